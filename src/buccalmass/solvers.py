"""Solver objects: each integrates a :class:`Problem` and returns a :class:`RawSolution`.

:func:`buccalmass.solve.simulate` validates the input, cuts the stimulus into
segments and computes the output grid once, in a :class:`Problem`, and hands it
to a solver.  A solver only integrates: it returns the raw solution (times,
states, status, steps, right-hand-side evaluations) and knows nothing about
output variables, summaries or self-checks.

* :class:`Radau` (SciPy's Radau IIA, implicit, 5th order): the full (inertial)
  form, which is very stiff once I2 is active; the default for ``form="full"``.
* :class:`DOP853` (SciPy's explicit 8(5,3) pair): either form; the reference
  for the quasi-static form (tested against :class:`DormandPrince`).
* :class:`DormandPrince` (compiled, :mod:`buccalmass.dopri`): the quasi-static
  form only, all members in parallel; the default for ``form="quasi-static"``.

Tolerances mean the same for every solver (:class:`Tolerances`): the local
error of state i is kept below ``rtol |y_i| + atol_scale * scale_i``, with
``scale_i`` the typical size of the state (:data:`STATE_SCALE`).
"""

from __future__ import annotations

import functools
import math
import warnings
from dataclasses import dataclass, replace
from typing import Callable, ClassVar

import numpy as np

from . import status as outcome
from .errors import InputError

# .dynamics (numba) is imported inside the methods that run a solver, not with this module: a
# sweep's plan names its solver and tolerances (the store's attributes) in the command's own
# process without loading numba (sweeps.run.store_attrs)

__all__ = ["Tolerances", "Problem", "RawSolution", "Radau", "DOP853", "DormandPrince", "STATE_SCALE", "default_solver"]

#: Typical size of each state (X, V, a_I2, a_I1I3, F_M) [m, m/s, -, -, N]: scales of the absolute tolerances.
STATE_SCALE = np.array([1e-2, 1e-2, 1.0, 1.0, 1.0])
#: Tolerances the integrators can honour in double precision (bounds of rtol and atol_scale) [-].
TOLERANCE_BOUNDS = (1e-12, 1e-2)


@dataclass(frozen=True)
class Tolerances:
    """Local error tolerances, one meaning for every solver.

    Parameters
    ----------
    rtol : float
        Relative tolerance [-], between 1e-12 and 1e-2.
    atol_scale : float, optional
        Absolute tolerance of state i is ``atol_scale * STATE_SCALE[i]`` (X: 1 cm,
        V: 1 cm/s, activations: 1, F_M: 1 N); default ``rtol``.
    """

    rtol: float = 1e-6
    atol_scale: float | None = None

    def __post_init__(self) -> None:
        lo, hi = TOLERANCE_BOUNDS
        for name in ("rtol", "atol_scale"):
            value = getattr(self, name)
            if value is None and name == "atol_scale":
                continue
            ok = isinstance(value, (int, float, np.floating)) and not isinstance(value, bool) and math.isfinite(value)
            if not (ok and lo <= value <= hi):
                raise InputError(f"tolerance {name} must be between {lo:g} and {hi:g} (what the integrators can honour), got {value!r}")

    @property
    def atol_scale_value(self) -> float:
        """``atol_scale``, or ``rtol`` if it was not given.

        Returns
        -------
        float
            The scale of the absolute tolerances [-].
        """
        return self.rtol if self.atol_scale is None else self.atol_scale

    @property
    def atol(self) -> np.ndarray:
        """Absolute tolerances of the states.

        Returns
        -------
        numpy.ndarray
            ``atol_scale_value * STATE_SCALE`` (N_STATE values) [SI].
        """
        return self.atol_scale_value * STATE_SCALE

    def tighter(self, factor: float) -> "Tolerances":
        """The same tolerances divided by ``factor`` (at least 1e-12).

        Parameters
        ----------
        factor : float
            How many times tighter [-].

        Returns
        -------
        Tolerances
            The tighter tolerances.
        """
        scale = self.rtol if self.atol_scale is None else self.atol_scale
        return Tolerances(max(self.rtol / factor, TOLERANCE_BOUNDS[0]), max(scale / factor, TOLERANCE_BOUNDS[0]))


@dataclass(frozen=True)
class Problem:
    """Everything a solver needs, computed once by :func:`buccalmass.solve.simulate`.

    ``P`` the parameter records (members), ``y0`` initial states (members x N_STATE),
    ``edges`` segment boundaries [s] (members x segments+1, padded with the
    duration), ``f_i2``, ``f_i1i3`` the frequencies on each segment [Hz], ``n_seg``
    segments per member, ``time`` the output grid [s] (shared by all members).
    """

    form: str
    P: np.recarray
    y0: np.ndarray
    edges: np.ndarray
    f_i2: np.ndarray
    f_i1i3: np.ndarray
    n_seg: np.ndarray
    time: np.ndarray
    dt: float
    tolerances: Tolerances
    summary_only: bool = False
    progress: Callable[[int, int], None] | None = None

    @property
    def n(self) -> int:
        """Number of members.

        Returns
        -------
        int
            Rows of ``y0``.
        """
        return int(self.y0.shape[0])


@dataclass
class RawSolution:
    """What a solver returns: per member ``status`` (a name, "ok" on success),
    ``message``, ``steps``, ``rhs_evaluations``; ``states`` (members x times x
    N_STATE) unless summary-only; ``quadratures`` the solver's own summary
    quantities (name → per-member array), if it integrates them; ``final_state``
    (members x N_STATE) the state at the end of each run [SI], if the solver keeps it
    without the samples (else the last sample of ``states`` is used)."""

    time: np.ndarray
    states: np.ndarray | None
    status: np.ndarray
    message: np.ndarray
    steps: np.ndarray
    rhs_evaluations: np.ndarray
    quadratures: dict
    final_state: np.ndarray | None = None


def _raw(problem: Problem, states) -> RawSolution:
    n = problem.n
    # object arrays from lists: np.full of an object costs more than the list for any n
    return RawSolution(
        problem.time, states, np.array([outcome.name(outcome.OK)] * n, dtype=object),
        np.array([outcome.message(outcome.OK)] * n, dtype=object),
        np.zeros(n, dtype=np.int64), np.zeros(n, dtype=np.int64), {},
    )


class _Scipy:
    """A SciPy integrator (``scipy.integrate`` OdeSolver class ``method``), member by member."""

    method: ClassVar[str]
    forms: ClassVar[tuple[str, ...]] = ("full", "quasi-static")
    default_tolerances: ClassVar[Tolerances] = Tolerances(1e-7, 1e-7)

    def __init__(self, max_step: float = 0.05):
        if not (isinstance(max_step, (int, float)) and math.isfinite(max_step) and max_step > 0):
            raise InputError(f"max_step must be a positive number of seconds, got {max_step!r}")
        self.max_step = float(max_step)

    @property
    def name(self) -> str:
        return f"scipy {self.method}"

    def solve(self, problem: Problem) -> RawSolution:
        from .dynamics import N_STATE
        states = np.full((problem.n, problem.time.size, N_STATE), np.nan)  # a sample no step fills fails the checks
        raw = _raw(problem, states)
        ticker = _Ticker(problem.progress, problem.n * problem.time.size)
        for b in range(problem.n):
            self._member(problem, b, raw, ticker)
        if problem.summary_only:
            raw.states = states  # summaries are taken from the samples: keep them
        return raw

    def _member(self, problem: Problem, b: int, raw: RawSolution, ticker: "_Ticker") -> None:
        from .dynamics import activation_inputs, rhs_full_at, rhs_quasi_static_at
        rhs = rhs_full_at if problem.form == "full" else rhs_quasi_static_at
        p, t_out, states = problem.P[b], problem.time, raw.states[b]
        row = problem.P[b : b + 1].view(np.ndarray)  # fast to pass from Python, once per evaluation
        edges = problem.edges[b, : problem.n_seg[b] + 1]
        y = problem.y0[b].astype(float)
        states[0] = y
        for seg, (t0, t1) in enumerate(zip(edges[:-1], edges[1:])):
            u_i2, u_i1i3 = activation_inputs(problem.f_i2[b, seg], problem.f_i1i3[b, seg], p)
            sel = np.flatnonzero((t_out > t0) & (t_out <= t1))
            try:
                ok, y, msg, stats = _segment(
                    self.method, lambda t, s: rhs(s, u_i2, u_i1i3, row), t0, t1, y, t_out[sel], states, sel,
                    problem.tolerances, self.max_step, lambda done: ticker(b * t_out.size + done),
                )
            except (ArithmeticError, ValueError, np.linalg.LinAlgError) as exc:
                ok, msg, stats = False, f"{self.method} failed between t = {t0:.4g} and {t1:.4g} s ({exc})", (0, 0)
            raw.steps[b] += stats[0]
            raw.rhs_evaluations[b] += stats[1]
            if not ok:
                raw.status[b], raw.message[b] = outcome.name(outcome.SOLVER_FAILED), outcome.message(outcome.SOLVER_FAILED, detail=msg)
                return


class Radau(_Scipy):
    """SciPy's Radau IIA (order 5, implicit): the stiff full form's solver."""

    method = "Radau"
    #: stiff solvers have returned wrong trajectories while reporting success on this
    #: model: every run is checked against a tighter run (:mod:`buccalmass.checks`)
    checks_accuracy = True


class DOP853(_Scipy):
    """SciPy's DOP853 (explicit 8(5,3)): the quasi-static reference."""

    method = "DOP853"


class _Ticker:
    """Calls ``progress(done, total)`` at most every 1 % of ``total``."""

    def __init__(self, progress, total: int):
        self.progress, self.total, self.last = progress, max(1, int(total)), -1

    def __call__(self, done: int) -> None:
        if self.progress is None:
            return
        if done >= self.total or (done - self.last) * 100 >= self.total:
            self.last = done
            self.progress(int(min(done, self.total)), self.total)


def _segment(method, fun, t0, t1, y0, t_eval, states, rows, tolerances, max_step, on_samples):
    """Integrate one segment with SciPy's OdeSolver ``method`` (the step loop of
    ``solve_ivp`` with ``t_eval``, samples from each step's dense output, so
    progress can be reported per step).  Returns (ok, y(t1), message, (steps, nfev))."""
    from scipy.integrate import DOP853 as _DOP853
    from scipy.integrate import Radau as _Radau

    cls = {"Radau": _Radau, "DOP853": _DOP853}[method]
    solver = cls(fun, float(t0), y0, float(t1), rtol=tolerances.rtol, atol=tolerances.atol, max_step=max_step)
    if method == "Radau":
        _direct_lapack(solver)
    i = 0
    steps = 0
    while solver.status == "running":
        message = solver.step()
        steps += 1
        if solver.status == "failed":
            return False, solver.y, f"{method} stopped at t = {solver.t:.6g} s: {message}", (steps, solver.nfev)
        j = int(np.searchsorted(t_eval, solver.t, side="right"))
        if j > i:
            sol = solver.dense_output()
            states[rows[i:j]] = sol(t_eval[i:j]).T
            on_samples(int(rows[j - 1]) + 1)
            i = j
    y = solver.y.copy()
    if not np.all(np.isfinite(y)):
        return False, y, f"{method}: state is not finite at t = {t1:.6g} s", (steps, solver.nfev)
    return True, y, "", (steps, solver.nfev)


def _direct_lapack(solver) -> None:
    """Give SciPy's Radau the LU factorisation and solve it uses (``scipy.linalg.lu_factor``
    with ``overwrite_a``, ``lu_solve`` with ``overwrite_b``, finite inputs checked) as direct
    calls of the same LAPACK routines (getrf, getrs), so the steps and their results are the
    same, bit for bit (tests/test_solve.py).  On this model's 5 states the two functions'
    argument handling, not LAPACK, was most of their cost, at ~7 calls a step: a converted
    recording's full-form run takes 0.7x the time, an 8-s protocol 0.85x (docs/performance.md,
    "Fifth pass").  A sparse Jacobian keeps SciPy's own (``splu``)."""
    from scipy.linalg import LinAlgWarning

    def lu(A):
        solver.nlu += 1
        if not np.isfinite(A).all():
            raise ValueError("array must not contain infs or NaNs")
        lu_, piv, info = _lapack("getrf", A)(A, overwrite_a=True)
        if info < 0:
            raise ValueError(f"illegal value in {-info}th argument of internal getrf (lu_factor)")
        if info > 0:
            warnings.warn(f"Diagonal number {info} is exactly zero. Singular matrix.", LinAlgWarning, stacklevel=2)
        return lu_, piv

    def solve_lu(LU, b):
        lu_, piv = LU
        if not np.isfinite(b).all():
            raise ValueError("array must not contain infs or NaNs")
        x, info = _lapack("getrs", lu_, b)(lu_, piv, b, trans=0, overwrite_b=True)
        if info != 0:
            raise ValueError(f"illegal value in {-info}th argument of internal gesv|posv")
        return x

    if isinstance(getattr(solver, "J", None), np.ndarray):
        solver.lu, solver.solve_lu = lu, solve_lu


_LAPACK: dict = {}


def _lapack(name: str, *arrays):
    """SciPy's LAPACK routine ``name`` for the arrays' types (as ``get_lapack_funcs`` picks it), kept."""
    key = (name, *(a.dtype.char for a in arrays))
    if key not in _LAPACK:
        from scipy.linalg.lapack import get_lapack_funcs

        _LAPACK[key] = get_lapack_funcs((name,), arrays)[0]
    return _LAPACK[key]


#: With a progress callback, batches of at most this many members are integrated one by one with pauses.
PAUSED_MEMBERS = 4

class DormandPrince:
    """The compiled Dormand–Prince 5(4) (:mod:`buccalmass.dopri`), quasi-static form,
    members in parallel.

    Parameters
    ----------
    max_steps : int
        Largest number of steps per run.
    chunk : int
        Members per compiled call when progress is reported.
    """

    forms: ClassVar[tuple[str, ...]] = ("quasi-static",)
    default_tolerances: ClassVar[Tolerances] = Tolerances(1e-6, 1e-6)
    name = "numba Dormand-Prince 5(4), dense output"

    def __init__(self, max_steps: int = 100_000, chunk: int = 1024):
        if isinstance(max_steps, bool) or not isinstance(max_steps, (int, np.integer)) or max_steps < 1:
            raise InputError(f"max_steps must be a positive integer, got {max_steps!r}")
        self.max_steps, self.chunk = int(max_steps), max(1, int(chunk))

    def solve(self, problem: Problem) -> RawSolution:
        """Integrate every member of ``problem``, members in parallel threads.

        Parameters
        ----------
        problem : Problem
            The members, their inputs and the output grid (quasi-static form).

        Returns
        -------
        RawSolution
            Samples (unless summary-only), outcomes, counts, the summary quadratures and the
            final states.
        """
        from .dynamics import N_STATE
        from . import dopri
        from .threads import run_ranges

        n, t_out = problem.n, problem.time
        full = not problem.summary_only
        # NaN, as in _Scipy.solve: the samples a failed member never reaches stay NaN (np.empty left
        # whatever was in memory there, which could overflow in the derived outputs: a flaky warning)
        states = np.full((n, t_out.size, N_STATE) if full else (1, 1, N_STATE), np.nan)
        works = np.empty((n, 2, dopri.N_WORK))
        carries = np.empty((n, dopri.N_CARRY))
        atol = self._atol(problem)
        if problem.progress is not None and n <= PAUSED_MEMBERS:
            self._paused(problem, states if full else None, works, carries)
            return self._raw(problem, states if full else None, works, carries)
        step = self.chunk if problem.progress is not None else n
        for lo in range(0, n, step):
            hi = min(n, lo + step)
            cut = (lambda a: a) if hi - lo == n else (lambda a: a[lo:hi])  # noqa: E731  the whole batch: no views to make
            args = (cut(problem.P), cut(problem.y0), cut(problem.edges), cut(problem.f_i2), cut(problem.f_i1i3), cut(problem.n_seg),
                    t_out, problem.tolerances.rtol, atol, self.max_steps, not full, cut(states) if full else states, cut(works),
                    cut(carries))
            # one member: called here (no thread pool to ask for its size)
            run_ranges(dopri.run_members, hi - lo, *args, threads=1 if hi - lo == 1 else None)
            if problem.progress is not None:
                problem.progress(hi, n)
        return self._raw(problem, states if full else None, works, carries)

    def _paused(self, problem: Problem, states, works, carries, pauses: int = 50) -> None:
        """Members one by one, pausing ``pauses`` times for progress (the same steps as
        without pauses: the integrator's whole state is carried, :mod:`buccalmass.dopri`)."""
        from .dynamics import N_STATE
        from . import dopri

        atol = self._atol(problem)
        scratch = np.empty((1, N_STATE))
        none = np.array([-1.0, 0.0, 0.0])
        duration = problem.time[-1]
        for b in range(problem.n):
            carry = dopri.new_carry(works[b], problem.y0[b])
            for k in range(1, pauses + 1):
                t_pause = duration * k / pauses if k < pauses else np.inf
                status = dopri.advance(
                    problem.P[b], works[b], carry, problem.edges[b], problem.f_i2[b], problem.f_i1i3[b], problem.n_seg[b],
                    problem.time, problem.tolerances.rtol, atol, self.max_steps, states is None, t_pause,
                    none, scratch if states is None else states[b],
                )
                problem.progress(b * pauses + k, problem.n * pauses)
                if status != dopri.PAUSED:
                    break
            carries[b] = carry

    @staticmethod
    def _atol(problem: Problem) -> np.ndarray:
        """Absolute tolerances of the work vector (:data:`buccalmass.dopri.N_WORK`) [SI]."""
        return _work_atol(problem.tolerances)

    def solve_with_events(self, problem: Problem, member: int, event: tuple[int, float, int], on_event, max_events: int = 1000):
        """Integrate one member, stopping at state events (the seam for closed-loop inputs).

        ``event`` is (state index, level, direction): a zero of ``y[index] - level``
        crossed upwards (+1), downwards (-1) or either way (0), located on the dense
        output to 1e-10 s.  At each event ``on_event(t, y, inputs)`` is called with the
        time [s], the state and the current input description ``(edges, f_i2, f_i1i3)``
        and returns the input description to use from ``t`` on (it must cover
        [t, duration]) or None to stop watching; the integration restarts at ``t``
        as at a breakpoint.

        Parameters
        ----------
        problem : Problem
            The members (quasi-static form).
        member : int
            Which member to integrate.
        event : tuple
            (state index, level [the state's unit], direction +1/-1/0).
        on_event : callable
            ``on_event(t, y, inputs)`` -> new input description or None.
        max_events : int
            Most events to act on.

        Returns
        -------
        tuple
            (RawSolution of this member, list of event times [s]).
        """
        from .dynamics import N_STATE
        from . import dopri

        b, t_out = member, problem.time
        inputs = (problem.edges[b].copy(), problem.f_i2[b].copy(), problem.f_i1i3[b].copy())
        n_seg = int(problem.n_seg[b])
        states = np.full((1, t_out.size, N_STATE), np.nan)  # unreached samples NaN (as in solve)
        works = np.empty((1, 2, dopri.N_WORK))
        carry = dopri.new_carry(works[0], problem.y0[b])
        watch = np.array([float(event[0]), float(event[1]), float(event[2])])
        times = []
        while True:
            status = dopri.advance(problem.P[b], works[0], carry, *inputs, n_seg, t_out, problem.tolerances.rtol, self._atol(problem),
                                   self.max_steps, False, np.inf, watch, states[0])
            if status != dopri.EVENT or len(times) >= max_events:
                break
            t = float(carry[dopri.C_T_EVENT])
            times.append(t)
            new = on_event(t, works[0, 0, :N_STATE].copy(), inputs)
            if new is None:
                watch = np.array([-1.0, 0.0, 0.0])
            else:
                inputs = tuple(np.ascontiguousarray(a, dtype=float) for a in new)
                n_seg = inputs[0].size - 1
        one = replace(problem, P=problem.P[b : b + 1], y0=problem.y0[b : b + 1])
        return self._raw(one, states, works, carry[None, :]), times

    def _raw(self, problem, states, works, carries) -> RawSolution:
        from .dynamics import N_STATE
        from . import dopri

        codes = carries[:, dopri.C_STATUS].astype(np.int64)
        raw = _raw(problem, states)
        raw.steps[:] = carries[:, dopri.C_STEPS]
        raw.rhs_evaluations[:] = carries[:, dopri.C_NFEV]
        for b in (codes != dopri.OK).nonzero()[0]:
            raw.status[b] = outcome.name(codes[b])
            raw.message[b] = outcome.message(codes[b], t=carries[b, dopri.C_T_FAIL], max_steps=self.max_steps)
        # columns of fresh arrays (the carries and works are this call's own): no copies
        raw.quadratures = {
            "peak_protraction_bml": carries[:, dopri.C_PEAK],
            "peak_time_s": carries[:, dopri.C_PEAK_T],
            "i1i3_protraction_impulse_ns": carries[:, dopri.C_PEAK_Q],
            "i1i3_active_impulse_ns": works[:, 0, dopri.Q_ACTIVE],
            "i1i3_active_time_s": works[:, 0, dopri.T_ACTIVE],
        }
        raw.final_state = works[:, 0, :N_STATE]  # where each run ended (also summary-only)
        return raw


@functools.lru_cache(maxsize=16)
def _work_atol(tolerances: Tolerances) -> np.ndarray:
    """The compiled solver's absolute tolerances of its work vector [SI]: the states' and, for
    the quadratures, a scale of 1 N s (Q is error-controlled; Q_A, T_A are not).  Kept per
    tolerance (the kernel only reads it)."""
    from .dynamics import N_STATE
    from . import dopri

    return np.append(tolerances.atol, tolerances.atol_scale_value * np.ones(dopri.N_WORK - N_STATE))


def default_solver(form: str):
    """The solver of a form.

    Parameters
    ----------
    form : {"full", "quasi-static"}
        The equation of motion.

    Returns
    -------
    Radau or DormandPrince
        :class:`Radau` for the full form, :class:`DormandPrince` for the quasi-static one.
    """
    return Radau() if form == "full" else DormandPrince()
