"""Fitting the model to measured kinematics: bounded least squares with honest uncertainty.

Given one or more measured odontophore trajectories (time [s], position x [m] relative to the
ring's plane, as ``simulate`` writes it) and the stimulus that drove each, find the values of
chosen parameters that make the quasi-static model reproduce them, with standard errors,
correlations, profile-likelihood intervals and a verdict on whether the data determine each
parameter.  The method and how to read its output are in ``docs/fitting.md``.

Model of the data (one animal, K traces, all measured from the same landmark)::

    x_data_k(t_i) = x_model(t_i; stimulus_k, theta) + c + e_ki,   e_ki ~ N(0, s^2) independent

theta are the free parameters, c is one constant offset shared by every trace of the fit (the
unknown landmark, fitted with ``fit_offset=True``, else 0).  The model is the quasi-static form
(eqs 1-12 of Sutton et al. 2004 with the inertial terms dropped, docs/model.md) integrated by the
compiled Dormand-Prince solver through ``buccalmass.solve.simulate`` (all members of a batch in
parallel); ``x_model`` at the data times is interpolated linearly from the engine's
output grid (``model_dt``, default 5 ms: the interpolation error on the paper's bite is
2.5e-7 m, measured by ``benchmarks/fit.py --check-interpolation``).

Method
------
* Parameters are worked in scaled form z = (theta - low) / (high - low) in [0, 1] (one scale for
  all of them: conditioning), the offset in millimetres, the residuals in millimetres.
* Starts: a scrambled Sobol sample (``scipy.stats.qmc``) over the bounds plus the base
  parameter set, all evaluated in ONE batch of the engine; the best few are refined by SciPy's
  ``least_squares`` (trust-region reflective, bounds) stacked into one problem, so every
  evaluation of every start is one batch; the best is polished alone.
* Jacobians are finite differences computed by our own ``jac`` callable: every perturbed
  parameter set of every stacked problem in one batch (forward differences during the
  iterations, central differences at the estimate).  The offset's column is exact (ones).
* Covariance from the Jacobian at the estimate: ``cov = s^2 (J^T J)^-1`` with
  ``s^2 = RSS / (n - q)`` (q: fitted quantities including the offset); 95 % intervals
  ``estimate +- t(0.975, n - q) stderr``.
* Profile likelihood: each free parameter fixed on a grid, the others re-optimised; all grid
  points of one parameter are one stacked ``least_squares`` problem, so each of its evaluations
  is one batch.  95 % interval: where the profile RSS stays below
  ``RSS_min (1 + F(0.95; 1, n - q) / (n - q))`` (the F form of the likelihood-ratio test with the
  noise variance estimated: Bates & Watts 1988, Nonlinear Regression Analysis, §6.1; for large n
  it is ``RSS - RSS_min <= 3.84 s^2``).
* Verdict per parameter: ``identified`` when the profile interval is closed by the data on both
  sides; ``in_combination`` (partner named) when it is open or closed only where a partner
  reaches its bound, and moving the parameter alone (the others at the estimate) does raise the
  RSS past the threshold, i.e. the data fix a combination of the two; ``not_identified`` when
  the profile is open and the data do not notice the parameter even when it moves alone.

Why SciPy's ``least_squares`` and our own profile loop rather than lmfit (installed): lmfit
wraps the same SciPy solver, and its ``conf_interval`` re-optimises one profile point after
another; here every point set (starts, Jacobian columns, profile grid) must be one batch of the
engine, which needs the ``jac`` callable and the stacking of independent problems above.

Departures and choices (ours; the paper fits nothing): the engine's tolerance for fitting is
rtol 1e-8 (at the default 1e-6 the adaptive steps make finite differences noisy: 12 % between
two step sizes of 0.17 %, against 0.7 % at 1e-8; ``benchmarks/fit.py`` measures it); one
offset per fit, not per trace (one animal, one landmark); equal weights (one noise level for
every sample of every trace).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from .errors import InputError, SolverError
from .params import SPECS, Parameters, _unknown
from .stimulus import Stimulus

__all__ = [
    "Trace",
    "FreeParameter",
    "FreeSpace",
    "FitProblem",
    "FitResult",
    "read_trace",
    "make_trace",
    "parse_free",
    "free_parameter",
    "model_positions",
    "fit",
    "fit_replicates",
    "FIT_RTOL",
    "MODEL_DT",
    "MIN_TRACE_POINTS",
    "EXIT_NOT_CONVERGED",
]

#: Relative tolerance of the engine while fitting [-] (module docstring: finite differences).
FIT_RTOL = 1e-8
#: Spacing of the engine's output grid from which x is interpolated at the data times [s].
MODEL_DT = 5e-3
#: Fewest samples a trace may have [-].
MIN_TRACE_POINTS = 3
#: Residuals and the offset are worked in millimetres (conditioning) [m].
POSITION_SCALE = 1e-3
#: Finite-difference step in scaled parameters (fraction of the bounds' width) [-].
FD_STEP = 3e-3
#: Residual [mm] given to every sample of a run the engine could not finish (a cliff the
#: trust region steps back from; the run is counted in ``n_failed``).
FAILED_RESIDUAL_MM = 100.0
#: Largest numbers of residual evaluations of ``least_squares``: the stacked refinement of the
#: best starts, the polish of the best one, each profile round [-].
MAX_NFEV_LOCAL, MAX_NFEV_POLISH, MAX_NFEV_PROFILE = 60, 40, 40
#: ``least_squares`` tolerances (ftol, xtol, gtol) of a profile round [-]: the K points' sum of
#: squares is K n s^2, so a step that changes it by less than 1e-7 of that moves a point's RSS by
#: well under 0.1 s^2, against a threshold of 3.84 s^2.
PROFILE_TOL = 1e-7
#: Step tolerance (xtol) of a profile round [-]: relative to |z| ~ 0.5, so 1e-12 stops only at
#: steps of 5e-13 in z.  On noise-free data a stderr is ~1e-6 of the bounds' width; PROFILE_TOL as
#: xtol stopped every profile point at its start (profiles 800 times narrower than the
#: linearised intervals on the README's example).
PROFILE_XTOL = 1e-12
#: Inner grid of a profile, in linearised stderr from the estimate on each side (ending at 4) [-].
PROFILE_STEPS = (0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 4.0)
#: Points added between the two profile points that bracket a crossing far from the estimate [-].
PROFILE_REFINE = 4
#: Reference of the numerical floor: the engine at this tolerance [-] on this output grid [s].
FLOOR_REFERENCE_RTOL, FLOOR_REFERENCE_DT = 1e-10, 1e-3
#: Exit code of ``buccalmass fit`` when the fit did not converge (outputs are still written).
EXIT_NOT_CONVERGED = 3
#: A partner on its bound closes a profile "only in combination" if |corr| from J exceeds this [-].
COMBINATION_CORRELATION = 0.95
#: Confidence level of every interval [-].
LEVEL = 0.95
# A scaled value this close to 0 or 1 is "at its bound".
_AT_BOUND = 1e-3


# --------------------------------------------------------------------------- data


@dataclass(frozen=True)
class Trace:
    """One measured trajectory.

    Parameters
    ----------
    time_s : array of float
        Sample times on the stimulus's clock, strictly increasing, >= 0 [s].
    x_m : array of float
        Measured position of the odontophore's centre along the axis [m].
    name : str
        Where it came from (file name), used in messages.
    """

    time_s: np.ndarray
    x_m: np.ndarray
    name: str = "trace"

    @property
    def end_s(self) -> float:
        """Last sample time [s]."""
        return float(self.time_s[-1])


def make_trace(time_s, x_m, name: str = "trace") -> Trace:
    """A validated :class:`Trace` from arrays (times [s], positions [m]).

    Raises :class:`InputError` naming ``name`` and the row for a NaN, a time that does not
    increase, a negative time, or fewer than :data:`MIN_TRACE_POINTS` samples.
    """
    t = np.asarray(time_s, dtype=float).ravel()
    x = np.asarray(x_m, dtype=float).ravel()
    if t.size != x.size:
        raise InputError(f"{name}: {t.size} times but {x.size} positions")
    if t.size < MIN_TRACE_POINTS:
        raise InputError(f"{name}: {t.size} sample{'' if t.size == 1 else 's'}; a trace needs at least {MIN_TRACE_POINTS}")
    for label, v in (("time_s", t), ("position", x)):
        bad = np.flatnonzero(~np.isfinite(v))
        if bad.size:
            raise InputError(f"{name}: row {bad[0] + 1}, {label}: not a finite number")
    if t[0] < 0:
        raise InputError(f"{name}: row 1, time_s: {t[0]:g} s is before the stimulus starts (0 s)")
    steps = np.flatnonzero(np.diff(t) <= 0)
    if steps.size:
        k = steps[0] + 1
        raise InputError(f"{name}: row {k + 1}, time_s: {t[k]:g} s is not after row {k} ({t[k - 1]:g} s); times must increase")
    t.setflags(write=False)
    x.setflags(write=False)
    return Trace(t, x, name)


def read_trace(path: str | Path) -> Trace:
    """Read a measured trajectory from CSV: ``time_s`` and ``x_m`` [m] or ``x_mm`` [mm].

    A ``buccalmass simulate`` CSV is accepted as it is (its ``x_m`` column is used, the other
    columns ignored); lines starting with ``#`` are comments.  Errors name the file, the row
    (1-based, counting data rows) and the column.
    """
    import pandas as pd

    from .io import read_csv_text

    path = Path(path)
    where = str(path)
    frame = read_csv_text(path, "trace file")
    if "time_s" not in frame.columns:
        raise InputError(f"{where}: missing column 'time_s' (need time_s and x_m or x_mm; found {','.join(frame.columns)})")
    if "x_m" in frame.columns and "x_mm" in frame.columns:
        raise InputError(f"{where}: has both x_m and x_mm; keep one")
    column = "x_m" if "x_m" in frame.columns else "x_mm" if "x_mm" in frame.columns else None
    if column is None:
        raise InputError(f"{where}: missing column 'x_m' or 'x_mm' (position relative to the ring's plane; found {','.join(frame.columns)})")
    values = {}
    for name in ("time_s", column):
        num = pd.to_numeric(frame[name], errors="coerce").to_numpy(dtype=float)
        bad = np.flatnonzero(~np.isfinite(num))
        if bad.size:
            raise InputError(f"{where}: row {bad[0] + 1}, column {name}: {frame[name].iloc[bad[0]]!r} is not a finite number")
        # Python's float() rounds each decimal text correctly (pandas' own parser before 3.0 may be one
        # unit in the last place off), so a run written by ``simulate`` reads back bit for bit
        values[name] = np.array([float(text) for text in frame[name]], dtype=float)
    x = values[column] * (1e-3 if column == "x_mm" else 1.0)
    return make_trace(values["time_s"], x, where)


# --------------------------------------------------------------------------- free parameters


@dataclass(frozen=True)
class FreeParameter:
    """A parameter to fit, with its bounds ``low < high`` (SI units of the parameter)."""

    name: str
    low: float
    high: float

    @property
    def unit(self) -> str:
        """The parameter's unit (``parameters.toml``)."""
        return SPECS[self.name].unit


def free_parameter(name: str, low: float | None = None, high: float | None = None, where: str = "--free ") -> FreeParameter:
    """A validated :class:`FreeParameter`; bounds default to the parameter's allowed range.

    Raises :class:`InputError` for an unknown name, reversed bounds, bounds outside the allowed
    range, or a missing bound where the allowed range has no end (or an excluded end).
    """
    if name not in SPECS:
        raise InputError(_unknown(name, prefix=where))
    spec = SPECS[name]
    unit = "" if spec.unit == "1" else f" {spec.unit}"
    hint = f"give bounds: {where.strip()} {name}=LOW:HIGH"
    if low is None:
        if spec.min is None or spec.min_exclusive:
            raise InputError(f"{where}{name}: its allowed range has no usable lower end; {hint}")
        low = spec.min
    if high is None:
        if spec.max is None or spec.max_exclusive:
            raise InputError(f"{where}{name}: its allowed range has no usable upper end; {hint}")
        high = spec.max
    low, high = float(low), float(high)
    if not (math.isfinite(low) and math.isfinite(high)):
        raise InputError(f"{where}{name}: bounds must be finite numbers, got {low:g}:{high:g}")
    if not low < high:
        raise InputError(f"{where}{name}={low:g}:{high:g}: the lower bound must be below the upper bound")
    for value in (low, high):
        try:
            spec.check(value)
        except InputError as exc:
            raise InputError(f"{where}{name}={low:g}:{high:g}: bound outside the allowed range ({exc})") from None
    return FreeParameter(name, low, high)


def parse_free(text: str) -> FreeParameter:
    """Parse ``NAME`` or ``NAME=LOW:HIGH`` (the CLI's ``--free``).

    >>> parse_free("i2_max_force=0.1:0.5")
    FreeParameter(name='i2_max_force', low=0.1, high=0.5)
    """
    name, sep, bounds = text.partition("=")
    name = name.strip()
    if not name:
        raise InputError(f"--free {text!r}: expected NAME or NAME=LOW:HIGH")
    if not sep:
        return free_parameter(name)
    low_text, colon, high_text = bounds.partition(":")
    if not colon:
        raise InputError(f"--free {text!r}: expected NAME=LOW:HIGH (a colon between the bounds)")
    try:
        low = float(low_text) if low_text.strip() else None
        high = float(high_text) if high_text.strip() else None
    except ValueError:
        raise InputError(f"--free {text!r}: a bound is not a number") from None
    return free_parameter(name, low, high)


# --------------------------------------------------------------------------- the problem


class FreeSpace:
    """What a problem that :func:`fit` solves derives from its ``free`` quantities (each with
    ``name``, ``low``, ``high``), its ``traces`` and ``fit_offset``: names, counts, bounds, the data
    and the map between the quantities and their scaled values in [0, 1] that the optimiser moves.
    Shared by :class:`FitProblem` (parameters) and :class:`buccalmass.inference.InferProblem`
    (the features of a motor pattern)."""

    @property
    def names(self) -> tuple[str, ...]:
        """Names of the free parameters."""
        return tuple(f.name for f in self.free)

    @property
    def n_free(self) -> int:
        return len(self.free)

    @property
    def n_fitted(self) -> int:
        """Free parameters plus the offset, if fitted [-]."""
        return self.n_free + int(self.fit_offset)

    @property
    def n_data(self) -> int:
        return int(sum(t.time_s.size for t in self.traces))

    @property
    def low(self) -> np.ndarray:
        return np.array([f.low for f in self.free])

    @property
    def high(self) -> np.ndarray:
        return np.array([f.high for f in self.free])

    @property
    def data(self) -> np.ndarray:
        """Every trace's positions, concatenated [m]."""
        return np.concatenate([t.x_m for t in self.traces])

    def physical(self, z) -> np.ndarray:
        """Scaled values z in [0, 1] → parameter values (SI)."""
        return self.low + np.asarray(z, dtype=float) * (self.high - self.low)

    def scaled(self, theta) -> np.ndarray:
        """Parameter values (SI) → scaled values."""
        return (np.asarray(theta, dtype=float) - self.low) / (self.high - self.low)


@dataclass(frozen=True)
class FitProblem(FreeSpace):
    """What to fit: traces with their stimuli, free parameters, the fixed rest.

    Parameters
    ----------
    traces, stimuli : sequences of Trace and Stimulus
        Paired in order; each trace must end no later than its stimulus's last breakpoint [s].
    free : sequence of FreeParameter
        Parameters to estimate (distinct names).
    base : Parameters
        Values of every other parameter (and the start of the search).
    fit_offset : bool
        Fit one constant offset c [m] shared by all traces (unknown landmark).
    model_dt : float
        Output grid of the engine, interpolated at the data times [s].
    rtol : float
        Relative tolerance of the engine [-].
    """

    traces: tuple
    stimuli: tuple
    free: tuple
    base: Parameters = field(default_factory=Parameters.default)
    fit_offset: bool = False
    model_dt: float = MODEL_DT
    rtol: float = FIT_RTOL

    def __post_init__(self) -> None:
        traces, stimuli, free = tuple(self.traces), tuple(self.stimuli), tuple(self.free)
        object.__setattr__(self, "traces", traces)
        object.__setattr__(self, "stimuli", stimuli)
        object.__setattr__(self, "free", free)
        if not traces:
            raise InputError("fit: give at least one trace (--data) with its stimulus")
        if len(traces) != len(stimuli):
            raise InputError(f"fit: {len(traces)} traces (--data) but {len(stimuli)} stimuli; give one stimulus per trace, in the same order")
        if not free:
            raise InputError("fit: give at least one parameter to fit (--free NAME[=LOW:HIGH])")
        names = [f.name for f in free]
        for name in names:
            if names.count(name) > 1:
                raise InputError(f"--free {name}: given twice")
        for trace, stim in zip(traces, stimuli):
            if trace.end_s > stim.end_s + 1e-9:
                raise InputError(
                    f"{trace.name}: ends at {trace.end_s:g} s, after its stimulus ends ({stim.end_s:g} s); give a stimulus "
                    f"lasting at least {trace.end_s:g} s (e.g. add a row at {trace.end_s:g} s, or the pulse ';i1i3=0@{stim.end_s:g}-{trace.end_s:g}')"
                )
        if self.n_data <= self.n_fitted:
            raise InputError(f"fit: {self.n_data} samples in all for {self.n_fitted} fitted quantities; give more data")

    def parameters(self, theta) -> Parameters:
        """The full parameter set with the free ones at ``theta`` (SI)."""
        return self.base.replace(**{n: float(v) for n, v in zip(self.names, theta)})

    def start_values(self) -> np.ndarray:
        """The first start of the search: the base values of the free parameters (SI)."""
        return np.array([self.base[nm] for nm in self.names])

    def members(self, theta) -> tuple[tuple, Parameters]:
        """What the engine runs for one value of the unknowns: (a stimulus per trace, parameters).

        Every problem solved by this module's machinery has this method (``buccalmass.inference``
        builds the stimuli from the unknowns instead)."""
        return self.stimuli, self.parameters(theta)


# --------------------------------------------------------------------------- the model


def _engine_positions(stimuli: list[Stimulus], params: list[Parameters], duration: float, dt: float, rtol: float):
    """The ONE call to the solver: positions x over a common grid for paired members
    (the quasi-static form, compiled Dormand-Prince, all members in parallel).

    Returns (time [s], x [m] members x time, ok [bool] per member).
    """
    from .solve import SaveAt, Tolerances, simulate

    # only x is read: no other time course is built, and no Dataset (output="arrays", member first)
    out = simulate(list(stimuli), list(params), form="quasi-static", tolerances=Tolerances(rtol=rtol), save=SaveAt(dt=dt, courses=("x_m",)),
                   duration=duration, on_failure="status", output="arrays")
    return out["time"], out["x_m"], out["status"] == "ok"


def model_positions(problem: FitProblem, thetas, *, rtol: float | None = None, dt: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Model positions at the data times for many parameter sets, in one batch.

    Parameters
    ----------
    problem : FitProblem
        Or any problem with the same attributes and a ``members(theta)`` method.
    thetas : array (m, n_free)
        Values of the free parameters (SI), one row per member.
    rtol, dt : float, optional
        Engine tolerance [-] and output grid [s]; default the problem's (``rtol``, ``model_dt``).

    Returns
    -------
    x : array (m, n_data)
        Model x at every data time of every trace, concatenated like :attr:`FitProblem.data` [m];
        NaN for a member whose run failed.
    ok : array (m,) of bool
        Whether the member's run succeeded.
    """
    thetas = np.atleast_2d(np.asarray(thetas, dtype=float))
    m, k = thetas.shape[0], len(problem.traces)
    built = [problem.members(row) for row in thetas]
    stimuli = [s for stims, _ in built for s in stims]
    members = [p for _, p in built for _ in range(k)]
    duration = max(t.end_s for t in problem.traces)
    time, x, ok = _engine_positions(stimuli, members, duration, problem.model_dt if dt is None else dt,
                                    problem.rtol if rtol is None else rtol)
    out = np.empty((m, problem.n_data))
    good = np.ones(m, dtype=bool)
    for j in range(m):
        pos = 0
        for i, trace in enumerate(problem.traces):
            b = j * k + i
            n = trace.time_s.size
            if ok[b]:
                out[j, pos : pos + n] = np.interp(trace.time_s, time, x[b])
            else:
                out[j, pos : pos + n] = np.nan
                good[j] = False
            pos += n
    return out, good


class _Evaluator:
    """Scaled residuals of the problem for batches of scaled parameter sets; counts runs."""

    def __init__(self, problem: FitProblem):
        self.problem = problem
        self.n_evaluations = 0  # model runs of parameter sets (one per set, all traces)
        self.n_failed = 0
        self.n_batches = 0

    def model_mm(self, z) -> tuple[np.ndarray, np.ndarray]:
        """(model x at the data times [mm] per row of scaled z, ok per row)."""
        z = np.atleast_2d(z)
        x, ok = model_positions(self.problem, self.problem.physical(np.clip(z, 0.0, 1.0)))
        self.n_evaluations += z.shape[0]
        self.n_failed += int((~ok).sum())
        self.n_batches += 1
        return x / POSITION_SCALE, ok


def _residual_rows(model_mm: np.ndarray, ok: np.ndarray, data_mm: np.ndarray, offset_mm: np.ndarray) -> np.ndarray:
    """Residuals model + offset - data [mm]; the cliff value for failed rows."""
    r = model_mm + offset_mm[:, None] - data_mm
    r[~ok] = FAILED_RESIDUAL_MM
    return r


# --------------------------------------------------------------------------- stacked least squares


@dataclass
class _Stacked:
    """Result of K independent problems solved as one."""

    z: np.ndarray  # (K, n_free) scaled, fixed entries included
    offset_mm: np.ndarray  # (K,)
    residual_mm: np.ndarray  # (K, n)
    rss_mm2: np.ndarray  # (K,)
    ok: np.ndarray  # (K,) last evaluation of each succeeded
    status: int  # least_squares status
    message: str
    nfev: int


def _solve_stacked(
    ev: _Evaluator,
    data_mm: np.ndarray,
    z0: np.ndarray,
    offset0_mm: np.ndarray,
    fixed: int | None = None,
    max_nfev: int = 60,
    tol: float = 1e-10,
    xtol: float | None = None,
) -> _Stacked:
    """Minimise K independent sums of squares at once with ``least_squares`` (trf, bounds).

    Problem k has data ``data_mm[k]`` and starts at ``z0[k]`` (scaled) and ``offset0_mm[k]``;
    with ``fixed`` = i, parameter i stays at ``z0[k, i]`` (a profile).  Every evaluation and
    every finite-difference Jacobian of all K problems is one batch of the engine.  The stacked
    Jacobian is block diagonal: for K > 1 it is passed sparse and the trust-region steps are
    solved by LSMR (the dense SVD of a 14 x 8,501-row Jacobian took 0.7 s a step, more than the
    simulations).
    """
    from scipy.optimize import least_squares
    from scipy.sparse import block_diag

    problem = ev.problem
    data_mm = np.atleast_2d(data_mm)
    K, n = data_mm.shape
    p = problem.n_free
    vary = [i for i in range(p) if i != fixed]
    q_sim = len(vary)
    use_offset = problem.fit_offset
    q = q_sim + int(use_offset)
    base_z = np.array(z0, dtype=float, copy=True)
    if q == 0:  # nothing left to optimise (a one-parameter profile without offset)
        x, ok = ev.model_mm(base_z)
        r = _residual_rows(x, ok, data_mm, np.zeros(K))
        return _Stacked(base_z, np.zeros(K), r, (r**2).sum(axis=1), ok, 1, "nothing to optimise", 1)

    def unpack(u):
        U = u.reshape(K, q)
        Z = base_z.copy()
        Z[:, vary] = U[:, :q_sim]
        off = U[:, q_sim] if use_offset else np.zeros(K)
        return Z, off

    cache: dict[bytes, tuple] = {}

    def evaluate(u):
        key = u.tobytes()
        if key not in cache:
            Z, off = unpack(u)
            x, ok = ev.model_mm(Z)
            if len(cache) > 4:
                cache.pop(next(iter(cache)))
            cache[key] = (x, ok, _residual_rows(x, ok, data_mm, off))
        return cache[key]

    def fun(u):
        return evaluate(u)[2].ravel()

    def jac(u):
        x0, ok0, r0 = evaluate(u)
        Z, off = unpack(u)
        blocks = np.empty((K, n, q))
        if q_sim:
            steps = np.where(Z[:, vary] + FD_STEP <= 1.0, FD_STEP, -FD_STEP)  # (K, q_sim), inward at the upper bound
            Zp = np.repeat(Z, q_sim, axis=0)
            Zp[np.arange(K * q_sim), np.tile(np.array(vary, dtype=int), K)] += steps.ravel()
            xp, okp = ev.model_mm(Zp)
            dx = (xp.reshape(K, q_sim, n) - x0[:, None, :]) / steps[:, :, None]  # (K, q_sim, n)
            dx[~(okp.reshape(K, q_sim) & ok0[:, None])] = 0.0
            blocks[:, :, :q_sim] = np.transpose(dx, (0, 2, 1))
        if use_offset:
            blocks[:, :, q_sim] = 1.0
        if K == 1:
            return blocks[0]
        return block_diag(list(blocks), format="csr")

    u0 = np.empty((K, q))
    u0[:, :q_sim] = np.clip(base_z[:, vary], 0.0, 1.0)
    if use_offset:
        u0[:, q_sim] = offset0_mm
    lower = np.tile(np.r_[np.zeros(q_sim), [-np.inf] * int(use_offset)], K)
    upper = np.tile(np.r_[np.ones(q_sim), [np.inf] * int(use_offset)], K)
    sol = least_squares(
        fun, u0.ravel(), jac=jac, bounds=(lower, upper), method="trf", x_scale=1.0,
        ftol=tol, xtol=tol if xtol is None else xtol, gtol=tol, max_nfev=max_nfev,
        tr_solver="lsmr" if K > 1 else "exact",
    )
    Z, off = unpack(sol.x)
    x, ok, r = evaluate(sol.x)
    return _Stacked(Z, off, r, (r**2).sum(axis=1), ok, int(sol.status), str(sol.message), int(sol.nfev))


def _central_jacobians(ev: _Evaluator, Z: np.ndarray) -> np.ndarray:
    """d(model x [mm]) / dz at each row of Z (scaled), central differences (one-sided at a
    bound), all rows in one batch; (K, n, n_free)."""
    Z = np.atleast_2d(Z)
    K, p = Z.shape
    up = np.minimum(Z + FD_STEP, 1.0)
    down = np.maximum(Z - FD_STEP, 0.0)
    rows = np.repeat(Z, 2 * p, axis=0).reshape(K, 2 * p, p)
    for i in range(p):
        rows[:, 2 * i, i] = up[:, i]
        rows[:, 2 * i + 1, i] = down[:, i]
    x, ok = ev.model_mm(rows.reshape(K * 2 * p, p))
    if not ok.all():
        raise SolverError("fit: the engine failed next to the estimate while computing the Jacobian")
    x = x.reshape(K, 2 * p, -1)
    return np.stack([(x[:, 2 * i] - x[:, 2 * i + 1]) / (up[:, i] - down[:, i])[:, None] for i in range(p)], axis=2)


# --------------------------------------------------------------------------- results


@dataclass
class ParameterEstimate:
    """The estimate of one free parameter (SI units of the parameter)."""

    name: str
    unit: str
    bounds: tuple[float, float]
    estimate: float
    stderr: float  # inf when the Jacobian does not determine it
    ci95: tuple[float, float]
    profile_ci95: tuple[float | None, float | None]  # None: open on that side (the data allow the bound)
    identified: str  # "identified" | "in_combination" | "not_identified"
    partner: str | None = None
    slope: float | None = None  # d partner / d this along the profile [partner unit / unit]
    profile_values: np.ndarray = field(default_factory=lambda: np.empty(0))
    profile_rss_m2: np.ndarray = field(default_factory=lambda: np.empty(0))
    profile_others: np.ndarray = field(default_factory=lambda: np.empty((0, 0)))  # re-optimised free params along the profile (SI)
    profile_offset_m: np.ndarray = field(default_factory=lambda: np.empty(0))  # re-optimised offset along the profile [m]
    floor: float = 0.0  # largest shift of the estimate the forward model's numerical error can cause (SI); in both intervals


@dataclass
class FitResult:
    """Everything a fit produced (SI units).  :meth:`to_json` gives ``fit.json``."""

    problem: FitProblem
    parameters: list[ParameterEstimate]
    offset_m: float
    offset_stderr_m: float
    offset_ci95_m: tuple[float, float]
    rss_m2: float
    rms_residual_m: float
    sigma_m: float  # s = sqrt(RSS / (n - q))
    correlations: np.ndarray  # (q, q), offset last if fitted
    model_m: np.ndarray  # fitted model + offset at the data times (concatenated) [m]
    profile_threshold_m2: float
    n_evaluations: int
    n_failed: int
    converged: bool
    status: str
    message: str
    starts: list[dict]
    notes: list[str] = field(default_factory=list)
    floor_rms_m: float = 0.0  # rms over the data of the numerical floor (the larger of the two errors, sample by sample) [m]
    floor_max_m: float = 0.0  # its largest value [m]
    offset_floor_m: float = 0.0  # the floor's share of the offset's interval [m]

    @property
    def theta(self) -> np.ndarray:
        return np.array([e.estimate for e in self.parameters])

    def fitted_parameters(self) -> Parameters:
        """The base parameter set with the estimates."""
        return self.problem.parameters(self.theta)

    def to_json(self) -> dict:
        """The content of ``fit.json`` (numbers SI; ``null`` for undetermined / open)."""

        def num(v):
            return None if v is None or not math.isfinite(v) else float(v)

        names = list(self.problem.names) + (["offset"] if self.problem.fit_offset else [])
        params = {}
        for e in self.parameters:
            params[e.name] = {
                "estimate": e.estimate,
                "stderr": num(e.stderr),
                "ci95": [num(e.ci95[0]), num(e.ci95[1])],
                "profile_ci95": [num(e.profile_ci95[0]), num(e.profile_ci95[1])],
                "identified": e.identified,
                "partner": e.partner,
                "profile_slope": num(e.slope),
                "numerical_floor": num(e.floor),
                "unit": e.unit,
                "bounds": list(e.bounds),
            }
        corr = {a: {b: num(self.correlations[i, j]) for j, b in enumerate(names)} for i, a in enumerate(names)}
        return {
            "parameters": params,
            "offset_m": self.offset_m,
            "offset_mm": self.offset_m * 1e3,
            "offset_stderr_m": num(self.offset_stderr_m),
            "offset_ci95_m": [num(v) for v in self.offset_ci95_m],
            "offset_fitted": self.problem.fit_offset,
            "rms_residual_m": self.rms_residual_m,
            "residual_sd_m": self.sigma_m,
            "rss_m2": self.rss_m2,
            "profile_threshold_rss_m2": self.profile_threshold_m2,
            "numerical_floor": {
                "rms_m": self.floor_rms_m, "max_m": self.floor_max_m, "offset_m": self.offset_floor_m,
                "reference": f"engine at rtol {FLOOR_REFERENCE_RTOL:g} on a {FLOOR_REFERENCE_DT:g}-s grid",
                "rule": "floor of a parameter = sum_j |pinv(J)_ij| max(|x_fit - x_ref|, |x_default - x_ref|)_j at the estimate "
                        "(x_fit: the fit's model; x_default: the engine at its default tolerance and grid, as simulate writes); "
                        "both intervals widened by it on each side (docs/fitting.md)",
            },
            "n_data": self.problem.n_data,
            "n_fitted": self.problem.n_fitted,
            "correlations": corr,
            "n_evaluations": self.n_evaluations,
            "n_failed_evaluations": self.n_failed,
            "status": self.status,
            "message": self.message,
            "starts": self.starts,
            "notes": self.notes,
            "traces": [{"file": t.name, "samples": int(t.time_s.size), "end_s": t.end_s} for t in self.problem.traces],
            "method": (
                f"bounded least squares (scipy least_squares, trf), multistart Sobol; stderr from J (cov = s^2 (J^T J)^-1); "
                f"ci95 = estimate +- (t(0.975, n-q) stderr + numerical_floor); profile_ci95: RSS <= RSS_min (1 + F(0.95; 1, n-q)/(n-q)), "
                f"widened by numerical_floor on each side; "
                f"null = not determined / open to the bound; engine rtol {self.problem.rtol:g}, output grid {self.problem.model_dt:g} s"
            ),
            "units": {
                "estimate": "unit of the parameter (see 'unit')", "stderr": "unit of the parameter",
                "offset_m": "m", "offset_mm": "mm", "rms_residual_m": "m", "residual_sd_m": "m", "rss_m2": "m^2",
                "profile_slope": "partner's unit per this parameter's unit", "numerical_floor": "unit of the parameter",
            },
        }


# --------------------------------------------------------------------------- the fit


def _covariance(J: np.ndarray, rss: float, dof: int) -> np.ndarray:
    """s^2 (J^T J)^-1 by SVD; directions J cannot see get infinite variance."""
    U, S, Vt = np.linalg.svd(J, full_matrices=False)
    s2 = rss / dof
    tol = S.max() * 1e-9 if S.size else 0.0
    with np.errstate(divide="ignore"):
        inv = np.where(S > tol, 1.0 / np.maximum(S, tol) ** 2, np.inf)
    finite = np.isfinite(inv)
    cov = (Vt[finite].T * inv[finite]) @ Vt[finite] * s2
    if not finite.all():  # a null direction: infinite variance along it
        null = Vt[~finite]
        touched = np.any(np.abs(null) > 1e-6, axis=0)
        cov[touched, :] = np.nan
        cov[:, touched] = np.nan
        cov[touched, touched] = np.inf
    return cov


def _best_offsets(model_mm: np.ndarray, data_mm: np.ndarray) -> np.ndarray:
    """Least-squares offset per row: mean(data - model) [mm] (the offset enters linearly)."""
    return np.mean(data_mm - model_mm, axis=1)


def fit(
    problem: FitProblem,
    *,
    n_starts: int = 16,
    n_local: int = 3,
    seed: int = 0,
    profiles: bool = True,
    profile_steps: tuple = PROFILE_STEPS,
    progress: Callable[[str], None] | None = None,
) -> FitResult:
    """Fit the free parameters (and the offset) of ``problem`` to its traces.

    Parameters
    ----------
    problem : FitProblem
    n_starts : int
        Sobol starts over the bounds (rounded up to a power of two), plus the base values.
    n_local : int
        How many of the best starts are refined by ``least_squares`` (together, one batch each).
    seed : int
        Seed of the scrambled Sobol sample (reproducible).
    profiles : bool
        Compute the profile-likelihood intervals and the verdicts (else ``identified`` is
        decided from the linearised intervals only and ``profile_ci95`` is empty).
    profile_steps : tuple of float
        Inner profile grid in linearised stderr on each side of the estimate (ending at 4) [-].
    progress : callable, optional
        Called with a short text at each stage.

    Returns
    -------
    FitResult
    """
    say = progress or (lambda text: None)
    if isinstance(n_starts, bool) or not isinstance(n_starts, (int, np.integer)) or n_starts < 1:
        raise InputError(f"--starts must be a positive whole number, got {n_starts!r}")
    if isinstance(n_local, bool) or not isinstance(n_local, (int, np.integer)) or n_local < 1:
        raise InputError(f"n_local must be a positive whole number, got {n_local!r}")
    ev = _Evaluator(problem)
    data_mm = problem.data / POSITION_SCALE
    final, start_report = _search(ev, data_mm, n_starts, n_local, seed, say)
    say("Jacobian at the estimate")
    result, J, sd_z = _linearised(ev, final, data_mm, start_report)
    say("numerical floor at the estimate")
    numerical_floor(ev, result, final.z[0], J)
    if profiles:
        z_hat, off_hat, rss = final.z[0], float(final.offset_mm[0]), float(final.rss_mm2[0])
        threshold = result.profile_threshold_m2 / POSITION_SCALE**2
        for i in range(problem.n_free):
            say(f"profile of {problem.names[i]}")
            _profile(ev, result, i, z_hat, off_hat, rss, threshold, sd_z, data_mm, J, profile_steps)
            widen_profile_interval(result.parameters[i])
        best_profile = min((float(np.min(e.profile_rss_m2)) for e in result.parameters if e.profile_rss_m2.size), default=math.inf)
        if best_profile < result.rss_m2 * (1 - 1e-6):
            result.notes.append(
                f"a profile found a lower RSS ({best_profile:.6g} m^2 < {result.rss_m2:.6g} m^2): the fit may not be the best; try more --starts"
            )
    result.n_evaluations = ev.n_evaluations
    result.n_failed = ev.n_failed
    return result


def _search(ev: _Evaluator, data_mm, n_starts: int, n_local: int, seed: int, say) -> tuple[_Stacked, list[dict]]:
    """Sobol starts (+ the base values) in one batch; the best ``n_local`` refined as one
    stacked problem; the best of those polished alone.  Returns (polished fit, start report)."""
    from scipy.stats import qmc

    problem = ev.problem
    say(f"evaluating {n_starts} starts")
    sobol = qmc.Sobol(d=problem.n_free, scramble=True, seed=seed).random_base2(int(math.ceil(math.log2(max(n_starts, 2)))))
    base_z = np.clip(problem.scaled(problem.start_values()), 0.0, 1.0)
    starts = np.vstack([base_z[None, :], sobol])
    x, ok = ev.model_mm(starts)
    off = _best_offsets(np.nan_to_num(x), data_mm[None, :]) if problem.fit_offset else np.zeros(len(starts))
    rss0 = (_residual_rows(x, ok, data_mm[None, :], off) ** 2).sum(axis=1)
    order = np.argsort(rss0)[: min(n_local, len(starts))]
    say(f"refining the best {len(order)} starts")
    local = _solve_stacked(ev, np.repeat(data_mm[None, :], len(order), axis=0), starts[order], off[order], max_nfev=MAX_NFEV_LOCAL)
    best = int(np.argmin(local.rss_mm2))
    say("polishing the best fit")
    final = _solve_stacked(ev, data_mm[None, :], local.z[best : best + 1], local.offset_mm[best : best + 1], max_nfev=MAX_NFEV_POLISH)
    report = [
        {
            "start": problem.physical(starts[i]).tolist(),
            "rss_start_m2": float(rss0[i]) * POSITION_SCALE**2,
            "estimate": problem.physical(local.z[k]).tolist(),
            "rss_m2": float(local.rss_mm2[k]) * POSITION_SCALE**2,
        }
        for k, i in enumerate(order)
    ]
    return final, report


def _linearised(ev: _Evaluator, final: _Stacked, data_mm, start_report) -> tuple[FitResult, np.ndarray, np.ndarray]:
    """The result with the estimates, stderr, correlations and t intervals from the
    central-difference Jacobian at the estimate.  Returns (result, J (n, q) scaled, stderr of z)."""
    from scipy.stats import f as fisher_f
    from scipy.stats import t as student_t

    problem = ev.problem
    p, n = problem.n_free, data_mm.size
    dof = n - problem.n_fitted
    z_hat, off_hat, rss = final.z[0], float(final.offset_mm[0]), float(final.rss_mm2[0])
    if not final.ok[0]:
        status = "not converged: the engine failed at the best parameters found"
    elif final.status == 0:
        status = "not converged: the largest number of evaluations was reached"
    elif final.status < 0:
        status = f"not converged: {final.message}"
    else:
        status = "converged"
    Jx = _central_jacobians(ev, z_hat)[0]
    J = np.hstack([Jx, np.ones((n, 1))]) if problem.fit_offset else Jx
    cov = _covariance(J, rss, dof)
    with np.errstate(invalid="ignore", divide="ignore"):
        sd = np.sqrt(np.diag(cov))
        corr = cov / np.outer(sd, sd)
    corr[np.isinf(sd), :] = np.nan
    corr[:, np.isinf(sd)] = np.nan
    np.fill_diagonal(corr, 1.0)
    theta_hat = problem.physical(z_hat)
    stderr = sd[:p] * (problem.high - problem.low)
    tq = float(student_t.ppf(0.5 + LEVEL / 2, dof))
    estimates = []
    for i, free in enumerate(problem.free):
        finite = math.isfinite(stderr[i])
        ci = (theta_hat[i] - tq * stderr[i], theta_hat[i] + tq * stderr[i]) if finite else (math.nan, math.nan)
        estimates.append(
            ParameterEstimate(free.name, free.unit, (free.low, free.high), float(theta_hat[i]), float(stderr[i]), ci, (None, None),
                              "identified" if finite else "not_identified")
        )
    off_sd = float(sd[p]) if problem.fit_offset else 0.0
    result = FitResult(
        problem=problem, parameters=estimates,
        offset_m=off_hat * POSITION_SCALE,
        offset_stderr_m=off_sd * POSITION_SCALE,
        offset_ci95_m=((off_hat - tq * off_sd) * POSITION_SCALE, (off_hat + tq * off_sd) * POSITION_SCALE),
        rss_m2=rss * POSITION_SCALE**2,
        rms_residual_m=math.sqrt(rss / n) * POSITION_SCALE,
        sigma_m=math.sqrt(rss / dof) * POSITION_SCALE,
        correlations=corr,
        model_m=(data_mm + final.residual_mm[0]) * POSITION_SCALE,
        profile_threshold_m2=rss * (1.0 + float(fisher_f.ppf(LEVEL, 1, dof)) / dof) * POSITION_SCALE**2,
        n_evaluations=0, n_failed=0, converged=bool(final.ok[0]) and final.status > 0, status=status,
        message=final.message, starts=start_report,
    )
    return result, J, sd[:p]


def _profile_grid(z: float, se: float, side: int, inner: bool, steps=None) -> np.ndarray:
    """Scaled values on one side (+1/-1) of the estimate z: out to 4 stderr (inner), then to the bound."""
    room = (1.0 - z) if side > 0 else z
    if room <= _AT_BOUND:
        return np.empty(0)
    reach = 4.0 * se if math.isfinite(se) else math.inf
    if inner:
        if reach >= room:
            d = np.linspace(room / 6, room, 6)
        else:
            d = se * np.asarray(PROFILE_STEPS if steps is None else steps, dtype=float)
    else:
        if reach >= room:
            return np.empty(0)
        d = np.linspace(reach, room, 6)[1:]
    return z + side * d


def _profile(ev, result: FitResult, i: int, z_hat, off_hat, rss_min, threshold, sd_z, data_mm, J, steps=None) -> None:
    """Fill the profile, its interval and the verdict of parameter i (in place).

    The grid (scaled units) runs out from the estimate to 4 linearised stderr on each side (or
    to the bound if nearer); a side that has not crossed the threshold by then is extended to
    its bound.  All points of one round are one stacked problem.  Each point starts where the
    linearised model puts the others' optimum (``-pinv(J_others) J_i dz_i``), so a ridge is
    followed from the first iteration.
    """
    problem = ev.problem
    est = result.parameters[i]
    others_cols = [j for j in range(J.shape[1]) if j != i]
    # d(others)/dz_i (offset last); directions 1e3 times weaker than the strongest are left out
    # (they are finite-difference noise on a ridge, and would throw the starts to the bounds)
    follow = -np.linalg.lstsq(J[:, others_cols], J[:, i], rcond=1e-3)[0]

    def starts(grid):
        Z0 = np.repeat(z_hat[None, :], grid.size, axis=0)
        off0 = np.full(grid.size, off_hat)
        dz = grid - z_hat[i]
        for col, j in enumerate(others_cols):
            if j < problem.n_free:
                Z0[:, j] = np.clip(z_hat[j] + follow[col] * dz, 0.0, 1.0)
            else:
                off0 = off_hat + follow[col] * dz
        Z0[:, i] = grid
        return Z0, off0

    zs = {side: _profile_grid(z_hat[i], sd_z[i], side, True, steps) for side in (-1, 1)}
    rss = {side: np.empty(0) for side in (-1, 1)}
    Zs = {side: np.empty((0, problem.n_free)) for side in (-1, 1)}
    Os = {side: np.empty(0) for side in (-1, 1)}  # the re-optimised offset [mm]
    for _round in range(2):
        todo = {side: zs[side][rss[side].size :] for side in (-1, 1)}
        grid = np.concatenate([todo[-1], todo[1]])
        if grid.size:
            Z0, off0 = starts(grid)
            data = np.repeat(data_mm[None, :], grid.size, axis=0)
            sol = _solve_stacked(ev, data, Z0, off0, fixed=i, max_nfev=MAX_NFEV_PROFILE, tol=PROFILE_TOL, xtol=PROFILE_XTOL)
            split = todo[-1].size
            for side, sl in ((-1, slice(0, split)), (1, slice(split, None))):
                rss[side] = np.concatenate([rss[side], sol.rss_mm2[sl]])
                Zs[side] = np.vstack([Zs[side], sol.z[sl]])
                Os[side] = np.concatenate([Os[side], sol.offset_mm[sl]])
        extended = False
        for side in (-1, 1):
            if zs[side].size and rss[side].max() <= threshold:
                more = _profile_grid(z_hat[i], sd_z[i], side, False)
                if more.size:
                    zs[side] = np.concatenate([zs[side], more])
                    extended = True
        if not extended:
            break

    # a crossing bracketed by two points of the outer grid (farther apart than one stderr, or the
    # stderr infinite) is located by PROFILE_REFINE more points between them, one stacked round
    todo = {side: np.empty(0) for side in (-1, 1)}
    for side in (-1, 1):
        z_line = np.concatenate([[z_hat[i]], zs[side]])
        r_line = np.concatenate([[rss_min], rss[side]])
        above = np.flatnonzero(r_line > threshold)
        if above.size:
            a, b = z_line[above[0] - 1], z_line[above[0]]
            if not abs(b - a) <= sd_z[i]:
                todo[side] = a + (b - a) * np.arange(1, PROFILE_REFINE + 1) / (PROFILE_REFINE + 1)
    grid = np.concatenate([todo[-1], todo[1]])
    if grid.size:
        Z0, off0 = starts(grid)
        sol = _solve_stacked(ev, np.repeat(data_mm[None, :], grid.size, axis=0), Z0, off0, fixed=i, max_nfev=MAX_NFEV_PROFILE,
                             tol=PROFILE_TOL, xtol=PROFILE_XTOL)
        split = todo[-1].size
        for side, sl in ((-1, slice(0, split)), (1, slice(split, None))):
            zz = np.concatenate([zs[side], todo[side]])
            order = np.argsort(np.abs(zz - z_hat[i]), kind="stable")
            zs[side] = zz[order]
            rss[side] = np.concatenate([rss[side], sol.rss_mm2[sl]])[order]
            Zs[side] = np.vstack([Zs[side], sol.z[sl]])[order]
            Os[side] = np.concatenate([Os[side], sol.offset_mm[sl]])[order]

    # the interval: first crossing of the threshold walking out from the estimate
    ends: dict[int, float | None] = {}
    bound_partners: list[int] = []  # partners that sit on a bound where the profile crosses
    probes: list[np.ndarray] = []  # farthest points below the threshold on open / bound-closed sides
    for side in (-1, 1):
        z_line = np.concatenate([[z_hat[i]], zs[side]])
        r_line = np.concatenate([[rss_min], rss[side]])
        Z_line = np.vstack([z_hat[None, :], Zs[side]])
        O_line = np.concatenate([[off_hat], Os[side]])
        above = np.flatnonzero(r_line > threshold)
        if above.size:
            k = above[0]
            frac = (threshold - r_line[k - 1]) / (r_line[k] - r_line[k - 1])
            z_end = z_line[k - 1] + frac * (z_line[k] - z_line[k - 1])
            ends[side] = float(problem.low[i] + z_end * (problem.high[i] - problem.low[i]))
            # a partner that reached its bound there, and that J says trades off with i
            hits = [
                j for j in range(problem.n_free)
                if j != i and ((Z_line[k, j] <= _AT_BOUND < z_hat[j]) or (Z_line[k, j] >= 1 - _AT_BOUND > z_hat[j]))
                and not abs(result.correlations[i, j]) <= COMBINATION_CORRELATION
            ]
            if hits:
                bound_partners.extend(hits)
                probes.append((Z_line[k - 1], O_line[k - 1]))
        else:
            ends[side] = None
            probes.append((Z_line[-1], O_line[-1]))
    est.profile_ci95 = (ends[-1], ends[1])

    # the profile as a curve, ascending, with the estimate
    Z_all = np.vstack([Zs[-1][::-1], z_hat[None, :], Zs[1]])
    r_all = np.concatenate([rss[-1][::-1], [rss_min], rss[1]])
    O_all = np.concatenate([Os[-1][::-1], [off_hat], Os[1]])
    order = np.argsort(Z_all[:, i], kind="stable")
    Z_all, r_all, O_all = Z_all[order], r_all[order], O_all[order]
    est.profile_others = problem.physical(Z_all)
    est.profile_offset_m = O_all * POSITION_SCALE
    est.profile_values = est.profile_others[:, i].copy()
    est.profile_rss_m2 = r_all * POSITION_SCALE**2

    if ends[-1] is not None and ends[1] is not None and not bound_partners:
        est.identified, est.partner = "identified", None
        return
    _verdict(ev, est, i, z_hat, off_hat, probes, Z_all, r_all, threshold, data_mm)


def _verdict(ev, est: ParameterEstimate, i: int, z_hat, off_hat, probes, Z_all, r_all, threshold, data_mm) -> None:
    """``in_combination`` or ``not_identified`` for a profile that is open or closed by a bound.

    Move parameter i alone to the farthest probed point (the others and the offset at the
    estimate); if the fit stays within the threshold the data do not see i.  Otherwise the
    partner is the one (another free parameter, or the offset) whose move to its profile value
    there restores the fit best.
    """
    problem = ev.problem
    probe = max(probes, key=lambda pt: abs(pt[0][i] - z_hat[i])) if probes else None
    if probe is None or abs(probe[0][i] - z_hat[i]) <= 0.0:
        est.identified, est.partner = "not_identified", None  # estimate on the bound, nothing probed
        return
    probe_z, probe_off = probe
    others = [j for j in range(problem.n_free) if j != i]
    alone = z_hat.copy()
    alone[i] = probe_z[i]
    rows = [alone] + [np.where(np.arange(problem.n_free) == j, probe_z, alone) for j in others]
    x, ok = ev.model_mm(np.array(rows))
    offsets = np.full(len(rows), off_hat)
    names = [problem.names[j] for j in others]
    if problem.fit_offset:  # the offset as a partner: i alone, the offset at its profile value
        x, ok = np.vstack([x, x[:1]]), np.append(ok, ok[0])
        offsets = np.append(offsets, probe_off)
        names.append("offset")
    rr = (_residual_rows(x, ok, data_mm[None, :], offsets) ** 2).sum(axis=1)
    if rr[0] <= threshold or not names:
        est.identified, est.partner = "not_identified", None
        return
    k = int(np.argmin(rr[1:]))  # the partner whose move alone restores the fit best
    est.identified, est.partner = "in_combination", names[k]
    if names[k] == "offset":
        partner_values, free_j = est.profile_offset_m, np.ones(r_all.size, dtype=bool)
    else:
        j = others[k]
        partner_values = est.profile_others[:, j]
        free_j = (Z_all[:, j] > _AT_BOUND) & (Z_all[:, j] < 1 - _AT_BOUND)
    below = (r_all <= threshold) & free_j  # where the partner could follow
    if below.sum() >= 2 and np.ptp(est.profile_values[below]) > 0:
        est.slope = float(np.polyfit(est.profile_values[below], partner_values[below], 1)[0])


# --------------------------------------------------------------------------- the numerical floor


def numerical_floor(ev: _Evaluator, result: FitResult, z_hat: np.ndarray, J: np.ndarray) -> np.ndarray:
    """Widen the linearised intervals of ``result`` by the forward model's own error (in place).

    The residual model is ``x_data = x_model + c + b + e``: besides the noise e, a systematic
    error b that no parameter explains, of the size of the engine's numerical error.  It is
    measured at the estimate against a reference run (rtol :data:`FLOOR_REFERENCE_RTOL` on a
    :data:`FLOOR_REFERENCE_DT` grid, interpolated to the data times): ``b_fit`` is the error of
    the model as the fit evaluates it (its tolerance and grid), ``b_default`` the error of the
    engine at its default tolerance and output grid (how ``simulate`` writes data, so what
    noise-free data made by this package carry).  The floor at sample j is
    ``delta_j = max(|b_fit_j|, |b_default_j|)``; the floor of an unknown is the largest shift of
    the least-squares solution that any error pattern within it can cause,
    ``sum_j |pinv(J)_ij| delta_j`` (the error's pattern changes with the parameters: the adaptive
    steps do), and each interval is widened by it on both sides.  With noisy data it is
    negligible (a few % of the stderr at 0.1 mm of noise).

    Returns the floor of every fitted quantity in scaled units (offset last, in mm).
    """
    from .solve import SaveAt, Tolerances

    problem = ev.problem
    theta = problem.physical(z_hat)[None, :]
    runs = [model_positions(problem, theta)]
    runs.append(model_positions(problem, theta, rtol=FLOOR_REFERENCE_RTOL, dt=FLOOR_REFERENCE_DT))
    runs.append(model_positions(problem, theta, rtol=Tolerances().rtol, dt=SaveAt().dt))
    ev.n_evaluations += 3
    if not all(ok.all() for _, ok in runs):
        result.notes.append("the numerical floor could not be measured: a reference run failed at the estimate; intervals exclude it")
        return np.zeros(J.shape[1])
    (x_fit, _), (x_ref, _), (x_def, _) = runs
    errors = np.vstack([x_fit[0] - x_ref[0], x_def[0] - x_ref[0]]) / POSITION_SCALE  # (2, n) [mm]
    delta_mm = np.abs(errors).max(axis=0)  # the floor at each sample [mm]
    floor_z = np.abs(np.linalg.pinv(J, rcond=1e-9)) @ delta_mm  # the largest shift of any error within it
    floor_m = delta_mm * POSITION_SCALE
    result.floor_rms_m = float(np.sqrt(np.mean(floor_m**2)))
    result.floor_max_m = float(floor_m.max())
    width = problem.high - problem.low
    for i, est in enumerate(result.parameters):
        est.floor = float(floor_z[i] * width[i])
        est.ci95 = (est.ci95[0] - est.floor, est.ci95[1] + est.floor)
    if problem.fit_offset:
        result.offset_floor_m = float(floor_z[-1]) * POSITION_SCALE
        lo, hi = result.offset_ci95_m
        result.offset_ci95_m = (lo - result.offset_floor_m, hi + result.offset_floor_m)
    return floor_z


def widen_profile_interval(est: ParameterEstimate) -> None:
    """The profile interval widened by the numerical floor on each closed side, and never
    narrower there than the linearised interval (which includes the floor), within the bounds.

    Where the solver's jitter makes the profile's RSS rise faster than the curvature of the
    model allows (noise-free data: every profile point sits ~10^3 s^2 up), the crossing says
    nothing and the linearised interval stands; with noisy data the two agree (docs/fitting.md).
    """
    lo, hi = est.profile_ci95
    if lo is not None:
        lo = lo - est.floor
        if math.isfinite(est.ci95[0]):
            lo = min(lo, est.ci95[0])
        lo = max(lo, est.bounds[0])
    if hi is not None:
        hi = hi + est.floor
        if math.isfinite(est.ci95[1]):
            hi = max(hi, est.ci95[1])
        hi = min(hi, est.bounds[1])
    est.profile_ci95 = (lo, hi)


# --------------------------------------------------------------------------- replicates (coverage)


def fit_replicates(problem: FitProblem, data_m: np.ndarray, theta_start) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Fit many data sets of the same design at once (no multistart, no profiles).

    Every data set (a row of ``data_m``, concatenated like :attr:`FitProblem.data`) is fitted
    from ``theta_start`` as one problem of a stacked ``least_squares`` (one batch per
    evaluation).  For coverage studies.

    Returns
    -------
    (estimates (K, n_free) [SI], stderr (K, n_free) [SI], ci half-width factor t(0.975, n - q))
    """
    from scipy.stats import t as student_t

    data_mm = np.atleast_2d(data_m) / POSITION_SCALE
    K, n = data_mm.shape
    ev = _Evaluator(problem)
    z0 = np.repeat(np.clip(problem.scaled(theta_start), 0, 1)[None, :], K, axis=0)
    x0, _ = ev.model_mm(z0[:1])
    off0 = _best_offsets(np.repeat(x0, K, axis=0), data_mm) if problem.fit_offset else np.zeros(K)
    sol = _solve_stacked(ev, data_mm, z0, off0, max_nfev=MAX_NFEV_LOCAL)
    dof = n - problem.n_fitted
    width = problem.high - problem.low
    theta = problem.physical(sol.z)
    se = np.empty_like(theta)
    jacobians = _central_jacobians(ev, sol.z)
    for k in range(K):
        Jx = jacobians[k]
        J = np.hstack([Jx, np.ones((n, 1))]) if problem.fit_offset else Jx
        se[k] = np.sqrt(np.diag(_covariance(J, float(sol.rss_mm2[k]), dof)))[: problem.n_free] * width
    return theta, se, np.full(K, float(student_t.ppf(0.5 + LEVEL / 2, dof)))
