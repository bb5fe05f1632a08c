"""Inferring the motor pattern from movement: the stimulus of I2 and I1/I3 that reproduces a
measured trajectory, with what the data determine about it.

The inverse of ``simulate``: given one or more measured odontophore trajectories of one
behaviour (time [s], position x [m] relative to the ring's plane, read as ``fit`` reads them),
find the stimulation frequencies of I2 and I1/I3 (the model's inputs, Sutton et al. 2004 §2.3)
that make the quasi-static model reproduce them.  Two descriptions of a motor pattern:

* ``bursts``: each muscle fires one or more square bursts.  The unknowns are the features the
  paper's argument is about: I2's onset [s], each burst's duration [s] and frequency [Hz], the
  onset of I1/I3's first burst *relative to I2's first onset* [s] (the bite/swallow switch:
  paper Introduction, Fig 6), later bursts by their gap after the previous burst [s].  Every
  feature gets an estimate, a 95 % profile-likelihood interval and a verdict (identified / only
  in combination / not identified), computed by :func:`buccalmass.fitting.fit` itself: the
  pattern's features are the free unknowns of a fitting problem whose model builds the stimulus
  from them (:class:`InferProblem`, ``members``).  Derived times (offsets, I1/I3's absolute
  onset) get linearised intervals from the features' covariance.
* ``piecewise``: each muscle's frequency is constant on intervals of a chosen width; the
  unknowns are those frequencies, with a roughness penalty ``lambda sum (f_j+1 - f_j)^2`` chosen
  by generalised cross-validation (GCV, Craven & Wahba 1979); bands are the penalised model's
  Bayesian intervals ``s^2 (J^T J + lambda D^T D)^-1`` (Wahba 1983).

Model parameters may be fixed (``--set/--params``: the base set) or fitted jointly (``free``).
Frequencies are bounded by :data:`MAX_FREQUENCY_HZ` (30 Hz: the recordings' I2 EMG and BN2
rates, recordings/synth.py, reach 25 Hz).  Method, limits and how to read the output:
``docs/inference.md``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from .errors import InputError
from .fitting import fit
from .fitting.problem import FIT_RTOL, MODEL_DT, POSITION_SCALE, FreeSpace, _Evaluator, _residual_rows, model_positions
from .fitting.result import FLOOR_REFERENCE_DT, FLOOR_REFERENCE_RTOL, LEVEL, FitResult
from .fitting.search import FD_STEP, _best_offsets
from .params import Parameters
from .stimulus import Stimulus, square_pulses

__all__ = [
    "Feature",
    "BurstPattern",
    "PiecewisePattern",
    "InferProblem",
    "InferResult",
    "infer",
    "MAX_FREQUENCY_HZ",
    "MIN_BURST_S",
]

#: Largest stimulation frequency an inferred pattern may have [Hz] (physiological bound).
MAX_FREQUENCY_HZ = 30.0
#: Shortest burst [s]: a burst shorter than one 5-ms output step of the engine is not seen.
MIN_BURST_S = 0.05
#: Earliest onset of I1/I3 relative to I2's onset, default lower bound [s].
MIN_LAG_S = -2.0
#: Default width of the intervals of a piecewise pattern [s].
PIECEWISE_INTERVAL_S = 0.5
#: Values of lambda tried by GCV (penalty on differences of frequencies scaled by 30 Hz) [-].
GCV_LAMBDAS = tuple(10.0 ** k for k in (3, 2, 1, 0, -1, -2))
MUSCLES = ("i2", "i1i3")
#: Inner profile grid of a feature, in linearised stderr on each side [-]: 4 points, not fit's 7
#: (a crossing near 1.96 stderr interpolated between 1 and 2 stderr of a parabola lands 0.7 %
#: inside it; the profiles are most of the inference's cost).
PROFILE_STEPS = (1.0, 2.0, 3.0, 4.0)


@dataclass(frozen=True)
class Feature:
    """One unknown of a motor pattern, with its bounds ``low < high`` (its unit)."""

    name: str
    low: float
    high: float
    unit: str


# --------------------------------------------------------------------------- patterns


@dataclass(frozen=True)
class BurstPattern:
    """Square bursts: ``n_i2`` of I2 and ``n_i1i3`` of I1/I3 (at least one burst in all).

    Unknowns (names): ``i2_onset_s``; ``i1i3_lag_s`` (I1/I3's first onset minus I2's first
    onset; without I2 bursts: ``i1i3_onset_s``); for burst k >= 2 of a muscle ``M_bK_gap_s``
    (after burst k-1 ends); for every burst ``M_bK_duration_s`` and ``M_bK_frequency_hz``
    (k = 1 written ``M_duration_s``, ``M_frequency_hz`` when the muscle has one burst).
    """

    n_i2: int = 1
    n_i1i3: int = 1

    kind = "bursts"

    def features(self, end_s: float, bounds: dict) -> tuple[Feature, ...]:
        """The unknowns with their default bounds for a trace ending at ``end_s`` [s], overridden by ``bounds``.

        Parameters
        ----------
        end_s : float
            End of the longest trace [s].
        bounds : dict
            ``{feature: (low, high)}`` given with ``--bound`` [s or Hz]; an end ``None`` keeps the default.

        Returns
        -------
        tuple of Feature
            The unknowns, in order.
        """
        out = []
        for muscle, n in (("i2", self.n_i2), ("i1i3", self.n_i1i3)):
            for k in range(1, n + 1):
                tag = _tag(muscle, k, n)
                if k == 1:
                    if muscle == "i1i3" and self.n_i2:
                        out.append(Feature("i1i3_lag_s", MIN_LAG_S, end_s, "s"))
                    else:
                        out.append(Feature(f"{muscle}_onset_s", 0.0, end_s - MIN_BURST_S, "s"))
                else:
                    out.append(Feature(f"{tag}_gap_s", 0.0, end_s, "s"))
                out.append(Feature(f"{tag}_duration_s", MIN_BURST_S, end_s, "s"))
                out.append(Feature(f"{tag}_frequency_hz", 0.0, MAX_FREQUENCY_HZ, "Hz"))
        return tuple(_bounded(f, bounds) for f in out)

    def start(self, features: tuple[Feature, ...], end_s: float) -> np.ndarray:
        """A plausible first start: I2 from 10 % of the trace for a third of it at 20 Hz, I1/I3
        from half-way to the end at 20 Hz, later bursts after short gaps (then clipped to the bounds).

        Parameters
        ----------
        features : tuple of Feature
            The unknowns (their bounds).
        end_s : float
            End of the longest trace [s].

        Returns
        -------
        numpy.ndarray
            The start, one value per feature [s or Hz].
        """
        guess = {}
        for f in features:
            if f.name.endswith("frequency_hz"):
                guess[f.name] = 20.0
            elif f.name == "i2_onset_s" or f.name == "i1i3_onset_s":
                guess[f.name] = 0.1 * end_s
            elif f.name == "i1i3_lag_s":
                guess[f.name] = 0.4 * end_s
            elif f.name.endswith("gap_s"):
                guess[f.name] = 0.1 * end_s
            else:
                guess[f.name] = (0.3 if f.name.startswith("i2") else 0.5) * end_s
        return np.array([min(max(guess[f.name], f.low), f.high) for f in features])

    def bursts(self, values: dict) -> dict[str, list[tuple[float, float, float]]]:
        """Per muscle the bursts (frequency [Hz], onset [s], offset [s]) of the feature values.

        Parameters
        ----------
        values : dict
            Feature name -> value [s or Hz].

        Returns
        -------
        dict
            ``{muscle: [(frequency [Hz], onset [s], offset [s]), ...]}``.
        """
        out = {}
        i2_onset = values.get("i2_onset_s", 0.0)
        for muscle, n in (("i2", self.n_i2), ("i1i3", self.n_i1i3)):
            bursts = []
            for k in range(1, n + 1):
                tag = _tag(muscle, k, n)
                if k == 1:
                    onset = values[f"{muscle}_onset_s"] if f"{muscle}_onset_s" in values else i2_onset + values["i1i3_lag_s"]
                else:
                    onset = bursts[-1][2] + values[f"{tag}_gap_s"]
                bursts.append((values[f"{tag}_frequency_hz"], onset, onset + values[f"{tag}_duration_s"]))
            out[muscle] = bursts
        return out

    def stimulus(self, values: dict, end_s: float) -> Stimulus:
        """The square-pulse stimulus of the feature values, lasting at least to ``end_s`` [s]
        (a burst starting before 0 is cut at 0; one entirely before 0 is dropped).

        Parameters
        ----------
        values : dict
            Feature name -> value [s or Hz].
        end_s : float
            The stimulus lasts at least to here [s].

        Returns
        -------
        Stimulus
            The square pulses.
        """
        pulses = {}
        last = end_s
        for muscle, bursts in self.bursts(values).items():
            kept = []
            for freq, a, b in bursts:
                a = max(a, 0.0)
                if b > a + 1e-9:
                    kept.append((float(freq), float(a), float(b)))
                    last = max(last, b)
            pulses[muscle] = kept
        stim = square_pulses(**pulses)
        if stim.end_s < last:
            stim = Stimulus(np.append(stim.time_s, last), np.append(stim.i2_hz, 0.0), np.append(stim.i1i3_hz, 0.0))
        return stim


@dataclass(frozen=True)
class PiecewisePattern:
    """Each muscle's frequency constant on intervals of ``interval_s`` from 0 to the trace's end.

    Unknowns ``M_f{j}_hz`` (j = 0, 1, ...: the interval starting at ``j * interval_s``).
    """

    interval_s: float = PIECEWISE_INTERVAL_S

    kind = "piecewise"

    def edges(self, end_s: float) -> np.ndarray:
        """Interval edges from 0 to ``end_s`` [s] (the last interval may be shorter).

        Parameters
        ----------
        end_s : float
            End of the longest trace [s].

        Returns
        -------
        numpy.ndarray
            The edges [s].
        """
        n = max(1, int(math.ceil(end_s / self.interval_s - 1e-9)))
        return np.minimum(np.arange(n + 1) * self.interval_s, end_s)

    def features(self, end_s: float, bounds: dict) -> tuple[Feature, ...]:
        """A frequency per interval and muscle, 0 to 30 Hz, overridden by ``bounds``.

        Parameters
        ----------
        end_s : float
            End of the longest trace [s].
        bounds : dict
            ``{feature: (low, high)}`` given with ``--bound`` [s or Hz]; an end ``None`` keeps the default.

        Returns
        -------
        tuple of Feature
            The unknowns, in order.
        """
        n = self.edges(end_s).size - 1
        out = [Feature(f"{m}_f{j}_hz", 0.0, MAX_FREQUENCY_HZ, "Hz") for m in MUSCLES for j in range(n)]
        return tuple(_bounded(f, bounds) for f in out)

    def start(self, features, end_s: float) -> np.ndarray:
        """The first start: every interval at 10 Hz (within its bounds).

        Parameters
        ----------
        features : tuple of Feature
            The unknowns (their bounds).
        end_s : float
            End of the longest trace [s].

        Returns
        -------
        numpy.ndarray
            The start, one value per feature [Hz].
        """
        return np.array([min(max(10.0, f.low), f.high) for f in features])

    def stimulus(self, values: dict, end_s: float) -> Stimulus:
        """The piecewise-constant stimulus of the feature values, lasting to ``end_s`` [s].

        Parameters
        ----------
        values : dict
            Feature name -> value [Hz].
        end_s : float
            End of the stimulus [s].

        Returns
        -------
        Stimulus
            The piecewise-constant stimulus.
        """
        edges = self.edges(end_s)
        n = edges.size - 1
        i2 = [values[f"i2_f{j}_hz"] for j in range(n)] + [0.0]
        i1i3 = [values[f"i1i3_f{j}_hz"] for j in range(n)] + [0.0]
        return Stimulus(edges, np.array(i2), np.array(i1i3))


def _tag(muscle: str, k: int, n: int) -> str:
    return muscle if n == 1 else f"{muscle}_b{k}"


def _bounded(f: Feature, bounds: dict) -> Feature:
    if f.name not in bounds:
        return f
    low, high = bounds[f.name]
    low = f.low if low is None else float(low)
    high = f.high if high is None else float(high)
    return Feature(f.name, low, high, f.unit)


def parse_bound(text: str) -> tuple[str, tuple[float | None, float | None]]:
    """``NAME=LOW:HIGH`` (the CLI's ``--bound``; either end may be empty) → (name, (low, high)).

    Parameters
    ----------
    text : str
        ``NAME=LOW:HIGH`` [s or Hz].

    Returns
    -------
    tuple
        (name, (low, high)); an empty end is ``None``.
    """
    name, sep, rest = text.partition("=")
    low_text, colon, high_text = rest.partition(":")
    if not sep or not colon or not name.strip():
        raise InputError(f"--bound {text!r}: expected FEATURE=LOW:HIGH, e.g. i2_onset_s=0:2")
    try:
        low = float(low_text) if low_text.strip() else None
        high = float(high_text) if high_text.strip() else None
    except ValueError:
        raise InputError(f"--bound {text!r}: a bound is not a number") from None
    return name.strip(), (low, high)


# --------------------------------------------------------------------------- the problem


class InferProblem(FreeSpace):
    """A motor pattern to infer: traces of one behaviour, the pattern's description, free model
    parameters, the fixed rest.

    It has the attributes and methods :mod:`buccalmass.fitting`'s machinery uses (``free``,
    ``names``, ``physical``, ``members``, ...), so :func:`buccalmass.fitting.fit` solves it: the
    unknowns are the pattern's features followed by the free model parameters.

    Parameters
    ----------
    traces : sequence of Trace
        Measured trajectories of one behaviour (the same pattern drives each), times on the
        stimulus's clock [s].
    pattern : BurstPattern or PiecewisePattern
    free : sequence of FreeParameter
        Model parameters fitted jointly with the pattern (default none).
    base : Parameters
        Every other parameter's value.
    bounds : dict of str to (low, high)
        Bounds replacing the features' defaults (feature units; None keeps that end).
    fit_offset : bool
        Fit one landmark offset [m] shared by the traces.
    model_dt : float
        Output step of the model runs compared with the traces [s].
    rtol : float
        Relative tolerance of the model runs [-].
    """

    def __init__(self, traces, pattern, free=(), base: Parameters | None = None, bounds: dict | None = None,
                 fit_offset: bool = False, model_dt: float = MODEL_DT, rtol: float = FIT_RTOL):
        self.traces = tuple(traces)
        if not self.traces:
            raise InputError("infer: give at least one trace (--data)")
        self.pattern = pattern
        self.base = base if base is not None else Parameters.default()
        self.fit_offset = bool(fit_offset)
        self.model_dt, self.rtol = model_dt, rtol
        self.end_s = max(t.end_s for t in self.traces)
        bounds = dict(bounds or {})
        features = pattern.features(self.end_s, bounds)
        known = {f.name for f in features}
        for name in bounds:
            if name not in known:
                raise InputError(f"--bound {name}: not a feature of this pattern (features: {', '.join(sorted(known))})")
        _check_bounds(features, self.end_s)
        self.features = features
        self.model_free = tuple(free)
        for f in self.model_free:
            if f.name in known:
                raise InputError(f"--free {f.name}: is a feature of the pattern")
        self.free = features + self.model_free
        names = self.names
        for name in names:
            if names.count(name) > 1:
                raise InputError(f"--free {name}: given twice")
        if self.n_data <= self.n_fitted:
            raise InputError(f"infer: {self.n_data} samples in all for {self.n_fitted} unknowns of the pattern; give more data "
                             f"(a longer or denser trace) or fewer bursts/intervals")

    def parameters(self, theta) -> Parameters:
        """The model parameters at ``theta`` (the free ones follow the features).

        Parameters
        ----------
        theta : array_like
            Values of the unknowns (features, then free model parameters) [SI units].

        Returns
        -------
        Parameters
            The base set with the free model parameters at their values.
        """
        if not self.model_free:
            return self.base  # the pattern alone is inferred: the same set every evaluation (no re-validation)
        k = len(self.features)
        return self.base.replace(**{f.name: float(v) for f, v in zip(self.model_free, np.asarray(theta)[k:])})

    def values(self, theta) -> dict:
        """Feature name → value [s or Hz] at ``theta``.

        Parameters
        ----------
        theta : array_like
            Values of the unknowns [SI units].

        Returns
        -------
        dict
            Feature name -> value [s or Hz].
        """
        return {f.name: float(v) for f, v in zip(self.features, theta)}

    def stimulus(self, theta) -> Stimulus:
        """The pattern's stimulus at ``theta``, lasting at least to the longest trace's end.

        Parameters
        ----------
        theta : array_like
            Values of the unknowns [SI units].

        Returns
        -------
        Stimulus
            The pattern's stimulus.
        """
        return self.pattern.stimulus(self.values(theta), self.end_s)

    def start_values(self) -> np.ndarray:
        """The first start of the search: the pattern's plausible start, then the free parameters' base values.

        Returns
        -------
        numpy.ndarray
            The start [SI units].
        """
        start = self.pattern.start(self.features, self.end_s)
        return np.concatenate([start, [self.base[f.name] for f in self.model_free]])

    def members(self, theta):
        """What the engine runs for one value of the unknowns: (a stimulus per trace, parameters).

        Parameters
        ----------
        theta : array_like
            Values of the unknowns [SI units].

        Returns
        -------
        tuple
            (the stimulus of each trace, the parameter set).
        """
        stim = self.stimulus(theta)
        return tuple(stim for _ in self.traces), self.parameters(theta)


def _check_bounds(features, end_s: float) -> None:
    """One-line errors for bounds that exclude every pattern."""
    for f in features:
        if not (math.isfinite(f.low) and math.isfinite(f.high)):
            raise InputError(f"--bound {f.name}: bounds must be finite numbers, got {f.low:g}:{f.high:g}")
        if not f.low < f.high:
            raise InputError(f"--bound {f.name}={f.low:g}:{f.high:g}: the lower bound must be below the upper bound")
        if f.unit == "Hz" and (f.low < 0 or f.high > MAX_FREQUENCY_HZ):
            raise InputError(f"--bound {f.name}={f.low:g}:{f.high:g}: frequencies must lie within 0-{MAX_FREQUENCY_HZ:g} Hz (physiological bounds)")
        if f.name.endswith("duration_s") and f.low < MIN_BURST_S:
            raise InputError(f"--bound {f.name}={f.low:g}:{f.high:g}: a burst lasts at least {MIN_BURST_S:g} s")
        if f.name.endswith("onset_s") and f.low >= end_s:
            raise InputError(f"--bound {f.name}={f.low:g}:{f.high:g}: every allowed onset is after the trace ends ({end_s:g} s); "
                             f"no pattern within these bounds can move the odontophore during the trace")
        if f.name.endswith("gap_s") and f.low < 0:
            raise InputError(f"--bound {f.name}={f.low:g}:{f.high:g}: a gap between bursts is >= 0 s")
    by_name = {f.name: f for f in features}
    if "i2_onset_s" in by_name and "i1i3_lag_s" in by_name:
        earliest = by_name["i2_onset_s"].low + by_name["i1i3_lag_s"].low
        if earliest >= end_s:
            raise InputError(f"--bound i1i3_lag_s={by_name['i1i3_lag_s'].low:g}:{by_name['i1i3_lag_s'].high:g}: with I2's onset at "
                             f"{by_name['i2_onset_s'].low:g} s or later, every allowed I1/I3 onset is after the trace ends ({end_s:g} s); "
                             f"no pattern within these bounds drives I1/I3 during the trace")


# --------------------------------------------------------------------------- results


@dataclass
class InferResult:
    """An inferred motor pattern.  :meth:`to_json` gives ``infer.json``."""

    problem: InferProblem
    fit: FitResult | None  # bursts: the fit of the features (profiles, verdicts); piecewise: None
    theta: np.ndarray  # best unknowns (features, then free model parameters) [s, Hz, SI]
    model_m: np.ndarray  # model + offset at the data times (concatenated) [m]
    rss_m2: float
    sigma_m: float
    offset_m: float
    bursts: dict = field(default_factory=dict)  # muscle -> list of {onset_s, offset_s, frequency_hz: {estimate, ci95}}
    features: dict = field(default_factory=dict)  # feature -> {estimate, ci95, identified, partner, unit, interval}
    piecewise: dict = field(default_factory=dict)  # muscle -> {edges_s, estimate_hz, band_low_hz, band_high_hz}
    penalty: dict = field(default_factory=dict)  # piecewise: lambda, rule, gcv scores, effective dof
    notes: list = field(default_factory=list)
    status: str = "converged"
    converged: bool = True
    n_evaluations: int = 0

    @property
    def stimulus(self) -> Stimulus:
        """The best pattern as a stimulus (``stimulus.csv``)."""
        return self.problem.stimulus(self.theta)

    def to_json(self) -> dict:
        """The content of ``infer.json`` (numbers SI; ``null`` for undetermined / open).

        Returns
        -------
        dict
            ``infer.json``'s content.
        """
        out = {
            "pattern": self.problem.pattern.kind,
            "status": self.status,
            "rms_residual_m": math.sqrt(self.rss_m2 / self.problem.n_data),
            "residual_sd_m": self.sigma_m,
            "offset_m": self.offset_m if self.problem.fit_offset else None,
            "n_data": self.problem.n_data,
            "n_unknowns": self.problem.n_fitted,
            "n_evaluations": self.n_evaluations,
            "traces": [{"file": t.name, "samples": int(t.time_s.size), "end_s": t.end_s} for t in self.problem.traces],
            "notes": self.notes,
        }
        if self.bursts:
            out["muscles"] = self.bursts
            out["features"] = self.features
        if self.piecewise:
            out["muscles"] = self.piecewise
            out["penalty"] = self.penalty
        if self.fit is not None:
            fj = self.fit.to_json()
            out["model_parameters"] = {f.name: fj["parameters"][f.name] for f in self.problem.model_free}
            out["correlations"] = fj["correlations"]
            out["numerical_floor"] = fj["numerical_floor"]
            out["method"] = "bursts: " + fj["method"]
        elif self.problem.model_free:
            out["model_parameters"] = self.features_of(self.problem.model_free)
        out["units"] = {"onset_s": "s", "offset_s": "s", "frequency_hz": "Hz", "rms_residual_m": "m", "residual_sd_m": "m", "offset_m": "m"}
        return out

    def features_of(self, frees) -> dict:
        """The entries of ``features`` for the given free quantities.

        Parameters
        ----------
        frees : sequence
            Free quantities (each with ``name``).

        Returns
        -------
        dict
            ``{name: entry}`` (an empty entry for one not reported).
        """
        return {f.name: self.features.get(f.name, {}) for f in frees}


def _num(v):
    return None if v is None or not math.isfinite(v) else float(v)


# --------------------------------------------------------------------------- inference


def infer(problem: InferProblem, *, n_starts: int = 32, n_local: int = 3, seed: int = 0, profiles: bool = True,
          progress: Callable[[str], None] | None = None) -> InferResult:
    """Infer the motor pattern of ``problem`` from its traces.

    Bursts: :func:`buccalmass.fitting.fit` on the features (Sobol multistart over the bounds,
    batched Jacobians, profiles, verdicts, numerical floor).  Piecewise: the penalised fit with
    lambda by GCV (:func:`_piecewise`).

    Parameters
    ----------
    problem : InferProblem
    n_starts, n_local, seed : int
        Multistart: Sobol starts over the bounds, how many of the best are refined, the seed.
    profiles : bool
        Bursts: compute profile intervals and verdicts (else linearised intervals only).
    progress : callable, optional
        Called with a short text at each stage.

    Returns
    -------
    InferResult
    """
    if isinstance(problem.pattern, BurstPattern):
        result = fit(problem, n_starts=n_starts, n_local=n_local, seed=seed, profiles=profiles, profile_steps=PROFILE_STEPS,
                     progress=progress)
        return _burst_result(problem, result)
    return _piecewise(problem, n_starts=n_starts, seed=seed, progress=progress or (lambda text: None))


def _burst_result(problem: InferProblem, fit: FitResult) -> InferResult:
    """The fit of the features as bursts: profiled features as they are, derived times
    (offsets, I1/I3's absolute onset) with linearised intervals from the covariance."""
    from scipy.stats import t as student_t

    theta = fit.theta
    est = {e.name: e for e in fit.parameters}
    names = list(problem.names)
    se = np.array([e.stderr for e in fit.parameters])
    corr = fit.correlations[: len(names), : len(names)]
    with np.errstate(invalid="ignore"):
        cov = corr * np.outer(se, se)
    tq = float(student_t.ppf(0.5 + LEVEL / 2, problem.n_data - problem.n_fitted))

    def profiled(name):
        e = est[name]
        ci = e.profile_ci95 if any(v is not None for v in e.profile_ci95) or e.profile_values.size else e.ci95
        return {"estimate": e.estimate, "ci95": [_num(ci[0]) if ci[0] is not None else e.bounds[0], _num(ci[1]) if ci[1] is not None else e.bounds[1]],
                "identified": e.identified, "partner": e.partner, "interval": "profile likelihood" if e.profile_values.size else "linearised",
                "open": [ci[0] is None, ci[1] is None], "unit": e.unit, "bounds": list(e.bounds), "numerical_floor": e.floor}

    def derived(terms: list[str]):
        """Sum of features: estimate, and t * sqrt(var of the sum) + the floors' sum."""
        idx = [names.index(t) for t in terms]
        value = float(sum(theta[i] for i in idx))
        var = float(sum(cov[i, j] for i in idx for j in idx))
        floor = float(sum(est[t].floor for t in terms))
        if not math.isfinite(var) or var < 0:
            return {"estimate": value, "ci95": [None, None], "interval": "linearised (not determined)", "identified": "not_identified"}
        half = tq * math.sqrt(var) + floor
        verdicts = {est[t].identified for t in terms}
        return {"estimate": value, "ci95": [value - half, value + half], "interval": "linearised (sum of features)",
                "identified": "identified" if verdicts == {"identified"} else "in_combination" if "not_identified" not in verdicts else "not_identified"}

    pattern = problem.pattern
    features = {name: profiled(name) for name in names}
    muscles = {}
    for muscle, n in (("i2", pattern.n_i2), ("i1i3", pattern.n_i1i3)):
        chain: list[str] = []  # the features whose sum is the current burst's onset
        bursts = []
        for k in range(1, n + 1):
            tag = _tag(muscle, k, n)
            if k == 1:
                chain = ["i2_onset_s", "i1i3_lag_s"] if (muscle == "i1i3" and pattern.n_i2) else [f"{muscle}_onset_s"]
            else:
                chain = chain + [f"{_tag(muscle, k - 1, n)}_duration_s", f"{tag}_gap_s"]
            onset = profiled(chain[0]) if len(chain) == 1 else derived(chain)
            offset = derived(chain + [f"{tag}_duration_s"])
            bursts.append({"onset_s": onset, "offset_s": offset, "frequency_hz": profiled(f"{tag}_frequency_hz"),
                           "duration_s": profiled(f"{tag}_duration_s")})
        muscles[muscle] = bursts
    if pattern.n_i2 and pattern.n_i1i3:
        features["i1i3_lag_s"]["meaning"] = "onset of I1/I3's first burst minus the onset of I2's first burst [s]"
    return InferResult(problem=problem, fit=fit, theta=theta, model_m=fit.model_m, rss_m2=fit.rss_m2, sigma_m=fit.sigma_m,
                       offset_m=fit.offset_m, bursts=muscles, features=features, notes=list(fit.notes), status=fit.status,
                       converged=fit.converged, n_evaluations=fit.n_evaluations)


def _difference_matrix(problem: InferProblem) -> np.ndarray:
    """First differences of neighbouring intervals' frequencies within each muscle (scaled units);
    zero columns for the free model parameters."""
    n = len(problem.features) // 2
    rows = []
    for m in range(2):
        for j in range(n - 1):
            r = np.zeros(problem.n_free)
            r[m * n + j], r[m * n + j + 1] = -1.0, 1.0
            rows.append(r)
    return np.array(rows).reshape(-1, problem.n_free)


def _piecewise(problem: InferProblem, *, n_starts: int, seed: int, progress) -> InferResult:
    """Penalised least squares over the interval frequencies, lambda by GCV.

    For each lambda of :data:`GCV_LAMBDAS` (largest first, each warm-started from the last) the
    penalised problem ``|x_model + c - x_data|^2 + lambda |D z|^2`` (z the frequencies over 30 Hz,
    residuals in mm) is solved by ``least_squares`` with forward-difference Jacobians, all
    perturbed patterns in one batch.  GCV(lambda) = n RSS / (n - tr A)^2 with the influence matrix
    A = J (J^T J + lambda D^T D)^-1 J^T at the solution; the smallest GCV wins.  Bands: estimate
    +- 1.96 sqrt(diag(s^2 (J^T J + lambda D^T D)^-1)), s^2 = RSS / (n - tr A), plus the
    numerical floor mapped the same way, clipped to the bounds.
    """
    ev = _Evaluator(problem)
    data_mm = problem.data / POSITION_SCALE
    n, p = data_mm.size, problem.n_free
    u = _piecewise_start(ev, data_mm, n_starts, seed, progress)
    scores, solutions = _penalised_path(ev, data_mm, u, progress)
    k = int(np.argmin([s["gcv_mm2"] for s in scores]))
    u, J, Hinv, rss, trace_a, status = solutions[k]
    lam = GCV_LAMBDAS[k]
    z, c = u[:p], (u[p] if problem.fit_offset else 0.0)
    theta = problem.physical(z)
    s2 = rss / max(n - trace_a, 1.0)
    lo, hi = _piecewise_bands(problem, theta, J, Hinv, s2)
    x, ok = ev.model_mm(z[None, :])
    converged = status > 0 and bool(ok[0])
    result = InferResult(problem=problem, fit=None, theta=theta, model_m=(x[0] + c) * POSITION_SCALE, rss_m2=rss * POSITION_SCALE**2,
                         sigma_m=math.sqrt(s2) * POSITION_SCALE, offset_m=c * POSITION_SCALE,
                         piecewise=_piecewise_muscles(problem, theta, lo, hi),
                         features={f.name: {"estimate": float(theta[i]), "ci95": [float(lo[i]), float(hi[i])], "unit": f.unit,
                                            "interval": "Bayesian band of the penalised fit"} for i, f in enumerate(problem.free)},
                         penalty={"lambda": lam, "rule": "generalised cross-validation (smallest n RSS / (n - tr A)^2 over the lambdas tried)",
                                  "scores": scores, "effective_dof": trace_a,
                                  "meaning": "lambda multiplies the sum of squared differences of neighbouring intervals' frequencies, in units of 30 Hz, against residuals in mm"},
                         status="converged" if converged else "not converged: the largest number of evaluations was reached",
                         converged=converged, n_evaluations=ev.n_evaluations)
    if k in (0, len(GCV_LAMBDAS) - 1):
        result.notes.append(f"GCV chose the {'largest' if k == 0 else 'smallest'} lambda tried ({lam:g}); the optimum may lie beyond")
    return result


def _piecewise_start(ev: _Evaluator, data_mm: np.ndarray, n_starts: int, seed: int, progress) -> np.ndarray:
    """The best of constant levels of each muscle (a 2-D Sobol sample) and the default start, in
    one batch: the unknowns (scaled; the offset [mm] last if fitted)."""
    from scipy.stats import qmc

    problem = ev.problem
    nf = len(problem.features)
    progress(f"evaluating {n_starts} constant-level starts")
    levels = qmc.Sobol(d=2, scramble=True, seed=seed).random_base2(int(math.ceil(math.log2(max(n_starts, 2)))))
    z_start = np.clip(problem.scaled(problem.start_values()), 0, 1)
    starts = np.repeat(z_start[None, :], len(levels) + 1, axis=0)
    half = nf // 2
    starts[1:, :half] = levels[:, :1]
    starts[1:, half:nf] = levels[:, 1:2]
    x, ok = ev.model_mm(starts)
    off = _best_offsets(np.nan_to_num(x), data_mm[None, :]) if problem.fit_offset else np.zeros(len(starts))
    rss0 = (_residual_rows(x, ok, data_mm[None, :], off) ** 2).sum(axis=1)
    best = int(np.argmin(rss0))
    return np.r_[starts[best], [off[best]] if problem.fit_offset else []]


def _penalised_path(ev: _Evaluator, data_mm: np.ndarray, u: np.ndarray, progress) -> tuple[list, list]:
    """The penalised fit at each lambda of :data:`GCV_LAMBDAS`, each warm-started from the last.

    Returns (a score per lambda: GCV [mm^2], RSS [m^2], effective unknowns; a solution per lambda:
    (unknowns, J, (J^T J + lambda D^T D)^-1, RSS [mm^2], tr A, least_squares status))."""
    from scipy.optimize import least_squares

    problem = ev.problem
    n, p = data_mm.size, problem.n_free
    use_off = problem.fit_offset
    D = _difference_matrix(problem)
    Dq = np.hstack([D, np.zeros((D.shape[0], int(use_off)))])
    lower = np.r_[np.zeros(p), [-np.inf] * int(use_off)]
    upper = np.r_[np.ones(p), [np.inf] * int(use_off)]

    def jac_data(u):
        z, c = u[:p], (u[p] if use_off else 0.0)
        step = np.where(z + FD_STEP <= 1.0, FD_STEP, -FD_STEP)
        rows = np.repeat(z[None, :], p + 1, axis=0)
        rows[np.arange(1, p + 1), np.arange(p)] += step
        xs, oks = ev.model_mm(rows)
        r0 = _residual_rows(xs[:1], oks[:1], data_mm[None, :], np.array([c]))[0]
        J = (xs[1:] - xs[:1]) / step[:, None]
        J[~oks[1:]] = 0.0
        J = J.T
        if use_off:
            J = np.hstack([J, np.ones((n, 1))])
        return r0, J

    cache: dict = {}

    def both(u):
        key = u.tobytes()
        if key not in cache:
            cache.clear()
            cache[key] = jac_data(u)
        return cache[key]

    scores, solutions = [], []
    for lam in GCV_LAMBDAS:
        progress(f"penalised fit, lambda {lam:g}")
        cache.clear()  # each lambda's fit evaluates its start afresh
        root = math.sqrt(lam)
        sol = least_squares(lambda u: np.concatenate([both(u)[0], root * (Dq @ u)]), np.clip(u, lower, upper),
                            jac=lambda u: np.vstack([both(u)[1], root * Dq]), bounds=(lower, upper), method="trf", max_nfev=30,
                            ftol=1e-8, xtol=1e-10, gtol=1e-8)
        u = sol.x
        r0, J = both(u)
        rss = float(r0 @ r0)
        Hinv = np.linalg.pinv(J.T @ J + lam * (Dq.T @ Dq))
        trace_a = float(np.trace(J @ Hinv @ J.T))
        gcv = n * rss / max(n - trace_a, 1.0) ** 2
        scores.append({"lambda": lam, "gcv_mm2": gcv, "rss_m2": rss * POSITION_SCALE**2, "effective_dof": trace_a})
        solutions.append((u.copy(), J, Hinv, rss, trace_a, int(sol.status)))
    return scores, solutions


def _piecewise_bands(problem: InferProblem, theta: np.ndarray, J: np.ndarray, Hinv: np.ndarray, s2: float) -> tuple[np.ndarray, np.ndarray]:
    """The 95 % Bayesian band of each unknown [Hz]: 1.96 sd from ``s2`` [mm^2] Hinv, plus the
    numerical floor mapped through the same penalised solution (fitting's rule), within the bounds."""
    from .solve import SaveAt, Tolerances

    p = problem.n_free
    sd_z = np.sqrt(np.maximum(np.diag(Hinv) * s2, 0.0))
    floor_z = np.zeros(J.shape[1])
    runs = [model_positions(problem, theta[None, :]), model_positions(problem, theta[None, :], rtol=FLOOR_REFERENCE_RTOL, dt=FLOOR_REFERENCE_DT),
            model_positions(problem, theta[None, :], rtol=Tolerances().rtol, dt=SaveAt().dt)]
    if all(ok.all() for _, ok in runs):
        errs = np.vstack([runs[0][0][0] - runs[1][0][0], runs[2][0][0] - runs[1][0][0]]) / POSITION_SCALE
        floor_z = np.abs(Hinv @ J.T) @ np.abs(errs).max(axis=0)
    width = problem.high - problem.low
    zq = 1.959963984540054  # normal 97.5 % point (Bayesian band)
    lo = np.clip(theta - (zq * sd_z[:p] + floor_z[:p]) * width, problem.low, problem.high)
    hi = np.clip(theta + (zq * sd_z[:p] + floor_z[:p]) * width, problem.low, problem.high)
    return lo, hi


def _piecewise_muscles(problem: InferProblem, theta: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> dict:
    """Per muscle: the interval edges [s], the frequencies and their bands [Hz], and each interval."""
    edges = problem.pattern.edges(problem.end_s)
    nint = edges.size - 1
    muscles = {}
    for m, muscle in enumerate(MUSCLES):
        sl = slice(m * nint, (m + 1) * nint)
        muscles[muscle] = {"edges_s": edges.tolist(), "frequency_hz": theta[sl].tolist(), "band_low_hz": lo[sl].tolist(),
                           "band_high_hz": hi[sl].tolist(),
                           "intervals": [{"start_s": float(edges[j]), "end_s": float(edges[j + 1]),
                                          "frequency_hz": {"estimate": float(theta[sl][j]), "ci95": [float(lo[sl][j]), float(hi[sl][j])]}}
                                         for j in range(nint)]}
    return muscles
