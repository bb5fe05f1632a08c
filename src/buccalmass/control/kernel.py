"""Compiled closed-loop integration: the package's one step loop with the controller as one more input, batched.

One member is integrated by :func:`_member`; :func:`run_batch` maps it over a range of members,
and ranges run in parallel threads (:func:`buccalmass.threads.run_ranges`; no pickling).  There
is no integrator here: :func:`_member` is an outer loop around
:func:`buccalmass.dopri.integrate` (the package's one Dormand-Prince 5(4) step loop, Hairer,
Norsett & Wanner, *Solving ODEs I*, §II.5-6, the same one the open loop's
:func:`buccalmass.dopri.advance` runs per stimulus segment), called with this module's rates
function :func:`_rates` (the quasi-static form with the load and the grasp state,
:func:`buccalmass.control.logic.loop_rates`) and switching function :func:`_comparators`:

    advance with the motor outputs held until an EVENT (a comparator crosses) or an input
    breakpoint -> the controller settles (:func:`_settle`: comparators flip, neurons update,
    events are logged) -> new motor outputs and load -> advance again.

Events.  :func:`_comparators` is the largest of the comparators' switching functions
(:func:`buccalmass.control.logic.switching`), all negative once the controller has settled, so
its first zero is the first comparator to cross; :func:`buccalmass.dopri.locate_zero` (the
package's one locator, Illinois) finds it on the step's dense output to
:data:`buccalmass.dopri.EVENT_TIME_TOLERANCE`; the step is cut there, the output samples before
it come from the dense output, and after the settle the integration restarts (new first stage,
the unclipped step size kept) exactly as at a stimulus breakpoint.  Sensory-input breakpoints
are hit exactly, like stimulus breakpoints.  What is closed-loop specific stays here: signals
and per-member thresholds, the controller's update, the motor outputs (written per sample for
the samples each advance produced), the event log and the statuses.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .. import dopri
from ..dopri import C_J_OUT, C_NEED_K1, C_NFEV, C_PEAK, C_STEPS, C_T, first_sample, fresh_carry, integrate
from ..dynamics import N_STATE, SAMPLE_COLUMNS, S_A_I1I3, S_A_I2, S_FM, S_V, S_X, _common_rates, activation_inputs, quasi_static_velocity_loaded, sample_row_into
from ..hinge import protraction_weight
from ..muscle import active_fraction
from .loads import grasp_rate
from ..status import CHATTERING, MAX_EVENTS, MAX_STEPS, NAMES, NOT_FINITE, OK, STALLED, STEP_TOO_SMALL
from ..threads import run_ranges
from .logic import (
    MAX_SWEEPS,
    N_LOOP_STATE,
    S_GRASP,
    init_comparators,
    input_row,
    load_values,
    mechanics,
    motor_outputs,
    needs_mechanics,
    refresh_comparators,
    signal_values,
    switching,
    update_neurons,
)
from .spec import SIG_ACT_I1I3, SIG_ACT_I2, SIG_F_I1I3, SIG_GRASP, SIG_TIME, SIG_TIME_IN_STATE, SIG_V, SIG_X

#: Chattering: this many located events within :data:`CHATTER_WINDOW` [s].
CHATTER_EVENTS = 64
CHATTER_WINDOW = 1e-3

#: The outcomes' names (:mod:`buccalmass.status`, the one enumeration of every solver).
STATUS_NAMES = NAMES

# What :func:`_member` reports per member (``info``), by name: outcome code, time of the failure
# [s], steps, right-hand-side evaluations, neuron changes logged, longest time without one [s],
# peak over the output samples [BML], located events, then the final state (N_LOOP_STATE values).
I_STATUS, I_T_FAIL, I_STEPS, I_NFEV, I_EVENTS, I_GAP, I_PEAK, I_LOCATED, I_FINAL = range(9)
N_INFO = I_FINAL + N_LOOP_STATE

#: The controller's arrays handed to the kernel as one tuple, in this order (fields of
#: :class:`buccalmass.control.spec.CompiledController`, :func:`buccalmass.control.run.controller_arrays`).
CONTROLLER_FIELDS = ("neuron_init", "comp_signal", "comp_arg", "comp_sign", "terms", "term_owner", "input_times", "input_values",
                     "motor", "load_kind", "load_params", "load_neuron", "grasp_tau", "stall_time")

#: Columns of :func:`sample_mechanics`: the open loop's derived outputs (one definition,
#: :func:`buccalmass.dynamics.sample_row_into`) and the load on the odontophore [N].
LOOP_SAMPLE_COLUMNS = SAMPLE_COLUMNS + ("load_n",)


@njit(cache=True)
def _rates(t, y, args, out):
    """dy/dt of the closed-loop state in the form of :func:`buccalmass.dopri._step`'s rates
    functions; ``args`` = (u_I2, u_I1I3 [-] (eq 6a, of the motor outputs held), grasp command
    [-], load kind, load parameters, seaweed held, tau_g [s], parameter record).

    The arithmetic of :func:`buccalmass.control.logic.loop_rates` (the SciPy reference's rates)
    without its two per-call costs: the inputs u of eq 6a are computed once per held interval
    (they depend on the motor outputs only), and the rates are written into ``out`` directly
    (no temporary array); the same numbers bit for bit (tests/test_control.py).
    """
    u_i2, u_i1i3, gcmd, load_kind, lp, attached, grasp_tau, p = args
    l_p, l_r, l_h = load_values(load_kind, lp, t, min(max(y[S_GRASP], 0.0), 1.0), attached)
    a0 = p.activation_offset
    v = quasi_static_velocity_loaded(y[S_X], active_fraction(y[S_A_I2], a0), active_fraction(y[S_A_I1I3], a0), y[S_FM], l_p, l_r, l_h, p)
    out[S_X] = v
    out[S_V] = 0.0
    _common_rates(y, v, protraction_weight(v, 0.0), u_i2, u_i1i3, p, out)
    out[S_GRASP] = grasp_rate(y[S_GRASP], gcmd, grasp_tau)


@njit(cache=True)
def _one_signal(j, t, ys, comp_signal, comp_arg, last_change, load_kind, lp, attached, p) -> float:
    """Signal of comparator ``j`` in state ``ys`` at ``t`` (the root-finder's function)."""
    code = comp_signal[j]
    if code == SIG_X:
        return (ys[S_X] - p.rest_position) / p.buccal_mass_length
    if code == SIG_GRASP:
        return ys[S_GRASP]
    if code == SIG_TIME_IN_STATE:
        return t - last_change[comp_arg[j]]
    if code == SIG_TIME:
        return t
    if code == SIG_ACT_I2 or code == SIG_ACT_I1I3:
        return active_fraction(ys[2 if code == SIG_ACT_I2 else 3], p.activation_offset)
    v, f13, load, _ = mechanics(t, ys, load_kind, lp, attached, p)
    if code == SIG_V:
        return v / p.buccal_mass_length
    if code == SIG_F_I1I3:
        return f13
    return load  # SIG_LOAD


@njit(cache=True)
def _settle(t, y, p, neurons, comp_state, last_change, inputs_now, sig, old, comp_signal, comp_arg, comp_sign, thr_on, thr_off,
            terms, term_owner, mech, load_kind, lp, load_neuron, ev_t, ev_n, ev_v, counters):
    """Flip comparators and update neurons at an event until nothing changes; log neuron changes.

    ``counters`` = [events logged, longest gap between neuron changes [s], time of the last
    change [s]].  Returns a status (OK, CHATTERING, MAX_EVENTS).
    """
    for _ in range(MAX_SWEEPS):
        attached = load_neuron >= 0 and neurons[load_neuron] == 1
        signal_values(t, y, comp_signal, comp_arg, last_change, mech, load_kind, lp, attached, p, sig)
        flips = refresh_comparators(sig, comp_sign, thr_on, thr_off, comp_state)
        for k in range(neurons.size):
            old[k] = neurons[k]
        if update_neurons(comp_state, neurons, inputs_now, terms, term_owner) < 0:
            return CHATTERING
        changed = 0
        for k in range(neurons.size):
            if neurons[k] != old[k]:
                n_ev = int(counters[0])
                if n_ev >= ev_t.size:
                    return MAX_EVENTS
                ev_t[n_ev] = t
                ev_n[n_ev] = k
                ev_v[n_ev] = neurons[k]
                counters[0] = n_ev + 1
                counters[1] = max(counters[1], t - counters[2])
                counters[2] = t
                last_change[k] = t
                changed += 1
        if changed == 0 and flips == 0:
            return OK
    return CHATTERING


@njit(cache=True)
def _comparators(t, ye, args) -> float:
    """The closed loop's switching function for :func:`buccalmass.dopri.integrate`: the largest of
    the comparators' switching functions (:func:`buccalmass.control.logic.switching`) in state
    ``ye`` at ``t`` [s] (all negative after the controller has settled, so the first comparator
    to cross its threshold is the event); -1 without comparators."""
    sig, comp_signal, comp_arg, comp_sign, thr_on, thr_off, comp_state, last_change, mech, load_kind, lp, attached, p = args
    if comp_signal.size == 0:
        return -1.0
    signal_values(t, ye, comp_signal, comp_arg, last_change, mech, load_kind, lp, attached, p, sig)
    g = -math.inf
    for j in range(comp_signal.size):
        g = max(g, switching(comp_sign[j], thr_on[j], thr_off[j], comp_state[j], sig[j]))
    return g


@njit(cache=True, inline="always")  # copied into run_batch, its one caller: one module for LLVM to optimise, not two
def _member(p, y0, thr_on, thr_off, controller, t_out, atol, limits, states_out, drive_out, ev_t, ev_n, ev_v, info):
    """Integrate one closed-loop run (see the module docstring).

    ``p`` the parameter record, ``y0`` the initial state, ``thr_on``/``thr_off`` the member's
    comparator thresholds, ``controller`` the controller's arrays (:data:`CONTROLLER_FIELDS`, in
    that order: :func:`buccalmass.control.run.controller_arrays`), ``t_out`` the output times
    [s], ``atol`` the absolute tolerances (N_LOOP_STATE), ``limits`` = (duration [s], rtol [-],
    max_steps, summary_only).  ``states_out`` (n_out x 6) receives the state at ``t_out``,
    ``drive_out`` (n_out x 3) the motor outputs in force (I2 [Hz], I1/I3 [Hz], seaweed held
    0/1), ``ev_*`` the event log, ``info`` the :data:`N_INFO` numbers (``I_*``).
    """
    (neuron_init, comp_signal, comp_arg, comp_sign, terms, term_owner, input_times, input_values, motor, load_kind, lp, load_neuron,
     grasp_tau, stall_time) = controller
    duration, rtol, max_steps, summary_only = limits
    n = N_LOOP_STATE
    n_c = comp_signal.size
    n_n = neuron_init.size
    y = y0.copy()
    neurons = neuron_init.copy()
    old = neuron_init.copy()
    comp_state = np.zeros(n_c, dtype=np.int8)
    last_change = np.zeros(n_n)
    sig = np.empty(n_c)
    sig_g = np.empty(n_c)
    mech = needs_mechanics(comp_signal)
    counters = np.zeros(3)
    ring = np.empty(CHATTER_EVENTS)  # the last located events' times [s]
    for i in range(CHATTER_EVENTS):  # a loop, not np.full, whose implementation takes ~0.4 s to compile
        ring[i] = -math.inf
    n_located = 0
    k = np.empty((7, n))
    ys, yn, r5, ye = np.empty(n), np.empty(n), np.empty(n), np.empty(n)  # the step loop's scratch vectors
    carry = fresh_carry()
    row = 0
    attached = load_neuron >= 0 and neurons[load_neuron] == 1
    signal_values(0.0, y, comp_signal, comp_arg, last_change, mech, load_kind, lp, attached, p, sig)
    init_comparators(sig, comp_sign, thr_on, comp_state)
    status = _settle(0.0, y, p, neurons, comp_state, last_change, input_values[row], sig, old, comp_signal, comp_arg, comp_sign,
                     thr_on, thr_off, terms, term_owner, mech, load_kind, lp, load_neuron, ev_t, ev_n, ev_v, counters)
    t = 0.0
    peak = -math.inf
    if status == OK:
        first_sample(y, t_out, p, summary_only, states_out, carry)
        j_first = 0  # the first output sample with no motor outputs yet
        while True:
            # advance with the motor outputs held until an event or an input breakpoint ...
            f2, f13, gcmd = motor_outputs(neurons, motor)
            attached = load_neuron >= 0 and neurons[load_neuron] == 1
            t_end = duration
            if row + 1 < input_times.size and input_times[row + 1] < duration:
                t_end = input_times[row + 1]
            u_i2, u_i1i3 = activation_inputs(f2, f13, p)
            gargs = (sig_g, comp_signal, comp_arg, comp_sign, thr_on, thr_off, comp_state, last_change, mech, load_kind, lp, attached, p)
            code = integrate(_rates, (u_i2, u_i1i3, gcmd, load_kind, lp, attached, grasp_tau, p), _comparators, gargs, y, k, ys, yn, r5, ye,
                             n, n, n, carry, t_end, t_out, p, summary_only, states_out, -1, -1, 0.0, -1, rtol, atol, max_steps,
                             math.inf)
            t = carry[C_T]
            if not summary_only:
                for j in range(j_first, int(carry[C_J_OUT])):
                    drive_out[j, 0] = f2
                    drive_out[j, 1] = f13
                    drive_out[j, 2] = 1.0 if attached else 0.0
            j_first = int(carry[C_J_OUT])
            if code == MAX_STEPS or code == NOT_FINITE or code == STEP_TOO_SMALL:
                status = code  # the step loop's failures are outcomes of the one enumeration
                break
            if code == dopri.OK and t_end >= duration:
                break
            # ... then the controller settles and the integration restarts there
            if code == dopri.EVENT:
                n_located += 1
                ring[n_located % CHATTER_EVENTS] = t
                if n_located >= CHATTER_EVENTS and t - ring[(n_located + 1) % CHATTER_EVENTS] < CHATTER_WINDOW:
                    status = CHATTERING
                    break
            else:
                row = input_row(input_times, t)
            status = _settle(t, y, p, neurons, comp_state, last_change, input_values[row], sig, old, comp_signal, comp_arg,
                             comp_sign, thr_on, thr_off, terms, term_owner, mech, load_kind, lp, load_neuron, ev_t, ev_n, ev_v,
                             counters)
            if status != OK:
                break
            carry[C_NEED_K1] = 1.0
        peak = carry[C_PEAK]
    t_fail = math.nan if status == OK else t
    gap = max(counters[1], (duration if status == OK else t) - counters[2])
    if status == OK and gap > stall_time:
        status = STALLED
    info[I_STATUS] = status
    info[I_T_FAIL] = t_fail
    info[I_STEPS] = carry[C_STEPS]
    info[I_NFEV] = carry[C_NFEV]
    info[I_EVENTS] = counters[0]
    info[I_GAP] = gap
    info[I_PEAK] = peak
    info[I_LOCATED] = n_located
    for i in range(n):
        info[I_FINAL + i] = y[i]


@njit(cache=True, nogil=True)
def run_batch(lo, hi, P, Y0, THR_ON, THR_OFF, controller, t_out, atol, limits, states, drive, ev_t, ev_n, ev_v, info):
    """:func:`_member` for rows ``lo <= b < hi`` of ``P`` (parameters), ``Y0`` (initial states),
    ``THR_ON``/``THR_OFF`` (thresholds) and the outputs; ``controller``, ``t_out``, ``atol``,
    ``limits`` shared (:func:`_member`).  The GIL is released (ranges of members in parallel
    threads, :func:`buccalmass.threads.run_ranges`).

    Parameters
    ----------
    lo, hi : int
        The members' range.
    P : numpy.recarray
        Parameter records (members).
    Y0 : numpy.ndarray
        Initial states (members x N_LOOP_STATE) [SI].
    THR_ON, THR_OFF : numpy.ndarray
        Thresholds (members x comparators) [signal units].
    controller : tuple
        The controller's arrays (:data:`CONTROLLER_FIELDS`).
    t_out : numpy.ndarray
        Output times [s].
    atol : numpy.ndarray
        Absolute tolerances (N_LOOP_STATE) [SI].
    limits : tuple
        (duration [s], rtol [-], max_steps, summary_only).
    states, drive, ev_t, ev_n, ev_v, info : numpy.ndarray
        Outputs per member (:func:`_member`).
    """
    summary_only = limits[3]
    for b in range(lo, hi):
        # summary_only as a run-time flag (as in dopri.run_members), not a literal per branch: one
        # compiled _member instead of two (about 15 s less compiling on 2 cores), the same arithmetic
        _member(P[b], Y0[b], THR_ON[b], THR_OFF[b], controller, t_out, atol, limits, states[0] if summary_only else states[b],
                drive[0] if summary_only else drive[b], ev_t[b], ev_n[b], ev_v[b], info[b])


@njit(cache=True, nogil=True)
def _mechanics_jobs(lo, hi, states, t_out, load_kind, lp, attached, P, out):
    """:data:`LOOP_SAMPLE_COLUMNS` of jobs ``lo <= job < hi`` (job = member x samples + sample)
    into ``out`` (members x samples x columns): the velocity and the load of the closed loop's
    force balance (:func:`buccalmass.control.logic.mechanics`), then the open loop's derived
    outputs of that state and velocity (:func:`buccalmass.dynamics.sample_row_into`)."""
    nt = states.shape[1]
    n_derived = len(SAMPLE_COLUMNS)
    for job in range(lo, hi):
        b = job // nt
        i = job % nt
        if math.isnan(states[b, i, 0]):
            out[b, i, :] = math.nan
            continue
        p = P[b]
        y = states[b, i]
        v, _, load, _ = mechanics(t_out[i], y, load_kind, lp, attached[b, i] > 0.5, p)
        # full=False (the quasi-static form's outputs) as a run-time bool, not the literal False:
        # the version the open loop's derived outputs compiled, not one more
        sample_row_into(y, v, np.bool_(False), load, p, out[b, i])
        out[b, i, n_derived] = load


def sample_mechanics(states, t_out, load_kind, lp, attached, P) -> dict[str, np.ndarray]:
    """Derived quantities at each sample of each member (members x samples each), by name:
    :data:`LOOP_SAMPLE_COLUMNS` (units in :mod:`buccalmass.schema`; in a stick zone f_hinge_n
    is the reaction that holds the sphere against the muscles and the load).

    Parameters
    ----------
    states : numpy.ndarray
        Sampled closed-loop states (members x samples x N_LOOP_STATE) [SI].
    t_out : numpy.ndarray
        Sample times [s].
    load_kind : int
        The load's kind code.
    lp : numpy.ndarray
        The load's parameters.
    attached : numpy.ndarray
        Seaweed held (1) or not (0) at each sample (members x samples).
    P : numpy.recarray
        Parameter records (members).

    Returns
    -------
    dict
        Column name -> array (members x samples).
    """
    out = np.empty((states.shape[0], states.shape[1], len(LOOP_SAMPLE_COLUMNS)))
    run_ranges(_mechanics_jobs, states.shape[0] * states.shape[1], states, t_out, load_kind, lp, attached, P, out)
    return {name: out[:, :, k] for k, name in enumerate(LOOP_SAMPLE_COLUMNS)}
