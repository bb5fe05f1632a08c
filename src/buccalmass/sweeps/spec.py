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
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from ..errors import InputError
from ..params import SPECS, Parameters, _unknown
from ..stimulus import Stimulus, parse_pulses, read_stimulus_csv

__all__ = ["Factor", "SweepSpec", "examples", "load_spec", "parse_spec", "design_table", "member_stimulus", "DESIGN_KINDS", "FORMS"]

#: Designs a sweep spec may ask for (``sensitivity`` adds ``saltelli`` and ``morris``).
DESIGN_KINDS = ("grid", "sobol", "lhs", "random")
#: Designs made by :mod:`buccalmass.sweeps.sensitivity` (not written in a spec).
SENSITIVITY_KINDS = ("saltelli", "morris")
#: Forms of the model a sweep can run.
FORMS = ("quasi-static", "full")
#: Largest number of members of one sweep (the store holds every member's summary in one array).
MAX_MEMBERS = 100_000_000
_TOP_KEYS = {"stimulus", "stimulus_file", "controller", "load", "duration_s", "form", "design", "factors", "set", "save"}
#: Prefix of a factor that is a threshold of the spec's closed-loop controller (``controller.x_on``).
THRESHOLD_PREFIX = "controller."
_PLACEHOLDER_FIELD = re.compile(r"\{([A-Za-z_][A-Za-z0-9_]*)\}")
# one pulse of the inline form with any field a placeholder: MUSCLE=HZ@START-END
_PULSE_FIELDS = re.compile(r"^\s*(i2|i1i3)\s*=\s*([^@\s]+)\s*@\s*([^-\s]+)\s*-\s*(\S+)\s*$")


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
        """Map unit-interval samples ``u`` [-] to this factor's values [its unit]."""
        if self.values is not None:
            idx = np.minimum((np.asarray(u) * len(self.values)).astype(np.int64), len(self.values) - 1)
            return np.asarray(self.values, dtype=float)[idx]
        return self.low + np.asarray(u, dtype=float) * (self.high - self.low)

    def grid(self, n: int) -> np.ndarray:
        """``n`` evenly spaced values over the range, or the list [its unit]."""
        if self.values is not None:
            return np.asarray(self.values, dtype=float)
        return np.linspace(self.low, self.high, n)

    def canonical(self) -> dict[str, Any]:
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
        return self.controller is not None

    @property
    def thresholds(self) -> tuple[str, ...]:
        """The factors that are controller thresholds, as comparator names."""
        return tuple(f.name[len(THRESHOLD_PREFIX):] for f in self.factors if f.kind == "threshold")

    @property
    def factor_names(self) -> tuple[str, ...]:
        return tuple(f.name for f in self.factors)

    @property
    def placeholders(self) -> tuple[str, ...]:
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
        """The parameter set every member starts from: the defaults with ``[set]`` applied."""
        return Parameters.default().replace(**dict(self.fixed))

    def canonical(self) -> dict[str, Any]:
        """Everything that decides the store's content, as plain JSON data (no file paths)."""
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
        return json.dumps(self.canonical(), sort_keys=True, separators=(",", ":"))

    def with_design(self, kind: str, n: int) -> "SweepSpec":
        """A copy with another design (used by ``sensitivity``)."""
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
    """The example specs shipped with the package, ``{name: path}`` (``data/examples/*.toml``)."""
    from importlib import resources

    folder = resources.files("buccalmass").joinpath("data/examples")
    return {p.name[:-5]: Path(str(p)) for p in sorted(folder.iterdir(), key=lambda p: p.name) if p.name.endswith(".toml")}


def load_spec(path: str | Path, design_required: bool = True) -> SweepSpec:
    """Read and check a sweep spec file (TOML); ``design_required=False``: [design] may be
    left out (``sensitivity`` makes its own design and takes only the seed from it)."""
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
    """``{placeholder: unit}`` of an inline-pulse template; checks the template's shape."""
    names: dict[str, str] = {}
    parts = [p for p in template.split(";") if p.strip()]
    if not parts:
        raise InputError(f"{where}: stimulus is empty; expected e.g. 'i2=20@0-5;i1i3=20@{{onset_s}}-8.5'")
    for part in parts:
        m = _PULSE_FIELDS.match(part)
        if not m:
            raise InputError(f"{where}: stimulus: cannot read {part.strip()!r}; expected MUSCLE=HZ@START-END with MUSCLE i2 or i1i3")
        for text, unit in zip(m.groups()[1:], ("Hz", "s", "s")):
            inner = _PLACEHOLDER_FIELD.fullmatch(text)
            if inner:
                names.setdefault(inner[1], unit)
            elif "{" in text or "}" in text:
                raise InputError(f"{where}: stimulus: {text!r} in {part.strip()!r} is not a number or a {{name}} placeholder")
    return names


def member_stimulus(template: str, values: Mapping[str, float]) -> Stimulus:
    """The stimulus of one member: ``template`` with its placeholders filled in [Hz, s]."""
    return parse_pulses(template.format_map({k: repr(float(v)) for k, v in values.items()}))


def parse_spec(text: str, where: str = "spec", base_dir: Path | None = None, design_required: bool = True) -> SweepSpec:
    """Parse and check the TOML text of a sweep spec; errors name ``where`` and the key."""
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

    # stimulus, or a closed-loop controller
    has_inline, has_file = "stimulus" in data, "stimulus_file" in data
    controller, load = _closed_loop_inputs(data, where, base_dir)
    if controller is not None and (has_inline or has_file):
        raise InputError(f"{where}: give a stimulus or a controller, not both (a controller makes its own stimulus from the state)")
    if controller is None and has_inline == has_file:
        raise InputError(f"{where}: give exactly one of stimulus (inline pulses), stimulus_file or controller")
    template = stimulus = None
    fields: dict[str, str] = {}
    if controller is not None:
        pass
    elif has_inline:
        template = data["stimulus"]
        if not isinstance(template, str):
            raise InputError(f"{where}: stimulus must be a string like 'i2=20@0-5;i1i3=20@{{onset_s}}-8.5'")
        fields = _template_fields(template, where)
    else:
        name = data["stimulus_file"]
        if not isinstance(name, str):
            raise InputError(f"{where}: stimulus_file must be a path (string)")
        file = Path(name)
        if not file.is_absolute() and base_dir is not None:
            file = base_dir / file
        try:
            stimulus = read_stimulus_csv(file)
        except InputError as exc:
            raise InputError(f"{where}: stimulus_file: {exc}") from None

    duration = data.get("duration_s")
    if duration is not None:
        duration = _number(duration, f"{where}: duration_s")
        if duration <= 0:
            raise InputError(f"{where}: duration_s must be > 0 s, got {duration:g}")
    form = data.get("form", "quasi-static")
    if form not in FORMS:
        raise InputError(f"{where}: form must be one of {', '.join(FORMS)}, got {form!r}")
    if controller is not None:
        if duration is None:
            raise InputError(f"{where}: a closed-loop sweep needs duration_s (a controller runs until stopped)")
        if form != "quasi-static":
            raise InputError(f"{where}: a closed-loop controller runs the quasi-static form only; remove form = {form!r}")

    # [set]: fixed parameter changes applied to every member
    fixed: dict[str, float] = {}
    for name, value in data.get("set", {}).items():
        if name not in SPECS:
            raise InputError(f"{where}: [set] {_unknown(name)}")
        fixed[name] = SPECS[name].check(_number(value, f"{where}: [set] {name}"), where=f"{where}: [set] ")

    # [factors]
    raw = data.get("factors", {})
    if not raw:
        raise InputError(f"{where}: [factors] is empty: give at least one parameter or stimulus placeholder")
    factors = []
    for name, value in _factor_items(raw):
        key = f"{where}: [factors] {name}"
        if name.startswith(THRESHOLD_PREFIX):
            if controller is None:
                raise InputError(f"{key}: a controller threshold needs controller = NAME (e.g. 'reduced-swallow') at the top of the spec")
            comparator = name[len(THRESHOLD_PREFIX):]
            names = [c.name for c in controller.comparators]
            if comparator not in names:
                raise InputError(f"{key}: controller {controller.name} has no comparator {comparator!r} (thresholds: "
                                 f"{', '.join(THRESHOLD_PREFIX + c for c in names)})")
            from ..control.spec import SIGNALS

            kind, unit = "threshold", SIGNALS[controller.comparator(comparator).signal][1]
        elif name in fields:
            kind, unit = "placeholder", fields[name]
        elif name in SPECS:
            kind, unit = "parameter", SPECS[name].unit
            if name in fixed:
                raise InputError(f"{key}: also fixed in [set]; keep one")
        else:
            hint = _unknown(name)
            if template is not None:
                hint += f"; the stimulus's placeholders are {', '.join(fields) or 'none'}"
            if controller is not None:
                hint += f"; the controller's thresholds are {', '.join(THRESHOLD_PREFIX + c.name for c in controller.comparators)}"
            raise InputError(f"{key}: not a parameter or a stimulus placeholder: {hint}")
        if isinstance(value, dict):
            if set(value) != {"values"}:
                raise InputError(f"{key}: a table factor takes only values = [...]")
            values = value["values"]
            if not isinstance(values, list) or not values:
                raise InputError(f"{key}: values must be a non-empty list of numbers")
            values = tuple(_number(v, f"{key}: values") for v in values)
            if len(set(values)) != len(values):
                raise InputError(f"{key}: values has duplicates")
            checks = values
            factor = Factor(name, kind, unit, values=values)
        elif isinstance(value, list) and len(value) == 2:
            low, high = (_number(v, key) for v in value)
            if not low < high:
                raise InputError(f"{key}: range [{low:g}, {high:g}] is empty; need low < high")
            checks = (low, high)
            factor = Factor(name, kind, unit, low=low, high=high)
        else:
            raise InputError(f"{key}: expected [low, high] or {{ values = [...] }}, got {value!r}")
        for v in checks:
            if kind == "parameter":
                SPECS[name].check(v, where=f"{key}: ")
            elif kind == "threshold":
                pass  # any finite value (checked above) is a threshold
            elif v < 0:
                raise InputError(f"{key}: {v:g} {unit} is negative (stimulus {'frequencies' if unit == 'Hz' else 'times'} are >= 0)")
        factors.append(factor)
    missing = [name for name in fields if name not in raw]
    if missing:
        raise InputError(f"{where}: stimulus placeholder {{{missing[0]}}} has no entry in [factors]")

    # [design]
    design = data.get("design", {})
    bad = sorted(set(design) - {"kind", "n", "seed"})
    if bad:
        raise InputError(f"{where}: [design] unknown key {bad[0]!r} (known: kind, n, seed)")
    kind = design.get("kind", "grid")
    if kind not in DESIGN_KINDS:
        raise InputError(f"{where}: [design] kind must be one of {', '.join(DESIGN_KINDS)}, got {kind!r}")
    n = design.get("n", 1 if all(f.values is not None for f in factors) else None if design_required else 2)
    if n is None:
        raise InputError(f"{where}: [design] n is missing (members, or points per factor for a grid)")
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise InputError(f"{where}: [design] n must be a positive integer, got {n!r}")
    if kind == "grid" and n < 2 and any(f.values is None for f in factors):
        raise InputError(f"{where}: [design] a grid needs n >= 2 points per range factor, got {n}")
    if kind == "sobol" and n & (n - 1):
        raise InputError(f"{where}: [design] a Sobol design needs n a power of 2 (its balance properties), got {n}; use {1 << n.bit_length()}")
    seed = design.get("seed")
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int) or seed < 0):
        raise InputError(f"{where}: [design] seed must be a non-negative integer, got {seed!r}")
    if kind != "grid" and seed is None:
        raise InputError(f"{where}: [design] a {kind} design needs a seed (so a rerun makes the same members)")

    # [save]
    save = data.get("save", {})
    bad = sorted(set(save) - {"time_courses", "dt"})
    if bad:
        raise InputError(f"{where}: [save] unknown key {bad[0]!r} (known: time_courses, dt)")
    time_courses = save.get("time_courses", False)
    if not isinstance(time_courses, bool):
        raise InputError(f"{where}: [save] time_courses must be true or false")
    dt = _number(save.get("dt", 1e-3), f"{where}: [save] dt")
    if dt <= 0:
        raise InputError(f"{where}: [save] dt must be > 0 s, got {dt:g}")
    if controller is not None and time_courses:
        raise InputError(f"{where}: [save] time_courses is not available for a closed-loop sweep (summary outputs only); "
                         "run `buccalmass simulate --controller` for one member's time courses")

    spec = SweepSpec(
        factors=tuple(factors), design=kind, n=n, seed=seed, form=form, stimulus_template=template,
        stimulus=stimulus, duration_s=duration, fixed=fixed, time_courses=time_courses, dt=dt,
        where=where, source_text=text, controller=controller, load=load,
    )
    if spec.n_members > MAX_MEMBERS:
        raise InputError(f"{where}: the design has {spec.n_members:,} members (limit {MAX_MEMBERS:,}); lower n")
    check_members(spec)
    return spec


def check_members(spec: SweepSpec) -> None:
    """Check, before any work, that every member's stimulus and parameters can be built.

    Parameter ranges were checked at both ends (allowed ranges are intervals); a stimulus
    template is checked at every combination of its placeholders' extreme values (the
    corners of the box), where overlapping or reversed pulses would first show.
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
    start on 2 cores (docs/sweeps.md, "Start-up, sixth pass").  Sobol' sequences need
    SciPy's direction numbers and scrambling, and import it.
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
    """``--out`` as a Path; InputError unless it names a Zarr folder (``*.zarr``)."""
    out = Path(out)
    if out.suffix != ".zarr":
        raise InputError(f"--out {out}: a sweep store is a Zarr folder; name it *.zarr")
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {out}: is a file, not a Zarr folder")
    parent = next((q for q in out.absolute().parents if q.exists()), None)  # the store's nearest existing folder
    if parent is not None and not (parent.is_dir() and os.access(parent, os.W_OK | os.X_OK)):
        raise InputError(f"--out {out}: cannot write in {parent}")  # before any cluster starts
    return out
