"""The animals' measurements: the shipped ``data/animal_data.toml`` and users' ``--data`` files.

Values are kept in SI (lengths in m; periods in s; fractions and BML as they are); the unit a
file gives is converted once, here (:data:`UNITS`).

User files (``--data FILE``):

* a **table** of metric values: TOML with one table per value, as ``data/animal_data.toml``
  (``metric``, ``behaviour``, ``mean``, ``sd`` or ``sem``, ``n``, ``unit``, ``source``), or CSV with
  the columns ``metric, behaviour, mean, sd, n, unit`` (``sd`` and ``n`` may be empty; ``source``
  optional);
* a **translation curve** over the normalised cycle: CSV with the columns ``phase, mean_mm, sd_mm``
  and ``behaviour`` (one behaviour per file), phase from 0 to 1.  The curve is shifted to 0 at
  phase 0, as the model's cycle is (:func:`buccalmass.validation.metrics.normalised_cycle`).
"""

from __future__ import annotations

import csv
import math
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from ..errors import InputError
from .metrics import METRICS

__all__ = ["AnimalValue", "AnimalCurve", "BEHAVIOURS", "UNITS", "builtin_animal_data", "load_data"]

BEHAVIOURS = ("bite", "swallow", "loaded-swallow", "rejection")

#: Factor from a unit a file may give to the SI unit of the metric, per metric's SI unit.
UNITS = {"s": {"s": 1.0, "ms": 1e-3}, "m": {"m": 1.0, "mm": 1e-3}, "1": {"1": 1.0, "%": 1e-2}, "BML": {"BML": 1.0}}


@dataclass(frozen=True)
class AnimalValue:
    """One measured metric: mean and SD between animals (SI units of the metric), N (None when not given)."""

    key: str
    metric: str
    behaviour: str
    mean: float
    sd: float | None
    n: int | None
    unit: str
    source: str
    note: str = ""


@dataclass(frozen=True)
class AnimalCurve:
    """A translation curve over the normalised cycle: phase [-], mean and SD [m], 0 at phase 0."""

    key: str
    behaviour: str
    phase: np.ndarray
    mean_m: np.ndarray
    sd_m: np.ndarray
    source: str


def _number(value, what: str, where: str, *, optional: bool = False) -> float | None:
    if value is None or (isinstance(value, str) and value.strip() == ""):
        if optional:
            return None
        raise InputError(f"{where}: {what} is missing")
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{where}: {what} {value!r} is not a number") from None
    if not math.isfinite(x):
        raise InputError(f"{where}: {what} {value!r} is not finite")
    return x


def _value(key: str, entry: dict, where: str) -> AnimalValue:
    metric = entry.get("metric")
    if metric not in METRICS:
        raise InputError(f"{where}: metric {metric!r} is not one of {', '.join(METRICS)}")
    behaviour = entry.get("behaviour")
    if behaviour not in BEHAVIOURS:
        raise InputError(f"{where}: behaviour {behaviour!r} is not one of {', '.join(BEHAVIOURS)}")
    si = METRICS[metric][0]
    unit = str(entry.get("unit") or si)
    if unit not in UNITS[si]:
        raise InputError(f"{where}: unit {unit!r} does not fit {metric} (use one of {', '.join(UNITS[si])})")
    scale = UNITS[si][unit]
    mean = _number(entry.get("mean"), "mean", where)
    n_raw = _number(entry.get("n"), "n", where, optional=True)
    if n_raw is not None and (n_raw != int(n_raw) or n_raw < 2):
        raise InputError(f"{where}: n {entry.get('n')!r} must be a whole number of animals >= 2")
    n = None if n_raw is None else int(n_raw)
    sd = _number(entry.get("sd"), "sd", where, optional=True)
    sem = _number(entry.get("sem"), "sem", where, optional=True)
    if sem is not None:
        if sd is not None:
            raise InputError(f"{where}: give sd or sem, not both")
        if n is None:
            raise InputError(f"{where}: sem needs n (sd = sem * sqrt(n))")
        sd = sem * math.sqrt(n)
    if sd is not None and sd <= 0:
        raise InputError(f"{where}: sd must be > 0")
    return AnimalValue(key, metric, behaviour, mean * scale, None if sd is None else sd * scale, n, unit,
                       str(entry.get("source", "")), str(entry.get("note", "")))


def _from_toml(text: str, where: str) -> list[AnimalValue]:
    try:
        table = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{where}: not valid TOML ({exc})") from None
    out = []
    for key, entry in table.items():
        if not isinstance(entry, dict):
            raise InputError(f"{where}: {key} is not a table ([{key}] with metric, behaviour, mean, ...)")
        out.append(_value(key, entry, f"{where} [{key}]"))
    if not out:
        raise InputError(f"{where}: no measurements in the file")
    return out


def builtin_animal_data() -> list[AnimalValue]:
    """The shipped measurements (``buccalmass/data/animal_data.toml``), in SI units.

    Returns
    -------
    list of AnimalValue
        One per metric, behaviour and source, mean and SD in the metric's SI unit.
    """
    text = resources.files("buccalmass").joinpath("data/animal_data.toml").read_text(encoding="utf-8")
    return _from_toml(text, "animal_data.toml")


TABLE_COLUMNS = {"metric", "behaviour", "mean"}
CURVE_COLUMNS = {"phase", "mean_mm", "sd_mm", "behaviour"}


def _curve(rows: list[dict], path: Path) -> AnimalCurve:
    where = f"--data {path}"
    kinds = {r["behaviour"].strip() for r in rows}
    if len(kinds) != 1 or next(iter(kinds)) not in ("bite", "swallow"):
        raise InputError(f"{where}: the behaviour column must name one behaviour, bite or swallow (found {', '.join(sorted(kinds))})")
    cols = {}
    for name in ("phase", "mean_mm", "sd_mm"):
        cols[name] = np.array([_number(r[name], name, f"{where}: line {k + 2}") for k, r in enumerate(rows)])
    phase = cols["phase"]
    if phase.size < 2 or np.any(np.diff(phase) <= 0) or phase[0] < 0 or phase[-1] > 1:
        raise InputError(f"{where}: phase must increase from >= 0 to <= 1 (the normalised cycle)")
    if np.any(cols["sd_mm"] <= 0):
        raise InputError(f"{where}: sd_mm must be > 0")
    mean = cols["mean_mm"] - np.interp(0.0, phase, cols["mean_mm"])  # 0 at phase 0, as the model's cycle
    return AnimalCurve(path.stem, next(iter(kinds)), phase, 1e-3 * mean, 1e-3 * cols["sd_mm"], f"user: {path.name}")


def load_data(path: str | Path) -> list[AnimalValue] | AnimalCurve:
    """A user's ``--data`` file (module docstring): a list of values, or a curve.

    Parameters
    ----------
    path : str or pathlib.Path
        A ``.toml`` or ``.csv`` table (metric, behaviour, mean, sd, n, unit) or a ``.csv``
        curve (phase, mean_mm, sd_mm, behaviour).

    Returns
    -------
    list of AnimalValue or AnimalCurve
        The table's values (SI units), or the curve (converted to [m], shifted to 0 at phase 0).

    Raises
    ------
    InputError
        For a missing, unreadable or malformed file, or columns that are neither form.
    """
    path = Path(path)
    where = f"--data {path}"
    if not path.is_file():
        raise InputError(f"{where}: no such file")
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"{where}: cannot be read ({exc.__class__.__name__})") from None
    suffix = path.suffix.lower()
    if suffix == ".toml":
        return [_with_source(v, path) for v in _from_toml(text, where)]
    if suffix != ".csv":
        raise InputError(f"{where}: use a .csv (table or curve) or a .toml table")
    lines = [line for line in text.splitlines() if line.strip() and not line.lstrip().startswith("#")]
    reader = csv.DictReader(lines)
    columns = {c.strip() for c in (reader.fieldnames or [])}
    rows = [{(k or "").strip(): (v or "") for k, v in r.items()} for r in reader]
    if not rows:
        raise InputError(f"{where}: no rows after the header")
    if CURVE_COLUMNS <= columns:
        return _curve(rows, path)
    if TABLE_COLUMNS <= columns:
        return [_with_source(_value(f"{path.stem}_{k + 1}", r, f"{where}: line {k + 2}"), path) for k, r in enumerate(rows)]
    raise InputError(f"{where}: columns {', '.join(sorted(columns)) or 'none'}: a table needs metric, behaviour, mean "
                     "(sd, n, unit); a curve needs phase, mean_mm, sd_mm, behaviour")


def _with_source(v: AnimalValue, path: Path) -> AnimalValue:
    from dataclasses import replace

    return replace(v, source=f"user: {path.name}" + (f" ({v.source})" if v.source else ""))
