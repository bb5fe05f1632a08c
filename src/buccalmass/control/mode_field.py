"""The closed loop's vector field in one mode of the hybrid system, compiled: the field, its
Jacobian and the switching functions that end the mode.

The continuous state (docs/cycles.md, "The hybrid system")

    u = [X, a_I2, a_I1I3, F_M, g, c_1 .. c_k, eps]      (m, -, -, N, -, s ..., N)

is the quasi-static form's state without V (algebraic), the grasp g, the clocks c_i of the
neurons a timer reads (c' = 1) and the load's magnitude eps (eps' = 0).  A *mode* fixes the
controller's motor outputs, the hinge's branch (``mech``: PROTRACT, STICK, RETRACT; the Filippov
rule of :func:`buccalmass.dynamics.quasi_static_velocity_loaded`) and whether each activation
sits on its lower bound (eq 6b's a >= floor).  In a mode the field is the model's own equations
(the physics functions the engine calls): the velocity is the root of the force balance on the
mode's hinge branch, continued smoothly past v = 0 (the mode's boundary) so that differences at
a boundary stay on one branch.  The Jacobian is by central differences of that field, compiled.

The switching functions of a mode are negative until their event: the comparators'
(:func:`buccalmass.control.logic.switching`), the hinge's (leaving protraction: -f+; leaving the
stick zone forward: f+, backward: -f-; leaving retraction: f-) and the activations' bounds
(floor - a).  The compiled integrator (:mod:`buccalmass.control.variational`) locates the first
zero of their maximum.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..dynamics import activation_inputs
from ..forces import muscle_axial_force_slope, muscle_axial_forces, muscle_state
from ..hinge import hinge_elastic_force, maxwell_force_rate
from ..muscle import active_fraction
from .loads import grasp_rate
from .logic import N_LOOP_STATE, load_values, signal_values, switching

__all__ = ["PROTRACT", "STICK", "RETRACT", "EVENT_OFFSET", "N_HINGE_BOUND_FUNCTIONS", "mode_field", "mode_field_jacobian",
           "mode_velocity", "branch_forces", "loop_state", "switching_functions", "largest_switching_function"]

PROTRACT, STICK, RETRACT = 1, 0, -1
#: Events fire when a switching function exceeds this [its unit: BML, N, -] rather than 0, so that
#: one resting exactly at 0 (the net force at rest with the muscles silent) is not a crossing.
EVENT_OFFSET = 1e-13
#: Largest speed of the velocity solve [m/s] (as :data:`buccalmass.dynamics.MAX_SPEED`).
MAX_SPEED = 10.0
#: Switching functions after the comparators': the hinge's two, the two activations' bounds.
N_HINGE_BOUND_FUNCTIONS = 4


@njit(cache=True)
def _balance(state, v, elastic, fm, p):
    f2, f13 = muscle_axial_forces(state, v, p)
    return f2 + f13 - elastic - p.hinge_e1 * v - fm


@njit(cache=True)
def _branch_velocity(state, elastic, fm, p):
    """Root v [m/s] of the force balance on one hinge branch (``elastic`` its spring force less
    the load [N]), for v of either sign: the branch continued past v = 0, where it is a mode's
    boundary.  The balance decreases with v; safeguarded Newton in a bracket."""
    g0 = _balance(state, 0.0, elastic, fm, p)
    if g0 == 0.0:
        return 0.0
    if g0 > 0.0:
        lo, hi = 0.0, 1e-6
        while _balance(state, hi, elastic, fm, p) > 0.0:
            lo = hi
            hi *= 4.0
            if hi > MAX_SPEED:
                return math.nan
    else:
        lo, hi = -1e-6, 0.0
        while _balance(state, lo, elastic, fm, p) < 0.0:
            hi = lo
            lo *= 4.0
            if lo < -MAX_SPEED:
                return math.nan
    v = 0.5 * (lo + hi)
    for _ in range(100):
        g = _balance(state, v, elastic, fm, p)
        if g > 0.0:
            lo = v
        else:
            hi = v
        slope = muscle_axial_force_slope(state, v, p) - p.hinge_e1
        v_new = v - g / slope if slope < 0.0 else 0.5 * (lo + hi)
        if not (lo < v_new < hi):
            v_new = 0.5 * (lo + hi)
        if abs(v_new - v) <= 1e-17 + 1e-14 * abs(v_new) or hi - lo <= 1e-17 + 1e-15 * abs(v):
            return v_new
        v = v_new
    return v


@njit(cache=True)
def _loads(u, n, load_kind, lp, mag_index, attached):
    """(protracting, retracting, hold) load [N] with the magnitude eps = u[n-1] [N]."""
    q = lp.copy()
    if mag_index >= 0:
        q[mag_index] = u[n - 1]
    g = min(max(u[4], 0.0), 1.0)
    return load_values(load_kind, q, 1e30, g, attached)


@njit(cache=True)
def branch_forces(u, fargs):
    """The net force at rest on the protraction and on the retraction branch, with the load.

    The Filippov tests of :func:`buccalmass.dynamics.quasi_static_velocity_loaded`.

    Parameters
    ----------
    u : ndarray
        The continuous state (module docstring) [SI].
    fargs : tuple
        The mode's arguments (:meth:`buccalmass.control.hybrid.HybridLoop.args`).

    Returns
    -------
    tuple of float
        (f+, f-) [N].
    """
    n, p = fargs[0], fargs[13]
    load_kind, lp, mag_index, attached = fargs[8], fargs[9], fargs[10], fargs[11]
    a0 = p.activation_offset
    x = u[0]
    l_p, l_r, l_h = _loads(u, n, load_kind, lp, mag_index, attached)
    state = muscle_state(x, active_fraction(u[1], a0), active_fraction(u[2], a0), p)
    f2, f13 = muscle_axial_forces(state, 0.0, p)
    xh = x - p.hinge_zero_position
    f_plus = f2 + f13 - (hinge_elastic_force(xh, 1.0, p) - l_p) - u[3]
    f_minus = f2 + f13 - hinge_elastic_force(xh, 0.0, p) + l_h - u[3]
    return f_plus, f_minus


@njit(cache=True)
def mode_velocity(u, fargs):
    """The sphere's velocity in the mode: 0 when stuck, else the root on the mode's hinge branch.

    Parameters
    ----------
    u : ndarray
        The continuous state [SI].
    fargs : tuple
        The mode's arguments (:meth:`buccalmass.control.hybrid.HybridLoop.args`).

    Returns
    -------
    float
        V [m/s].
    """
    n, mech, p = fargs[0], fargs[2], fargs[13]
    load_kind, lp, mag_index, attached = fargs[8], fargs[9], fargs[10], fargs[11]
    if mech == STICK:
        return 0.0
    a0 = p.activation_offset
    l_p, l_r, l_h = _loads(u, n, load_kind, lp, mag_index, attached)
    x = u[0]
    state = muscle_state(x, active_fraction(u[1], a0), active_fraction(u[2], a0), p)
    xh = x - p.hinge_zero_position
    if mech == PROTRACT:
        return _branch_velocity(state, hinge_elastic_force(xh, 1.0, p) - l_p, u[3], p)
    return _branch_velocity(state, hinge_elastic_force(xh, 0.0, p) - l_r, u[3], p)


@njit(cache=True)
def mode_field(u, fargs, out):
    """du/dt in one mode (module docstring), into ``out``.

    Parameters
    ----------
    u : ndarray
        The continuous state [SI].
    fargs : tuple
        (n, n_clk, mech, pin2, pin13, f_I2 [Hz], f_I1I3 [Hz], grasp command [-], load kind,
        load parameters, index of the magnitude among them (-1 none), seaweed held, grasp time
        constant [s], parameter record): :meth:`buccalmass.control.hybrid.HybridLoop.args`.
    out : ndarray
        Output, size n [state units per s].
    """
    n, n_clk, mech, pin2, pin13 = fargs[0], fargs[1], fargs[2], fargs[3], fargs[4]
    f2hz, f13hz, gcmd, grasp_tau, p = fargs[5], fargs[6], fargs[7], fargs[12], fargs[13]
    v = mode_velocity(u, fargs)
    u2, u13 = activation_inputs(f2hz, f13hz, p)
    beta, tau = p.activation_beta, p.activation_time_constant
    w = 1.0 if mech == PROTRACT else (0.0 if mech == RETRACT else 0.5)  # hinge.protraction_weight(v, 0) of the mode
    out[0] = v
    out[1] = 0.0 if pin2 else (u2 - (beta + (1.0 - beta) * u2) * u[1]) / tau  # [1] eq 6b, off its bound
    out[2] = 0.0 if pin13 else (u13 - (beta + (1.0 - beta) * u13) * u[2]) / tau  # [1] eq 6b
    out[3] = maxwell_force_rate(u[0] - p.hinge_zero_position, v, u[3], w, p)
    out[4] = grasp_rate(u[4], gcmd, grasp_tau)
    for i in range(n_clk):
        out[5 + i] = 1.0
    out[n - 1] = 0.0


@njit(cache=True)
def mode_field_jacobian(u, fargs, steps, f0, jac):
    """The field and its Jacobian by central differences, into ``f0`` and ``jac`` (the clocks'
    columns are 0: no rate depends on a clock).

    Parameters
    ----------
    u : ndarray
        The continuous state [SI].
    fargs : tuple
        The mode's arguments (:func:`mode_field`).
    steps : ndarray
        Difference step per component [state units].
    f0 : ndarray
        Output: du/dt (n) [state units per s].
    jac : ndarray
        Output: d(du/dt)/du (n x n) [1/s in state units].
    """
    n = u.size
    n_clk = fargs[1]
    mode_field(u, fargs, f0)
    up = u.copy()
    fp = np.empty(n)
    fm = np.empty(n)
    for j in range(n):
        if 5 <= j < 5 + n_clk:  # the field does not depend on the clocks (c' = 1)
            for i in range(n):
                jac[i, j] = 0.0
            continue
        h = steps[j]
        up[j] = u[j] + h
        mode_field(up, fargs, fp)
        up[j] = u[j] - h
        mode_field(up, fargs, fm)
        up[j] = u[j]
        for i in range(n):
            jac[i, j] = (fp[i] - fm[i]) / (2.0 * h)


@njit(cache=True)
def loop_state(u, fargs):
    """The engine's closed-loop state [X, V, a_I2, a_I1I3, F_M, g] of ``u`` (V of the mode).

    Parameters
    ----------
    u : ndarray
        The continuous state [SI].
    fargs : tuple
        The mode's arguments (:func:`mode_field`).

    Returns
    -------
    ndarray
        [m, m/s, -, -, N, -].
    """
    y = np.empty(N_LOOP_STATE)
    y[0] = u[0]
    y[1] = mode_velocity(u, fargs)
    y[2] = u[1]
    y[3] = u[2]
    y[4] = u[3]
    y[5] = u[4]
    return y


@njit(cache=True)
def _effective_load_parameters(u, fargs):
    """The load's parameters with the magnitude eps = u[n-1] [N] in its place."""
    n, lp, mag_index = fargs[0], fargs[9], fargs[10]
    q = lp.copy()
    if mag_index >= 0:
        q[mag_index] = u[n - 1]
    return q


@njit(cache=True)
def comparator_signals(t, u, fargs, sargs, out):
    """Each comparator's signal at (t, u) (:func:`buccalmass.control.logic.signal_values`), into ``out``.

    Parameters
    ----------
    t : float
        Time [s].
    u : ndarray
        The continuous state [SI].
    fargs : tuple
        The mode's arguments (:func:`mode_field`).
    sargs : tuple
        The mode's switching arguments (:meth:`buccalmass.control.hybrid.HybridLoop.switch_args`):
        comparator states, signal codes, signal arguments, clock neurons, the neurons' last
        changes [s], whether a signal needs the mechanics, signs, on and off thresholds
        [signal units], the activations' floors [-].
    out : ndarray
        Output: one value per comparator [signal units].
    """
    n, load_kind, attached, p = fargs[0], fargs[8], fargs[11], fargs[13]
    comp_signal, comp_arg, clock_neurons, base, mech_needed = sargs[1], sargs[2], sargs[3], sargs[4], sargs[5]
    y = loop_state(u, fargs)
    last_change = base.copy()
    for i in range(clock_neurons.size):
        last_change[clock_neurons[i]] = t - u[5 + i]
    signal_values(t, y, comp_signal, comp_arg, last_change, mech_needed, load_kind, _effective_load_parameters(u, fargs),
                  attached, p, out)


@njit(cache=True)
def switching_functions(t, u, fargs, sargs, out):
    """All switching functions of the mode at (t, u), negative until their event, into ``out``.

    Order: the comparators, then the hinge's (leaving protraction: -f+; leaving the stick zone
    forward: f+, backward: -f-; leaving retraction: f-), then the bounds (floor - a) of free
    activations; -1 where one does not apply.

    Parameters
    ----------
    t : float
        Time [s].
    u : ndarray
        The continuous state [SI].
    fargs : tuple
        The mode's arguments (:func:`mode_field`).
    sargs : tuple
        The mode's switching arguments (:func:`comparator_signals`).
    out : ndarray
        Output: comparators + :data:`N_HINGE_BOUND_FUNCTIONS` values [signal units, N, -].
    """
    mech, pin2, pin13 = fargs[2], fargs[3], fargs[4]
    comp_state, sign, on, off, floor2, floor13 = sargs[0], sargs[6], sargs[7], sargs[8], sargs[9], sargs[10]
    n_c = comp_state.size
    for j in range(out.size):
        out[j] = -1.0
    sig = np.empty(n_c)
    comparator_signals(t, u, fargs, sargs, sig)
    for j in range(n_c):
        out[j] = switching(sign[j], on[j], off[j], comp_state[j], sig[j])
    fp, fm = branch_forces(u, fargs)
    if mech == PROTRACT:
        out[n_c] = -fp
    elif mech == STICK:
        out[n_c] = fp
        out[n_c + 1] = -fm
    else:
        out[n_c + 1] = fm
    if not pin2:
        out[n_c + 2] = floor2 - u[1]
    if not pin13:
        out[n_c + 3] = floor13 - u[2]


@njit(cache=True)
def largest_switching_function(t, ye, gargs):
    """The event function of a mode for :func:`buccalmass.dopri.integrate`: the largest switching
    function less :data:`EVENT_OFFSET` (so the first to cross is the event).

    Parameters
    ----------
    t : float
        Time [s].
    ye : ndarray
        The integrator's vector, its first n components the state [SI].
    gargs : tuple
        (fargs, sargs, scratch of comparators + 4 values).

    Returns
    -------
    float
        [signal units, N or -].
    """
    fargs, sargs, scratch = gargs
    n = fargs[0]
    switching_functions(t, ye[:n], fargs, sargs, scratch)
    return np.max(scratch) - EVENT_OFFSET
