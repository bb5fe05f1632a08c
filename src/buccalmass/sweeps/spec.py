"""Sweep specifications: a TOML file read, checked and turned into a design.

A spec says which stimulus, which factors (model parameters or ``{placeholders}`` of an
inline stimulus) over which ranges, and which design (grid, Sobol, Latin hypercube,
random) picks the members; ``docs/sweeps.md`` documents the format.  Everything is
checked here, before any work starts: an error is one :class:`~buccalmass.errors.InputError`
line naming the spec file and the key.

Examples
--------
>>> spec = parse_spec('''
... stimulus = "i2=20@0-5;i1i3=20@{onset_s}-8.5"
... [design]
... kind = "grid"
... n = 3
... [factors]
... onset_s = [1.0, 5.0]
... i2_max_force = { values = [0.24, 0.48] }
... ''')
>>> spec.n_members
6
>>> design_table(spec)["onset_s"].tolist()
[1.0, 1.0, 3.0, 3.0, 5.0, 5.0]
"""

from __future__ import annotations

import itertools
import json
import math
import os
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping

import numpy as np

from ..errors import InputError
from ..params import SPECS, Parameters, _unknown
from ..stimulus import Stimulus, parse_pulses, pulse_fields, read_stimulus_csv

__all__ = ["Factor", "SweepSpec", "examples", "load_spec", "parse_spec", "design_table", "member_stimulus", "DESIGN_KINDS", "FORMS"]

#: Designs a sweep spec may ask for (``sensitivity`` adds ``saltelli`` and ``morris``).
DESIGN_KINDS = ("grid", "sobol", "lhs", "random")
#: Designs made by :mod:`buccalmass.sweeps.sensitivity` (not written in a spec).
SENSITIVITY_KINDS = ("saltelli", "morris")
#: Forms of the model a sweep can run.
FORMS = ("quasi-static", "full")
#: Largest number of members of one sweep (the store holds every member's summary in one array).
MAX_MEMBERS = 100_000_000
#: Prefix of a factor that is a threshold of the spec's closed-loop controller (``controller.x_on``).
THRESHOLD_PREFIX = "controller."


@dataclass(frozen=True)
class Factor:
    """One factor of a sweep: a model parameter, a stimulus placeholder or (kind ``threshold``,
    named ``controller.<comparator>``) a threshold of the closed-loop controller.

    Either a range ``[low, high]`` (absolute values, SI units) or a list ``values``.
    """

    name: str
    kind: str  # "parameter", "placeholder" or "threshold"
    unit: str
    low: float | None = None
    high: float | None = None
    values: tuple[float, ...] | None = None

    def scale(self, u: np.ndarray) -> np.ndarray:
        """Map unit-interval samples ``u`` [-] to this factor's values [its unit].

        Parameters
        ----------
        u : numpy.ndarray
            Samples in [0, 1) [-], any shape.

        Returns
        -------
        numpy.ndarray
            Same shape: low + u (high - low) for a range; for a list, the entry of u's equal-width
            bin.
        """
        if self.values is not None:
            idx = np.minimum((np.asarray(u) * len(self.values)).astype(np.int64), len(self.values) - 1)
            return np.asarray(self.values, dtype=float)[idx]
        return self.low + np.asarray(u, dtype=float) * (self.high - self.low)

    def grid(self, n: int) -> np.ndarray:
        """``n`` evenly spaced values over the range, or the list [its unit].

        Parameters
        ----------
        n : int
            Number of points of a range (ignored for a list).

        Returns
        -------
        numpy.ndarray
            Shape (n,) for a range (both ends included), the list's length for a list.
        """
        if self.values is not None:
            return np.asarray(self.values, dtype=float)
        return np.linspace(self.low, self.high, n)

    def canonical(self) -> dict[str, Any]:
        """The factor as plain JSON data: its kind, unit and range or list.

        Returns
        -------
        dict
            ``kind``, ``unit`` and ``range`` ([low, high]) or ``values``.
        """
        out: dict[str, Any] = {"kind": self.kind, "unit": self.unit}
        if self.values is not None:
            out["values"] = list(self.values)
        else:
            out["range"] = [self.low, self.high]
        return out


@dataclass(frozen=True)
class SweepSpec:
    """A checked sweep specification (see ``docs/sweeps.md``)."""

    factors: tuple[Factor, ...]
    design: str
    n: int
    seed: int | None
    form: str = "quasi-static"
    stimulus_template: str | None = None
    stimulus: Stimulus | None = None
    duration_s: float | None = None
    fixed: Mapping[str, float] = field(default_factory=dict)
    time_courses: bool = False
    dt: float = 1e-3
    where: str = "spec"
    source_text: str = ""
    controller: Any = None  # a buccalmass.control.spec.Controller: a closed-loop sweep (no stimulus)
    load: Any = None  # a buccalmass.control.spec.Load or None

    @property
    def closed_loop(self) -> bool:
        """Whether the members run a controller (a closed loop) rather than a stimulus."""
        return self.controller is not None

    @property
    def thresholds(self) -> tuple[str, ...]:
        """The factors that are controller thresholds, as comparator names."""
        return tuple(f.name[len(THRESHOLD_PREFIX):] for f in self.factors if f.kind == "threshold")

    @property
    def factor_names(self) -> tuple[str, ...]:
        """The factors' names, in the spec's order."""
        return tuple(f.name for f in self.factors)

    @property
    def placeholders(self) -> tuple[str, ...]:
        """The names of the factors that fill the stimulus template's ``{placeholders}``."""
        return tuple(f.name for f in self.factors if f.kind == "placeholder")

    @property
    def n_members(self) -> int:
        """Members of the design [-]."""
        d = len(self.factors)
        if self.design == "grid":
            return math.prod(len(f.grid(self.n)) for f in self.factors)
        if self.design == "saltelli":
            return self.n * (d + 2)
        if self.design == "morris":
            return self.n * (d + 1)
        return self.n

    def base_parameters(self) -> Parameters:
        """The parameter set every member starts from: the defaults with ``[set]`` applied.

        Returns
        -------
        Parameters
            The base set (SI units).
        """
        return Parameters.default().replace(**dict(self.fixed))

    def canonical(self) -> dict[str, Any]:
        """Everything that decides the store's content, as plain JSON data (no file paths).

        Returns
        -------
        dict
            ``stimulus``, ``duration_s`` [s], ``form``, ``design``, ``factors``, ``set`` and
            ``save`` (``dt`` [s]).
        """
        stim: Any
        if self.closed_loop:
            stim = {"controller": _plain(self.controller), "load": _plain(self.load)}
        elif self.stimulus_template is not None:
            stim = {"pulses": self.stimulus_template}
        else:
            stim = {name: getattr(self.stimulus, name).tolist() for name in ("time_s", "i2_hz", "i1i3_hz")}
        return {
            "stimulus": stim,
            "duration_s": self.duration_s,
            "form": self.form,
            "design": {"kind": self.design, "n": self.n, "seed": self.seed},
            "factors": {f.name: f.canonical() for f in self.factors},
            "set": dict(sorted(self.fixed.items())),
            "save": {"time_courses": self.time_courses, "dt": self.dt},
        }

    def canonical_json(self) -> str:
        """:meth:`canonical` as compact JSON with sorted keys (compared to tell one store's maker).

        Returns
        -------
        str
            The JSON text.
        """
        return json.dumps(self.canonical(), sort_keys=True, separators=(",", ":"))

    def with_design(self, kind: str, n: int) -> "SweepSpec":
        """A copy with another design (used by ``sensitivity``).

        Parameters
        ----------
        kind : str
            The design's kind (``"grid"``, ``"sobol"``, ``"lhs"``, ``"random"``, ``"saltelli"``,
            ``"morris"``).
        n : int
            Its size parameter.

        Returns
        -------
        SweepSpec
            The copy.
        """
        from dataclasses import replace

        return replace(self, design=kind, n=n)


def _plain(obj) -> Any:
    """A controller or load (frozen dataclasses) as plain JSON data: every field, so the store
    says exactly which controller ran, whether it came from a preset or a file."""
    import dataclasses

    if obj is None:
        return None
    if dataclasses.is_dataclass(obj):
        return {f.name: _plain(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, Mapping):  # as [key, value] pairs: the order of neurons is their evaluation order
        return [[str(k), _plain(v)] for k, v in obj.items()]
    if isinstance(obj, (list, tuple)):
        return [_plain(v) for v in obj]
    if isinstance(obj, float) and not math.isfinite(obj):
        return repr(obj)  # "inf": JSON has no infinity
    return obj


def _closed_loop_inputs(data: Mapping[str, Any], where: str, base_dir: Path | None):
    """(controller, load) of a closed-loop spec (``controller = NAME | FILE.toml``, optional
    ``load = NAME | FILE.toml``; files relative to the spec), or (None, None)."""

    def resolve(value, key):
        if not isinstance(value, str):
            raise InputError(f"{where}: {key} must be a built-in name or a .toml file (string), got {value!r}")
        if value.endswith(".toml") and base_dir is not None and not Path(value).is_absolute():
            return base_dir / value
        return value

    if "controller" not in data:
        if "load" in data:
            raise InputError(f"{where}: load applies to a closed-loop run: give controller = NAME (e.g. 'reduced-swallow') too")
        return None, None
    from ..control.spec import load_controller, load_load  # the control package imports the engine (1 s): only when needed

    try:
        ctl = load_controller(resolve(data["controller"], "controller"))
    except InputError as exc:
        raise InputError(f"{where}: controller: {exc}") from None
    ld = None
    if "load" in data:
        try:
            ld = load_load(resolve(data["load"], "load"))
        except InputError as exc:
            raise InputError(f"{where}: load: {exc}") from None
    return ctl, ld


def _factor_items(raw: Mapping[str, Any]) -> list[tuple[str, Any]]:
    """The [factors] entries; ``controller.x_on = ...`` (a TOML dotted key, i.e. a table
    ``controller``) becomes the factor ``controller.x_on``."""
    items = []
    for name, value in raw.items():
        if name == "controller" and isinstance(value, dict) and set(value) != {"values"}:
            items.extend((THRESHOLD_PREFIX + k, v) for k, v in value.items())
        else:
            items.append((name, value))
    return items


def examples() -> dict[str, Path]:
    """The example specs shipped with the package, ``{name: path}`` (``data/examples/*.toml``).

    Returns
    -------
    dict of str to pathlib.Path
        File stem -> path, sorted by name.
    """
    from importlib import resources

    folder = resources.files("buccalmass").joinpath("data/examples")
    return {p.name[:-5]: Path(str(p)) for p in sorted(folder.iterdir(), key=lambda p: p.name) if p.name.endswith(".toml")}


def load_spec(path: str | Path, design_required: bool = True) -> SweepSpec:
    """Read and check a sweep spec file (TOML); ``design_required=False``: [design] may be
    left out (``sensitivity`` makes its own design and takes only the seed from it).

    Parameters
    ----------
    path : str or pathlib.Path
        The spec file, or the name of a shipped example (:func:`examples`).
    design_required : bool
        Whether a ``[design]`` table must be given.

    Returns
    -------
    SweepSpec
        The checked spec.

    Raises
    ------
    InputError
        When the file cannot be read or the spec is invalid (:func:`parse_spec`).
    """
    path = Path(path)
    if not path.exists() and path.name == str(path) and path.stem in examples():
        path = examples()[path.stem]  # a shipped example, by name
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError(f"{path}: no such file (shipped examples: {', '.join(examples())})") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: cannot read ({getattr(exc, 'strerror', None) or exc})") from None
    return parse_spec(text, where=str(path), base_dir=path.parent, design_required=design_required)


def _number(value, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise InputError(f"{where}: expected a finite number, got {value!r}")
    return float(value)


def _template_fields(template: str, where: str) -> dict[str, str]:
    """``{placeholder: unit}`` of an inline-pulse template, read by the ``--pulses`` grammar
    (:func:`buccalmass.stimulus.pulse_fields`, which refuses what it does not define)."""
    names: dict[str, str] = {}
    for _, *fields in pulse_fields(template, placeholders=True, what=f"{where}: stimulus"):
        for value, unit in zip(fields, ("Hz", "s", "s")):
            if isinstance(value, str):
                names.setdefault(value, unit)
    return names


def member_stimulus(template: str, values: Mapping[str, float]) -> Stimulus:
    """The stimulus of one member: ``template`` with its placeholders filled in [Hz, s].

    Parameters
    ----------
    template : str
        Inline pulses with ``{placeholder}`` fields (``--pulses`` grammar).
    values : mapping of str to float
        Each placeholder's value, in its field's unit ([Hz] or [s]).

    Returns
    -------
    Stimulus
        The member's stimulus.
    """
    return parse_pulses(template.format_map({k: repr(float(v)) for k, v in values.items()}))


@dataclass(frozen=True)
class Key:
    """One key of a spec's table, declared: the TOML types it takes, its default, its rule.

    ``types`` are the Python types TOML gives (a number is ``(int, float)``, never ``bool``);
    ``rule`` the condition a value of those types must meet, and ``must`` how the error says
    it ("... must be <must>, got <value>").  :func:`_read_table` is the one validator.
    """

    types: tuple[type, ...]
    default: Any = None
    rule: Callable[[Any], bool] | None = None
    must: str = ""


_NUMBER = (int, float)
_POSITIVE = Key(_NUMBER, None, lambda v: math.isfinite(v) and v > 0, "> 0 s")

#: The top level of a spec (the stimulus and the controller are read by :func:`_stimulus_inputs`).
TOP_KEYS: dict[str, Key] = {
    "stimulus": Key((str,), None, None, "a string like 'i2=20@0-5;i1i3=20@{onset_s}-8.5'"),
    "stimulus_file": Key((str,), None, None, "a path (string)"),
    "controller": Key((str,)),
    "load": Key((str,)),
    "duration_s": _POSITIVE,
    "form": Key((str,), "quasi-static", lambda v: v in FORMS, f"one of {', '.join(FORMS)}"),
    "design": Key((dict,), {}),
    "factors": Key((dict,), {}),
    "set": Key((dict,), {}),
    "save": Key((dict,), {}),
}
#: ``[design]``: how the members are picked (``n`` defaults by :func:`_design`).
DESIGN_KEYS: dict[str, Key] = {
    "kind": Key((str,), "grid", lambda v: v in DESIGN_KINDS, f"one of {', '.join(DESIGN_KINDS)}"),
    "n": Key((int,), None, lambda v: v >= 1, "a positive integer"),
    "seed": Key((int,), None, lambda v: v >= 0, "a non-negative integer"),
}
#: ``[save]``: what each member keeps.
SAVE_KEYS: dict[str, Key] = {
    "time_courses": Key((bool,), False, None, "true or false"),
    "dt": Key(_NUMBER, 1e-3, lambda v: math.isfinite(v) and v > 0, "> 0 s"),
}
_TOP_KEYS = set(TOP_KEYS)


def _read_table(data: Mapping[str, Any], keys: Mapping[str, Key], where: str) -> dict[str, Any]:
    """``data`` checked against its declared ``keys``: unknown keys, types and rules, defaults
    filled in.  ``where`` starts each error ("spec.toml: [design]")."""
    unknown = sorted(set(data) - set(keys))
    if unknown:
        raise InputError(f"{where} unknown key {unknown[0]!r} (known: {', '.join(keys)})")
    out = {}
    for name, key in keys.items():
        if name not in data:
            out[name] = key.default
            continue
        value = data[name]
        typed = isinstance(value, key.types) and not (isinstance(value, bool) and bool not in key.types)
        if not typed or (key.rule is not None and not key.rule(value)):
            if key.types == (dict,):
                raise InputError(f"{where} {name} must be a table ([{name}])")
            if not key.must:
                raise InputError(f"{where} {name}: expected {' or '.join(t.__name__ for t in key.types)}, got {value!r}")
            shown = f"{value:g}" if typed and isinstance(value, float) else repr(value)
            raise InputError(f"{where} {name} must be {key.must}, got {shown}")
        out[name] = float(value) if key.types == _NUMBER else value
    return out


def parse_spec(text: str, where: str = "spec", base_dir: Path | None = None, design_required: bool = True) -> SweepSpec:
    """Parse and check the TOML text of a sweep spec; errors name ``where`` and the key.

    Parameters
    ----------
    text : str
        The spec (TOML, docs/sweeps.md).
    where : str
        The spec's name in error messages (its file).
    base_dir : Path, optional
        Folder that relative ``stimulus_file``, ``controller`` and ``load`` paths start from.
    design_required : bool
        False: ``[design]`` may leave ``n`` out (``sensitivity`` makes its own design).

    Returns
    -------
    SweepSpec
    """
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{where}: not valid TOML ({str(exc).splitlines()[0]})") from None
    unknown = sorted(set(data) - _TOP_KEYS)
    if unknown:
        raise InputError(f"{where}: unknown key {unknown[0]!r} (known: {', '.join(sorted(_TOP_KEYS))})")
    for table in ("design", "factors", "set", "save"):
        if table in data and not isinstance(data[table], dict):
            raise InputError(f"{where}: {table} must be a table ([{table}])")
    controller, load, template, stimulus, fields = _stimulus_inputs(data, where, base_dir)
    top = _read_table({k: v for k, v in data.items() if k in ("duration_s", "form")}, TOP_KEYS, f"{where}:")
    duration, form = top["duration_s"], top["form"]
    if controller is not None:
        if duration is None:
            raise InputError(f"{where}: a closed-loop sweep needs duration_s (a controller runs until stopped)")
        if form != "quasi-static":
            raise InputError(f"{where}: a closed-loop controller runs the quasi-static form only; remove form = {form!r}")
    fixed = _fixed_parameters(data.get("set", {}), where)
    factors = _factors(data.get("factors", {}), where, fields, fixed, template, controller)
    kind, n, seed = _design(data.get("design", {}), where, factors, design_required)
    save = _read_table(data.get("save", {}), SAVE_KEYS, f"{where}: [save]")
    if controller is not None and save["time_courses"]:
        raise InputError(f"{where}: [save] time_courses is not available for a closed-loop sweep (summary outputs only); "
                         "run `buccalmass simulate --controller` for one member's time courses")
    spec = SweepSpec(
        factors=tuple(factors), design=kind, n=n, seed=seed, form=form, stimulus_template=template,
        stimulus=stimulus, duration_s=duration, fixed=fixed, time_courses=save["time_courses"], dt=save["dt"],
        where=where, source_text=text, controller=controller, load=load,
    )
    if spec.n_members > MAX_MEMBERS:
        raise InputError(f"{where}: the design has {spec.n_members:,} members (limit {MAX_MEMBERS:,}); lower n")
    check_members(spec)
    return spec


def _stimulus_inputs(data: Mapping[str, Any], where: str, base_dir: Path | None):
    """(controller, load, template, stimulus, placeholder units) of a spec: exactly one of an
    inline ``stimulus`` (a template with ``{placeholders}``), a ``stimulus_file`` or a ``controller``."""
    has_inline, has_file = "stimulus" in data, "stimulus_file" in data
    controller, load = _closed_loop_inputs(data, where, base_dir)
    if controller is not None and (has_inline or has_file):
        raise InputError(f"{where}: give a stimulus or a controller, not both (a controller makes its own stimulus from the state)")
    if controller is None and has_inline == has_file:
        raise InputError(f"{where}: give exactly one of stimulus (inline pulses), stimulus_file or controller")
    if controller is not None:
        return controller, load, None, None, {}
    given = _read_table({k: data[k] for k in ("stimulus", "stimulus_file") if k in data}, TOP_KEYS, f"{where}:")
    if has_inline:
        return None, None, given["stimulus"], None, _template_fields(given["stimulus"], where)
    file = Path(given["stimulus_file"])
    if not file.is_absolute() and base_dir is not None:
        file = base_dir / file
    try:
        return None, None, None, read_stimulus_csv(file), {}
    except InputError as exc:
        raise InputError(f"{where}: stimulus_file: {exc}") from None


def _fixed_parameters(raw: Mapping[str, Any], where: str) -> dict[str, float]:
    """``[set]``: parameter changes applied to every member, each checked against its range [SI units]."""
    fixed: dict[str, float] = {}
    for name, value in raw.items():
        if name not in SPECS:
            raise InputError(f"{where}: [set] {_unknown(name)}")
        fixed[name] = SPECS[name].check(_number(value, f"{where}: [set] {name}"), where=f"{where}: [set] ")
    return fixed


def _factor_kind(name: str, key: str, fields, fixed, template, controller) -> tuple[str, str]:
    """(kind, unit) of the factor ``name``: a controller threshold, a stimulus placeholder or a parameter."""
    if name.startswith(THRESHOLD_PREFIX):
        if controller is None:
            raise InputError(f"{key}: a controller threshold needs controller = NAME (e.g. 'reduced-swallow') at the top of the spec")
        comparator = name[len(THRESHOLD_PREFIX):]
        names = [c.name for c in controller.comparators]
        if comparator not in names:
            raise InputError(f"{key}: controller {controller.name} has no comparator {comparator!r} (thresholds: "
                             f"{', '.join(THRESHOLD_PREFIX + c for c in names)})")
        from ..control.spec import SIGNALS

        return "threshold", SIGNALS[controller.comparator(comparator).signal][1]
    if name in fields:
        return "placeholder", fields[name]
    if name in SPECS:
        if name in fixed:
            raise InputError(f"{key}: also fixed in [set]; keep one")
        return "parameter", SPECS[name].unit
    hint = _unknown(name)
    if template is not None:
        hint += f"; the stimulus's placeholders are {', '.join(fields) or 'none'}"
    if controller is not None:
        hint += f"; the controller's thresholds are {', '.join(THRESHOLD_PREFIX + c.name for c in controller.comparators)}"
    raise InputError(f"{key}: not a parameter or a stimulus placeholder: {hint}")


def _factor(name: str, kind: str, unit: str, value: Any, key: str) -> Factor:
    """One ``[factors]`` entry: a range ``[low, high]`` or ``{ values = [...] }``, each value
    within its allowed range (a parameter's bounds; stimulus frequencies and times >= 0)."""
    if isinstance(value, dict):
        if set(value) != {"values"}:
            raise InputError(f"{key}: a table factor takes only values = [...]")
        values = value["values"]
        if not isinstance(values, list) or not values:
            raise InputError(f"{key}: values must be a non-empty list of numbers")
        values = tuple(_number(v, f"{key}: values") for v in values)
        if len(set(values)) != len(values):
            raise InputError(f"{key}: values has duplicates")
        factor, checks = Factor(name, kind, unit, values=values), values
    elif isinstance(value, list) and len(value) == 2:
        low, high = (_number(v, key) for v in value)
        if not low < high:
            raise InputError(f"{key}: range [{low:g}, {high:g}] is empty; need low < high")
        factor, checks = Factor(name, kind, unit, low=low, high=high), (low, high)
    else:
        raise InputError(f"{key}: expected [low, high] or {{ values = [...] }}, got {value!r}")
    for v in checks:
        if kind == "parameter":
            SPECS[name].check(v, where=f"{key}: ")
        elif kind == "placeholder" and v < 0:
            raise InputError(f"{key}: {v:g} {unit} is negative (stimulus {'frequencies' if unit == 'Hz' else 'times'} are >= 0)")
    return factor


def _factors(raw: Mapping[str, Any], where: str, fields, fixed, template, controller) -> list[Factor]:
    """``[factors]``: at least one, each a parameter, a placeholder of the stimulus or a threshold;
    every placeholder of the stimulus has one."""
    if not raw:
        raise InputError(f"{where}: [factors] is empty: give at least one parameter or stimulus placeholder")
    factors = []
    for name, value in _factor_items(raw):
        key = f"{where}: [factors] {name}"
        kind, unit = _factor_kind(name, key, fields, fixed, template, controller)
        factors.append(_factor(name, kind, unit, value, key))
    missing = [name for name in fields if name not in raw]
    if missing:
        raise InputError(f"{where}: stimulus placeholder {{{missing[0]}}} has no entry in [factors]")
    return factors


def _design(raw: Mapping[str, Any], where: str, factors: list[Factor], design_required: bool) -> tuple[str, int, int | None]:
    """``[design]`` → (kind, n, seed), with the rules that tie them to each other and to the factors."""
    design = _read_table(raw, DESIGN_KEYS, f"{where}: [design]")
    kind, n, seed = design["kind"], design["n"], design["seed"]
    if n is None:
        n = 1 if all(f.values is not None for f in factors) else None if design_required else 2
    if n is None:
        raise InputError(f"{where}: [design] n is missing (members, or points per factor for a grid)")
    if kind == "grid" and n < 2 and any(f.values is None for f in factors):
        raise InputError(f"{where}: [design] a grid needs n >= 2 points per range factor, got {n}")
    if kind == "sobol" and n & (n - 1):
        raise InputError(f"{where}: [design] a Sobol design needs n a power of 2 (its balance properties), got {n}; use {1 << n.bit_length()}")
    if kind != "grid" and seed is None:
        raise InputError(f"{where}: [design] a {kind} design needs a seed (so a rerun makes the same members)")
    return kind, n, seed


def check_members(spec: SweepSpec) -> None:
    """Check, before any work, that every member's stimulus and parameters can be built.

    Parameter ranges were checked at both ends (allowed ranges are intervals); a stimulus
    template is checked at every combination of its placeholders' extreme values (the
    corners of the box), where overlapping or reversed pulses would first show.

    Parameters
    ----------
    spec : SweepSpec
        The sweep's specification.

    Raises
    ------
    InputError
        Naming the corner at which a stimulus cannot be built.
    """
    if spec.stimulus_template is None:
        return
    ph = [f for f in spec.factors if f.kind == "placeholder"]
    ends = [(min(f.values), max(f.values)) if f.values is not None else (f.low, f.high) for f in ph]
    for corner in itertools.product(*ends):
        values = dict(zip((f.name for f in ph), corner))
        try:
            member_stimulus(spec.stimulus_template, values)
        except InputError as exc:
            shown = ", ".join(f"{k}={v:g}" for k, v in values.items())
            raise InputError(f"{spec.where}: stimulus at {shown}: {exc}") from None


def design_table(spec: SweepSpec) -> dict[str, np.ndarray]:
    """Each factor's value for every member, ``{name: array (n_members,)}`` [the factor's unit].

    ``grid``: the full factorial of ``n`` evenly spaced points per range (lists as given), the
    last factor varying fastest; ``sobol``: a scrambled Sobol' sequence
    (:class:`scipy.stats.qmc.Sobol`); ``lhs``: a Latin hypercube (each factor's ``n``
    equal strata of [0, 1) in a random order, one uniform point in each: McKay, Beckman &
    Conover 1979); ``random``: uniform; all from :func:`numpy.random.default_rng` seeded by
    ``seed``.  A list factor in a sampled design takes the list entry of the sample's
    equal-width bin.  ``saltelli`` / ``morris``: SALib's samples (see
    :mod:`buccalmass.sweeps.sensitivity`).

    The Latin hypercube is these two NumPy lines, not :class:`scipy.stats.qmc.LatinHypercube`
    (the same construction): that class is reached only through all of ``scipy.stats``,
    1.3-1.7 s of CPU to import in the command's process, on the critical path of a sweep's
    start on 2 cores (CHANGELOG.md, "Start-up, sixth pass").  Sobol' sequences need
    SciPy's direction numbers and scrambling, and import it.

    Parameters
    ----------
    spec : SweepSpec
        The sweep's specification.

    Returns
    -------
    dict of str to numpy.ndarray
        Factor name -> values, shape (n_members,).
    """
    d = len(spec.factors)
    if spec.design == "grid":
        axes = [f.grid(spec.n) for f in spec.factors]
        mesh = np.meshgrid(*axes, indexing="ij")
        return {f.name: m.ravel().copy() for f, m in zip(spec.factors, mesh)}
    if spec.design in SENSITIVITY_KINDS:
        from .sensitivity import sample

        x = sample(spec)
        return {f.name: x[:, i].copy() for i, f in enumerate(spec.factors)}
    rng = np.random.default_rng(spec.seed)
    if spec.design == "sobol":
        from scipy.stats import qmc

        u = qmc.Sobol(d, scramble=True, rng=rng).random_base2(int(math.log2(spec.n)))
    elif spec.design == "lhs":
        strata = rng.permuted(np.tile(np.arange(spec.n), (d, 1)), axis=1).T  # (n, d): stratum of each member per factor
        u = (strata + rng.random((spec.n, d))) / spec.n
    else:
        u = rng.random((spec.n, d))
    return {f.name: f.scale(u[:, i]) for i, f in enumerate(spec.factors)}


def check_out(out) -> Path:
    """``--out`` as a Path; InputError unless it names a Zarr folder (``*.zarr``).

    Parameters
    ----------
    out : str or pathlib.Path
        The ``--out`` argument.

    Returns
    -------
    pathlib.Path
        ``out``.

    Raises
    ------
    InputError
        When ``out`` does not end in ``.zarr``, is a file, or its nearest existing folder is
        not writable.
    """
    out = Path(out)
    if out.suffix != ".zarr":
        raise InputError(f"--out {out}: a sweep store is a Zarr folder; name it *.zarr")
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {out}: is a file, not a Zarr folder")
    parent = next((q for q in out.absolute().parents if q.exists()), None)  # the store's nearest existing folder
    if parent is not None and not (parent.is_dir() and os.access(parent, os.W_OK | os.X_OK)):
        raise InputError(f"--out {out}: cannot write in {parent}")  # before any cluster starts
    return out
