"""SciPy reference path for closed-loop runs: ``solve_ivp`` with events, restarted at each event.

The same right-hand side (:func:`buccalmass.control.logic.loop_rates`, i.e. the quasi-static
:func:`buccalmass.dynamics.rhs_quasi_static_loaded` plus the grasp lag) and the same
controller logic (:func:`buccalmass.control.kernel._settle`) as the compiled kernel; only the
integrator and the event location differ: each comparator's switching function is a terminal
``solve_ivp`` event with ``direction=+1`` (located by SciPy with Brent's method on its dense
output), the integration stops at the earliest, the controller settles, and a new
``solve_ivp`` starts there; sensory-input breakpoints end a solve as well.  Used to check the
compiled event times (tests/test_control.py) - slow (a Python call per evaluation).
"""

from __future__ import annotations

import numpy as np
import pandas as pd
from scipy.integrate import solve_ivp

from ..errors import InputError, SolverError
from ..params import Parameters
from .kernel import OK, STATUS_NAMES, _one_signal, _settle
from .logic import N_LOOP_STATE, init_comparators, loop_rates, motor_outputs, needs_mechanics, signal_values, switching
from .run import LOOP_STATE_SCALE, as_controller, as_load, initial_loop_state
from .spec import compile_controller

__all__ = ["simulate_reference"]


def simulate_reference(controller, params: Parameters | None = None, duration: float = 20.0, *, load=None,
                       thresholds: dict | None = None, method: str = "DOP853", rtol: float = 1e-10,
                       max_events: int = 4096) -> dict:
    """One closed-loop run integrated by SciPy with events (see the module docstring).

    Returns ``{"events": DataFrame(time_s, neuron, value), "t": [s], "y": (n x 6) states,
    "nfev": int}``: every failure raises (there is no partial result), so the result carries no
    status; atol = rtol x :data:`buccalmass.control.run.LOOP_STATE_SCALE`.

    Parameters
    ----------
    controller : Controller or str
        The controller, or a built-in preset's name or a file.
    params : Parameters, optional
        The parameters; the defaults when None.
    duration : float
        Run length [s].
    load : Load or str, optional
        The load; none when None.
    thresholds : dict, optional
        Threshold overrides by name, one value each [their units].
    method : str
        SciPy's integrator (:func:`scipy.integrate.solve_ivp`).
    rtol : float
        Relative tolerance [-].
    max_events : int
        Size of the event log.

    Returns
    -------
    dict
        As above; the states' columns are the closed loop's state layout (SI units).

    Raises
    ------
    InputError
        For more than one value of a threshold.
    SolverError
        When the controller does not settle at an event (chattering, a full event log), the
        integrator fails, or a located event is not crossed.
    """
    ctl = as_controller(controller)
    ld = as_load(load)
    params = params or Parameters.default()
    thr = ctl.thresholds(**(thresholds or {}))
    if any(a.size != 1 for a in thr.values()):
        raise InputError("simulate_reference runs one member: give one value per threshold")
    cc = compile_controller(ctl, ld, 1, thr)
    p = params.record
    on, off, sign = cc.thr_on[0], cc.thr_off[0], cc.comp_sign
    y = initial_loop_state(p)
    neurons = cc.neuron_init.copy()
    old = neurons.copy()
    comp_state = np.zeros(cc.comp_signal.size, dtype=np.int8)
    last_change = np.zeros(neurons.size)
    sig = np.empty(cc.comp_signal.size)
    mech = needs_mechanics(cc.comp_signal)
    ev_t = np.full(max_events, np.nan)
    ev_n = np.full(max_events, -1, dtype=np.int64)
    ev_v = np.zeros(max_events, dtype=np.int8)
    counters = np.zeros(3)
    row = 0
    attached = lambda: cc.load_neuron >= 0 and neurons[cc.load_neuron] == 1  # noqa: E731

    def settle(t):
        status = _settle(t, y, p, neurons, comp_state, last_change, cc.input_values[row], sig, old, cc.comp_signal, cc.comp_arg,
                         sign, on, off, cc.terms, cc.term_owner, mech, cc.load_kind, cc.load_params, cc.load_neuron,
                         ev_t, ev_n, ev_v, counters)
        if status != OK:
            raise SolverError(f"reference closed loop ({ctl.name}): {STATUS_NAMES[status]} at t = {t:.6g} s")

    signal_values(0.0, y, cc.comp_signal, cc.comp_arg, last_change, mech, cc.load_kind, cc.load_params, attached(), p, sig)
    init_comparators(sig, sign, on, comp_state)
    settle(0.0)
    t = 0.0
    ts, ys = [np.array([0.0])], [y[None, :].copy()]
    nfev = 0
    atol = rtol * LOOP_STATE_SCALE
    while t < duration:
        f2, f13, gcmd = motor_outputs(neurons, cc.motor)
        held = attached()
        out = np.empty(N_LOOP_STATE)

        def rhs(tt, yy, f2=f2, f13=f13, gcmd=gcmd, held=held):
            loop_rates(tt, yy, f2, f13, gcmd, cc.load_kind, cc.load_params, held, cc.grasp_tau, p, out)
            return out.copy()

        events = []
        for j in range(cc.comp_signal.size):
            def ev(tt, yy, j=j, state=int(comp_state[j]), held=held):
                s = _one_signal(j, tt, yy, cc.comp_signal, cc.comp_arg, last_change, cc.load_kind, cc.load_params, held, p)
                return switching(sign[j], on[j], off[j], state, s)

            ev.terminal = True
            ev.direction = 1.0
            events.append(ev)
        t_end = cc.input_times[row + 1] if row + 1 < cc.input_times.size and cc.input_times[row + 1] < duration else duration
        sol = solve_ivp(rhs, (t, t_end), y, method=method, rtol=rtol, atol=atol, events=events, dense_output=True)
        nfev += sol.nfev
        if sol.status < 0:
            raise SolverError(f"reference closed loop ({ctl.name}): {sol.message}")
        ts.append(sol.t[1:])
        ys.append(sol.y[:, 1:].T)
        if sol.status == 1:
            hits = [(te[0], j) for j, te in enumerate(sol.t_events) if te.size]
            t_ev, j = min(hits)
            # SciPy's root may sit on either side of the zero: take the first point past it on the
            # same dense output (as the compiled kernel takes the right end of its bracket)
            delta = 0.0
            while events[j](t_ev + delta, sol.sol(t_ev + delta)) <= 0.0:
                delta = max(2.0 * delta, 1e-15 * max(1.0, t_ev))
                if delta > 1e-9:
                    raise SolverError(f"reference closed loop ({ctl.name}): event {j} at t = {t_ev:.9g} s not crossed")
            t = float(t_ev + delta)
            y[:] = sol.sol(t)
            settle(t)
        else:
            t = float(sol.t[-1])
            y[:] = sol.y[:, -1]
            if t < duration:
                row += 1
                settle(t)
    n = int(counters[0])
    names = np.array(cc.neuron_names)
    events = pd.DataFrame({"time_s": ev_t[:n], "neuron": names[ev_n[:n]], "value": ev_v[:n].astype(int)})
    return {"events": events, "t": np.concatenate(ts), "y": np.concatenate(ys), "nfev": nfev}
