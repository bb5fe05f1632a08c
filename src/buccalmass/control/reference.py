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

    Every failure raises (there is no partial result), so the result carries no status;
    atol = rtol x :data:`buccalmass.control.run.LOOP_STATE_SCALE`.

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
        ``events``: a DataFrame of (``time_s`` [s], ``neuron``, ``value`` 0/1), one row per
        change of a neuron; ``t``: the solver's output times [s], shape (n,); ``y``: the states
        there, shape (n, 6), the closed loop's state layout (SI units); ``nfev``: right-hand side
        evaluations [-].

    Raises
    ------
    InputError
        For more than one value of a threshold.
    SolverError
        When the controller does not settle at an event (chattering, a full event log), the
        integrator fails, or a located event is not crossed.
    """
    ctl, ld = as_controller(controller), as_load(load)
    thr = ctl.thresholds(**(thresholds or {}))
    if any(a.size != 1 for a in thr.values()):
        raise InputError("simulate_reference runs one member: give one value per threshold")
    loop = _Loop(ctl.name, compile_controller(ctl, ld, 1, thr), (params or Parameters.default()).record, max_events)
    t, nfev = 0.0, 0
    ts, ys = [np.array([0.0])], [loop.y[None, :].copy()]
    atol = rtol * LOOP_STATE_SCALE
    while t < duration:
        rhs, events = loop.rates(), loop.switching_events()
        t_end = loop.next_input_time(duration)
        sol = solve_ivp(rhs, (t, t_end), loop.y, method=method, rtol=rtol, atol=atol, events=events, dense_output=True)
        nfev += sol.nfev
        if sol.status < 0:
            raise SolverError(f"reference closed loop ({ctl.name}): {sol.message}")
        ts.append(sol.t[1:])
        ys.append(sol.y[:, 1:].T)
        if sol.status == 1:  # an event: the controller settles just past it
            t = loop.past_event(sol, events)
            loop.y[:] = sol.sol(t)
            loop.settle(t)
        else:  # an input breakpoint (the next row of the sensory inputs) or the end
            t = float(sol.t[-1])
            loop.y[:] = sol.y[:, -1]
            if t < duration:
                loop.row += 1
                loop.settle(t)
    return {"events": loop.event_table(), "t": np.concatenate(ts), "y": np.concatenate(ys), "nfev": nfev}


class _Loop:
    """The controller's state between solves: neurons, comparators, event log, sensory-input row."""

    def __init__(self, name: str, cc, p, max_events: int):
        self.name, self.cc, self.p = name, cc, p
        self.on, self.off, self.sign = cc.thr_on[0], cc.thr_off[0], cc.comp_sign
        self.y = initial_loop_state(p)
        self.neurons = cc.neuron_init.copy()
        self.old = self.neurons.copy()
        self.comp_state = np.zeros(cc.comp_signal.size, dtype=np.int8)
        self.last_change = np.zeros(self.neurons.size)
        self.sig = np.empty(cc.comp_signal.size)
        self.mech = needs_mechanics(cc.comp_signal)
        self.ev_t = np.full(max_events, np.nan)
        self.ev_n = np.full(max_events, -1, dtype=np.int64)
        self.ev_v = np.zeros(max_events, dtype=np.int8)
        self.counters = np.zeros(3)
        self.row = 0
        signal_values(0.0, self.y, cc.comp_signal, cc.comp_arg, self.last_change, self.mech, cc.load_kind, cc.load_params,
                      self.attached(), p, self.sig)
        init_comparators(self.sig, self.sign, self.on, self.comp_state)
        self.settle(0.0)

    def attached(self) -> bool:
        """Whether the load is held (its neuron on)."""
        return self.cc.load_neuron >= 0 and self.neurons[self.cc.load_neuron] == 1

    def settle(self, t: float) -> None:
        """Let the controller settle at ``t`` [s] (:func:`buccalmass.control.kernel._settle`); raise unless it does."""
        cc = self.cc
        status = _settle(t, self.y, self.p, self.neurons, self.comp_state, self.last_change, cc.input_values[self.row], self.sig,
                         self.old, cc.comp_signal, cc.comp_arg, self.sign, self.on, self.off, cc.terms, cc.term_owner, self.mech,
                         cc.load_kind, cc.load_params, cc.load_neuron, self.ev_t, self.ev_n, self.ev_v, self.counters)
        if status != OK:
            raise SolverError(f"reference closed loop ({self.name}): {STATUS_NAMES[status]} at t = {t:.6g} s")

    def rates(self):
        """The right-hand side for the neurons now on (motor outputs and grasp held fixed until the next event)."""
        cc, p = self.cc, self.p
        f2, f13, gcmd = motor_outputs(self.neurons, cc.motor)
        held = self.attached()
        out = np.empty(N_LOOP_STATE)

        def rhs(tt, yy):
            loop_rates(tt, yy, f2, f13, gcmd, cc.load_kind, cc.load_params, held, cc.grasp_tau, p, out)
            return out.copy()

        return rhs

    def switching_events(self) -> list:
        """One terminal ``solve_ivp`` event per comparator: its switching function, rising through 0."""
        cc, p, held = self.cc, self.p, self.attached()
        events = []
        for j in range(cc.comp_signal.size):
            def ev(tt, yy, j=j, state=int(self.comp_state[j])):
                s = _one_signal(j, tt, yy, cc.comp_signal, cc.comp_arg, self.last_change, cc.load_kind, cc.load_params, held, p)
                return switching(self.sign[j], self.on[j], self.off[j], state, s)

            ev.terminal = True
            ev.direction = 1.0
            events.append(ev)
        return events

    def next_input_time(self, duration: float) -> float:
        """End of this solve [s]: the next sensory-input breakpoint, or ``duration``."""
        times, k = self.cc.input_times, self.row + 1
        return times[k] if k < times.size and times[k] < duration else duration

    def past_event(self, sol, events) -> float:
        """The first time [s] past the earliest located event at which its switching function is positive.

        SciPy's root may sit on either side of the zero: the first point past it on the same dense
        output is taken (as the compiled kernel takes the right end of its bracket).
        """
        t_ev, j = min((te[0], j) for j, te in enumerate(sol.t_events) if te.size)
        delta = 0.0
        while events[j](t_ev + delta, sol.sol(t_ev + delta)) <= 0.0:
            delta = max(2.0 * delta, 1e-15 * max(1.0, t_ev))
            if delta > 1e-9:
                raise SolverError(f"reference closed loop ({self.name}): event {j} at t = {t_ev:.9g} s not crossed")
        return float(t_ev + delta)

    def event_table(self) -> pd.DataFrame:
        """The event log: ``time_s`` [s], ``neuron``, ``value`` (0/1)."""
        n = int(self.counters[0])
        names = np.array(self.cc.neuron_names)
        return pd.DataFrame({"time_s": self.ev_t[:n], "neuron": names[self.ev_n[:n]], "value": self.ev_v[:n].astype(int)})
