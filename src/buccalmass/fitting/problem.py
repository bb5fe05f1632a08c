"""What a fit fits: measured traces, free parameters with bounds, the problem, and the model's
positions and residuals at the data times (one batch of the engine per set of parameter sets).

The model of the data and the scaling are in :mod:`buccalmass.fitting` (docs/fitting.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..params import SPECS, Parameters, _unknown
from ..stimulus import Stimulus

__all__ = [
    "Trace",
    "FreeParameter",
    "FreeSpace",
    "FitProblem",
    "read_trace",
    "make_trace",
    "parse_free",
    "free_parameter",
    "model_positions",
    "FIT_RTOL",
    "MODEL_DT",
    "MIN_TRACE_POINTS",
    "POSITION_SCALE",
]

#: Relative tolerance of the engine while fitting [-] (module docstring: finite differences).
FIT_RTOL = 1e-8
#: Spacing of the engine's output grid from which x is interpolated at the data times [s].
MODEL_DT = 5e-3
#: Fewest samples a trace may have [-].
MIN_TRACE_POINTS = 3
#: Residuals and the offset are worked in millimetres (conditioning) [m].
POSITION_SCALE = 1e-3
#: Residual [mm] given to every sample of a run the engine could not finish (a cliff the
#: trust region steps back from; the run is counted in ``n_failed``).
FAILED_RESIDUAL_MM = 100.0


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

    Parameters
    ----------
    time_s : array_like of float
        Sample times, strictly increasing, >= 0 [s].
    x_m : array_like of float
        Measured positions [m].
    name : str
        Where the trace came from, for messages.

    Returns
    -------
    Trace
        The trace (read-only arrays).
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

    Parameters
    ----------
    path : str or Path
        The CSV file.

    Returns
    -------
    Trace
        The trace, positions in metres [m].
    """
    import pandas as pd

    from ..io import read_csv_text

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

    Parameters
    ----------
    name : str
        The parameter's name (``buccalmass params``).
    low, high : float or None
        Its bounds [the parameter's SI unit]; ``None``: the end of its allowed range.
    where : str
        Prefix of the messages (the option that gave it).

    Returns
    -------
    FreeParameter
        The parameter with its bounds.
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

    Parameters
    ----------
    text : str
        ``NAME`` or ``NAME=LOW:HIGH`` [the parameter's SI unit].

    Returns
    -------
    FreeParameter
        The parameter with its bounds.

    Examples
    --------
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
        """Number of free quantities [-]."""
        return len(self.free)

    @property
    def n_fitted(self) -> int:
        """Free parameters plus the offset, if fitted [-]."""
        return self.n_free + int(self.fit_offset)

    @property
    def n_data(self) -> int:
        """Samples of all traces together [-]."""
        return int(sum(t.time_s.size for t in self.traces))

    @property
    def low(self) -> np.ndarray:
        """Lower bounds of the free quantities [their SI units]."""
        return np.array([f.low for f in self.free])

    @property
    def high(self) -> np.ndarray:
        """Upper bounds of the free quantities [their SI units]."""
        return np.array([f.high for f in self.free])

    @property
    def data(self) -> np.ndarray:
        """Every trace's positions, concatenated [m]."""
        return np.concatenate([t.x_m for t in self.traces])

    def physical(self, z) -> np.ndarray:
        """Scaled values z in [0, 1] → parameter values (SI).

        Parameters
        ----------
        z : array_like
            Scaled values in [0, 1] [-], the last axis over the free quantities.

        Returns
        -------
        numpy.ndarray
            The quantities' values [their SI units].
        """
        return self.low + np.asarray(z, dtype=float) * (self.high - self.low)

    def scaled(self, theta) -> np.ndarray:
        """Parameter values (SI) → scaled values.

        Parameters
        ----------
        theta : array_like
            Values of the free quantities [their SI units].

        Returns
        -------
        numpy.ndarray
            Their scaled values [-] (0 at the lower bound, 1 at the upper).
        """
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
        """The full parameter set with the free ones at ``theta`` (SI).

        Parameters
        ----------
        theta : array_like
            Values of the free parameters [their SI units].

        Returns
        -------
        Parameters
            The base set with those values.
        """
        return self.base.replace(**{n: float(v) for n, v in zip(self.names, theta)})

    def start_values(self) -> np.ndarray:
        """The first start of the search: the base values of the free parameters (SI).

        Returns
        -------
        numpy.ndarray
            The base values of the free parameters [their SI units].
        """
        return np.array([self.base[nm] for nm in self.names])

    def members(self, theta) -> tuple[tuple, Parameters]:
        """What the engine runs for one value of the unknowns: (a stimulus per trace, parameters).

        Every problem solved by this module's machinery has this method (``buccalmass.inference``
        builds the stimuli from the unknowns instead).

        Parameters
        ----------
        theta : array_like
            Values of the free parameters [their SI units].

        Returns
        -------
        tuple
            (the stimulus of each trace, the parameter set).
        """
        return self.stimuli, self.parameters(theta)


# --------------------------------------------------------------------------- the model


def _engine_positions(stimuli: list[Stimulus], params: list[Parameters], duration: float, dt: float, rtol: float):
    """The ONE call to the solver: positions x over a common grid for paired members
    (the quasi-static form, compiled Dormand-Prince, all members in parallel).

    Returns (time [s], x [m] members x time, ok [bool] per member).
    """
    from ..solve import SaveAt, Tolerances, simulate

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
