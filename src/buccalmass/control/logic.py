"""The controller's update, compiled: signals -> comparators -> Boolean neurons -> motor outputs.

Pure numba functions of arrays (no Python objects), shared by the compiled kernel
(:mod:`buccalmass.control.kernel`) and the SciPy reference (:mod:`buccalmass.control.reference`),
so both paths run the same logic and differ only in the integrator.

Closed-loop state y (6 values): the model's state of :mod:`buccalmass.dynamics`
[X, V, a_I2, a_I1I3, F_M] and the grasp state g [-].

Update semantics ("event"): at an event (a comparator crossing, located on the integrator's
dense output, or a schedule breakpoint) every comparator whose switching function is
positive flips; then all neurons are evaluated synchronously from the previous sweep's values
(as Webster-Wood et al. 2020 update theirs), and the sweep is repeated until nothing changes;
then the comparators (timers included) are refreshed and the whole repeats until neither
changes.  No fixed point within :data:`MAX_SWEEPS` sweeps is ``chattering``.  Webster-Wood et
al. sweep once every 0.05 s, so each of their connections carries a 0.05 s delay; here the
sweeps take no time (docs/control.md).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ..dynamics import N_STATE, activation_inputs, S_A_I1I3, S_A_I2, S_FM, S_X, quasi_static_velocity_loaded, rhs_quasi_static_loaded
from ..forces import axial_forces, i1i3_active_axial_force, muscle_state
from ..hinge import protraction_weight
from ..muscle import active_fraction
from .loads import grasp_rate, prescribed_load, retraction_pull, seaweed_load, tether_tension
from .spec import LOAD_RAMP, LOAD_SEAWEED, SIG_ACT_I1I3, SIG_ACT_I2, SIG_F_I1I3, SIG_GRASP, SIG_LOAD, SIG_TIME_IN_STATE, SIG_V, SIG_X

#: Index of the grasp state in the closed-loop state vector.
S_GRASP = N_STATE
N_LOOP_STATE = N_STATE + 1
#: Largest number of synchronous sweeps of the neurons before a run is declared chattering.
MAX_SWEEPS = 32


@njit(cache=True)
def load_values(kind: int, lp, t: float, grasp: float, attached: bool):
    """(protracting, retracting, hold) load [N] at time ``t`` [s] (:mod:`buccalmass.control.loads`).

    Parameters
    ----------
    kind : int
        ``LOAD_NONE``, ``LOAD_RAMP`` or ``LOAD_SEAWEED``.
    lp : numpy.ndarray
        The load's parameters, shape (8,): force [N], ramp start [s], ramp end [s], grasp force
        [N], mu_s [-], mu_k [-], 0, 0 (:attr:`CompiledController.load_params`).
    t : float
        Time [s].
    grasp : float
        Grasper closure g [-], in [0, 1].
    attached : bool
        Whether a seaweed is still attached.

    Returns
    -------
    protracting, retracting, hold : float
        The load [N] (:func:`buccalmass.dynamics.quasi_static_velocity_loaded`).
    """
    if kind == LOAD_RAMP:
        return prescribed_load(t, grasp, lp[0], lp[1], lp[2])
    if kind == LOAD_SEAWEED:
        return seaweed_load(grasp, lp[3], lp[4], lp[5], attached)
    return 0.0, 0.0, 0.0


@njit(cache=True)
def loop_rates(t, y, f_i2, f_i1i3, grasp_cmd, load_kind, lp, attached, grasp_tau, p, out):
    """dy/dt of the closed-loop state at time ``t`` [s] with the motor outputs held [Hz, Hz, -].

    Parameters
    ----------
    t : float
        Time [s].
    y : numpy.ndarray
        Closed-loop state [X [m], V [m/s], a_I2 [-], a_I1I3 [-], F_M [N], g [-]], shape (6,).
    f_i2, f_i1i3 : float
        Motor outputs: stimulation frequencies [Hz].
    grasp_cmd : float
        Commanded grasper closure [-].
    load_kind : int
        The load's kind (:func:`load_values`).
    lp : numpy.ndarray
        The load's parameters, shape (8,).
    attached : bool
        Whether a seaweed is still attached.
    grasp_tau : float
        Time constant of the grasp state [s].
    p : numpy.record
        Parameter record (:attr:`buccalmass.params.Parameters.record`, SI units).
    out : numpy.ndarray
        dy/dt, written in place, shape (6,): [m/s, 0, 1/s, 1/s, N/s, 1/s].
    """
    g = min(max(y[S_GRASP], 0.0), 1.0)
    l_p, l_r, l_h = load_values(load_kind, lp, t, g, attached)
    u2, u13 = activation_inputs(f_i2, f_i1i3, p)
    d = rhs_quasi_static_loaded(y[:N_STATE], u2, u13, l_p, l_r, l_h, p)
    for i in range(N_STATE):
        out[i] = d[i]
    out[S_GRASP] = grasp_rate(y[S_GRASP], grasp_cmd, grasp_tau)


@njit(cache=True)
def mechanics(t, y, load_kind, lp, attached, p):
    """(v [m/s], f_I1I3 [N], load [N], f_I1I3 active part [N]) in state ``y`` at ``t``.

    Parameters
    ----------
    t : float
        Time [s].
    y : numpy.ndarray
        Closed-loop state, shape (6,).
    load_kind : int
        The load's kind (:func:`load_values`).
    lp : numpy.ndarray
        The load's parameters, shape (8,).
    attached : bool
        Whether a seaweed is still attached.
    p : numpy.record
        Parameter record (SI units).

    Returns
    -------
    v : float
        Sphere velocity [m/s] (quasi-static force balance with the load).
    f_i1i3 : float
        I1/I3's axial force [N].
    load : float
        The force the load carries [N].
    f_i1i3_active : float
        The active part of I1/I3's axial force [N].
    """
    a0 = p.activation_offset
    x = y[S_X]
    a2 = active_fraction(y[S_A_I2], a0)
    a13 = active_fraction(y[S_A_I1I3], a0)
    g = min(max(y[S_GRASP], 0.0), 1.0)
    l_p, l_r, l_h = load_values(load_kind, lp, t, g, attached)
    v = quasi_static_velocity_loaded(x, a2, a13, y[S_FM], l_p, l_r, l_h, p)
    w = protraction_weight(v, 0.0)
    f13 = axial_forces(x, v, a2, a13, y[S_FM], w, p)[1]
    f13_active = i1i3_active_axial_force(muscle_state(x, a2, a13, p), v, p)
    if load_kind == LOAD_RAMP:
        load = l_p
    elif load_kind == LOAD_SEAWEED:
        load = tether_tension(v, retraction_pull(x, a2, a13, y[S_FM], p), l_r, l_h) if l_h > 0.0 else 0.0
    else:
        load = 0.0
    return v, f13, load, f13_active


@njit(cache=True)
def signal_values(t, y, comp_signal, comp_arg, last_change, needs_mechanics, load_kind, lp, attached, p, out):
    """Value of each comparator's signal in state ``y`` at time ``t`` [signal units].

    Parameters
    ----------
    t : float
        Time [s].
    y : numpy.ndarray
        Closed-loop state, shape (6,).
    comp_signal : numpy.ndarray
        Each comparator's signal code (``SIG_*``), shape (n_c,).
    comp_arg : numpy.ndarray
        Each comparator's timer neuron index (else -1), shape (n_c,).
    last_change : numpy.ndarray
        Time of each neuron's last change [s], shape (n_n,).
    needs_mechanics : bool
        Whether any signal needs :func:`mechanics` (:func:`needs_mechanics`).
    load_kind : int
        The load's kind.
    lp : numpy.ndarray
        The load's parameters, shape (8,).
    attached : bool
        Whether a seaweed is still attached.
    p : numpy.record
        Parameter record (SI units).
    out : numpy.ndarray
        Written in place, shape (n_c,): x [BML], v [BML/s], Act [-], f_I1I3 [N], load [N],
        g [-], time in state [s] or time [s].
    """
    v = 0.0
    f13 = 0.0
    load = 0.0
    if needs_mechanics:
        v, f13, load, _ = mechanics(t, y, load_kind, lp, attached, p)
    bml = p.buccal_mass_length
    a0 = p.activation_offset
    for j in range(comp_signal.size):
        code = comp_signal[j]
        if code == SIG_X:
            out[j] = (y[S_X] - p.rest_position) / bml
        elif code == SIG_V:
            out[j] = v / bml
        elif code == SIG_ACT_I2:
            out[j] = active_fraction(y[S_A_I2], a0)
        elif code == SIG_ACT_I1I3:
            out[j] = active_fraction(y[S_A_I1I3], a0)
        elif code == SIG_F_I1I3:
            out[j] = f13
        elif code == SIG_LOAD:
            out[j] = load
        elif code == SIG_GRASP:
            out[j] = y[S_GRASP]
        elif code == SIG_TIME_IN_STATE:
            out[j] = t - last_change[comp_arg[j]]
        else:  # SIG_TIME
            out[j] = t


@njit(cache=True)
def switching(sign: float, on: float, off: float, state: int, s: float) -> float:
    """Switching function of a comparator: it flips when this becomes > 0 [signal units].

    Parameters
    ----------
    sign : float
        +1 for an ``above`` comparator, -1 for ``below``.
    on, off : float
        Thresholds for switching on and off [signal units].
    state : int
        The comparator's state (0 off, 1 on).
    s : float
        The signal's value [signal units].

    Returns
    -------
    float
        sign (s - on) when off, sign (off - s) when on.
    """
    if state == 0:
        return sign * (s - on)
    return sign * (off - s)


@njit(cache=True)
def init_comparators(sig, comp_sign, thr_on, comp_state):
    """Comparator states consistent with the signals at the start: on iff past ``on``.

    Parameters
    ----------
    sig : numpy.ndarray
        Signal values, shape (n_c,) [signal units].
    comp_sign : numpy.ndarray
        +1 (above) or -1 (below), shape (n_c,).
    thr_on : numpy.ndarray
        On thresholds, shape (n_c,) [signal units].
    comp_state : numpy.ndarray
        Written in place, shape (n_c,), int8.
    """
    for j in range(sig.size):
        comp_state[j] = 1 if comp_sign[j] * (sig[j] - thr_on[j]) > 0.0 else 0


@njit(cache=True)
def refresh_comparators(sig, comp_sign, thr_on, thr_off, comp_state) -> int:
    """Flip every comparator whose switching function is positive; number flipped.

    Parameters
    ----------
    sig : numpy.ndarray
        Signal values, shape (n_c,) [signal units].
    comp_sign : numpy.ndarray
        +1 (above) or -1 (below), shape (n_c,).
    thr_on, thr_off : numpy.ndarray
        On and off thresholds, shape (n_c,) [signal units].
    comp_state : numpy.ndarray
        Updated in place, shape (n_c,), int8.

    Returns
    -------
    int
        Number of comparators flipped.
    """
    flips = 0
    for j in range(sig.size):
        if switching(comp_sign[j], thr_on[j], thr_off[j], comp_state[j], sig[j]) > 0.0:
            comp_state[j] = 1 - comp_state[j]
            flips += 1
    return flips


@njit(cache=True)
def update_neurons(comp_state, neurons, inputs_now, terms, term_owner) -> int:
    """Evaluate the neurons in synchronous sweeps (each from the previous sweep's values) until none changes.

    ``neurons`` (int8) is updated in place.  Returns the number of sweeps, or -1 if no
    fixed point was reached within :data:`MAX_SWEEPS` (chattering).

    Parameters
    ----------
    comp_state : numpy.ndarray
        Comparator states, shape (n_c,), int8.
    neurons : numpy.ndarray
        Neuron values, shape (n_n,), int8; updated in place.
    inputs_now : numpy.ndarray
        Sensory input values, shape (n_in,), int8.
    terms : numpy.ndarray
        Products of literals, shape (n_terms, n_lit), int8 (+1 literal, -1 negated, 0 absent,
        2 both the literal and its negation, ``a & !a``: the product is never true; codes and
        literal layout of :class:`~buccalmass.control.spec.CompiledController`).
    term_owner : numpy.ndarray
        The neuron of each product, shape (n_terms,).

    Returns
    -------
    int
        Number of sweeps, or -1 (chattering).
    """
    n_c = comp_state.size
    n_n = neurons.size
    n_t, n_lit = terms.shape
    lits = np.empty(n_lit, dtype=np.int8)
    new = np.zeros(n_n, dtype=np.int8)
    for j in range(n_c):
        lits[j] = comp_state[j]
    for j in range(n_n):
        lits[n_c + j] = neurons[j]
    for j in range(inputs_now.size):
        lits[n_c + n_n + j] = inputs_now[j]
    lits[n_lit - 1] = 1
    for sweep in range(MAX_SWEEPS):
        for k in range(n_n):
            new[k] = 0
        for i in range(n_t):
            k = term_owner[i]
            if new[k]:
                continue
            ok = True
            for j in range(n_lit):
                c = terms[i, j]
                if c == 0:
                    continue
                if c == 2 or (c == 1 and lits[j] == 0) or (c == -1 and lits[j] == 1):
                    ok = False
                    break
            if ok:
                new[k] = 1
        changed = False
        for k in range(n_n):
            if new[k] != lits[n_c + k]:
                lits[n_c + k] = new[k]
                changed = True
        if not changed:
            for k in range(n_n):
                neurons[k] = new[k]
            return sweep + 1
    for k in range(n_n):
        neurons[k] = lits[n_c + k]
    return -1


@njit(cache=True)
def motor_outputs(neurons, motor):
    """(I2 [Hz], I1/I3 [Hz], grasp command [-]) of the active neurons (summed; grasp capped at 1).

    Parameters
    ----------
    neurons : numpy.ndarray
        Neuron values, shape (n_n,).
    motor : numpy.ndarray
        Each neuron's outputs, shape (n_n, 3): I2 [Hz], I1/I3 [Hz], grasp [-].

    Returns
    -------
    f_i2, f_i1i3 : float
        Summed frequencies [Hz].
    grasp : float
        Grasp command [-], at most 1.
    """
    f2 = 0.0
    f13 = 0.0
    g = 0.0
    for k in range(neurons.size):
        if neurons[k]:
            f2 += motor[k, 0]
            f13 += motor[k, 1]
            g += motor[k, 2]
    return f2, f13, min(g, 1.0)


@njit(cache=True)
def needs_mechanics(comp_signal) -> bool:
    """Whether any comparator reads a signal that needs the velocity solve.

    Parameters
    ----------
    comp_signal : numpy.ndarray
        Each comparator's signal code, shape (n_c,).

    Returns
    -------
    bool
        True if any reads the velocity, f_I1I3 or the load.
    """
    for j in range(comp_signal.size):
        c = comp_signal[j]
        if c == SIG_V or c == SIG_F_I1I3 or c == SIG_LOAD:
            return True
    return False


@njit(cache=True)
def input_row(input_times, t: float) -> int:
    """Row of the input schedule in force at ``t`` [s].

    Parameters
    ----------
    input_times : numpy.ndarray
        Breakpoints of the input schedule [s], shape (n_bp,), first 0.
    t : float
        Time [s].

    Returns
    -------
    int
        The last row whose time is <= ``t``.
    """
    k = 0
    while k + 1 < input_times.size and input_times[k + 1] <= t:
        k += 1
    return k

