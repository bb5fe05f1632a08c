"""Model parameters: Table 1 of Sutton et al. (2004), our corrections, the calibration.

The defaults live in ``buccalmass/data/parameters.toml`` (value, unit, symbol,
source, allowed range, and the printed value where ours departs from Table 1).
A :class:`Parameters` object is immutable; :meth:`Parameters.replace` returns a
validated copy.  The compiled physics reads parameters by name from a NumPy
record, ``params.record`` (``p.sphere_radius``), whose dtype (:data:`PARAMETER_DTYPE`)
is built from the table: numba compiles one machine-code version per record
layout, so a reordered or extended table gives a different compiled signature
and can never be read by position from stale machine code.  ``params.values``
is the same numbers as a flat float array in table order (for Python code).

Examples
--------
>>> p = Parameters.default()
>>> p["sphere_radius"]
0.005
>>> p.replace(i2_max_force=0.72)["i2_max_force"]
0.72
>>> Parameters.printed()["activation_rate_constant"]
-0.0198
"""

from __future__ import annotations

import json
import math
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from .errors import InputError

__all__ = ["ParameterSpec", "Parameters", "PARAMETER_NAMES", "PARAMETER_DTYPE", "SPECS", "record_array", "scale_hinge_stiffness", "HINGE_STIFFNESS_PARAMETERS"]


@dataclass(frozen=True)
class ParameterSpec:
    """One entry of the parameter table."""

    name: str
    symbol: str
    value: float
    unit: str
    source: str
    printed: float | None = None
    min: float | None = None
    max: float | None = None
    min_exclusive: bool = False
    max_exclusive: bool = False

    def check(self, value: float, where: str = "") -> float:
        """Return ``value`` as float if allowed, else raise :class:`InputError`.

        Parameters
        ----------
        value : float
            The value to check, in this parameter's unit (:attr:`unit`, SI).
        where : str
            Prefix of the error message naming where the value came from (e.g. a file name and
            ``": "``); empty for none.

        Returns
        -------
        float
            ``value`` as a float, in the parameter's unit.

        Raises
        ------
        InputError
            When ``value`` is not a finite number or lies outside [:attr:`min`, :attr:`max`].
        """
        prefix = f"{where}parameter {self.name}"
        unit = "" if self.unit == "1" else f" {self.unit}"
        try:
            value = float(value)
        except (TypeError, ValueError):
            raise InputError(f"{prefix}: {value!r} is not a number") from None
        if not math.isfinite(value):
            raise InputError(f"{prefix}: {value!r} is not a finite number")
        if self.min is not None and (value < self.min or (self.min_exclusive and value == self.min)):
            op = ">" if self.min_exclusive else ">="
            raise InputError(f"{prefix} must be {op} {self.min:g}{unit}, got {value:g}")
        if self.max is not None and (value > self.max or (self.max_exclusive and value == self.max)):
            op = "<" if self.max_exclusive else "<="
            raise InputError(f"{prefix} must be {op} {self.max:g}{unit}, got {value:g}")
        return value


def _load_specs() -> dict[str, ParameterSpec]:
    text = resources.files("buccalmass").joinpath("data/parameters.toml").read_text(encoding="utf-8")
    table = tomllib.loads(text)
    return {name: ParameterSpec(name=name, **entry) for name, entry in table.items()}


SPECS: dict[str, ParameterSpec] = _load_specs()
PARAMETER_NAMES: tuple[str, ...] = tuple(SPECS)

#: Record layout of :attr:`Parameters.record`: one float64 field per parameter, in table order.
PARAMETER_DTYPE = np.dtype([(name, np.float64) for name in PARAMETER_NAMES], align=True)
_INDEX = {name: i for i, name in enumerate(PARAMETER_NAMES)}


def record_array(params: "Sequence[Parameters]") -> np.recarray:
    """The parameter sets as a record array (one record per set, fields by name).

    Parameters
    ----------
    params : sequence of Parameters
        The parameter sets, n of them.

    Returns
    -------
    numpy.recarray
        Shape (n,), dtype :data:`PARAMETER_DTYPE`: one record per set, one float64 field per
        parameter in SI units.
    """
    out = np.empty(len(params), dtype=PARAMETER_DTYPE)
    flat = out.view(np.float64).reshape(len(params), len(PARAMETER_NAMES))
    for i, q in enumerate(params):
        flat[i] = q.values
    return out.view(np.recarray)


@dataclass(frozen=True)
class Parameters:
    """An immutable, validated set of model parameters (SI units).

    Use :meth:`default` (our corrected Table 1 plus the calibration),
    :meth:`printed` (Table 1 exactly as printed, same calibration) and
    :meth:`replace` to change values.
    """

    values: np.ndarray = field(repr=False)
    label: str = "default"
    #: The values as a NumPy record, fields by name (``record.sphere_radius``): what the
    #: compiled physics takes as ``p``.  Set in ``__post_init__``.
    record: np.record = field(init=False, repr=False, compare=False)
    #: The same as a one-element structured array (plain ndarray): numba dispatches an
    #: array argument from Python much faster than a record (~5 vs ~17 us per call), so
    #: compiled functions called many times from Python take this (the ``*_at`` wrappers).
    row: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        v = np.array(self.values, dtype=float)
        if v.shape != (len(PARAMETER_NAMES),):
            raise InputError(f"parameters: expected {len(PARAMETER_NAMES)} values, got {v.shape}")
        for name, x in zip(PARAMETER_NAMES, v):
            SPECS[name].check(x)
        v.setflags(write=False)
        object.__setattr__(self, "values", v)
        rows = record_array([self])
        object.__setattr__(self, "record", rows[0])
        object.__setattr__(self, "row", rows.view(np.ndarray))

    @classmethod
    def default(cls) -> "Parameters":
        """Table 1 with the corrections of docs/model.md and the calibration.

        Returns
        -------
        Parameters
            The default set, labelled ``"default"`` (values in SI units).
        """
        return cls(np.array([SPECS[n].value for n in PARAMETER_NAMES]), "default")

    @classmethod
    def printed(cls) -> "Parameters":
        """Table 1 exactly as printed (misprints included), with the same calibration.

        Returns
        -------
        Parameters
            The printed set, labelled ``"printed"`` (values in SI units).
        """
        values = [SPECS[n].printed if SPECS[n].printed is not None else SPECS[n].value for n in PARAMETER_NAMES]
        return cls(np.array(values), "printed")

    def __getitem__(self, name: str) -> float:
        try:
            return float(self.values[_INDEX[name]])
        except KeyError:
            raise InputError(_unknown(name)) from None

    def replace(self, **changes: float) -> "Parameters":
        """A copy with some values changed (validated).

        Parameters
        ----------
        **changes : float
            New values by parameter name, each in that parameter's SI unit (see
            ``data/parameters.toml``); each is checked against its allowed range.

        Returns
        -------
        Parameters
            The copy; its label gains ``"+modified"`` when anything changed.

        Raises
        ------
        InputError
            For an unknown name (with the closest known names) or a value out of range.
        """
        v = self.values.copy()
        for name, value in changes.items():
            if name not in SPECS:
                raise InputError(_unknown(name))
            v[_INDEX[name]] = SPECS[name].check(value)
        return Parameters(v, self.label if not changes else f"{self.label}+modified")

    def as_dict(self) -> dict[str, float]:
        """``{name: value}`` in SI units.

        Returns
        -------
        dict of str to float
            Every parameter by name, in table order, in SI units.
        """
        return {n: float(x) for n, x in zip(PARAMETER_NAMES, self.values)}

    def table(self) -> dict[str, dict[str, Any]]:
        """``{name: {value, unit, symbol, source}}`` (the ``params --json`` output).

        Returns
        -------
        dict of str to dict
            Per parameter name: ``value`` (SI), ``unit``, ``symbol``, ``source`` and, where ours
            departs from Table 1, ``printed``.
        """
        out = {}
        for n, x in zip(PARAMETER_NAMES, self.values):
            s = SPECS[n]
            entry = {"value": float(x), "unit": s.unit, "symbol": s.symbol, "source": s.source}
            if s.printed is not None:
                entry["printed"] = s.printed
            out[n] = entry
        return out

    @classmethod
    def from_file(cls, path: str | Path, base: "Parameters | None" = None) -> "Parameters":
        """Read overrides ``{name: value}`` from a JSON or TOML file.

        Parameters
        ----------
        path : str or pathlib.Path
            A ``.toml`` file (anything else is read as JSON) mapping parameter names to values in
            SI units, or to tables with a ``value`` key.
        base : Parameters, optional
            The set the overrides apply to; :meth:`default` when None.

        Returns
        -------
        Parameters
            ``base`` with the file's values (validated).

        Raises
        ------
        InputError
            For a folder, an unreadable or malformed file, a file that is not a mapping, or an
            unknown name or out-of-range value (the message starts with the path).
        """
        path = Path(path)
        if path.is_dir():
            raise InputError(f"{path}: is a folder, not a parameter file")
        try:
            text = path.read_text(encoding="utf-8")
        except OSError as exc:
            raise InputError(f"{path}: cannot read ({exc.strerror})") from None
        try:
            data = tomllib.loads(text) if path.suffix == ".toml" else json.loads(text)
        except (ValueError, tomllib.TOMLDecodeError) as exc:
            raise InputError(f"{path}: malformed parameter file ({str(exc).splitlines()[0]})") from None
        if not isinstance(data, Mapping):
            raise InputError(f"{path}: expected a mapping of parameter names to values")
        flat = {k: (v["value"] if isinstance(v, Mapping) and "value" in v else v) for k, v in data.items()}
        try:
            return (base or cls.default()).replace(**flat)
        except InputError as exc:
            raise InputError(f"{path}: {exc}") from None


#: The hinge's elastic (Kelvin spring) coefficients scaled by :func:`scale_hinge_stiffness`.
HINGE_STIFFNESS_PARAMETERS = ("hinge_a1", "hinge_a2", "hinge_b1", "hinge_b2", "hinge_b3", "hinge_b4")


def scale_hinge_stiffness(params: Parameters, factor: float) -> Parameters:
    """Parameters with the hinge's elastic stiffness multiplied by ``factor`` [-].

    Scales the Kelvin spring S0 of both branches (protraction sigmoid A1, A2 and
    retraction cubic B1..B4, :data:`HINGE_STIFFNESS_PARAMETERS`) by one factor, so
    the elastic force S0 x_h is scaled by ``factor`` everywhere.  The Maxwell
    element and the dashpots are unchanged.

    Parameters
    ----------
    params : Parameters
        The set to scale.
    factor : float
        The multiplier of S0 [-], > 0.

    Returns
    -------
    Parameters
        ``params`` with the :data:`HINGE_STIFFNESS_PARAMETERS` multiplied by ``factor``.

    Raises
    ------
    InputError
        When ``factor`` is not a positive finite number.

    Examples
    --------
    >>> p = scale_hinge_stiffness(Parameters.default(), 1.2)
    >>> round(p["hinge_a2"] / Parameters.default()["hinge_a2"], 12)
    1.2
    """
    if isinstance(factor, bool) or not (isinstance(factor, (int, float)) and math.isfinite(factor) and factor > 0):
        raise InputError(f"hinge stiffness factor must be a positive number, got {factor!r}")
    return params.replace(**{name: params[name] * factor for name in HINGE_STIFFNESS_PARAMETERS})


def _unknown(name: str, prefix: str = "") -> str:
    import difflib

    close = difflib.get_close_matches(name, PARAMETER_NAMES, n=1)
    hint = f" (did you mean {close[0]}?)" if close else " (see `buccalmass params`)"
    return f"{prefix}unknown parameter {name!r}{hint}"
