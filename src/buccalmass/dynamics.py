"""State, right-hand sides and the equation of motion (paper §2.5, eqs 1-4).

One state layout serves both forms of the model::

    y = [X, V, a_I2, a_I1I3, F_M]
         m  m/s  -     -      N

``X`` the sphere's centre relative to the ring plane (anterior positive), ``V``
its velocity, ``a_*`` the activation states of eq 6b, ``F_M`` the Maxwell force
of the hinge.

* **Full form** (:func:`rhs_full`): Newton for the sphere along x and for the
  ring along y with the contact constraint differentiated twice
  (docs/model.md, "Equation of motion")::

      (M - m Y' X/Y) X'' = F_net + m Y'' V**2 X / Y

  with ``F_net`` the axial forces of :func:`buccalmass.forces.axial_forces`
  (= F1 + F2 X/Y), Y' = dY/dX, Y'' = d2Y/dX2.  This is eq 4 rearranged.  Very
  stiff once I2 is active (time constants of microseconds).
* **Quasi-static form** (:func:`rhs_quasi_static`): both masses set to zero; the
  velocity solves the force balance F_net(X, V, ...) = 0 at every instant
  (:func:`quasi_static_velocity`).  Not stiff.  ``y[1]`` then holds no state
  (its derivative is 0); the velocity is recomputed for output.

The stimulation enters through the activation inputs u of eq 6a, constant between
the stimulus's breakpoints; the integrators restart at every breakpoint.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .forces import axial_forces, i1i3_active_axial_force, muscle_axial_force_slope, muscle_axial_forces, muscle_state
from .hinge import hinge_elastic_force, maxwell_force_rate, protraction_weight
from .muscle import activation_input, activation_rate, active_fraction

__all__ = [
    "S_X",
    "S_V",
    "S_A_I2",
    "S_A_I1I3",
    "S_FM",
    "N_STATE",
    "initial_state",
    "initial_states",
    "activation_inputs",
    "net_force",
    "quasi_static_velocity",
    "quasi_static_velocity_loaded",
    "quasi_static_velocity_of_state",
    "quasi_static_velocity_solve",
    "rhs_full",
    "rhs_quasi_static",
    "rhs_quasi_static_loaded",
    "sample_outputs",
    "sample_outputs_into",
    "sample_row_into",
    "SAMPLE_COLUMNS",
]

S_X, S_V, S_A_I2, S_A_I1I3, S_FM = 0, 1, 2, 3, 4
N_STATE = 5

#: Largest speed the quasi-static solver searches for [m/s]; the sphere moves mm/s.
MAX_SPEED = 10.0


def initial_state(p: np.record) -> np.ndarray:
    """The resting state: sphere at ``rest_position``, at rest, Maxwell element relaxed,
    both activation states at their unstimulated steady state, the lower bound of a
    (eq 6b with u = u_min: a decays to its bound): -a_0 for I2 (eq 6b),
    ``i1i3_activation_floor`` (0) for I1/I3 (docs/model.md, "I1/I3 rest state").

    Parameters
    ----------
    p : numpy.record
        Parameter record (:attr:`buccalmass.params.Parameters.record`, SI units).

    Returns
    -------
    numpy.ndarray
        The state [X [m], V [m/s], a_I2 [-], a_I1I3 [-], F_M [N]], shape (N_STATE,).
    """
    y = np.zeros(N_STATE)
    y[S_X] = p.rest_position
    y[S_A_I2] = -p.activation_offset
    y[S_A_I1I3] = p.i1i3_activation_floor
    return y


@njit(cache=True)
def activation_inputs(f_i2: float, f_i1i3: float, p) -> tuple[float, float]:
    """Neural inputs (u_I2, u_I1I3) of eq 6a for frequencies [Hz] → ([-], [-]).

    Parameters
    ----------
    f_i2, f_i1i3 : float
        Stimulation frequencies of I2 and I1/I3 [Hz].
    p : numpy.record
        Parameter record (:attr:`buccalmass.params.Parameters.record`, SI units).

    Returns
    -------
    u_i2 : float
        Neural input of I2 [-].
    u_i1i3 : float
        Neural input of I1/I3 [-] (u_min below its threshold frequency).
    """
    a, c, umin = p.activation_max_input, p.activation_rate_constant, p.activation_input_min
    u2 = activation_input(f_i2, a, p.i2_activation_b, c, umin, 0.0)
    u13 = activation_input(f_i1i3, a, p.i1i3_activation_b, c, umin, p.i1i3_threshold_frequency)
    return u2, u13


def initial_states(P) -> np.ndarray:
    """:func:`initial_state` of every record of the parameter array ``P`` (members x N_STATE), as arrays.

    Parameters
    ----------
    P : numpy.ndarray
        Parameter records, shape (members,), dtype :data:`buccalmass.params.PARAMETER_DTYPE`.

    Returns
    -------
    numpy.ndarray
        States, shape (members, N_STATE), columns as :func:`initial_state`.
    """
    fields = P.view(np.ndarray)  # plain field views (a recarray's own indexing costs microseconds per field)
    y = np.zeros((len(fields), N_STATE))
    y[:, S_X] = fields["rest_position"]
    y[:, S_A_I2] = -fields["activation_offset"]
    y[:, S_A_I1I3] = fields["i1i3_activation_floor"]
    return y


def holding_inputs(act_i2: float, act_i1i3: float, p: np.record) -> tuple[float, float]:
    """Inputs u [-] that hold the activations at ``act_i2``, ``act_i1i3`` [-] (0 to 1).

    Eq 6b is stationary at a = Act + a_0 when u = beta a / (1 - (1 - beta) a); with these
    inputs and that state, :func:`rhs_quasi_static` and :func:`rhs_full` integrate the model
    at constant activation (the equilibrium analyses of Fig 7).

    Parameters
    ----------
    act_i2, act_i1i3 : float
        Active fractions Act of I2 and I1/I3 [-], in [0, 1].
    p : numpy.record
        Parameter record (:attr:`buccalmass.params.Parameters.record`, SI units).

    Returns
    -------
    u_i2, u_i1i3 : float
        The holding inputs u [-] of I2 and I1/I3.
    """
    beta, a0 = p.activation_beta, p.activation_offset
    a2, a13 = act_i2 + a0, act_i1i3 + a0
    return beta * a2 / (1.0 - (1.0 - beta) * a2), beta * a13 / (1.0 - (1.0 - beta) * a13)


def held_state(x: float, act_i2: float, act_i1i3: float, maxwell_force: float, p: np.record) -> np.ndarray:
    """State at position ``x`` [m] at rest with activations held at ``act_*`` [-] and F_M [N].

    Parameters
    ----------
    x : float
        Sphere position X [m], anterior positive.
    act_i2, act_i1i3 : float
        Active fractions Act of I2 and I1/I3 [-], in [0, 1].
    maxwell_force : float
        Maxwell force F_M of the hinge [N].
    p : numpy.record
        Parameter record (:attr:`buccalmass.params.Parameters.record`, SI units).

    Returns
    -------
    numpy.ndarray
        The state, shape (N_STATE,): V = 0, a = Act + a_0.
    """
    y = np.zeros(N_STATE)
    y[S_X] = x
    y[S_A_I2] = act_i2 + p.activation_offset
    y[S_A_I1I3] = act_i1i3 + p.activation_offset
    y[S_FM] = maxwell_force
    return y


@njit(cache=True)
def net_force(x: float, v: float, act_i2: float, act_i1i3: float, maxwell_force: float, w: float, p) -> float:
    """Sum of the axial forces on the sphere, massless ring [N].

    ``x`` [m], ``v`` [m/s], ``act_*`` [-], ``maxwell_force`` [N], ``w`` the hinge's
    protraction-branch weight [-].

    Parameters
    ----------
    x : float
        Sphere position X [m], anterior positive.
    v : float
        Sphere velocity dX/dt [m/s].
    act_i2, act_i1i3 : float
        Active fractions Act of I2 and I1/I3 [-], in [0, 1].
    maxwell_force : float
        Maxwell force F_M of the hinge [N].
    w : float
        Weight of the hinge's protraction branch [-] (:func:`buccalmass.hinge.protraction_weight`).
    p : numpy.record
        Parameter record (:attr:`buccalmass.params.Parameters.record`, SI units).

    Returns
    -------
    float
        f_I2 + f_I1I3 + f_hinge [N], anterior positive.
    """
    f_i2, f_i1i3, f_hinge, _, _, _ = axial_forces(x, v, act_i2, act_i1i3, maxwell_force, w, p)
    return f_i2 + f_i1i3 + f_hinge


#: Widest first bracket of the velocity solve when the linearised solution is of no use [m/s].
_FIRST_WIDENING = 1e-6


@njit(cache=True)
def _solve_branch(state, x, maxwell_force, elastic, sign, g0, p):
    """Root of the net force for velocities of sign ``sign`` on one hinge branch → (v [m/s], evaluations [-]).

    g(v) = f_I2(v) + f_I1I3(v) - elastic - E1 v - F_M, with g(0) = ``g0`` of the
    sign ``sign``; g decreases with v.  Newton's method from v = 0, whose first step is the
    linearised solution -g(0)/g'(0), taken whole (on each branch the muscle terms are convex
    for v > 0 and concave for v < 0, so the Newton iterates approach the root from one side);
    from there a bracket is widened geometrically, never more than 4x past the last point with
    the sign of g0, until it holds the root, bisection as a fallback.  It ends on a Newton step
    below 1e-16 m/s + 1e-13 |v|, tested before the bracket (a converged step that rounds onto
    the bracket's end is not bisected), or on a bisection step that small.  ``evaluations``
    counts the evaluations of the muscle forces after g(0).
    """
    e1 = p.hinge_e1
    lo = 0.0  # g(lo) has the sign of ``sign``
    hi = math.nan  # g(hi) has the opposite sign, once found
    v = 0.0
    g = g0
    widen = _FIRST_WIDENING
    evaluations = 0
    for _ in range(200):
        slope = muscle_axial_force_slope(state, v, p) - e1
        step = -g / slope if slope < 0.0 else math.inf
        v_new = v + step
        if abs(step) <= 1e-16 + 1e-13 * abs(v_new):
            return v_new, evaluations
        if math.isnan(hi):
            if v == 0.0 and sign * step > 0.0 and abs(step) <= MAX_SPEED:
                widen = abs(step)  # the linearised solution
            limit = sign * max(4.0 * abs(lo), widen)
            if not (sign * v_new > 0.0) or abs(v_new) > abs(limit):
                v_new = limit
        elif not (min(lo, hi) < v_new < max(lo, hi)):
            v_new = 0.5 * (lo + hi)
        if abs(v_new - v) <= 1e-16 + 1e-13 * abs(v_new):
            return v_new, evaluations
        v = v_new
        if abs(v) > MAX_SPEED:
            return math.nan, evaluations
        f_i2, f_i1i3 = muscle_axial_forces(state, v, p)
        evaluations += 1
        g = f_i2 + f_i1i3 - elastic - e1 * v - maxwell_force
        if g == 0.0:
            return v, evaluations
        if g * sign > 0.0:
            lo = v
        else:
            hi = v
    return v, evaluations


@njit(cache=True)
def quasi_static_velocity(x: float, act_i2: float, act_i1i3: float, maxwell_force: float, p) -> float:
    """Velocity [m/s] at which the axial forces balance (massless model).

    The hinge switches branch exactly at v = 0 (Filippov): with f+ and f- the net
    force at rest on the protraction and the retraction branch,

    * f+ > 0: the sphere protracts, v > 0 solves F_net(v) = 0 on the protraction branch;
    * f- < 0: it retracts, v < 0 on the retraction branch;
    * f+ <= 0 <= f-: it sticks, v = 0 (the zone of neutral stability).

    Where both f+ > 0 and f- < 0 (the retraction spring stiffer than the
    protraction one, x_h > 19.6 mm with the defaults) the larger of |f+|, |f-|
    decides.  On each branch the net force decreases with velocity
    (force-velocity curves, dashpots), so the root is unique.  The
    velocity-independent parts (geometry, length-tension, passive and elastic
    forces) are computed once (:func:`buccalmass.forces.muscle_state`); the same
    forces as :func:`net_force`.  Returns NaN if no root is found within
    ``MAX_SPEED``.

    Parameters
    ----------
    x : float
        Sphere position X [m], anterior positive.
    act_i2, act_i1i3 : float
        Active fractions Act of I2 and I1/I3 [-], in [0, 1].
    maxwell_force : float
        Maxwell force F_M of the hinge [N].
    p : numpy.record
        Parameter record (:attr:`buccalmass.params.Parameters.record`, SI units).

    Returns
    -------
    float
        The balancing velocity [m/s]; 0 in the stick zone, NaN if none within ``MAX_SPEED``.
    """
    return quasi_static_velocity_loaded(x, act_i2, act_i1i3, maxwell_force, 0.0, 0.0, 0.0, p)


@njit(cache=True)
def quasi_static_velocity_loaded(
    x: float, act_i2: float, act_i1i3: float, maxwell_force: float, load_protracting: float, load_retracting: float, load_hold: float, p
) -> float:
    """:func:`quasi_static_velocity` with an external axial force on the odontophore (the closed loop).

    The load adds one term to the net axial force of eq 4 (anterior positive, like F1):
    ``load_protracting`` [N] while the sphere protracts (v > 0), ``load_retracting`` [N]
    while it retracts (v < 0), and at rest any reaction up to ``load_hold`` [N] against
    retraction (static friction; ``load_hold >= load_retracting``).  A prescribed force F
    is (F, F, F); a seaweed held by friction and tethered outside the mouth is
    (0, mu_k F_grasp, mu_s F_grasp) (docs/control.md, "Loads").  The load enters the
    Filippov tests exactly like the hinge's elastic force of each branch (it is
    velocity-independent on each branch), so the stick zone widens by ``load_hold``.
    Source of the term: the C++ kinetic model of the Chiel lab adds its seaweed force to
    the anterior axial force (CWRUChielLab/AplysiaFeedingKineticModel, line 979; no code copied).

    Parameters
    ----------
    x : float
        Sphere position X [m], anterior positive.
    act_i2, act_i1i3 : float
        Active fractions Act of I2 and I1/I3 [-], in [0, 1].
    maxwell_force : float
        Maxwell force F_M of the hinge [N].
    load_protracting : float
        External axial force while the sphere protracts [N], anterior positive.
    load_retracting : float
        External axial force while it retracts [N].
    load_hold : float
        Largest reaction against retraction at rest [N] (static friction).
    p : numpy.record
        Parameter record (:attr:`buccalmass.params.Parameters.record`, SI units).

    Returns
    -------
    float
        The balancing velocity [m/s] (as :func:`quasi_static_velocity`).
    """
    return quasi_static_velocity_of_state(muscle_state(x, act_i2, act_i1i3, p), x, maxwell_force, load_protracting, load_retracting,
                                          load_hold, p)


@njit(cache=True)
def quasi_static_velocity_of_state(state, x: float, maxwell_force: float, load_protracting: float, load_retracting: float,
                                   load_hold: float, p) -> float:
    """:func:`quasi_static_velocity_loaded` from the velocity-independent muscle terms ``state``
    (:func:`buccalmass.forces.muscle_state` at ``x`` [m]) [m/s]: for callers that need the
    geometry for more than the velocity (the compiled integrator's quadratures), so the ring's
    Newton solve runs once per evaluation.

    Parameters
    ----------
    state : MuscleState
        The velocity-independent muscle terms at X (:func:`buccalmass.forces.muscle_state`).
    x : float
        Sphere position X [m], anterior positive.
    maxwell_force : float
        Maxwell force F_M of the hinge [N].
    load_protracting : float
        External axial force while the sphere protracts [N], anterior positive.
    load_retracting : float
        External axial force while it retracts [N].
    load_hold : float
        Largest reaction against retraction at rest [N] (static friction).
    p : numpy.record
        Parameter record (:attr:`buccalmass.params.Parameters.record`, SI units).

    Returns
    -------
    float
        The balancing velocity [m/s] (as :func:`quasi_static_velocity`).
    """
    return quasi_static_velocity_solve(state, x, maxwell_force, load_protracting, load_retracting, load_hold, p)[0]


@njit(cache=True, inline="always")
def quasi_static_velocity_solve(state, x: float, maxwell_force: float, load_protracting: float, load_retracting: float,
                                load_hold: float, p) -> tuple[float, int]:
    """:func:`quasi_static_velocity_of_state` and the work of its root-find.

    Parameters
    ----------
    state : MuscleState
        The velocity-independent muscle terms at X (:func:`buccalmass.forces.muscle_state`).
    x : float
        Sphere position X [m], anterior positive.
    maxwell_force : float
        Maxwell force F_M of the hinge [N].
    load_protracting : float
        External axial force while the sphere protracts [N], anterior positive.
    load_retracting : float
        External axial force while it retracts [N].
    load_hold : float
        Largest reaction against retraction at rest [N] (static friction).
    p : numpy.record
        Parameter record (:attr:`buccalmass.params.Parameters.record`, SI units).

    Returns
    -------
    v : float
        The balancing velocity [m/s] (as :func:`quasi_static_velocity`).
    evaluations : int
        Evaluations of the muscle forces at v != 0 the root-find took [-] (0 in the stick zone).
    """
    xh = x - p.hinge_zero_position
    elastic_p = hinge_elastic_force(xh, 1.0, p) - load_protracting  # the load acts like a (negative) spring force
    elastic_r = hinge_elastic_force(xh, 0.0, p)
    f_i2, f_i1i3 = muscle_axial_forces(state, 0.0, p)
    f_plus = f_i2 + f_i1i3 - elastic_p - maxwell_force
    f_minus = f_i2 + f_i1i3 - elastic_r + load_hold - maxwell_force
    protract = f_plus > 0.0
    retract = f_minus < 0.0
    if protract and retract:
        protract = f_plus >= -f_minus
        retract = not protract
    if protract:
        return _solve_branch(state, x, maxwell_force, elastic_p, 1.0, f_plus, p)
    if retract:
        g0 = f_minus - load_hold + load_retracting  # kinetic value once it slips (< 0: load_retracting <= load_hold)
        return _solve_branch(state, x, maxwell_force, elastic_r - load_retracting, -1.0, g0, p)
    return 0.0, 0


@njit(cache=True)
def _common_rates(y, v, w, u_i2, u_i1i3, p, out):
    a0, beta, tau = p.activation_offset, p.activation_beta, p.activation_time_constant
    out[S_A_I2] = activation_rate(y[S_A_I2], u_i2, beta, tau, -a0)  # [1] eq 6b
    out[S_A_I1I3] = activation_rate(y[S_A_I1I3], u_i1i3, beta, tau, p.i1i3_activation_floor)  # [1] eq 6b, rest state docs/model.md
    out[S_FM] = maxwell_force_rate(y[S_X] - p.hinge_zero_position, v, y[S_FM], w, p)


@njit(cache=True)
def rhs_full(y, u_i2: float, u_i1i3: float, p):
    """dy/dt of the full (inertial) form [SI per s]; smooth hinge switch.

    Parameters
    ----------
    y : numpy.ndarray
        State [X [m], V [m/s], a_I2 [-], a_I1I3 [-], F_M [N]], shape (N_STATE,).
    u_i2, u_i1i3 : float
        Neural inputs u of I2 and I1/I3 [-] (eq 6a).
    p : numpy.record
        Parameter record (:attr:`buccalmass.params.Parameters.record`, SI units).

    Returns
    -------
    numpy.ndarray
        dy/dt, shape (N_STATE,): [m/s, m/s^2, 1/s, 1/s, N/s].
    """
    out = np.empty(N_STATE)
    x, v = y[S_X], y[S_V]
    a0 = p.activation_offset
    act_i2 = active_fraction(y[S_A_I2], a0)
    act_i1i3 = active_fraction(y[S_A_I1I3], a0)
    w = protraction_weight(v, p.hinge_switch_velocity)
    f_i2, f_i1i3, f_hinge, yy, dy, d2y = axial_forces(x, v, act_i2, act_i1i3, y[S_FM], w, p)
    m_ring = p.ring_mass
    tan_theta = x / yy
    effective_mass = p.sphere_mass - m_ring * dy * tan_theta  # [1] eq 4 denominator
    out[S_X] = v
    out[S_V] = (f_i2 + f_i1i3 + f_hinge + m_ring * d2y * v * v * tan_theta) / effective_mass  # [1] eqs 3-4
    _common_rates(y, v, w, u_i2, u_i1i3, p, out)
    return out


@njit(cache=True)
def rhs_quasi_static(y, u_i2: float, u_i1i3: float, p):
    """dy/dt of the quasi-static (massless) form [SI per s]; exact hinge switch; dy[S_V]/dt = 0.

    Parameters
    ----------
    y : numpy.ndarray
        State [X [m], V [m/s], a_I2 [-], a_I1I3 [-], F_M [N]], shape (N_STATE,).
    u_i2, u_i1i3 : float
        Neural inputs u of I2 and I1/I3 [-] (eq 6a).
    p : numpy.record
        Parameter record (:attr:`buccalmass.params.Parameters.record`, SI units).

    Returns
    -------
    numpy.ndarray
        dy/dt, shape (N_STATE,): [m/s, 0, 1/s, 1/s, N/s].
    """
    out = np.empty(N_STATE)
    a0 = p.activation_offset
    v = quasi_static_velocity(y[S_X], active_fraction(y[S_A_I2], a0), active_fraction(y[S_A_I1I3], a0), y[S_FM], p)
    out[S_X] = v
    out[S_V] = 0.0
    _common_rates(y, v, protraction_weight(v, 0.0), u_i2, u_i1i3, p, out)
    return out


@njit(cache=True)
def rhs_quasi_static_loaded(y, u_i2: float, u_i1i3: float, load_protracting: float, load_retracting: float, load_hold: float, p):
    """:func:`rhs_quasi_static` with an external load on the odontophore [SI per s]
    (:func:`quasi_static_velocity_loaded` for the meaning of the three load values [N]).

    Parameters
    ----------
    y : numpy.ndarray
        State [X [m], V [m/s], a_I2 [-], a_I1I3 [-], F_M [N]], shape (N_STATE,).
    u_i2, u_i1i3 : float
        Neural inputs u of I2 and I1/I3 [-] (eq 6a).
    load_protracting : float
        External axial force while the sphere protracts [N], anterior positive.
    load_retracting : float
        External axial force while it retracts [N].
    load_hold : float
        Largest reaction against retraction at rest [N] (static friction).
    p : numpy.record
        Parameter record (:attr:`buccalmass.params.Parameters.record`, SI units).

    Returns
    -------
    numpy.ndarray
        dy/dt, shape (N_STATE,): [m/s, 0, 1/s, 1/s, N/s].
    """
    out = np.empty(N_STATE)
    a0 = p.activation_offset
    v = quasi_static_velocity_loaded(
        y[S_X], active_fraction(y[S_A_I2], a0), active_fraction(y[S_A_I1I3], a0), y[S_FM], load_protracting, load_retracting, load_hold, p
    )
    out[S_X] = v
    out[S_V] = 0.0
    _common_rates(y, v, protraction_weight(v, 0.0), u_i2, u_i1i3, p, out)
    return out


@njit(cache=True)
def rhs_full_at(y, u_i2: float, u_i1i3: float, rows):
    """:func:`rhs_full` with the parameters as a one-element array (:attr:`Parameters.row`): fast from Python.

    Parameters
    ----------
    y : numpy.ndarray
        State [X [m], V [m/s], a_I2 [-], a_I1I3 [-], F_M [N]], shape (N_STATE,).
    u_i2, u_i1i3 : float
        Neural inputs u of I2 and I1/I3 [-] (eq 6a).
    rows : numpy.ndarray
        Parameter records, shape (1,) (:attr:`buccalmass.params.Parameters.row`).

    Returns
    -------
    numpy.ndarray
        dy/dt, shape (N_STATE,), as :func:`rhs_full`.
    """
    return rhs_full(y, u_i2, u_i1i3, rows[0])


@njit(cache=True)
def rhs_quasi_static_at(y, u_i2: float, u_i1i3: float, rows):
    """:func:`rhs_quasi_static` with the parameters as a one-element array (:attr:`Parameters.row`): fast from Python.

    Parameters
    ----------
    y : numpy.ndarray
        State [X [m], V [m/s], a_I2 [-], a_I1I3 [-], F_M [N]], shape (N_STATE,).
    u_i2, u_i1i3 : float
        Neural inputs u of I2 and I1/I3 [-] (eq 6a).
    rows : numpy.ndarray
        Parameter records, shape (1,) (:attr:`buccalmass.params.Parameters.row`).

    Returns
    -------
    numpy.ndarray
        dy/dt, shape (N_STATE,), as :func:`rhs_quasi_static`.
    """
    return rhs_quasi_static(y, u_i2, u_i1i3, rows[0])


@njit(cache=True)
def state_velocity(y, full: bool, p) -> float:
    """The sphere's velocity in state ``y`` [m/s]: y[S_V] (full) or the force balance.

    Parameters
    ----------
    y : numpy.ndarray
        State [X [m], V [m/s], a_I2 [-], a_I1I3 [-], F_M [N]], shape (N_STATE,).
    full : bool
        True for the full (inertial) form, False for the quasi-static form.
    p : numpy.record
        Parameter record (:attr:`buccalmass.params.Parameters.record`, SI units).

    Returns
    -------
    float
        Sphere velocity [m/s].
    """
    if full:
        return y[S_V]
    a0 = p.activation_offset
    return quasi_static_velocity(y[S_X], active_fraction(y[S_A_I2], a0), active_fraction(y[S_A_I1I3], a0), y[S_FM], p)


#: Output names of the columns of :func:`sample_outputs`, in order (units in :mod:`buccalmass.schema`).
SAMPLE_COLUMNS = (
    "v_m_s",
    "y_m",
    "r_m",
    "act_i2",
    "act_i1i3",
    "f_i2_n",
    "f_i1i3_n",
    "f_hinge_n",
    "i2_length_ratio",
    "i1i3_length_ratio",
    "f_i1i3_active_n",
)


@njit(cache=True)
def sample_outputs(states, full: bool, p):
    """Derived quantities at each row of ``states`` (n x N_STATE).

    Returns an (n x 11) array with the columns named by :data:`SAMPLE_COLUMNS`:
    v [m/s], Y [m], r [m], Act_I2 [-], Act_I1I3 [-], f_i2 [N], f_i1i3 [N],
    f_hinge [N], l_I2/L_opt [-], l_I1I3/L_opt [-], and the active part of f_i1i3 [N]
    (:func:`buccalmass.forces.i1i3_active_axial_force`).  In the quasi-static
    form's stick zone (v = 0) the hinge force is the reaction that balances the muscles.

    Parameters
    ----------
    states : numpy.ndarray
        States, shape (n, N_STATE).
    full : bool
        True for the full (inertial) form, False for the quasi-static form.
    p : numpy.record
        Parameter record (:attr:`buccalmass.params.Parameters.record`, SI units).

    Returns
    -------
    numpy.ndarray
        Shape (n, len(SAMPLE_COLUMNS)), units as listed above.
    """
    out = np.empty((states.shape[0], len(SAMPLE_COLUMNS)))
    sample_outputs_into(states, full, p, out)
    return out


@njit(cache=True)
def sample_outputs_into(states, full: bool, p, out) -> None:
    """:func:`sample_outputs` written into ``out`` (n x 11, e.g. a view of a larger array).

    Parameters
    ----------
    states : numpy.ndarray
        States, shape (n, N_STATE).
    full : bool
        True for the full (inertial) form, False for the quasi-static form.
    p : numpy.record
        Parameter record (:attr:`buccalmass.params.Parameters.record`, SI units).
    out : numpy.ndarray
        Written in place, shape (n, len(SAMPLE_COLUMNS)).
    """
    n = states.shape[0]
    for i in range(n):
        y = states[i]
        sample_row_into(y, state_velocity(y, full, p), full, 0.0, p, out[i])


@njit(cache=True)
def sample_row_into(y, v: float, full: bool, load: float, p, row) -> None:
    """The :data:`SAMPLE_COLUMNS` of one state ``y`` at velocity ``v`` [m/s] into ``row`` (11).

    ``full``: the inertial form (smooth hinge switch); else quasi-static, where at v = 0 (the
    Filippov stick zone) the hinge force is the reaction that balances the muscles and the
    external ``load`` [N] (0 in the open loop; the closed loop's load on the odontophore).
    The one place that computes the derived outputs of a state, for the open and the closed loop.

    Parameters
    ----------
    y : numpy.ndarray
        State [X [m], V [m/s], a_I2 [-], a_I1I3 [-], F_M [N]], shape (N_STATE,).
    v : float
        Sphere velocity dX/dt [m/s].
    full : bool
        True for the full (inertial) form, False for the quasi-static form.
    load : float
        External axial force on the odontophore [N] (quasi-static stick zone only).
    p : numpy.record
        Parameter record (:attr:`buccalmass.params.Parameters.record`, SI units).
    row : numpy.ndarray
        Written in place, shape (len(SAMPLE_COLUMNS),).
    """
    a0 = p.activation_offset
    act_i2 = active_fraction(y[S_A_I2], a0)
    act_i1i3 = active_fraction(y[S_A_I1I3], a0)
    w = protraction_weight(v, p.hinge_switch_velocity if full else 0.0)
    state = muscle_state(y[S_X], act_i2, act_i1i3, p)  # its geometry is kinematics(x): no second call
    f_i2, f_i1i3, f_hinge, _, _, _ = axial_forces(y[S_X], v, act_i2, act_i1i3, y[S_FM], w, p)
    if not full and v == 0.0:
        # stuck in the Filippov zone: the hinge supplies whatever force holds the sphere,
        # between its retraction- and protraction-branch values
        f_hinge = -(f_i2 + f_i1i3) - load
    row[0] = v
    row[1] = state.y
    row[2] = state.r
    row[3] = act_i2
    row[4] = act_i1i3
    row[5] = f_i2
    row[6] = f_i1i3
    row[7] = f_hinge
    row[8] = state.l_i2
    row[9] = state.l_i1i3
    row[10] = i1i3_active_axial_force(state, v, p)
