"""The compiled integrator: Dormand–Prince 5(4) with dense output, events and pauses (numba).

It integrates the quasi-static right-hand side,
:func:`buccalmass.dynamics.rhs_quasi_static` (the model's one source of truth:
this module contains no model equation), from inside compiled code, so a whole
run, and a whole batch (members in parallel threads, :mod:`buccalmass.threads`), runs
without returning to Python.  :class:`buccalmass.solvers.DormandPrince` drives it.

Method
------
Dormand–Prince 5(4) (Hairer, Nørsett & Wanner, *Solving ODEs I*, §II.5, the
``DOPRI5`` code): 7 stages with FSAL (6 new right-hand-side evaluations per
step), local extrapolation, the RMS error norm with ``atol_i + rtol max(|y_i|,
|y_new,i|)``, the PI step-size controller of ``DOPRI5`` (β = 0.04) and
Shampine's 4th-order continuous extension for the output samples (so the
samples do not shorten the steps).  Why this method: the quasi-static form is
not stiff (docs/numerics.md), an explicit method needs no Jacobian, and each
right-hand side costs a velocity root-find, so the pair with the fewest
evaluations per accepted step at moderate tolerance wins.

The work vector
---------------
``y = [X, V, a_I2, a_I1I3, F_M, Q, Q_A, T_A]``: the model's state
(:mod:`buccalmass.dynamics`) and three quadratures integrated along the steps,
Q = ∫ f_I1I3 dt (I1/I3's axial force on the sphere; error-controlled like the
states, so full and summary-only runs take the same steps), Q_A = ∫ f_I1I3,active
dt and T_A = ∫ dt, both over the time where Act_I1I3 > 0 (the summary's
``i1i3_active_impulse_ns``, ``i1i3_active_time_s``; not error-controlled).  T_A's
integrand is discontinuous, so it is not integrated by the stages but accumulated
per accepted step from the crossing of a_I1I3 = a_0 located on the dense output.

Inputs, segments, events, pauses (inputs that depend on the state are one more input)
-------------------------------------------------------------------------------------
There is one step loop, :func:`integrate`: it integrates from the carried state to an end
time with the inputs held and stops early at an *event*, a zero of a switching function g
evaluated on the dense output, located by the one locator :func:`locate_zero` (Illinois, to
``EVENT_TIME_TOLERANCE`` [s]); the state is set to the dense output there and the next call
restarts with a new first stage, exactly as at a breakpoint.  It is ``inline="always"`` and
takes the rates function and g as arguments, so each caller compiles its own copy with them
bound (numba caches it; a function passed to a separately compiled function it would not).
Two thin callers:

* the open loop, :func:`advance`: a run's input description is a list of segments,
  boundaries ``edges[0..n_seg]`` [s] and the stimulation frequencies on each segment [Hz]
  (→ the inputs u of eq 6a, :func:`buccalmass.dynamics.activation_inputs`); one
  :func:`integrate` per segment, with g = :func:`level_crossing` (a sign change of
  ``y[event_component] - event_level`` in ``event_direction``, +1 rising, -1 falling, 0
  both; none with component < 0).  The integrator's state lives in two arrays (``work``: the
  vector y and the FSAL stage; ``carry``: time, step size, controller memory, counters, the
  output index and the peak tracker, indices ``C_*``) and :func:`advance` returns at the end
  (``status`` OK), at an event (EVENT: the caller may give a new input description from that
  time on and call again) or at ``t_pause`` [s] after the step that passes it (PAUSED:
  calling again continues with the same steps as an uninterrupted run, so a progress bar
  costs nothing in accuracy);
* the closed loop, :func:`buccalmass.control.kernel._member`: advance with the motor
  outputs held until an event (g = the largest comparator switching function) or an input
  breakpoint -> the controller settles -> new motor outputs -> advance again.

At every segment boundary the integration restarts (new first stage) and lands exactly on
the boundary: the inputs jump there.

Compiled units.  Every separately compiled function costs a fixed ~70-90 ms of CPU to compile
(docs/performance.md, "Compile budget"), once per distinct tuple of argument types.  The step
loop's small helpers with one or two callers are ``inline="always"`` (typed in their callers);
the integers it hands to the helpers compiled on their own (:func:`_dense`, :func:`_emit`,
:func:`level_crossing`'s arguments) go through ``np.int64()``: numba types a module constant or a
literal integer as a type of its own (``Literal[int](8)``), so the sizes and component indices
each caller passes would make one more compiled version of each helper per value;
``np.int64()`` makes them run-time integers, one version each, the same arithmetic (and, unlike
``int()``, compiles no conversion function of its own).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .dynamics import N_STATE, S_A_I1I3, S_A_I2, S_FM, S_V, S_X, _common_rates, activation_inputs, quasi_static_velocity_of_state
from .forces import i1i3_active_axial_force, muscle_axial_forces, muscle_state
from .hinge import protraction_weight
from .muscle import active_fraction
from .status import MAX_STEPS, NOT_FINITE, OK, STEP_TOO_SMALL
from .summary import moves_peak_time

__all__ = [
    "advance",
    "integrate",
    "locate_zero",
    "level_crossing",
    "run_members",
    "new_carry",
    "fresh_carry",
    "first_sample",
    "N_WORK",
    "OK",
    "MAX_STEPS",
    "NOT_FINITE",
    "STEP_TOO_SMALL",
    "EVENT",
    "PAUSED",
]

# Return codes of the step loop: the outcomes OK, MAX_STEPS, NOT_FINITE, STEP_TOO_SMALL of
# :mod:`buccalmass.status` (the one enumeration), and, negative, the states of a run not yet ended.
EVENT, PAUSED, RUNNING = -2, -3, -1

Q, Q_ACTIVE, T_ACTIVE = N_STATE, N_STATE + 1, N_STATE + 2
N_WORK = N_STATE + 3
#: Components in the error norm: the states and Q.
N_CONTROLLED = N_STATE + 1

# Indices of the carry array.
C_T, C_H, C_ERR_OLD, C_REJECT, C_NEED_K1, C_J_OUT, C_STEPS, C_NFEV = 0, 1, 2, 3, 4, 5, 6, 7
C_PEAK, C_ANCHOR, C_PEAK_T, C_PEAK_Q, C_STATUS, C_T_FAIL, C_T_EVENT = 8, 9, 10, 11, 12, 13, 14
N_CARRY = 15

#: Width of the bracket in which a state event is located [s].
EVENT_TIME_TOLERANCE = 1e-10

# Dormand–Prince 5(4) tableau (Hairer et al., Table II.5.2).
_C2, _C3, _C4, _C5 = 1.0 / 5.0, 3.0 / 10.0, 4.0 / 5.0, 8.0 / 9.0
_A21 = 1.0 / 5.0
_A31, _A32 = 3.0 / 40.0, 9.0 / 40.0
_A41, _A42, _A43 = 44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0
_A51, _A52, _A53, _A54 = 19372.0 / 6561.0, -25360.0 / 2187.0, 64448.0 / 6561.0, -212.0 / 729.0
_A61, _A62, _A63, _A64, _A65 = 9017.0 / 3168.0, -355.0 / 33.0, 46732.0 / 5247.0, 49.0 / 176.0, -5103.0 / 18656.0
_A71, _A73, _A74, _A75, _A76 = 35.0 / 384.0, 500.0 / 1113.0, 125.0 / 192.0, -2187.0 / 6784.0, 11.0 / 84.0
# error coefficients: 5th-order weights minus the embedded 4th-order ones
_E1, _E3, _E4, _E5, _E6, _E7 = 71.0 / 57600.0, -71.0 / 16695.0, 71.0 / 1920.0, -17253.0 / 339200.0, 22.0 / 525.0, -1.0 / 40.0
# Shampine's dense output of DOPRI5 (Hairer et al., §II.6, code CONTD5)
_D1, _D3, _D4 = -12715105075.0 / 11282082432.0, 87487479700.0 / 32700410799.0, -10690763975.0 / 1880347072.0
_D5, _D6, _D7 = 701980252875.0 / 199316789632.0, -1453857185.0 / 822651844.0, 69997945.0 / 29380423.0


@njit(cache=True)
def _rates(t, y, args, out):
    """dy/dt of the work vector: :func:`buccalmass.dynamics.rhs_quasi_static` and the three quadratures.

    The rates function of the open-loop path in the form every rates function of this
    integrator has, ``rates(t, y, args, out)``; here ``args = (u_i2, u_i1i3, p)`` (the
    inputs of eq 6a and the parameter record) and ``t`` [s] is not used.  The muscles'
    velocity-independent terms (the ring's geometry, its Newton solve) are computed once
    (:func:`buccalmass.forces.muscle_state`) and serve the velocity and the quadratures: the
    same operations as :func:`~buccalmass.dynamics.rhs_quasi_static` followed by the
    quadratures, so the same numbers bit for bit (tests/test_dopri_engine.py).
    """
    u_i2, u_i1i3, p = args
    a0 = p.activation_offset
    x = y[S_X]
    act_i1i3 = active_fraction(y[S_A_I1I3], a0)
    state = muscle_state(x, active_fraction(y[S_A_I2], a0), act_i1i3, p)
    v = quasi_static_velocity_of_state(state, x, y[S_FM], 0.0, 0.0, 0.0, p)
    out[S_X] = v
    out[S_V] = 0.0
    _common_rates(y, v, protraction_weight(v, 0.0), u_i2, u_i1i3, p, out)
    out[Q] = muscle_axial_forces(state, v, p)[1]
    out[Q_ACTIVE] = i1i3_active_axial_force(state, v, p) if act_i1i3 > 0.0 else 0.0
    out[T_ACTIVE] = 0.0  # accumulated per step from the dense output (_indicator_time)


@njit(cache=True)  # a call (LLVM inlines it), not numba-IR inlining: one copy to type and lower, not one per caller
def _dense(i, th, h, y, yn, k, r5):
    """Component i of the continuous extension at t + th h (Hairer et al., CONTD5)."""
    th1 = 1.0 - th
    dyi = yn[i] - y[i]
    bsp = h * k[0, i] - dyi
    return y[i] + th * (dyi + th1 * (bsp + th * (dyi - h * k[6, i] - bsp + th1 * r5[i])))


@njit(cache=True, inline="always")  # small, part of the step loop: typed in its callers, no compiled unit of its own
def _dense_coefficients(h, k, r5, n):
    """The step's coefficient r5 of Shampine's continuous extension (CONTD5), components 0..n-1."""
    for i in range(n):
        r5[i] = h * (_D1 * k[0, i] + _D3 * k[2, i] + _D4 * k[3, i] + _D5 * k[4, i] + _D6 * k[5, i] + _D7 * k[6, i])


@njit(cache=True, inline="always")
def _step(rates, args, t, y, h, k, ys, yn, n, n_err, rtol, atol):
    """One Dormand–Prince step of size ``h`` from ``y`` at ``t`` [s] (k[0] = f(t, y)).

    ``rates(t, y, args, out)`` is the right-hand side (a compiled function: the open-loop
    :func:`_rates` or the closed loop's :func:`buccalmass.control.kernel._rates`), ``n`` the
    size of the work vector, ``n_err`` how many of its first components enter the error
    norm.  New state in ``yn``, stages in ``k``; returns the RMS error norm.

    Inlined (numba IR) into its caller so that ``rates`` is bound when the caller compiles:
    passed to a separately compiled function it would be a run-time object pointer, which
    numba cannot cache.
    """
    for i in range(n):
        ys[i] = y[i] + h * _A21 * k[0, i]
    rates(t + _C2 * h, ys, args, k[1])
    for i in range(n):
        ys[i] = y[i] + h * (_A31 * k[0, i] + _A32 * k[1, i])
    rates(t + _C3 * h, ys, args, k[2])
    for i in range(n):
        ys[i] = y[i] + h * (_A41 * k[0, i] + _A42 * k[1, i] + _A43 * k[2, i])
    rates(t + _C4 * h, ys, args, k[3])
    for i in range(n):
        ys[i] = y[i] + h * (_A51 * k[0, i] + _A52 * k[1, i] + _A53 * k[2, i] + _A54 * k[3, i])
    rates(t + _C5 * h, ys, args, k[4])
    for i in range(n):
        ys[i] = y[i] + h * (_A61 * k[0, i] + _A62 * k[1, i] + _A63 * k[2, i] + _A64 * k[3, i] + _A65 * k[4, i])
    rates(t + h, ys, args, k[5])
    for i in range(n):
        yn[i] = y[i] + h * (_A71 * k[0, i] + _A73 * k[2, i] + _A74 * k[3, i] + _A75 * k[4, i] + _A76 * k[5, i])
    rates(t + h, yn, args, k[6])
    err = 0.0
    for i in range(n_err):
        sc = atol[i] + rtol * max(abs(y[i]), abs(yn[i]))
        e = h * (_E1 * k[0, i] + _E3 * k[2, i] + _E4 * k[3, i] + _E5 * k[4, i] + _E6 * k[5, i] + _E7 * k[6, i])
        err += (e / sc) ** 2
    return math.sqrt(err / n_err)


@njit(cache=True, inline="always")  # small, part of the step loop: typed in its callers, no compiled unit of its own
def _initial_step(y, k1, rtol, atol, n):
    """Hairer's starting step (HINIT, first-order estimate) from components 0..n-1 [s], at most 10 ms."""
    d0 = 0.0
    d1 = 0.0
    for i in range(n):
        sc = atol[i] + rtol * abs(y[i])
        d0 += (y[i] / sc) ** 2
        d1 += (k1[i] / sc) ** 2
    d0 = math.sqrt(d0 / n)
    d1 = math.sqrt(d1 / n)
    h = 1e-6 if (d0 < 1e-5 or d1 < 1e-5) else 0.01 * d0 / d1
    return min(h, 1e-2)


@njit(cache=True, inline="always")  # small, part of the step loop: typed in its callers, no compiled unit of its own
def _accepted_step_size(h, h_try, err, err_old, reject, keep):
    """(next step [s], error memory) after an accepted step: the PI controller of ``DOPRI5``
    (expo1 = 0.2 - 0.75 beta, beta = 0.04); ``keep``: the step was clipped to land on a
    breakpoint or an event, so the unclipped ``h_try`` [s] is kept for the next one."""
    fac = 0.9 * err ** (-0.17) * err_old**0.04 if err > 0.0 else 10.0
    fac = min(10.0, max(0.2, fac))
    if reject:
        fac = min(fac, 1.0)
    return (max(h_try, h * fac) if keep else h * fac), max(err, 1e-4)


@njit(cache=True, inline="always")  # small, part of the step loop: typed in its callers, no compiled unit of its own
def _rejected_step_size(h, err):
    """Next trial step [s] after a rejected one (error norm ``err`` > 1)."""
    return h * max(0.2, 0.9 * err ** (-0.2))


@njit(cache=True)
def _emit(t, h, t_new, at_end, y, yn, k, r5, t_out, p, summary_only, states_out, carry, q_comp):
    """Write the output samples in (t, t_new] from the dense output (``yn`` at ``t_new``
    itself if ``at_end``, the step's end): components 0..states_out.shape[1]-1 unless
    ``summary_only``; track the peak of X (plateau rule of
    :func:`buccalmass.summary.moves_peak_time`) and, if ``q_comp`` >= 0, component
    ``q_comp`` at the peak's time (the open loop's impulse Q), interpolated once per step, at
    the last sample of the step that moved the peak time."""
    bml = p.buccal_mass_length
    rest = p.rest_position
    n_save = states_out.shape[1]
    j = int(carry[C_J_OUT])
    if summary_only and _below_peak(h, y, yn, k, r5, rest, bml, carry[C_PEAK]):
        # no sample of this step can raise the peak or move its time: only the index moves
        while j < t_out.size and t_out[j] <= t_new:
            j += 1
        carry[C_J_OUT] = j
        return
    th_q = -1.0  # fraction of the step of the last sample that moved the peak time (-1: none)
    q_at_end = False
    while j < t_out.size and t_out[j] <= t_new:
        tj = t_out[j]
        th = (tj - t) / h
        end = at_end and tj == t_new
        if end:
            xm = yn[S_X]
            if not summary_only:
                for i in range(n_save):
                    states_out[j, i] = yn[i]
        elif not summary_only:
            for i in range(n_save):
                states_out[j, i] = _dense(i, th, h, y, yn, k, r5)
            xm = states_out[j, S_X]
        else:
            xm = _dense(np.int64(S_X), th, h, y, yn, k, r5)
        xb = (xm - rest) / bml
        carry[C_PEAK] = max(carry[C_PEAK], xb)
        if moves_peak_time(xb, carry[C_ANCHOR]):
            carry[C_ANCHOR] = xb
            carry[C_PEAK_T] = tj
            th_q = th
            q_at_end = end
        j += 1
    carry[C_J_OUT] = j
    if q_comp >= 0 and th_q >= 0.0:
        carry[C_PEAK_Q] = yn[q_comp] if q_at_end else _dense(q_comp, th_q, h, y, yn, k, r5)


@njit(cache=True, inline="always")  # small, one caller (_emit): typed in its callers, no compiled unit of its own
def _below_peak(h, y, yn, k, r5, rest, bml, peak):
    """Whether X stays below the peak so far, ``peak`` [BML], over the whole step (dense output).

    X(th) of the continuous extension (:func:`_dense`) is y + th (d + (1 - th) (b + th (c + (1 -
    th) r5))) with th and 1 - th in [0, 1], so it is at most y + |d| + |b| + |c| + |r5|; with a
    margin of 1e-9 of that sum's scale for rounding, a step whose bound is below ``peak`` has no
    sample above the peak, hence none that moves the peak time either (the peak time's sample is
    within :data:`buccalmass.summary.PEAK_TOLERANCE_BML` of the peak): a summary-only run skips its
    samples with the same results bit for bit (a sampled run, which does not skip, gives the same
    peak, peak time and quadratures: tests/test_solve.py).
    """
    d = yn[S_X] - y[S_X]
    b = h * k[0, S_X] - d
    c = d - h * k[6, S_X] - b
    spread = abs(d) + abs(b) + abs(c) + abs(r5[S_X])
    top = y[S_X] + spread + 1e-9 * (abs(y[S_X]) + spread + abs(rest))
    return (top - rest) / bml < peak - 1e-12


@njit(cache=True, inline="always")
def locate_zero(g, gargs, lo, g_lo, hi, g_hi, t, h, y, yn, k, r5, ye, n):
    """Fraction th in (lo, hi] of the step where the switching function ``g`` first becomes
    positive, given g(lo) = ``g_lo`` <= 0 <= g(hi) = ``g_hi``: the package's one event locator.

    ``g(t, state, gargs)`` [any unit] is evaluated on the step's dense output (:func:`_dense`,
    components 0..n-1 into the scratch ``ye``) at t + th h [s].  The Illinois method (regula
    falsi with the value at a twice-kept end halved; Dahlquist & Björck, *Numerical Methods*,
    §6.2) with a bisection every 8th iteration, to a bracket of :data:`EVENT_TIME_TOLERANCE`
    [s] whose right end, returned, is past the zero (g > 0; ``hi`` itself if ``g_hi`` = 0): a
    controller's comparator flips there.  A point where g is exactly 0 counts as not yet past
    it (the iterates often land on the zero exactly).  Every try is kept half a tolerance inside
    the bracket (as the root finder of SUNDIALS CVODE, cvRootfind, does), so once the iterates converge on one side the next
    try lands just across the zero and closes the bracket; without that, regula falsi closes it
    only from one side (bisection would need log2(h / tolerance) tries).  Why Illinois and not
    bisection: docs/numerics.md.  Inlined like :func:`_step`, for ``g``.

    Parameters
    ----------
    g : function
        Compiled switching function ``g(t, state, gargs)``.
    gargs : tuple
        Its arguments.
    lo, hi : float
        The bracket, fractions of the step [-].
    g_lo, g_hi : float
        g at ``lo`` (<= 0) and at ``hi`` (>= 0).
    t, h : float
        The step's start and size [s].
    y, yn, k, r5 : numpy.ndarray
        The step's start, end, stages and dense-output coefficients.
    ye : numpy.ndarray
        Scratch for the interpolated state (n).
    n : int
        Components interpolated.

    Returns
    -------
    float
        The fraction th of the step just past the zero [-].
    """
    if g_hi == 0.0:
        return hi
    a, fa, b, fb = lo, g_lo, hi, g_hi
    half = 0.5 * EVENT_TIME_TOLERANCE / h
    side = 0
    it = 0
    while (b - a) * h > EVENT_TIME_TOLERANCE:
        tq = b - fb * (b - a) / (fb - fa)
        if it % 8 == 7 or not math.isfinite(tq):
            tq = 0.5 * (a + b)
        tq = min(max(tq, a + half), b - half)
        it += 1
        for i in range(n):
            ye[i] = _dense(i, tq, h, y, yn, k, r5)
        ft = g(t + tq * h, ye, gargs)
        if ft > 0.0:
            b, fb = tq, ft
            if side == 1:
                fa *= 0.5
            side = 1
        else:
            a, fa = tq, ft
            if side == -1:
                fb *= 0.5
            side = -1
    return b


@njit(cache=True)
def level_crossing(t, ye, args):
    """Switching function of one state component crossing a level, for :func:`locate_zero`.

    ``args = (component, level, direction, y)``: ``y`` is the step's start (the integrator's
    work vector itself, so it moves with the steps).  Returns direction·(ye[component] -
    level) [component's unit] when the start lies strictly on the negative side of it
    (direction 0: either side), else -1 (no crossing in this direction from here); component
    < 0: -1 (no event).

    Parameters
    ----------
    t : float
        Time [s] (not used).
    ye : numpy.ndarray
        The state where g is evaluated.
    args : tuple
        (component, level [component's unit], direction, step's start state).

    Returns
    -------
    float
        The switching function's value [component's unit].
    """
    component, level, direction, y = args
    if component < 0:
        return -1.0
    g0 = y[component] - level
    s = direction
    if s == 0.0:
        s = -1.0 if g0 > 0.0 else 1.0
    if s * g0 >= 0.0:
        return -1.0
    return s * (ye[component] - level)


@njit(cache=True)
def _indicator_time(lo, hi, y, ys, h, yn, k, r5, ye, n, component, level):
    """Time [s] within (t + lo h, t + hi h] of a step where y[component] > level, ``y`` the
    state at lo = 0 and ``ys`` at ``hi`` (the whole step, none of it, or the part after/before
    the crossing located on the dense output by :func:`locate_zero`: the indicator is
    discontinuous, so it is not a quadrature of the stages)."""
    g0 = y[component] - level
    g1 = ys[component] - level
    if g0 > 0.0 and g1 > 0.0:
        return (hi - lo) * h
    if g0 <= 0.0 and g1 <= 0.0:
        return 0.0
    if g0 == 0.0:
        return (hi - lo) * h  # the crossing is at the start
    s = 1.0 if g0 < 0.0 else -1.0
    th = locate_zero(level_crossing, (np.int64(component), level, s, y), lo, -abs(g0), hi, abs(g1), 0.0, h, y, yn, k, r5, ye, n)
    return (hi - th) * h if g1 > 0.0 else (th - lo) * h


@njit(cache=True, inline="always")
def integrate(rates, rargs, g, gargs, y, k, ys, yn, r5, ye, n, n_err, n_h0, carry, t_end, t_out, p, summary_only, states_out,
              q_comp, ind_comp, ind_level, ind_out, rtol, atol, max_steps, t_pause):
    """The one step loop: from the carried state to ``t_end`` [s], inputs held, stopping early
    at an event, a pause or a failure (module docstring).

    An *event*: ``g`` (negative at the step's start) reaches zero (:func:`locate_zero`); the
    state is set to the dense output there and the integration restarts (``C_NEED_K1``).
    Inlined (like :func:`_step`): ``rates`` and ``g`` are bound when the caller compiles.

    Parameters
    ----------
    rates, rargs : function, tuple
        The right-hand side ``rates(t, y, rargs, out)`` (:func:`_rates`, or the closed loop's
        :func:`buccalmass.control.kernel._rates`) and its arguments.
    g, gargs : function, tuple
        The switching function ``g(t, state, gargs)`` [any unit] and its arguments.
    y, k, ys, yn, r5, ye : numpy.ndarray
        Work vector (n), stages (7 x n; k[0] = f(y) unless ``carry[C_NEED_K1]``) and scratch (n).
    n, n_err, n_h0 : int
        Components integrated, in the error norm, in the starting-step estimate.
    carry, t_out, states_out : numpy.ndarray
        The integrator's carried state (N_CARRY); output times [s]; samples (len(t_out) x components).
    t_end, t_pause : float
        Where the held inputs end [s]; pause after the step that passes ``t_pause`` [s].
    p, summary_only : numpy.record, bool
        Parameter record; True: no samples written.
    q_comp, ind_comp, ind_out : int
        Component read at the peak's time; indicator component; the one accumulating the time
        [s] where y[ind_comp] > ind_level (-1: none).
    ind_level : float
        The indicator's level.
    rtol, atol, max_steps : float, numpy.ndarray, int
        Relative tolerance [-]; absolute tolerances (n) [SI]; the step limit.

    Returns
    -------
    int
        OK (reached ``t_end``), EVENT (time in ``carry[C_T_EVENT]``), PAUSED, MAX_STEPS,
        NOT_FINITE or STEP_TOO_SMALL; ``carry`` keeps time, step, controller memory, counters.
    """
    t = carry[C_T]
    h = carry[C_H]
    err_old = carry[C_ERR_OLD]
    reject = carry[C_REJECT] != 0.0
    steps = int(carry[C_STEPS])
    nfev = int(carry[C_NFEV])
    status = RUNNING
    if carry[C_NEED_K1] != 0.0:
        rates(t, y, rargs, k[0])
        nfev += 1
        carry[C_NEED_K1] = 0.0
        if h <= 0.0:
            h = _initial_step(y, k[0], rtol, atol, n_h0)
    while t < t_end:
        if steps >= max_steps:
            status = MAX_STEPS
            break
        if t >= t_pause:
            status = PAUSED
            break
        h_try = h
        last = t + 1.01 * h >= t_end
        if last:
            h = t_end - t
        steps += 1
        err = _step(rates, rargs, t, y, h, k, ys, yn, n, n_err, rtol, atol)
        nfev += 6
        if not math.isfinite(err):
            # a non-finite stage: try a much smaller step, give up if it persists
            if h < 1e-12 * max(1.0, abs(t)):
                status = NOT_FINITE
                break
            h *= 0.1
            reject = True
            continue
        if err <= 1.0:
            t_new = t_end if last else t + h
            t, th_event = _accept(g, gargs, t, h, t_new, y, k, ys, yn, r5, ye, n, carry, t_out, p, summary_only, states_out, q_comp,
                                  ind_comp, ind_level, ind_out)
            # after a clipped step (segment end, event) keep the unclipped step for the next one
            h, err_old = _accepted_step_size(h, h_try, err, err_old, reject, last or th_event <= 1.0)
            reject = False
            if th_event <= 1.0:
                carry[C_T_EVENT] = t
                carry[C_NEED_K1] = 1.0
                status = EVENT
                break
        else:
            h = _rejected_step_size(h, err)
            reject = True
        if h < 1e-14 * max(1.0, abs(t)):
            status = STEP_TOO_SMALL
            break
    if status == RUNNING:
        status = OK
    if status in (MAX_STEPS, NOT_FINITE, STEP_TOO_SMALL):
        carry[C_T_FAIL] = t
    carry[C_T], carry[C_H], carry[C_ERR_OLD], carry[C_REJECT] = t, h, err_old, 1.0 if reject else 0.0
    carry[C_STEPS], carry[C_NFEV], carry[C_STATUS] = steps, nfev, status
    return status


@njit(cache=True, inline="always")
def _accept(g, gargs, t, h, t_new, y, k, ys, yn, r5, ye, n, carry, t_out, p, summary_only, states_out, q_comp, ind_comp, ind_level,
            ind_out):
    """An accepted step from ``t`` to ``t_new`` [s] (new state in ``yn``): locate the first zero of
    ``g`` in it (an event), write the output samples up to the event or the step's end
    (:func:`_emit`), accumulate the indicator time (component ``ind_out`` >= 0) and move ``y``
    there (the state at the event from the dense output; at the step's end ``yn`` and its FSAL
    stage).  Returns (the new time [s], the event's fraction th of the step: 2 none, 1 at its end).
    Part of :func:`integrate`, inlined like it (for ``g``)."""
    _dense_coefficients(h, k, r5, n)
    th_event = 2.0
    g1 = g(t_new, yn, gargs)
    if g1 >= 0.0:
        g0 = g(t, y, gargs)
        # g0 = 0: the step starts on the zero (a comparator exactly at its threshold does not
        # flip), located just after it; g0 > 0 (no caller's g does that): taken at the end
        th_event = 1.0 if g0 > 0.0 else locate_zero(g, gargs, 0.0, g0, 1.0, g1, t, h, y, yn, k, r5, ye, n)
    if th_event < 1.0:
        # stop at the event: the samples up to it, the state from the dense output
        t_event = t + th_event * h
        # at_end as a run-time bool (False here, True below), not a literal: one compiled _emit
        _emit(t, h, t_event, th_event >= 1.0, y, yn, k, r5, t_out, p, summary_only, states_out, carry, np.int64(q_comp))
        for i in range(n):
            ys[i] = _dense(i, th_event, h, y, yn, k, r5)
        if ind_out >= 0:
            ys[ind_out] = y[ind_out] + _indicator_time(0.0, th_event, y, ys, h, yn, k, r5, ye, n, ind_comp, ind_level)
        for i in range(n):
            y[i] = ys[i]
        return t_event, th_event
    _emit(t, h, t_new, th_event >= 1.0, y, yn, k, r5, t_out, p, summary_only, states_out, carry, np.int64(q_comp))
    if ind_out >= 0:
        yn[ind_out] = y[ind_out] + _indicator_time(0.0, 1.0, y, yn, h, yn, k, r5, ye, n, ind_comp, ind_level)
    for i in range(n):
        y[i] = yn[i]
        k[0, i] = k[6, i]
    return t_new, th_event


@njit(cache=True)
def new_carry(work, y0):
    """Fill ``work`` and return a carry for a run from state ``y0`` at t = 0.

    Parameters
    ----------
    work : numpy.ndarray
        2 x N_WORK: the work vector and its FSAL stage, filled here.
    y0 : numpy.ndarray
        Initial state (N_STATE) [SI].

    Returns
    -------
    numpy.ndarray
        A fresh carry (:func:`fresh_carry`).
    """
    for i in range(N_WORK):
        work[0, i] = y0[i] if i < N_STATE else 0.0
    return fresh_carry()


@njit(cache=True, inline="always")  # small, called by the two loops' drivers: typed in its callers, no compiled unit of its own
def fresh_carry():
    """A carry for a run at t = 0: no step size yet (the starting step is estimated),
    no samples written, the first stage to compute.

    Returns
    -------
    numpy.ndarray
        N_CARRY values, indices ``C_*``.
    """
    carry = np.zeros(N_CARRY)
    carry[C_ERR_OLD] = 1e-4
    carry[C_NEED_K1] = 1.0
    carry[C_STATUS] = RUNNING
    carry[C_T_FAIL] = math.nan
    carry[C_T_EVENT] = math.nan
    carry[C_PEAK_T] = math.nan
    return carry


@njit(cache=True, inline="always")  # small, one caller (advance): typed in its callers, no compiled unit of its own
def _segment_at(t, edges, n_seg):
    seg = 0
    while seg < n_seg - 1 and edges[seg + 1] <= t:
        seg += 1
    return seg


@njit(cache=True, inline="always")  # small, called by the two loops' drivers: typed in its callers, no compiled unit of its own
def first_sample(y, t_out, p, summary_only, states_out, carry):
    """Output sample 0 (the initial state, components 0..states_out.shape[1]-1) and the peak tracker's start.

    Parameters
    ----------
    y : numpy.ndarray
        The initial work vector.
    t_out : numpy.ndarray
        Output times [s].
    p : numpy.record
        Parameter record.
    summary_only : bool
        No sample written.
    states_out : numpy.ndarray
        Samples.
    carry : numpy.ndarray
        The carry, whose peak tracker and output index are set.
    """
    if not summary_only:
        for i in range(states_out.shape[1]):
            states_out[0, i] = y[i]
    x0 = (y[S_X] - p.rest_position) / p.buccal_mass_length
    carry[C_PEAK] = x0
    carry[C_ANCHOR] = x0
    carry[C_PEAK_T] = t_out[0]
    carry[C_J_OUT] = 1.0


@njit(cache=True)
def advance(p, work, carry, edges, f_i2, f_i1i3, n_seg, t_out, rtol, atol, max_steps, summary_only, t_pause, event, states_out):
    """Integrate from the carried state until the end, an event or ``t_pause`` (module docstring).

    ``p`` the parameter record, ``work`` (2 x N_WORK: y and the FSAL stage f(y)),
    ``carry`` (N_CARRY, :func:`new_carry`), the input description ``edges``
    [s], ``f_i2``, ``f_i1i3`` [Hz] per segment, ``n_seg``; ``t_out`` the output
    times [s] (ascending, first 0); ``rtol`` [-], ``atol`` (N_WORK) absolute
    tolerances; ``event`` (component, level, direction), component < 0 for none;
    ``states_out`` (len(t_out) x N_STATE) the samples unless ``summary_only``.
    One :func:`integrate` per segment.

    Parameters
    ----------
    p : numpy.record
        Parameter record.
    work, carry : numpy.ndarray
        The integrator's state (:func:`new_carry`).
    edges, f_i2, f_i1i3 : numpy.ndarray
        Segment boundaries [s] and frequencies [Hz].
    n_seg : int
        Segments.
    t_out : numpy.ndarray
        Output times [s].
    rtol : float
        Relative tolerance [-].
    atol : numpy.ndarray
        Absolute tolerances (N_WORK) [SI].
    max_steps : int
        Step limit.
    summary_only : bool
        No samples.
    t_pause : float
        Pause time [s].
    event : numpy.ndarray
        (component, level, direction).
    states_out : numpy.ndarray
        Samples.

    Returns
    -------
    int
        The status (also in ``carry[C_STATUS]``).
    """
    y = work[0]
    k = np.empty((7, N_WORK))
    for i in range(N_WORK):
        k[0, i] = work[1, i]
    ys = np.empty(N_WORK)
    yn = np.empty(N_WORK)
    r5 = np.empty(N_WORK)
    ye = np.empty(N_WORK)
    gargs = (int(event[0]), event[1], event[2], y)
    if carry[C_T] == 0.0 and carry[C_J_OUT] == 0.0:
        first_sample(y, t_out, p, summary_only, states_out, carry)
    seg = _segment_at(carry[C_T], edges, n_seg)
    status = RUNNING
    while status == RUNNING:
        u_i2, u_i1i3 = activation_inputs(f_i2[seg], f_i1i3[seg], p)
        status = integrate(_rates, (u_i2, u_i1i3, p), level_crossing, gargs, y, k, ys, yn, r5, ye, N_WORK, N_CONTROLLED, N_STATE,
                           carry, edges[seg + 1], t_out, p, summary_only, states_out, Q, S_A_I1I3, p.activation_offset, T_ACTIVE,
                           rtol, atol, max_steps, t_pause)
        if status == OK and seg + 1 < n_seg:
            seg += 1
            carry[C_NEED_K1] = 1.0  # the inputs jump: restart
            status = RUNNING
    for i in range(N_WORK):
        work[1, i] = k[0, i]
    carry[C_STATUS] = status
    return status


@njit(cache=True, nogil=True)
def run_members(lo, hi, P, Y0, edges, f_i2, f_i1i3, n_seg, t_out, rtol, atol, max_steps, summary_only, states, works, carries):
    """Integrate members ``lo <= b < hi`` to their ends; member b's samples in ``states[b]``
    (``states[0]`` scratch, never written, when ``summary_only``), final work vector and carry
    in ``works[b]``, ``carries[b]``.  The GIL is released: :func:`buccalmass.threads.run_ranges`
    runs ranges of members in parallel threads.

    Parameters
    ----------
    lo, hi : int
        The members' range.
    P : numpy.recarray
        Parameter records (members).
    Y0 : numpy.ndarray
        Initial states (members x N_STATE) [SI].
    edges, f_i2, f_i1i3, n_seg : numpy.ndarray
        Per member: segment boundaries [s], frequencies [Hz], segments.
    t_out : numpy.ndarray
        Output times [s].
    rtol : float
        Relative tolerance [-].
    atol : numpy.ndarray
        Absolute tolerances (N_WORK) [SI].
    max_steps : int
        Step limit per member.
    summary_only : bool
        No samples.
    states, works, carries : numpy.ndarray
        Outputs per member.
    """
    # no event (component -1); filled element by element: np.array of a list would compile numba's
    # list-to-array conversion, np.empty's implementation is compiled for the batch kernels anyway
    none = np.empty(3)
    none[0], none[1], none[2] = -1.0, 0.0, 0.0
    for b in range(lo, hi):
        carry = new_carry(works[b], Y0[b])
        advance(
            P[b], works[b], carry, edges[b], f_i2[b], f_i1i3[b], n_seg[b], t_out, rtol, atol, max_steps,
            summary_only, math.inf, none, states[0] if summary_only else states[b],
        )
        for i in range(carry.size):  # element by element: a row assignment compiles numba's shape-mismatch error message (~2 s)
            carries[b, i] = carry[i]
