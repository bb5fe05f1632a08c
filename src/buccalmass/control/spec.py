"""Controllers and loads as data: the description, its TOML form, and its compilation to arrays.

A closed-loop controller (docs/control.md) is a small Boolean circuit that reads
the mechanics back:

* **signals** of the model (:data:`SIGNALS`): position, velocity, activations, I1/I3's axial
  force, the load, the grasp state, the time a neuron has spent in its state, the time;
* **comparators**: one signal against a threshold, with hysteresis (``above``: on when the
  signal rises through ``on``, off when it falls through ``on - hysteresis``; ``below`` the
  mirror image).  Thresholds may differ per batch member (:meth:`Controller.thresholds`);
* **sensory inputs**: Boolean schedules of time (the chemical/mechanical inputs that select
  bite, swallow or rejection in Webster-Wood et al. 2020);
* **neurons**: Boolean, each a sum of products of literals (comparators, neurons, inputs, each
  possibly negated), evaluated in declared order and repeated until nothing changes;
* **timers**: a comparator on ``time_in_state_s`` of a neuron;
* a **motor map**: Hz per active neuron onto I2 and I1/I3 (summed), and a grasp command (0-1)
  that drives the grasp state g (dg/dt = (command - g)/tau_g) the loads use.

A :class:`Load` is an external force on the odontophore (:mod:`buccalmass.control.loads`).
:func:`compile_controller` turns a controller, a load and per-member thresholds into flat
NumPy arrays (:class:`CompiledController`) read by the compiled kernel
(:mod:`buccalmass.control.kernel`) and by the SciPy reference (:mod:`buccalmass.control.reference`).
"""

from __future__ import annotations

import math
import re
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from ..errors import InputError
from ..stimulus import MAX_FREQUENCY_HZ

__all__ = [
    "SIGNALS",
    "Comparator",
    "SensoryInput",
    "Controller",
    "Load",
    "ClosedLoop",
    "CompiledController",
    "compile_controller",
    "load_controller",
    "load_load",
    "builtin_controllers",
    "builtin_loads",
]

#: Signals a comparator can read: name -> (code, unit, meaning).
SIGNALS = {
    "x_bml": (0, "BML", "sphere displacement from rest, anterior positive"),
    "v_bml_s": (1, "BML/s", "sphere velocity, anterior positive"),
    "act_i2": (2, "1", "I2 activation Act (eq 6c)"),
    "act_i1i3": (3, "1", "I1/I3 activation Act (eq 6c)"),
    "f_i1i3_n": (4, "N", "axial force of I1/I3 on the sphere (eq 11b)"),
    "load_n": (5, "N", "force of the external load on the odontophore (tether tension for a seaweed)"),
    "grasp": (6, "1", "grasp state g"),
    "time_in_state_s": (7, "s", "time since the named neuron last changed"),
    "time_s": (8, "s", "time since the start of the run"),
}
SIG_X, SIG_V, SIG_ACT_I2, SIG_ACT_I1I3, SIG_F_I1I3, SIG_LOAD, SIG_GRASP, SIG_TIME_IN_STATE, SIG_TIME = range(9)

LOAD_NONE, LOAD_RAMP, LOAD_SEAWEED = 0, 1, 2
_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
#: Reserved neuron of a breakable seaweed (1 while the seaweed is held in the tether).
SEAWEED_NEURON = "seaweed_attached"


@dataclass(frozen=True)
class Comparator:
    """One threshold on one signal.

    ``direction`` "above": on once the signal rises through ``threshold``, off once it falls
    through ``threshold - hysteresis``; "below": on once it falls through ``threshold``, off
    once it rises through ``threshold + hysteresis``.  Units: the signal's (:data:`SIGNALS`).
    ``neuron`` names the neuron of a ``time_in_state_s`` signal (a timer).
    """

    name: str
    signal: str
    direction: str
    threshold: float
    hysteresis: float = 0.0
    neuron: str | None = None


@dataclass(frozen=True)
class SensoryInput:
    """A Boolean input of time: ``values[i]`` holds from ``times_s[i]`` [s] (first time 0)."""

    name: str
    times_s: tuple[float, ...]
    values: tuple[bool, ...]

    def value_at(self, t: float) -> bool:
        k = int(np.searchsorted(self.times_s, t, side="right")) - 1
        return bool(self.values[max(k, 0)])


@dataclass(frozen=True)
class Controller:
    """A closed-loop controller (see the module docstring).

    ``neurons`` maps each neuron, in evaluation order, to its rule: a tuple of products, each a
    tuple of literals ``"name"`` or ``"!name"`` (a comparator, neuron or input; ``"true"``).
    ``motor`` maps a neuron to ``{"i2_hz": .., "i1i3_hz": .., "grasp": ..}`` [Hz, Hz, -].
    ``initial`` are the neurons on at t = 0 before the first evaluation; ``stall_time_s`` [s]
    marks a run ``stalled`` when no neuron changes for that long; ``grasp_time_constant_s``
    [s] is tau_g of the grasp state.
    """

    name: str
    comparators: tuple[Comparator, ...]
    neurons: Mapping[str, tuple[tuple[str, ...], ...]]
    motor: Mapping[str, Mapping[str, float]]
    inputs: tuple[SensoryInput, ...] = ()
    initial: tuple[str, ...] = ()
    stall_time_s: float = 30.0
    grasp_time_constant_s: float = 0.707
    description: str = ""
    source: str = ""

    def __post_init__(self) -> None:
        _validate_controller(self, self.name)

    @property
    def neuron_names(self) -> tuple[str, ...]:
        return tuple(self.neurons)

    def comparator(self, name: str) -> Comparator:
        for c in self.comparators:
            if c.name == name:
                return c
        raise InputError(f"controller {self.name}: no comparator {name!r} (have {', '.join(c.name for c in self.comparators)})")

    def thresholds(self, **per_member: Sequence[float] | float) -> dict[str, np.ndarray]:
        """Per-member thresholds ``{comparator: array}`` for :func:`compile_controller`
        (a check of the names; the values are in the signal's unit)."""
        out = {}
        for name, values in per_member.items():
            self.comparator(name)
            arr = np.atleast_1d(np.asarray(values, dtype=float))
            if not np.all(np.isfinite(arr)):
                raise InputError(f"controller {self.name}: threshold {name} must be finite numbers")
            out[name] = arr
        return out

    def with_inputs(self, **schedules: Sequence[tuple[float, bool]]) -> "Controller":
        """A copy with some sensory inputs replaced by schedules ``[(time_s, value), ...]``."""
        known = {i.name: i for i in self.inputs}
        new = dict(known)
        for name, rows in schedules.items():
            if name not in known:
                raise InputError(f"controller {self.name}: no sensory input {name!r} (have {', '.join(known) or 'none'})")
            rows = list(rows)
            new[name] = SensoryInput(name, tuple(float(t) for t, _ in rows), tuple(bool(v) for _, v in rows))
        return Controller(
            self.name + "+inputs", self.comparators, self.neurons, self.motor, tuple(new.values()), self.initial,
            self.stall_time_s, self.grasp_time_constant_s, self.description, self.source,
        )



@dataclass(frozen=True)
class Load:
    """An external axial force on the odontophore (docs/control.md, "Loads").

    ``kind`` "ramp": F = ``force_n`` x g x ramp(t), ramp rising linearly from 0 at
    ``ramp_start_s`` to 1 at ``ramp_end_s`` (the C++ model's perturbed swallow: 100 mN,
    1.5-2.5 s).  ``kind`` "seaweed": a seaweed tethered outside the mouth, held by the grasper
    with static/kinetic friction ``static_friction``/``kinetic_friction`` times the grasp force
    ``grasp_force_n`` x g; it resists only retraction; it breaks once the tether tension exceeds
    ``strength_n`` and then ``after_break`` = "latch" (stays broken, Bennington et al. 2025) or
    "rearm" (held again once X < ``rearm_below_bml`` with the grasper open, g <
    ``rearm_grasp_below``; Webster-Wood et al. 2020 re-arm at x < 0.3 while protracting).
    """

    name: str
    kind: str
    force_n: float = 0.0
    ramp_start_s: float = 1.5
    ramp_end_s: float = 2.5
    grasp_force_n: float = 0.0
    static_friction: float = 0.4
    kinetic_friction: float = 0.3
    strength_n: float = math.inf
    after_break: str = "rearm"
    rearm_below_bml: float = 0.05
    rearm_grasp_below: float = 0.1
    source: str = ""

    def __post_init__(self) -> None:
        _validate_load(self, self.name)


@dataclass(frozen=True)
class ClosedLoop:
    """A controller, an optional load and per-member thresholds: the input of
    ``buccalmass.solve.simulate(ClosedLoop(...), params, form="quasi-static", duration=...)``
    (a stimulus that is a function of the state is one more kind of input to the one entry point).
    ``thresholds`` maps comparator names to one value or one per member [signal units]."""

    controller: Controller
    load: Load | None = None
    thresholds: Mapping[str, Sequence[float] | float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not isinstance(self.controller, Controller):
            raise InputError(f"ClosedLoop: controller must be a Controller, got {type(self.controller).__name__}")
        if self.load is not None and not isinstance(self.load, Load):
            raise InputError(f"ClosedLoop: load must be a Load or None, got {type(self.load).__name__}")
        self.controller.thresholds(**dict(self.thresholds))



# --------------------------------------------------------------------------- validation


def _validate_controller(c: Controller, where: str) -> None:
    if not c.neurons:
        raise InputError(f"{where}: no neurons")
    names: dict[str, str] = {}
    for kind, items in (("comparator", [x.name for x in c.comparators]), ("neuron", list(c.neurons)), ("input", [i.name for i in c.inputs])):
        for n in items:
            if not isinstance(n, str) or not _NAME.match(n) or n == "true":
                raise InputError(f"{where}: {kind} name {n!r} is not a plain identifier")
            if n in names:
                raise InputError(f"{where}: name {n!r} is both a {names[n]} and a {kind}")
            names[n] = kind
    for comp in c.comparators:
        w = f"{where}: comparator {comp.name}"
        if comp.signal not in SIGNALS:
            raise InputError(f"{w}: unknown signal {comp.signal!r} (one of {', '.join(SIGNALS)})")
        if comp.direction not in ("above", "below"):
            raise InputError(f"{w}: direction must be 'above' or 'below', got {comp.direction!r}")
        for label, v in (("threshold", comp.threshold), ("hysteresis", comp.hysteresis)):
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise InputError(f"{w}: {label} must be a finite number, got {v!r}")
        if comp.hysteresis < 0:
            raise InputError(f"{w}: hysteresis must be >= 0, got {comp.hysteresis:g}")
        if comp.signal == "time_in_state_s":
            if comp.neuron not in c.neurons:
                raise InputError(f"{w}: a time_in_state_s comparator needs neuron = one of {', '.join(c.neurons)}, got {comp.neuron!r}")
        elif comp.neuron is not None:
            raise InputError(f"{w}: 'neuron' only goes with signal time_in_state_s")
    for inp in c.inputs:
        w = f"{where}: input {inp.name}"
        t = np.asarray(inp.times_s, dtype=float)
        if t.size == 0 or t.size != len(inp.values):
            raise InputError(f"{w}: times_s and values must be non-empty and of equal length")
        if not np.all(np.isfinite(t)) or t[0] != 0.0 or np.any(np.diff(t) <= 0):
            raise InputError(f"{w}: times_s must start at 0 and increase")
    for neuron, rule in c.neurons.items():
        w = f"{where}: neuron {neuron}"
        if not isinstance(rule, (tuple, list)) or not rule:
            raise InputError(f"{w}: rule must be a non-empty list of products")
        for prod in rule:
            if not prod:
                raise InputError(f"{w}: empty product")
            for lit in prod:
                base = lit[1:] if isinstance(lit, str) and lit.startswith("!") else lit
                if base != "true" and base not in names:
                    import difflib

                    close = difflib.get_close_matches(str(base), list(names), n=1)
                    hint = f" (did you mean {close[0]}?)" if close else ""
                    raise InputError(f"{w}: unknown literal {lit!r}{hint}")
    for n in c.initial:
        if n not in c.neurons:
            raise InputError(f"{where}: initial neuron {n!r} is not a neuron")
    for neuron, m in c.motor.items():
        w = f"{where}: motor.{neuron}"
        if neuron not in c.neurons:
            raise InputError(f"{w}: not a neuron")
        for key, v in m.items():
            if key not in ("i2_hz", "i1i3_hz", "grasp"):
                raise InputError(f"{w}: unknown key {key!r} (i2_hz, i1i3_hz, grasp)")
            hi = 1.0 if key == "grasp" else MAX_FREQUENCY_HZ
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not (0.0 <= v <= hi):
                raise InputError(f"{w}.{key} must be a number between 0 and {hi:g}, got {v!r}")
    for label, v in (("stall_time_s", c.stall_time_s), ("grasp_time_constant_s", c.grasp_time_constant_s)):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not (math.isfinite(v) and v > 0):
            raise InputError(f"{where}: {label} must be a positive number, got {v!r}")


def _validate_load(ld: Load, where: str) -> None:
    if ld.kind not in ("ramp", "seaweed"):
        raise InputError(f"{where}: load kind must be 'ramp' or 'seaweed', got {ld.kind!r}")
    for label in ("force_n", "ramp_start_s", "ramp_end_s", "grasp_force_n", "static_friction", "kinetic_friction", "rearm_below_bml", "rearm_grasp_below"):
        v = getattr(ld, label)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise InputError(f"{where}: {label} must be a finite number, got {v!r}")
    if not (isinstance(ld.strength_n, (int, float)) and not isinstance(ld.strength_n, bool) and ld.strength_n > 0):
        raise InputError(f"{where}: strength_n must be a positive number (inf: never breaks), got {ld.strength_n!r}")
    if ld.kind == "ramp":
        if ld.force_n < 0:
            raise InputError(f"{where}: force_n must be >= 0 N, got {ld.force_n:g}")
        if not (0 <= ld.ramp_start_s < ld.ramp_end_s):
            raise InputError(f"{where}: need 0 <= ramp_start_s < ramp_end_s, got {ld.ramp_start_s:g}, {ld.ramp_end_s:g}")
    else:
        if ld.grasp_force_n < 0:
            raise InputError(f"{where}: grasp_force_n must be >= 0 N, got {ld.grasp_force_n:g}")
        if not (0 <= ld.kinetic_friction <= ld.static_friction):
            raise InputError(f"{where}: need 0 <= kinetic_friction <= static_friction, got {ld.kinetic_friction:g}, {ld.static_friction:g}")
        if ld.after_break not in ("rearm", "latch"):
            raise InputError(f"{where}: after_break must be 'rearm' or 'latch', got {ld.after_break!r}")


# --------------------------------------------------------------------------- TOML


def _parse_product(text, where: str) -> tuple[str, ...]:
    if not isinstance(text, str):
        raise InputError(f"{where}: a product must be a string like 'a & !b', got {text!r}")
    lits = tuple(part.strip().replace(" ", "") for part in text.split("&"))
    if any(not lit or not _NAME.match(lit.lstrip("!")) for lit in lits):
        raise InputError(f"{where}: cannot read product {text!r} (literals NAME or !NAME joined by &)")
    return lits


def _table(data, key, where, kind=dict, required=True):
    if key not in data:
        if required:
            raise InputError(f"{where}: missing [{key}]")
        return kind()
    value = data[key]
    if not isinstance(value, kind):
        raise InputError(f"{where}: {key} must be a {'table' if kind is dict else 'list'}")
    return value


def controller_from_toml(text: str, where: str) -> Controller:
    """Parse a controller TOML document (format: docs/control.md); errors name ``where``."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{where}: malformed TOML ({str(exc).splitlines()[0]})") from None
    head = _table(data, "controller", where)
    unknown = set(data) - {"controller", "comparator", "input", "neurons", "motor"}
    if unknown:
        raise InputError(f"{where}: unknown section {sorted(unknown)[0]!r} (controller, comparator, input, neurons, motor)")
    comps = []
    for i, entry in enumerate(_table(data, "comparator", where, list, required=False)):
        w = f"{where}: comparator {i + 1}"
        if not isinstance(entry, dict):
            raise InputError(f"{w}: must be a table")
        extra = set(entry) - {"name", "signal", "above", "below", "hysteresis", "neuron"}
        if extra:
            raise InputError(f"{w}: unknown key {sorted(extra)[0]!r}")
        if ("above" in entry) == ("below" in entry):
            raise InputError(f"{w}: give exactly one of above = THRESHOLD, below = THRESHOLD")
        for k in ("name", "signal"):
            if k not in entry:
                raise InputError(f"{w}: missing {k}")
        direction = "above" if "above" in entry else "below"
        comps.append(Comparator(entry["name"], entry["signal"], direction, entry[direction], entry.get("hysteresis", 0.0), entry.get("neuron")))
    inputs = []
    for i, entry in enumerate(_table(data, "input", where, list, required=False)):
        w = f"{where}: input {i + 1}"
        if not isinstance(entry, dict) or "name" not in entry or "times_s" not in entry or "values" not in entry:
            raise InputError(f"{w}: needs name, times_s, values")
        try:
            times = tuple(float(t) for t in entry["times_s"])
            values = tuple(bool(int(v)) for v in entry["values"])
        except (TypeError, ValueError):
            raise InputError(f"{w}: times_s must be numbers and values 0/1") from None
        inputs.append(SensoryInput(entry["name"], times, values))
    neurons = {}
    for name, rule in _table(data, "neurons", where).items():
        w = f"{where}: neuron {name}"
        rule = [rule] if isinstance(rule, str) else rule
        if not isinstance(rule, list):
            raise InputError(f"{w}: rule must be a string or a list of strings")
        neurons[name] = tuple(_parse_product(p, w) for p in rule)
    motor = {}
    for name, m in _table(data, "motor", where, required=False).items():
        if not isinstance(m, dict):
            raise InputError(f"{where}: motor.{name} must be a table like {{ i2_hz = 20 }}")
        motor[name] = dict(m)
    extra = set(head) - {"name", "description", "source", "initial", "stall_time_s", "grasp_time_constant_s"}
    if extra:
        raise InputError(f"{where}: [controller] unknown key {sorted(extra)[0]!r}")
    initial = head.get("initial", [])
    if not isinstance(initial, list):
        raise InputError(f"{where}: [controller] initial must be a list of neuron names")
    try:
        return Controller(
            name=str(head.get("name", Path(where).stem)), comparators=tuple(comps), neurons=neurons, motor=motor,
            inputs=tuple(inputs), initial=tuple(initial), stall_time_s=head.get("stall_time_s", 30.0),
            grasp_time_constant_s=head.get("grasp_time_constant_s", 0.707), description=str(head.get("description", "")),
            source=str(head.get("source", "")),
        )
    except InputError as exc:
        msg = str(exc)
        raise InputError(msg if msg.startswith(where) else f"{where}: {msg}") from None


def load_from_toml(text: str, where: str) -> Load:
    """Parse a load TOML document (a ``[load]`` table; docs/control.md)."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{where}: malformed TOML ({str(exc).splitlines()[0]})") from None
    body = _table(data, "load", where)
    known = set(Load.__dataclass_fields__) - {"name"}
    extra = set(body) - known - {"name"}
    if extra:
        import difflib

        close = difflib.get_close_matches(sorted(extra)[0], sorted(known), n=1)
        hint = f" (did you mean {close[0]}?)" if close else ""
        raise InputError(f"{where}: [load] unknown key {sorted(extra)[0]!r}{hint}")
    if "kind" not in body:
        raise InputError(f"{where}: [load] missing kind ('ramp' or 'seaweed')")
    body = dict(body)
    if isinstance(body.get("strength_n"), str) and body["strength_n"].lower() == "inf":
        body["strength_n"] = math.inf
    try:
        return Load(name=str(body.pop("name", Path(where).stem)), **body)
    except InputError as exc:
        raise InputError(f"{where}: {str(exc).split(': ', 1)[-1]}") from None
    except TypeError as exc:
        raise InputError(f"{where}: {exc}") from None


def _preset_text(kind: str, name: str) -> str | None:
    ref = resources.files("buccalmass.control").joinpath(f"presets/{kind}/{name}.toml")
    return ref.read_text(encoding="utf-8") if ref.is_file() else None


def builtin_controllers() -> tuple[str, ...]:
    """Names of the controllers shipped as package data."""
    d = resources.files("buccalmass.control").joinpath("presets/controllers")
    return tuple(sorted(p.name[:-5] for p in d.iterdir() if p.name.endswith(".toml")))


def builtin_loads() -> tuple[str, ...]:
    """Names of the loads shipped as package data."""
    d = resources.files("buccalmass.control").joinpath("presets/loads")
    return tuple(sorted(p.name[:-5] for p in d.iterdir() if p.name.endswith(".toml")))


def _read(name_or_path: str | Path, kind: str, builtins: tuple[str, ...]) -> tuple[str, str]:
    text = _preset_text(kind, str(name_or_path)) if isinstance(name_or_path, str) and not str(name_or_path).endswith(".toml") else None
    if text is not None:
        return text, str(name_or_path)
    path = Path(name_or_path)
    if path.suffix != ".toml":
        raise InputError(f"{kind[:-1]} {name_or_path!r}: not a built-in ({', '.join(builtins)}) nor a .toml file")
    try:
        return path.read_text(encoding="utf-8"), str(path)
    except FileNotFoundError:
        raise InputError(f"{path}: no such file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: cannot read ({getattr(exc, 'strerror', None) or exc})") from None


def load_controller(name_or_path: str | Path) -> Controller:
    """A built-in controller by name (:func:`builtin_controllers`) or a TOML file."""
    text, where = _read(name_or_path, "controllers", builtin_controllers())
    return controller_from_toml(text, where)


def load_load(name_or_path: str | Path) -> Load:
    """A built-in load by name (:func:`builtin_loads`) or a TOML file."""
    text, where = _read(name_or_path, "loads", builtin_loads())
    return load_from_toml(text, where)


# --------------------------------------------------------------------------- compilation


@dataclass(frozen=True)
class CompiledController:
    """Flat arrays of a controller + load for ``n`` members (read by the compiled kernel).

    Literal layout: comparators, then neurons, then inputs, then the constant ``true``.
    """

    controller: Controller
    load: Load | None
    neuron_names: tuple[str, ...]
    comp_signal: np.ndarray  # (n_c,) int64 signal code
    comp_arg: np.ndarray  # (n_c,) int64 neuron index of a timer, else -1
    comp_sign: np.ndarray  # (n_c,) +1 above, -1 below
    thr_on: np.ndarray  # (n, n_c) [signal unit]
    thr_off: np.ndarray  # (n, n_c)
    terms: np.ndarray  # (n_terms, n_lit) int8: +1 literal, -1 negated, 0 absent
    term_owner: np.ndarray  # (n_terms,) int64 neuron
    neuron_init: np.ndarray  # (n_n,) int8
    input_times: np.ndarray  # (n_bp,) [s], first 0
    input_values: np.ndarray  # (n_bp, n_in) int8
    motor: np.ndarray  # (n_n, 3): I2 [Hz], I1/I3 [Hz], grasp [-]
    load_kind: int
    load_params: np.ndarray  # (8,): force, t0, t1, grasp force, mu_s, mu_k, 0, 0
    load_neuron: int  # index of seaweed_attached, or -1
    grasp_tau: float  # [s]
    stall_time: float  # [s]

    @property
    def n_members(self) -> int:
        return self.thr_on.shape[0]


def compile_controller(controller: Controller, load: Load | None = None, n: int = 1, thresholds: Mapping[str, np.ndarray] | None = None) -> CompiledController:
    """Compile ``controller`` (+ ``load``) to arrays for ``n`` members.

    ``thresholds`` maps comparator names to one value or ``n`` values (the comparator's
    ``threshold``; its hysteresis is kept).
    """
    comps = list(controller.comparators)
    neurons = dict(controller.neurons)
    initial = list(controller.initial)
    load_neuron_name = None
    if load is not None and load.kind == "seaweed":
        if SEAWEED_NEURON in neurons:
            raise InputError(f"controller {controller.name}: neuron name {SEAWEED_NEURON} is reserved for a seaweed load")
        comps.append(Comparator("_seaweed_break", "load_n", "above", min(load.strength_n, 1e30)))
        comps.append(Comparator("_seaweed_low", "x_bml", "below", load.rearm_below_bml))
        comps.append(Comparator("_seaweed_open", "grasp", "below", load.rearm_grasp_below))
        rule = [(SEAWEED_NEURON, "!_seaweed_break")]
        if load.after_break == "rearm":
            rule.append((f"!{SEAWEED_NEURON}", "_seaweed_low", "_seaweed_open"))
        neurons[SEAWEED_NEURON] = tuple(tuple(p) for p in rule)
        initial.append(SEAWEED_NEURON)
        load_neuron_name = SEAWEED_NEURON
    neuron_names = tuple(neurons)
    inputs = list(controller.inputs)
    lit_index = {c.name: i for i, c in enumerate(comps)}
    lit_index.update({nm: len(comps) + i for i, nm in enumerate(neuron_names)})
    lit_index.update({inp.name: len(comps) + len(neuron_names) + i for i, inp in enumerate(inputs)})
    n_lit = len(comps) + len(neuron_names) + len(inputs) + 1
    lit_index["true"] = n_lit - 1
    rows, owners = [], []
    for k, nm in enumerate(neuron_names):
        for prod in neurons[nm]:
            row = np.zeros(n_lit, dtype=np.int8)
            for lit in prod:
                neg = lit.startswith("!")
                j = lit_index[lit[1:] if neg else lit]
                if row[j] != 0 and row[j] != (-1 if neg else 1):
                    row[j] = 2  # a & !a: never true
                else:
                    row[j] = -1 if neg else 1
            rows.append(row)
            owners.append(k)
    thr_on = np.empty((n, len(comps)))
    thr_off = np.empty((n, len(comps)))
    thresholds = dict(thresholds or {})
    for j, c in enumerate(comps):
        value = np.broadcast_to(np.asarray(thresholds.pop(c.name, c.threshold), dtype=float), (n,))
        sign = 1.0 if c.direction == "above" else -1.0
        thr_on[:, j] = value
        thr_off[:, j] = value - sign * c.hysteresis
    if thresholds:
        raise InputError(f"controller {controller.name}: no comparator {sorted(thresholds)[0]!r}")
    times = sorted({0.0, *(t for inp in inputs for t in inp.times_s)})
    values = np.array([[inp.value_at(t) for inp in inputs] for t in times], dtype=np.int8).reshape(len(times), len(inputs))
    motor = np.zeros((len(neuron_names), 3))
    for nm, m in controller.motor.items():
        k = neuron_names.index(nm)
        motor[k] = (m.get("i2_hz", 0.0), m.get("i1i3_hz", 0.0), m.get("grasp", 0.0))
    lp = np.zeros(8)
    kind = LOAD_NONE
    if load is not None:
        kind = LOAD_RAMP if load.kind == "ramp" else LOAD_SEAWEED
        lp[:6] = (load.force_n, load.ramp_start_s, load.ramp_end_s, load.grasp_force_n, load.static_friction, load.kinetic_friction)
    return CompiledController(
        controller=controller,
        load=load,
        neuron_names=neuron_names,
        comp_signal=np.array([SIGNALS[c.signal][0] for c in comps], dtype=np.int64),
        comp_arg=np.array([neuron_names.index(c.neuron) if c.neuron else -1 for c in comps], dtype=np.int64),
        comp_sign=np.array([1.0 if c.direction == "above" else -1.0 for c in comps]),
        thr_on=np.ascontiguousarray(thr_on),
        thr_off=np.ascontiguousarray(thr_off),
        terms=np.ascontiguousarray(np.array(rows, dtype=np.int8).reshape(len(rows), n_lit)),
        term_owner=np.array(owners, dtype=np.int64),
        neuron_init=np.array([1 if nm in initial else 0 for nm in neuron_names], dtype=np.int8),
        input_times=np.array(times, dtype=float),
        input_values=np.ascontiguousarray(values),
        motor=motor,
        load_kind=kind,
        load_params=lp,
        load_neuron=neuron_names.index(load_neuron_name) if load_neuron_name else -1,
        grasp_tau=float(controller.grasp_time_constant_s),
        stall_time=float(controller.stall_time_s),
    )
