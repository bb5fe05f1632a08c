"""Runs held at constant activation: where a state settles, which attractor a run ends in, and
basin boundaries (the quasi-static form in (X, F_M) with the exact hinge switch, one compiled
batch for many starts).  The equilibria these runs settle at are found by
:mod:`buccalmass.analysis.equilibria`; docs/equilibria.md.
"""

from __future__ import annotations

import math

import numpy as np

from ..dynamics import S_A_I1I3, S_A_I2, S_FM, S_X, quasi_static_velocity
from ..errors import InputError, SolverError
from ..params import Parameters
from .equilibria import _check_activation, _values, find_equilibria

__all__ = [
    "held_runs",
    "constant_activation_run",
    "settle",
    "settle_many",
    "ATTRACTOR_RTOL",
    "end_attractors",
    "basin_boundary",
]



def _held_solution(x0_bml, act_i2, act_i1i3, maxwell_force, params, duration: float, t_out, rtol: float, on_failure: str):
    """The compiled batch behind :func:`held_runs` and :func:`settle_many`: (raw solution,
    members skipped for a non-finite start, member BML [m], member rest position [m])."""
    from ..params import record_array
    from ..solvers import DormandPrince, Problem, Tolerances

    if on_failure not in ("raise", "status"):
        raise InputError(f"on_failure must be 'raise' or 'status', got {on_failure!r}")
    x0, a2, a13, fm = np.broadcast_arrays(*(np.atleast_1d(np.asarray(v, dtype=float)) for v in (x0_bml, act_i2, act_i1i3, maxwell_force)))
    n = x0.size
    skip = ~(np.isfinite(x0) & np.isfinite(a2) & np.isfinite(a13) & np.isfinite(fm))
    if skip.any() and on_failure == "raise":
        raise InputError(f"constant-activation run {int(np.flatnonzero(skip)[0])} of {n} has a non-finite start")
    x0, a2, a13, fm = (np.where(skip, 0.0, v) for v in (x0, a2, a13, fm))
    for a, what in ((a2, "I2 activation"), (a13, "I1/I3 activation")):
        for v in np.unique(a):
            _check_activation(float(v), what)
    if params is None or isinstance(params, Parameters):
        P = record_array([params or Parameters.default()])
    elif isinstance(params, np.record):
        P = np.asarray(params).reshape(1).view(np.recarray)
    elif isinstance(params, (list, tuple)) and len(params) == n and all(isinstance(q, Parameters) for q in params):
        P = record_array(list(params))
    else:
        raise InputError(f"constant-activation runs need a Parameters object, None for the defaults, or {n} of them (one per member)")
    if P.size == 1:
        P = np.repeat(P, n).view(np.recarray)
    bml, rest = P.buccal_mass_length.copy(), P.rest_position.copy()
    y0 = np.zeros((n, 5))
    y0[:, S_X] = rest + x0 * bml  # at rest (F_M given), activations held: dynamics.held_state, vectorised
    y0[:, S_A_I2] = a2 + P.activation_offset
    y0[:, S_A_I1I3] = a13 + P.activation_offset
    y0[:, S_FM] = fm
    P.activation_time_constant[:] = np.inf  # frozen activations: eq 6b with an infinite time constant
    edges = np.array([0.0, float(duration)])
    time = edges if t_out is None else np.asarray(t_out, dtype=float)
    problem = Problem("quasi-static", P, np.ascontiguousarray(y0), np.tile(edges, (n, 1)), np.zeros((n, 1)), np.zeros((n, 1)),
                      np.ones(n, dtype=np.int64), time, float(duration), Tolerances(rtol, rtol), summary_only=t_out is None)
    raw = DormandPrince(max_steps=1_000_000).solve(problem)
    bad = np.flatnonzero((raw.status != "ok") & ~skip)
    if bad.size and on_failure == "raise":
        raise SolverError(f"constant-activation run {int(bad[0])} of {n} from {x0[bad[0]]:g} BML failed: {raw.message[bad[0]]}")
    return raw, skip | (raw.status != "ok"), bml, rest


def held_runs(x0_bml, act_i2, act_i1i3, maxwell_force=0.0, params=None, *, duration: float = 200.0,
              t_out, rtol: float = 1e-8) -> np.ndarray:
    """Quasi-static runs at constant activation, in one compiled batch: states [SI] at ``t_out``.

    Member i starts at rest at ``x0_bml[i]`` [BML] with Maxwell force ``maxwell_force[i]``
    [N] and activations held at ``act_i2[i]``, ``act_i1i3[i]`` [-] (scalars are
    broadcast) and runs ``duration`` [s].  The one solve pipeline's compiled
    Dormand-Prince solver (:class:`~buccalmass.solvers.DormandPrince`) integrates the
    model's one quasi-static right-hand side with the activations frozen: eq 6b's time
    constant is set to infinity in the members' parameter records, so da/dt = 0 exactly
    and Act stays at its held value.  ``params``: one Parameters (or record) for every
    member, None for the defaults, or one Parameters per member.  ``t_out``: ascending
    output times [s] starting at 0.  Returns an array (member, time, state) in the order
    of :mod:`buccalmass.dynamics` (X [m], V [m/s], a_I2, a_I1I3 [-], F_M [N]).

    Parameters
    ----------
    x0_bml : array_like
        Start positions, displacement from rest [BML].
    act_i2, act_i1i3 : array_like
        Held activations Act [-].
    maxwell_force : array_like
        Maxwell force at the start F_M [N].
    params : Parameters, record, list of Parameters or None
        One set for every member, one per member, or ``None`` for the defaults.
    duration : float
        Length of the runs [s].
    t_out : array_like
        Ascending output times from 0 [s].
    rtol : float
        Relative tolerance of the solver [-].

    Returns
    -------
    numpy.ndarray
        States (member, time, state) [SI units].

    Raises
    ------
    SolverError
        If a member fails (naming it).
    """
    return _held_solution(x0_bml, act_i2, act_i1i3, maxwell_force, params, duration, t_out, rtol, "raise")[0].states


def constant_activation_run(x0_bml: float, act_i2: float, act_i1i3: float, params=None, *, duration: float = 10.0,
                            maxwell_force: float = 0.0, n_out: int = 400):
    """Quasi-static motion at constant activation from X0, F_M(0) [N] (:func:`held_runs`,
    output on a grid dense at the start, where the motion is fastest).

    Parameters
    ----------
    x0_bml : float
        Start position, displacement from rest [BML].
    act_i2, act_i1i3 : float
        Held activations Act [-].
    params : Parameters or None
        The parameters; ``None``: the defaults.
    duration : float
        Length of the run [s].
    maxwell_force : float
        Maxwell force at the start F_M [N].
    n_out : int
        Output samples [-].

    Returns
    -------
    dict of arrays: ``time_s`` [s], ``x_bml`` [BML], ``v_m_s`` [m/s],
    ``maxwell_force_n`` [N].

    Raises
    ------
    SolverError
        If the integration fails.
    """
    a2 = _check_activation(act_i2, "I2 activation")
    a13 = _check_activation(act_i1i3, "I1/I3 activation")
    p = _values(params)
    bml, rest = p.buccal_mass_length, p.rest_position
    t = np.unique(np.concatenate([[0.0], np.geomspace(1e-4, duration, n_out)]))
    states = held_runs(x0_bml, a2, a13, maxwell_force, p, duration=duration, t_out=t)[0]
    x, fm = states[:, S_X], states[:, S_FM]
    v = np.array([quasi_static_velocity(xi, a2, a13, fi, p) for xi, fi in zip(x, fm)])
    return {
        "time_s": t,
        "x_bml": (x - rest) / bml,
        "v_m_s": v,
        "maxwell_force_n": fm,
    }


def settle(x0_bml: float, act_i2: float, act_i1i3: float, params=None, *, duration: float = 200.0, rtol: float = 1e-10) -> float:
    """Long-time position [BML] of a run at constant activation from rest at ``x0_bml``.

    The default duration is long because the slowest mode, the Maxwell element's
    relaxation coupled to X, has time constants of up to ~16 s (eigenvalues of
    :func:`~buccalmass.analysis.equilibria.linearise`).  ``rtol`` 1e-10: the reported positions (the equilibria
    report, summary.json) are then within 1e-10 BML of their rtol-1e-12 limit
    (measured: I1/I3 at maximal activation from rest, -0.0736345339 BML).

    Parameters
    ----------
    x0_bml : float
        Start position, displacement from rest [BML].
    act_i2, act_i1i3 : float
        Held activations Act [-].
    params : Parameters or None
        The parameters; ``None``: the defaults.
    duration : float
        Length of the run [s].
    rtol : float
        Relative tolerance of the solver [-].

    Returns
    -------
    float
        The final position, displacement from rest [BML].
    """
    return float(settle_many(x0_bml, act_i2, act_i1i3, params=params, duration=duration, rtol=rtol)[0])


def settle_many(x0_bml, act_i2, act_i1i3, maxwell_force=0.0, params=None, *, duration: float = 200.0,
                rtol: float = 1e-8, on_failure: str = "raise") -> np.ndarray:
    """Long-time positions [BML] of many runs at constant activation, in one compiled batch
    (the runs of :func:`held_runs` to ``duration`` [s], summary-only: the final state).

    ``params``: one Parameters for every member (default: the defaults) or one per member
    (a sweep's members).  ``on_failure="status"``: a member that fails, or whose start is
    not finite (a failed run's NaN end state), is NaN instead of raising.

    Parameters
    ----------
    x0_bml : array_like
        Start positions, displacement from rest [BML].
    act_i2, act_i1i3 : array_like
        Held activations Act [-].
    maxwell_force : array_like
        Maxwell force at the start F_M [N].
    params : Parameters, list of Parameters or None
        One set for every member, one per member, or ``None`` for the defaults.
    duration : float
        Length of the runs [s].
    rtol : float
        Relative tolerance of the solver [-].
    on_failure : str
        ``"raise"`` or ``"status"`` (NaN for a failed member).

    Returns
    -------
    numpy.ndarray
        Final positions, displacement from rest [BML].

    Raises
    ------
    SolverError
        If a member fails (naming it), unless ``on_failure="status"``.
    """
    raw, failed, bml, rest = _held_solution(x0_bml, act_i2, act_i1i3, maxwell_force, params, duration, None, rtol, on_failure)
    out = (raw.final_state[:, S_X] - rest) / bml
    out[failed] = np.nan
    return out


#: Tolerance of the continuation to the end attractor [-] (:func:`end_attractors`).
ATTRACTOR_RTOL = 1e-8


def end_attractors(x_bml, act_i2, act_i1i3, maxwell_force, params=None, *, settle_s: float = 200.0,
                   rtol: float = ATTRACTOR_RTOL, on_failure: str = "raise") -> tuple[np.ndarray, np.ndarray]:
    """Where runs that end at ``x_bml`` [BML] with activations ``act_i2``, ``act_i1i3`` [-] and
    Maxwell force ``maxwell_force`` [N] settle, and which side that is (the end attractor of
    :mod:`buccalmass.analysis.behaviours`, which re-exports this; it lives here, with the
    physics, so that a sweep's workers can classify their members without the reporting layer).

    The one definition of "the equilibrium the run ends in": the final state continued at the
    final activations for ``settle_s`` [s] (:func:`settle_many`, one compiled batch, relative
    tolerance ``rtol`` [-]); "protracted" if the settled position
    is anterior of the ring plane (X > 0, where I1/I3's mechanical advantage is positive, Fig
    4e), "retracted" otherwise.  ``params``: one Parameters or one per run.  With
    ``on_failure="status"`` a run with a non-finite end (a failed run) or a failed
    continuation gives NaN and the label "".

    Parameters
    ----------
    x_bml : array_like
        End positions of the runs, displacement from rest [BML].
    act_i2, act_i1i3 : array_like
        End activations Act [-].
    maxwell_force : array_like
        End Maxwell forces F_M [N].
    params : Parameters, list of Parameters or None
        One set, one per run, or ``None`` for the defaults.
    settle_s : float
        How long the end states are continued [s].
    rtol : float
        Relative tolerance of the continuation [-].
    on_failure : str
        ``"raise"`` or ``"status"``.

    Returns
    -------
    (settled [BML], labels) : arrays over the runs
    """
    settled = settle_many(x_bml, act_i2, act_i1i3, maxwell_force, params, duration=settle_s, rtol=rtol, on_failure=on_failure)
    qs = params if isinstance(params, (list, tuple)) else [params or Parameters.default()]
    bml = np.array([q["buccal_mass_length"] for q in qs])
    rest = np.array([q["rest_position"] for q in qs])
    x_m = rest + settled * bml
    # anterior of the ring plane (X > 0) I1/I3 holds the sphere forward, posterior back (Fig 4e)
    labels = np.where(np.isnan(settled), "", np.where(x_m > 0.0, "protracted", "retracted")).astype(object)
    return settled, labels


def basin_boundary(act_i1i3: float, params=None, *, act_i2: float = 0.0) -> float:
    """Displacement from rest [BML] dividing I1/I3's retracted and protracted basins.

    If the sphere sits (at rest, F_M = 0) anterior of this point when I1/I3 is
    switched on to ``act_i1i3`` (with I2 held at ``act_i2``), it ends in the
    protracted stable state, posterior of it in the retracted one.  It is the
    anterior edge of the unstable equilibrium set between the two attracting sets
    (starting inside the narrow unstable set the sphere stays put).  NaN if there
    is no unstable set between two attracting ones.

    Parameters
    ----------
    act_i1i3 : float
        I1/I3 activation Act [-].
    params : Parameters or None
        The parameters; ``None``: the defaults.
    act_i2 : float
        Held I2 activation Act [-].

    Returns
    -------
    float
        The boundary, displacement from rest [BML]; NaN if there is none.
    """
    p = _values(params)
    eq = find_equilibria(act_i2, act_i1i3, p)
    bml, rest = p.buccal_mass_length, p.rest_position
    for i in range(1, len(eq) - 1):
        if eq[i].stability == "unstable" and eq[i - 1].attracting and eq[i + 1].attracting:
            return float((eq[i].hi_m - rest) / bml)
    return math.nan
