"""The one entry point: :func:`simulate` a stimulus (or many) with parameters (or many).

::

    from buccalmass.solve import simulate, Tolerances, SaveAt
    run = simulate(stimulus)                                   # full form, SciPy Radau
    runs = simulate(stimuli, params, form="quasi-static", save=SaveAt(summary_only=True))

The pipeline, each step in one place:

1. validate the input and work out the members (one stimulus or parameter set
   is broadcast against a sequence of the other; dimension ``member``);
2. cut each stimulus into segments at its breakpoints (the inputs u of eq 6a
   jump there; every solver restarts there) and compute the output grid once:
   uniform at ``SaveAt.dt`` from 0, ending exactly at the duration;
3. hand the :class:`~buccalmass.solvers.Problem` to the solver
   (:mod:`buccalmass.solvers`), which returns the raw solution;
4. derive the time courses and the summary (:mod:`buccalmass.summary`), run the
   self-checks (:mod:`buccalmass.checks`) on every member, and build the Dataset
   from the one output schema (:mod:`buccalmass.schema`).

Examples
--------
>>> from buccalmass.stimulus import parse_pulses
>>> run = simulate(parse_pulses("i2=20@0-8"), form="quasi-static")
>>> 0.36 < float(run.peak_protraction_bml) < 0.50
True
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, replace
from typing import Callable, Literal, Sequence, TYPE_CHECKING

import numpy as np
from numba import njit

from . import checks
from .dynamics import S_A_I1I3, S_A_I2, S_FM, S_X, SAMPLE_COLUMNS, initial_states, sample_outputs_into
from .errors import InputError, SolverError
from .params import PARAMETER_NAMES, Parameters, record_array
from .schema import build_arrays, build_dataset
from .solvers import DormandPrince, Problem, RawSolution, Tolerances, default_solver
from .stimulus import Stimulus
from .summary import active_summary, i1i3_protracts, protraction_summary
from .threads import run_ranges
from .timegrid import MAX_OUTPUT_SAMPLES, output_grid, run_duration

if TYPE_CHECKING:  # annotations only: xarray is imported where a Dataset is built (schema.build_dataset)
    import xarray as xr

__all__ = ["simulate", "Tolerances", "SaveAt", "output_grid", "MAX_OUTPUT_SAMPLES", "state_courses", "sample_summary", "final_state_summary"]

Form = Literal["full", "quasi-static"]


@dataclass(frozen=True)
class SaveAt:
    """What to return: time courses every ``dt`` [s], or only the summary per member.

    ``courses``: the names of the time courses to build (of :data:`buccalmass.schema.TIME_COURSES`),
    default all; outputs a caller does not ask for are not built (a fit reads only ``x_m``).  With
    a subset, the summary comes from the solver's own quadratures where it integrates them (the
    compiled solver; the same quantities on its steps instead of the samples, within the
    integration tolerance), and the derived outputs are computed only if a requested course or a
    solver without quadratures needs them.  A closed-loop controller (no quadratures) builds every
    course and refuses a subset.
    """

    dt: float = 1e-3
    summary_only: bool = False
    courses: tuple[str, ...] | None = None

    def __post_init__(self) -> None:
        dt = self.dt
        if isinstance(dt, bool) or not (isinstance(dt, (int, float, np.floating)) and math.isfinite(dt) and dt > 0):
            raise InputError(f"dt (output sample spacing) must be a positive number of seconds, got {dt!r}")
        if self.courses is not None:
            from .schema import TIME_COURSES

            known = [v.name for v in TIME_COURSES]
            if isinstance(self.courses, str) or not all(isinstance(c, str) for c in self.courses):
                raise InputError(f"courses must be a sequence of time-course names, got {self.courses!r}")
            unknown = [c for c in self.courses if c not in known]
            if unknown:
                raise InputError(f"courses: {', '.join(map(repr, unknown))} not time courses of the schema (have {', '.join(known)})")
            object.__setattr__(self, "courses", tuple(self.courses))


def simulate(
    stimulus: Stimulus | Sequence[Stimulus],
    params: Parameters | Sequence[Parameters] | None = None,
    *,
    form: Form = "full",
    solver=None,
    tolerances: Tolerances | None = None,
    save: SaveAt = SaveAt(),
    duration: float | None = None,
    on_failure: Literal["raise", "status"] = "raise",
    progress: Callable[[int, int], None] | None = None,
    output: Literal["dataset", "arrays"] = "dataset",
) -> xr.Dataset | dict[str, np.ndarray]:
    """Simulate the buccal mass driven by ``stimulus``.

    Parameters
    ----------
    stimulus : Stimulus or sequence of Stimulus
        I2 and I1/I3 stimulation frequencies over time [Hz].
    params : Parameters or sequence of Parameters, optional
        Model parameters; default :meth:`Parameters.default`.  Two sequences must
        have the same length; a single one is used for every member.
    form : {"full", "quasi-static"}
        The inertial equation of motion (eq 4; default solver :class:`~buccalmass.solvers.Radau`)
        or its massless reduction (default :class:`~buccalmass.solvers.DormandPrince`, compiled).
    solver : solver object, optional
        :class:`~buccalmass.solvers.Radau`, :class:`~buccalmass.solvers.DOP853` or
        :class:`~buccalmass.solvers.DormandPrince`.
    tolerances : Tolerances, optional
        Default: the solver's (Radau, DOP853: rtol 1e-7; DormandPrince: 1e-6).
    save : SaveAt
        Output spacing ``dt`` [s] (uniform; breakpoints are handled inside the
        integration) or ``summary_only``.
    duration : float, optional
        Length of the run [s]; default the latest end of the stimuli.
    on_failure : {"raise", "status"}
        ``"raise"``: a failed member raises :class:`SolverError` naming it;
        ``"status"``: failed members get their ``status``/``message`` and NaN results.
    progress : callable, optional
        ``progress(done, total)``, called as the work advances.
    output : {"dataset", "arrays"}
        ``"arrays"``: the same variables as plain NumPy arrays, ``{name: array}``, member
        first even for one member (time courses members x times, with ``"time"`` [s]), in
        the units of :mod:`buccalmass.schema`; for code that must not import xarray (a
        sweep's worker processes, docs/sweeps.md).  Open-loop inputs only.

    Returns
    -------
    xarray.Dataset or dict
        The variables of :mod:`buccalmass.schema`; dimension ``member`` if
        ``stimulus`` or ``params`` is a sequence, ``time`` unless summary-only.  With
        ``output="arrays"``: those variables as ``{name: array}`` (not the Dataset's
        attributes, nor its ``param_*`` variables: the caller has the parameters).
    """
    if output not in ("dataset", "arrays"):
        raise InputError(f"output must be 'dataset' or 'arrays', got {output!r}")
    run_itself = _online_runner(stimulus)
    if run_itself is not None:
        # an input whose schedule is decided online (a closed-loop controller, buccalmass.control)
        # runs with the same arguments through the runner its layer registered: this module never
        # imports the layers above it
        if not isinstance(save, SaveAt):
            raise InputError(f"save must be a SaveAt, got {type(save).__name__}")
        if on_failure not in ("raise", "status"):
            raise InputError(f"on_failure must be 'raise' or 'status', got {on_failure!r}")
        return run_itself(stimulus, params, form=form, solver=solver, tolerances=tolerances, save=save, duration=duration,
                          on_failure=on_failure, progress=progress, output=output)
    stimuli, many_s = _as_list(stimulus, Stimulus, "stimulus")
    param_list, many_p = _as_list(_default_parameters() if params is None else params, Parameters, "params")
    if form not in ("full", "quasi-static"):
        raise InputError(f"form must be 'full' or 'quasi-static', got {form!r}")
    if on_failure not in ("raise", "status"):
        raise InputError(f"on_failure must be 'raise' or 'status', got {on_failure!r}")
    if not isinstance(save, SaveAt):
        raise InputError(f"save must be a SaveAt, got {type(save).__name__}")
    solver = default_solver(form) if solver is None else solver
    if form not in getattr(solver, "forms", ()):
        raise InputError(f"solver {getattr(solver, 'name', solver)!r} does not integrate the {form} form")
    problem = _problem(stimuli, param_list, form, solver, tolerances, save, duration, progress)
    raw = solver.solve(problem)
    time, courses, summary = _assemble(raw, problem, solver, stimuli, save.courses)
    failed = (summary["status"] != "ok").nonzero()[0]
    if failed.size and on_failure == "raise":
        k = int(failed[0])
        message = summary["message"][k]
        if problem.n == 1 and not (many_s or many_p):
            raise SolverError(f"{form} form: {message}")
        raise SolverError(f"member {k} of {problem.n} failed: {message} ({failed.size} failed in all; on_failure='status' keeps the others)")
    if output == "arrays":
        arrays = build_arrays(courses, summary)
        return arrays if time is None else {"time": time, **arrays}
    return build_dataset(time, courses, summary, single=not (many_s or many_p),
                         member_variables=_varying_parameters(problem, param_list), attrs=_attrs(problem, solver, param_list))


@functools.lru_cache(maxsize=1)
def _default_parameters() -> Parameters:
    """:meth:`Parameters.default`, built (and validated) once: it is immutable."""
    return Parameters.default()


#: Input kinds whose stimulus is decided while the run goes on (a closed-loop controller), each
#: with the function that runs it: ``runner(input, params, form=, solver=, tolerances=, save=,
#: duration=, on_failure=, progress=, output=)``.  Filled by the layers above (buccalmass.control
#: registers its Controller and ClosedLoop when it is imported) through :func:`register_online_input`.
_ONLINE_INPUTS: dict[type, Callable] = {}


def register_online_input(kind: type, runner: Callable) -> None:
    """Let :func:`simulate` run inputs of type ``kind`` (decided online) with ``runner``.

    Parameters
    ----------
    kind : type
        The input's class (e.g. :class:`buccalmass.control.spec.Controller`).
    runner : callable
        ``runner(input, params, *, form, solver, tolerances, save, duration, on_failure, progress,
        output)``, returning what :func:`simulate` returns.
    """
    _ONLINE_INPUTS[kind] = runner


def _online_runner(stimulus) -> Callable | None:
    for kind, runner in _ONLINE_INPUTS.items():
        if isinstance(stimulus, kind):
            return runner
    return None


def _as_list(obj, kind, name):
    if isinstance(obj, kind):
        return [obj], False
    try:
        items = list(obj)
    except TypeError:
        raise InputError(f"{name} must be a {kind.__name__} or a sequence of them, got {type(obj).__name__}") from None
    if not items:
        raise InputError(f"{name}: empty sequence")
    for i, item in enumerate(items):
        if not isinstance(item, kind):
            raise InputError(f"{name}[{i}] is a {type(item).__name__}, expected {kind.__name__}")
    return items, True


def _problem(stimuli, param_list, form, solver, tolerances, save, duration, progress) -> Problem:
    n_s, n_p = len(stimuli), len(param_list)
    if n_s != n_p and n_s != 1 and n_p != 1:
        raise InputError(f"{n_s} stimuli and {n_p} parameter sets: give equal numbers, or one of either")
    n = max(n_s, n_p)
    if tolerances is None:
        tolerances = solver.default_tolerances
    elif not isinstance(tolerances, Tolerances):
        raise InputError(f"tolerances must be a Tolerances, got {type(tolerances).__name__}")
    duration = run_duration(stimuli, duration, save.dt)
    # one parameter set: its own one-record array (Parameters.row, read only by the solvers) where it
    # has one (the sweeps' members are built without it, sweeps.members.build_parameters)
    row = getattr(param_list[0], "row", None) if n_p == 1 else None
    P = row.view(np.recarray) if row is not None else record_array(param_list)
    y0 = initial_states(P)
    if n_p == 1 and n > 1:
        P = np.repeat(P, n).view(np.recarray)
        y0 = np.repeat(y0, n, axis=0)
    edges, f_i2, f_i1i3, n_seg = _segments(stimuli, duration, n)
    return Problem(form, P, np.ascontiguousarray(y0), edges, f_i2, f_i1i3, n_seg, _output_grid(float(duration), float(save.dt)),
                   float(save.dt), tolerances, bool(save.summary_only), progress)


@functools.lru_cache(maxsize=16)
def _output_grid(duration: float, dt: float) -> np.ndarray:
    """:func:`output_grid`, kept per (duration [s], dt [s]): the solvers only read it, and a
    caller's copy is made where the grid is returned (:func:`_assemble`)."""
    return output_grid(duration, dt)


def _segments(stimuli, duration: float, n: int):
    """Segment boundaries [s] (padded with the duration) and frequencies [Hz] per member.

    Member i's boundaries are 0, its breakpoints strictly inside (0, ``duration``), then
    ``duration``; segment j's frequencies are those in force from its first boundary on
    (:meth:`Stimulus.frequencies_at`).  Many stimuli are handled as one padded array (their
    breakpoints sorted and distinct, which :class:`Stimulus` checks): no per-member NumPy calls.
    """
    if len(stimuli) == 1:  # one stimulus: its own arrays, no padding
        s = stimuli[0]
        t = s.time_s
        # as below, for one row; its breakpoints are sorted: the counts are two binary searches
        start = int(t.searchsorted(0.0, side="right"))
        count = int(t.searchsorted(duration, side="left")) - start
        e = np.empty(count + 2)
        e[0], e[1:-1], e[-1] = 0.0, t[start:start + count], duration
        freqs = []
        for level in (s.i2_hz, s.i1i3_hz):
            f = np.empty(count + 1)
            f[0], f[1:] = level[start - 1] if start else 0.0, level[start:start + count]
            freqs.append(f[None, :])
        one = (e[None, :], *freqs, np.array([count + 1], dtype=np.int64))
        return tuple(np.repeat(v, n, 0) for v in one) if n > 1 else one
    t, l_i2, l_i1i3 = _stacked(stimuli)  # members x breakpoints, padded with +inf (time) and 0 (levels)
    rows = np.arange(t.shape[0])[:, None]
    start = np.count_nonzero(t <= 0.0, axis=1)  # breakpoints at or before 0: the one in force at 0 is start - 1
    count = np.count_nonzero((t > 0.0) & (t < duration), axis=1)  # contiguous from ``start`` (sorted)
    slots = np.arange(int(count.max()))[None, :]
    inside = slots < count[:, None]
    at = np.minimum(start[:, None] + slots, t.shape[1] - 1)
    edges = np.full((t.shape[0], slots.size + 2), duration)
    edges[:, 0] = 0.0
    edges[:, 1:-1] = np.where(inside, t[rows, at], duration)
    freqs = []
    for level in (l_i2, l_i1i3):
        f = np.zeros((t.shape[0], slots.size + 1))
        f[:, 0] = np.where(start > 0, level[rows[:, 0], np.maximum(start - 1, 0)], 0.0)
        f[:, 1:] = np.where(inside, level[rows, at], 0.0)
        freqs.append(f)
    return edges, freqs[0], freqs[1], (count + 1).astype(np.int64)


def _stacked(stimuli) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The stimuli's breakpoint times [s], I2 and I1/I3 levels [Hz] as members x breakpoints
    arrays; shorter stimuli padded with +inf times and 0-Hz levels."""
    sizes = np.fromiter((s.time_s.size for s in stimuli), dtype=np.int64, count=len(stimuli))
    k = int(sizes.max())
    out = (np.full((sizes.size, k), np.inf), np.zeros((sizes.size, k)), np.zeros((sizes.size, k)))
    for size in np.unique(sizes):  # one np.stack per breakpoint count (a template's members share one)
        which = np.flatnonzero(sizes == size)
        group = [stimuli[i] for i in which]
        for array, name in zip(out, ("time_s", "i2_hz", "i1i3_hz")):
            array[which, :size] = np.stack([getattr(s, name) for s in group])
    return out


@njit(cache=True, nogil=True)
def _derived_jobs(lo, hi, states, P, full, n_chunks, out):
    """:func:`sample_outputs` of jobs ``lo <= job < hi`` into ``out`` (members x times x
    columns): job = member x ``n_chunks`` + chunk of time (:func:`_derived`)."""
    n_t = states.shape[1]
    chunk = (n_t + n_chunks - 1) // n_chunks
    for job in range(lo, hi):
        b = job // n_chunks
        t_lo = (job % n_chunks) * chunk
        t_hi = min(n_t, t_lo + chunk)
        if t_lo < t_hi:
            sample_outputs_into(states[b, t_lo:t_hi], full, P[b], out[b, t_lo:t_hi])  # in place: no shape check to compile


def _derived(states, P, full: bool, n_chunks: int) -> np.ndarray:
    """:func:`sample_outputs` of each member's states (members x times x N_STATE) ->
    members x times x ``len(SAMPLE_COLUMNS)``, chunked in time, the chunks in parallel threads
    (:func:`buccalmass.threads.run_ranges`)."""
    out = np.empty((states.shape[0], states.shape[1], len(SAMPLE_COLUMNS)))
    run_ranges(_derived_jobs, states.shape[0] * n_chunks, states, P, bool(full), int(n_chunks), out)
    return out


def _time_courses(raw: RawSolution, problem: Problem, stimuli, derive: bool = True) -> dict:
    """Time courses of the schema (members x times) from the raw states; without the derived
    outputs (:data:`~buccalmass.dynamics.SAMPLE_COLUMNS`) unless ``derive``."""
    states, P, t = raw.states, problem.P, problem.time
    derived = {}
    if derive:
        n_chunks = max(1, min(64, t.size // 512)) if problem.n < 4 else 1
        table = _derived(states, P, problem.form == "full", n_chunks)
        derived = {name: table[:, :, i] for i, name in enumerate(SAMPLE_COLUMNS)}
    freqs = [s.frequencies_at(t) for s in stimuli]
    shape = states.shape[:2]
    return state_courses(states, derived, P, np.broadcast_to(np.stack([f[0] for f in freqs]), shape),
                         np.broadcast_to(np.stack([f[1] for f in freqs]), shape))


def state_courses(states: np.ndarray, derived: dict, P, i2_hz: np.ndarray, i1i3_hz: np.ndarray) -> dict:
    """The schema's time courses of sampled states: the one place that names the state's columns.

    For the open and the closed loop.

    Parameters
    ----------
    states : numpy.ndarray
        Sampled states (members x times x at least N_STATE) [SI].
    derived : dict
        Derived outputs by name (:data:`~buccalmass.dynamics.SAMPLE_COLUMNS`), members x times.
    P : numpy.recarray
        The members' parameter records.
    i2_hz, i1i3_hz : numpy.ndarray
        Stimulation frequencies in force at the samples (members x times) [Hz].

    Returns
    -------
    dict
        Time course name -> array (members x times), in the units of :mod:`buccalmass.schema`.
    """
    x = states[:, :, S_X]
    courses = dict(derived)
    courses["x_m"] = x
    courses["x_bml"] = (x - P["rest_position"][:, None]) / P["buccal_mass_length"][:, None]
    courses["maxwell_force_n"] = states[:, :, S_FM]
    courses["a_i2"] = states[:, :, S_A_I2]
    courses["a_i1i3"] = states[:, :, S_A_I1I3]
    courses["i2_hz"] = i2_hz
    courses["i1i3_hz"] = i1i3_hz
    return courses


#: Summary variables that are NaN for a failed member.
FAILED_NAN = ("peak_protraction_bml", "peak_time_s", "i1i3_protraction_impulse_ns", "i1i3_active_impulse_ns", "i1i3_active_time_s",
              "final_x_bml", "final_act_i2", "final_act_i1i3", "final_maxwell_force_n")


def _summary(raw: RawSolution, problem: Problem, courses) -> dict:
    """Summary variables per member: from the samples where there are samples, else the solver's quadratures."""
    out = sample_summary(problem.time if courses is not None else None, courses, problem.P, problem.n, raw.quadratures)
    out.update(_final_state(raw, problem))
    out["steps"], out["rhs_evaluations"] = raw.steps, raw.rhs_evaluations
    return out


def sample_summary(t, courses, P, n: int, quad: dict) -> dict:
    """The summary of :mod:`buccalmass.summary` per member, from the samples or the solver's quadratures.

    Parameters
    ----------
    t : numpy.ndarray or None
        Sample times [s]; None without samples.
    courses : dict or None
        Time courses by name (members x times; ``x_bml``, ``f_i1i3_n`` and, unless ``quad``
        has the active impulse, ``a_i1i3``, ``f_i1i3_active_n``), or None.
    P : numpy.recarray
        The members' parameter records.
    n : int
        Number of members.
    quad : dict
        The solver's own summary quantities (name -> per-member array).

    Returns
    -------
    dict
        Summary name -> per-member array (NaN where neither samples nor quadratures give it).
    """
    out = {name: np.array(quad[name], dtype=float) if name in quad else np.full(n, np.nan) for name in
           ("peak_protraction_bml", "peak_time_s", "i1i3_protraction_impulse_ns", "i1i3_active_impulse_ns", "i1i3_active_time_s")}
    if courses is not None:
        a0 = P["activation_offset"]
        for b in range(n):
            # a contiguous row: protraction_summary is compiled for C arrays only once (not again for strided ones)
            out["peak_protraction_bml"][b], out["peak_time_s"][b], out["i1i3_protraction_impulse_ns"][b] = protraction_summary(
                t, np.ascontiguousarray(courses["x_bml"][b]), np.ascontiguousarray(courses["f_i1i3_n"][b]))
            if "i1i3_active_impulse_ns" not in quad:
                out["i1i3_active_impulse_ns"][b], out["i1i3_active_time_s"][b] = active_summary(
                    t, courses["a_i1i3"][b] - a0[b], courses["f_i1i3_active_n"][b])
    return out


#: Summary variables of the state a run ends in (schema ``final_*``).
FINAL_STATE = ("final_x_bml", "final_act_i2", "final_act_i1i3", "final_maxwell_force_n")


def _final_state(raw: RawSolution, problem: Problem) -> dict:
    """Where each run ends (:func:`final_state_summary`), from the solver's final state or, for
    solvers that keep only samples, the last sample (the sample at the duration: the same state)."""
    return final_state_summary(raw.final_state if raw.final_state is not None else raw.states[:, -1, :], problem.P)


def final_state_summary(y: np.ndarray, P) -> dict:
    """The schema's ``final_*`` of the final states.

    Parameters
    ----------
    y : numpy.ndarray
        Final states (members x at least N_STATE) [SI].
    P : numpy.recarray
        The members' parameter records.

    Returns
    -------
    dict
        ``final_x_bml`` [BML], ``final_act_i2``, ``final_act_i1i3`` (Act, eq 6c) [-],
        ``final_maxwell_force_n`` [N], per member.
    """
    fields = P.view(np.ndarray)  # plain field views (a recarray's own indexing costs microseconds per field)
    a0 = fields["activation_offset"]
    act = lambda a: np.minimum(np.maximum(a - a0, 0.0), 1.0)  # [1] eq 6c (np.clip's value, without its dispatch)
    return {
        "final_x_bml": (y[:, S_X] - fields["rest_position"]) / fields["buccal_mass_length"],
        "final_act_i2": act(y[:, S_A_I2]),
        "final_act_i1i3": act(y[:, S_A_I1I3]),
        "final_maxwell_force_n": y[:, S_FM].copy(),
    }


def _self_checks(raw: RawSolution, problem: Problem, solver, courses) -> dict:
    """The full form's accuracy check (a run of the same solver at CHECK_FACTOR times
    tighter tolerances) and its difference from the quasi-static form (the compiled
    solver at 100 times tighter tolerances: cheap, and then accurate to ~1e-8 BML)."""
    n = problem.n
    # one NaN block, a row per variable (one allocation)
    out = dict(zip(("integration_error_bml", "form_difference_bml", "form_difference_time_s"), np.full((3, n), np.nan)))
    if problem.form != "full" or courses is None:
        return out
    tight = replace(problem, tolerances=problem.tolerances.tighter(checks.CHECK_FACTOR), progress=None, summary_only=False)
    bml = problem.P.buccal_mass_length[:, None]
    if getattr(solver, "checks_accuracy", False):
        ref = solver.solve(tight)
        out["integration_error_bml"] = np.max(np.abs(ref.states[:, :, S_X] - raw.states[:, :, S_X]) / bml, axis=1)
    qs = DormandPrince().solve(replace(tight, form="quasi-static", tolerances=problem.tolerances.tighter(100.0)))
    out["form_difference_bml"], out["form_difference_time_s"] = checks.first_difference(
        problem.time, raw.states[:, :, S_X] / bml, qs.states[:, :, S_X] / bml, checks.FORM_DIFFERENCE_NOTICE_BML)
    return out


#: What the summary needs from the samples when the solver integrates no quadratures.
_SUMMARY_COURSES = ("x_bml", "f_i1i3_n", "a_i1i3", "f_i1i3_active_n")


def _assemble(raw: RawSolution, problem: Problem, solver, stimuli, wanted=None) -> tuple[np.ndarray | None, dict, dict]:
    """(output times [s] or None if summary-only, time courses, summary) of the schema, with the
    self-checks run and every failed member's results NaN; ``wanted`` the time courses to
    return (None: all), only what they and the summary need is built."""
    quadratures = "i1i3_active_impulse_ns" in raw.quadratures and "i1i3_protraction_impulse_ns" in raw.quadratures
    needs = None if wanted is None else set(wanted) | (set() if quadratures else set(_SUMMARY_COURSES))
    if problem.form == "full" and needs is not None:
        needs |= {"x_m"}
    courses = None
    if raw.states is not None:
        courses = _time_courses(raw, problem, stimuli, derive=needs is None or bool(needs & set(SAMPLE_COLUMNS)))
        if needs is not None:
            courses = {k: v for k, v in courses.items() if k in needs}
    summary = _summary(raw, problem, courses if wanted is None or not quadratures else None)
    extra = _self_checks(raw, problem, solver, courses)
    status, message = raw.status.copy(), raw.message.copy()
    failed = checks.check_members(status, message, problem.time, courses, problem.P, extra["integration_error_bml"]
                                  if getattr(solver, "checks_accuracy", False) and problem.form == "full" else None)
    if failed.size:
        for name in FAILED_NAN:
            summary[name][failed] = np.nan
    summary["i1i3_protracts"] = np.array([i1i3_protracts(x) if s == "ok" else False for x, s in zip(summary["i1i3_protraction_impulse_ns"], status)])
    summary.update(extra, status=status, message=message)
    if courses is not None and failed.size:
        courses = {k: np.array(v, dtype=float) for k, v in courses.items()}
        for v in courses.values():
            v[failed] = np.nan
    if problem.summary_only or courses is None:
        return None, {}, summary
    if wanted is not None:
        courses = {k: v for k, v in courses.items() if k in wanted}
    return problem.time.copy(), courses, summary


def _varying_parameters(problem: Problem, param_list) -> dict:
    if len(param_list) == 1:
        return {}
    flat = np.stack([q.values for q in param_list])
    return {f"param_{PARAMETER_NAMES[k]}": (flat[:, k].copy(), {"long_name": f"parameter {PARAMETER_NAMES[k]}"})
            for k in np.flatnonzero(np.any(flat != flat[:1], axis=0))}


def _attrs(problem: Problem, solver, param_list) -> dict:
    tol = problem.tolerances
    attrs = dict(
        form=problem.form, solver=getattr(solver, "name", type(solver).__name__), rtol=float(tol.rtol),
        atol_scale=float(tol.rtol if tol.atol_scale is None else tol.atol_scale),
        dt_s=problem.dt,
        duration_s=float(problem.time[-1]), summary_only=int(problem.summary_only),
    )
    if len(param_list) == 1:
        q = param_list[0]
        attrs.update(buccal_mass_length_m=q["buccal_mass_length"], rest_position_m=q["rest_position"], parameters=q.label)
    return attrs
