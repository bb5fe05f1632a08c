"""The periodic orbit of a closed loop by shooting on a Poincare section, with its monodromy
matrix and Floquet multipliers.

The section is the comparator event at which the controller's I2 drive rises from 0 (the cycle
onset of :func:`buccalmass.control.cycles.cycle_table`).  The compiled engine runs the transient
from rest (:func:`engine_transient`); Newton on the return map P(u0) - u0 = 0 then runs the
hybrid system's variational equations (:meth:`buccalmass.control.hybrid.HybridLoop.run`), whose
product of fundamental and saltation matrices over one period is the monodromy matrix.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from ..errors import SolverError
from .hybrid import Event, HybridLoop, Mode
from .logic import motor_outputs, update_neurons
from .mode_field import STICK
from .spec import LOAD_RAMP, LOAD_SEAWEED, compile_controller

__all__ = ["Cycle", "make_cycle", "is_stable", "nontrivial_multipliers", "periodic_orbit", "return_map", "engine_transient", "i2_onset", "TRANSIENT_RTOL"]

#: Relative tolerance of the transient that gives the shooting its first guess [-] (Newton then
#: works at the loop's tolerance).
TRANSIENT_RTOL = 1e-7



@dataclass
class Cycle:
    """A periodic orbit of a closed loop (:func:`periodic_orbit`).

    ``period_s`` [s]; ``u0`` the state just after the section event [SI], ``mode0``; ``section``
    (the comparator whose crossing, with the controller in ``mode0``'s state, starts the cycle:
    the onset of I2's drive); ``monodromy`` (n_phys x n_phys) and ``multipliers`` (complex,
    sorted by modulus, descending); ``events`` of one period; ``dperiod_dload_s_per_n`` [s/N]
    (None if not computed); ``newton_residual`` of the shooting [scaled]; ``loop`` (the
    HybridLoop).
    """

    loop: HybridLoop
    period_s: float
    u0: np.ndarray
    mode0: Mode
    last_change0: np.ndarray
    section: dict
    monodromy: np.ndarray
    return_jacobian: np.ndarray
    multipliers: np.ndarray
    events: list
    segments: list
    phi_full: np.ndarray
    newton_residual: float
    newton_iterations: int
    magnitude_n: float
    extras: dict = field(default_factory=dict)


def nontrivial_multipliers(multipliers) -> np.ndarray:
    """The Floquet multipliers without the trivial one (the one nearest 1, along the flow).

    Parameters
    ----------
    multipliers : array_like
        All multipliers (complex) [-].

    Returns
    -------
    ndarray
        The others, in the given order [-].
    """
    mu = np.asarray(multipliers, complex)
    if mu.size == 0:
        return mu
    return np.delete(mu, int(np.argmin(np.abs(mu - 1.0))))


def is_stable(multipliers) -> bool:
    """Whether a cycle is orbitally stable: every nontrivial multiplier inside the unit circle.

    Parameters
    ----------
    multipliers : array_like
        All multipliers (complex) [-].

    Returns
    -------
    bool
        True if stable.
    """
    rest = nontrivial_multipliers(multipliers)
    return bool(rest.size == 0 or np.max(np.abs(rest)) < 1.0)


def i2_onset(loop: HybridLoop):
    """The section's test: an event is a comparator crossing at which the I2 drive rises from 0.

    Parameters
    ----------
    loop : HybridLoop
        The closed loop (its motor map).

    Returns
    -------
    callable
        ``is_onset(event) -> bool``.
    """
    def is_onset(ev: Event) -> bool:
        return ev.drive_after[0] > 0 and motor_outputs(ev.mode_before.neurons, loop.cc.motor)[0] == 0 and ev.kind.startswith("comparator:")
    return is_onset


def engine_transient(loop: HybridLoop, magnitude: float, cycles: int, t_max: float):
    """The loop's transient from rest run by the compiled engine (:func:`buccalmass.control.simulate_closed_loop`).

    Runs ``t_max`` at the loop's tolerance (as many cycles as fit, so that the start is as close
    to the cycle as the slowest transient allows), needs more than ``cycles`` onsets of I2's
    drive in that time, then runs again to the midpoint t_e between the last onset and the
    neuron change before it (no event at t_e).  The mode at t_e is rebuilt from the engine's
    state and event log: the neurons and their last changes from the log, the hinge's mode and
    the bounds from the state (:meth:`HybridLoop.mech_mode`, :meth:`HybridLoop.set_bounds`), each
    comparator's state from its signal where that is past one threshold, and, where the signal
    is between its two thresholds (hysteresis), the one assignment with which the controller's
    neurons are a fixed point.

    Parameters
    ----------
    loop : HybridLoop
        The closed loop.
    magnitude : float
        The load's magnitude [N].
    cycles : int
        Onsets of I2's drive needed.
    t_max : float
        Duration of the engine's run [s].

    Returns
    -------
    tuple or None
        (t_e [s], u [SI], Mode, last change of each neuron [s]); None when the engine finds
        fewer cycles or the comparators are not determined (the caller then integrates the
        transient itself).
    """
    from ..params import record_array
    from .cycles import i2_onsets_from_events
    from .kernel import I_EVENTS, I_FINAL, I_STATUS, OK
    from .run import LOOP_STATE_SCALE, _integrate_compiled

    ld = loop.load
    if loop.load_kind == LOAD_RAMP:
        ld = replace(ld, force_n=magnitude, ramp_start_s=0.0, ramp_end_s=1e-9)  # the static load, ramp complete
    elif loop.load_kind == LOAD_SEAWEED:
        ld = replace(ld, grasp_force_n=magnitude)
    cc = compile_controller(loop.controller, ld, 1, {k: np.array([v]) for k, v in loop.thresholds.items()})
    P = record_array([loop.params])
    max_events = 100_000

    def engine(duration):
        out = _integrate_compiled(cc, P, duration, np.array([0.0, duration]), loop.rtol, loop.rtol * LOOP_STATE_SCALE,
                                  10_000_000, max_events, True)
        ev_t, ev_n, ev_v, info = out[2:]
        m = int(info[0, I_EVENTS])
        return ev_t[0, :m], ev_n[0, :m], ev_v[0, :m].astype(np.int8), info[0]

    times, who, values, info = engine(t_max)
    onsets = i2_onsets_from_events(cc.neuron_init, cc.motor[:, 0], times, who, values)
    if onsets.size <= cycles or onsets[-1] <= 0.0:
        return None
    t_on = onsets[-1]
    before = times[times < t_on]
    t_e = 0.5 * (t_on + (before.max() if before.size else 0.0))
    times, who, values, info = engine(t_e)
    if int(info[I_STATUS]) != OK:
        return None
    neurons = cc.neuron_init.copy()
    last_change = np.zeros(cc.neuron_init.size)
    for t, k, v in zip(times, who, values):
        neurons[k] = v
        last_change[k] = t
    y = info[I_FINAL:]  # the engine's state (X, V, a_I2, a_I1I3, F_M, g): V is algebraic here
    u = np.zeros(loop.n)
    u[:5] = y[[0, 2, 3, 4, 5]]
    for i, k in enumerate(loop.clock_neurons):
        u[5 + i] = t_e - last_change[k]
    u[loop.n - 1] = magnitude
    mode = Mode(np.zeros(cc.comp_signal.size, np.int8), neurons.copy(), STICK, False, False)
    mode.mech = loop.mech_mode(u, mode)
    loop.set_bounds(u, mode)
    sig = loop.signals(t_e, u, mode, last_change)
    past_on = loop.sign * (sig - loop.on) > 0.0
    past_off = loop.sign * (loop.off - sig) > 0.0
    free = np.flatnonzero(~past_on & ~past_off)
    if free.size > 12:
        return None
    found = []
    for bits in range(2 ** free.size):
        comp = np.where(past_on, 1, 0).astype(np.int8)
        comp[free] = [(bits >> i) & 1 for i in range(free.size)]
        trial = neurons.copy()
        if update_neurons(comp, trial, loop.inputs_now, cc.terms, cc.term_owner) >= 0 and np.array_equal(trial, neurons):
            found.append(comp)
    if len(found) != 1:
        return None
    mode.comp_state = found[0]
    return t_e, u, mode, last_change


def return_map(loop: HybridLoop, section: tuple, *, period_max: float = 60.0, variational: bool = True) -> dict:
    """One period from the section: the return map P, the period and their derivatives.

    Parameters
    ----------
    loop : HybridLoop
        The closed loop.
    section : tuple
        (u0 [SI], mode0, last change of each neuron [s], start time [s], the section's event
        kind, the controller's mode key before the section event): where the period starts.
    period_max : float
        Longest period [s].
    variational : bool
        Integrate the variational equations (for ``DP``, ``dperiod_du``).

    Returns
    -------
    dict
        ``u1`` (P(u0)) [SI], ``period_s`` [s], ``DP`` = R_u (I - f- n^T / n^T f-) Phi(T-) (n x n,
        the return map's Jacobian), ``dperiod_du`` = -n^T Phi(T-) / n^T f- (n) [s per state
        unit], ``run`` (:meth:`HybridLoop.run`'s result).

    Raises
    ------
    SolverError
        If the orbit does not return to the section within ``period_max``.
    """
    u0, mode0, lc0, t_start, section_kind, key0 = section
    onset = i2_onset(loop)

    def back(ev):
        return ev.kind == section_kind and ev.mode_before.key() == key0 and onset(ev)

    out = loop.run(t_start, u0, mode0, lc0, t_max=t_start + period_max, variational=variational, stop=back, keep_segments=variational)
    if not out["stopped"]:
        raise SolverError(f"cycle ({loop.controller.name}): no return to the section ({section_kind}) within {period_max:g} s: "
                          "the cycle is lost (stall or a different behaviour)")
    res = {"u1": out["u"], "period_s": float(out["t"] - t_start), "run": out, "DP": None, "dperiod_du": None}
    if variational:
        last = out["events"][-1]
        n = loop.n
        denom = float(last.normal @ last.field_before)
        Pi = np.eye(n) - np.outer(last.field_before, last.normal) / denom  # along f- onto the section
        R = np.eye(n)
        for i in range(loop.n_clk):
            if last.u_after[5 + i] == 0.0 and last.u_before[5 + i] != 0.0:
                R[5 + i, 5 + i] = 0.0  # the section event resets this clock
        res["DP"] = R @ Pi @ last.phi_before
        res["dperiod_du"] = -(last.normal @ last.phi_before) / denom
    return res


def _first_section(loop: HybridLoop, mag: float, transient_cycles: int, t_transient: float, period_max: float, engine: bool) -> tuple:
    """The section state after the transient from rest (:func:`periodic_orbit`)."""
    onset = i2_onset(loop)
    start = engine_transient(loop, mag, transient_cycles, t_transient) if engine else None
    if start is None:  # from rest in this module's integrator: all transient_cycles cycles
        t_a, (u, mode, lc), cycles_left = 0.0, loop.start(mag), transient_cycles
    else:  # the compiled engine ran the transient; the last stretch to the section runs here
        t_a, u, mode, lc = start
        cycles_left = 0
    count = [0]

    def stop(ev):
        if onset(ev):
            count[0] += 1
        return count[0] > cycles_left

    out = loop.run(t_a, u, mode, lc, t_max=t_a + (t_transient if start is None else period_max), stop=stop, rtol=TRANSIENT_RTOL)
    if not out["stopped"]:
        raise SolverError(f"cycle ({loop.controller.name}): fewer than {transient_cycles} cycles within {t_transient:g} s "
                          "(the loop stalls or never restarts I2): no cycle to find")
    ev = out["events"][-1]
    return out["u"], out["mode"], out["last_change"], out["t"], ev.kind, ev.mode_before.key()


def periodic_orbit(loop: HybridLoop, *, magnitude: float | None = None, transient_cycles: int = 6, t_transient: float = 120.0,
                   tol: float = 1e-10, max_newton: int = 12, guess=None, period_max: float = 60.0, engine: bool = True) -> Cycle:
    """The periodic orbit by shooting on the Poincare section of I2's drive onset.

    From the engine's resting start a transient gives the guess: with ``engine`` (default) the
    compiled engine runs ``t_transient`` (at least ``transient_cycles`` cycles in it) up to
    shortly before the last section crossing (:func:`engine_transient`), and only the stretch
    from there to the crossing runs in the hybrid system's integrator; without it (or when the
    engine's end state does not fix the controller's mode), ``transient_cycles`` cycles at rtol
    :data:`TRANSIENT_RTOL` run there.  Then Newton on P(u0) - u0 = 0 with the Jacobian of
    :func:`return_map`, to ``tol`` in the scaled state.

    Parameters
    ----------
    loop : HybridLoop
        The closed loop.
    magnitude : float, optional
        The load's magnitude [N] (default the loop's).
    transient_cycles : int
        Cycles of the transient.
    t_transient : float
        Longest transient [s].
    tol : float
        Newton's tolerance in the scaled state [-].
    max_newton : int
        Largest number of Newton steps.
    guess : tuple, optional
        A section state to start Newton from (:func:`return_map`'s ``section``), e.g. a nearby cycle's.
    period_max : float
        Longest period [s].
    engine : bool
        Run the transient in the compiled engine.

    Returns
    -------
    Cycle
        The orbit.

    Raises
    ------
    SolverError
        If no cycle: the run stalls (no section crossing within ``period_max``) or Newton does
        not converge.
    """
    mag = loop.magnitude0 if magnitude is None else float(magnitude)
    if guess is None:
        guess = _first_section(loop, mag, transient_cycles, t_transient, period_max, engine)
    u0, mode0, lc0, t_start, section_kind, key0 = guess
    u0 = u0.copy()
    u0[loop.n - 1] = mag
    m = loop.n_phys
    history = []
    for it in range(max_newton + 1):
        rm = return_map(loop, (u0, mode0, lc0, t_start, section_kind, key0), period_max=period_max)
        u1, DP = rm["u1"], rm["DP"]
        history.append(float(np.max(np.abs((u1 - u0)[:m] / loop.scale[:m]))))
        if history[-1] < tol or it == max_newton or (it >= 2 and history[-1] > 0.5 * history[-2] and history[-1] < 1e3 * tol):
            break  # converged, or at the integration's noise floor
        if it >= 3 and history[-1] > history[-2] > history[-3]:
            break  # diverging: no cycle near the guess
        try:
            delta = np.linalg.solve(DP[:m, :m] - np.eye(m), -(u1 - u0)[:m])
        except np.linalg.LinAlgError:
            raise SolverError(f"cycle ({loop.controller.name}): a multiplier is 1 (DP - I singular): the cycle is not isolated") from None
        u0 = u0.copy()
        u0[:m] += delta
        if not np.all(np.isfinite(u0)):
            break
    if history[-1] > max(tol, 1e-8):
        raise SolverError(f"cycle ({loop.controller.name}): shooting did not converge (residual {history[-1]:.2g} after {it} Newton steps)")
    return make_cycle(loop, rm, (u0, mode0, lc0, t_start, section_kind, key0), mag, history)


def make_cycle(loop: HybridLoop, rm: dict, section: tuple, mag: float, history: list) -> Cycle:
    """The :class:`Cycle` of a converged return map.

    Parameters
    ----------
    loop : HybridLoop
        The closed loop.
    rm : dict
        :func:`return_map`'s result at the fixed point.
    section : tuple
        The section state it started from (:func:`return_map`).
    mag : float
        The load's magnitude [N].
    history : list of float
        Newton's residuals [-, scaled].

    Returns
    -------
    Cycle
        The orbit.
    """
    u0, mode0, lc0, t_start, section_kind, key0 = section
    m = loop.n_phys
    out = rm["run"]
    M = out["phi"]
    mult = np.linalg.eigvals(M[:m, :m])
    mult = mult[np.argsort(-np.abs(mult))]
    return Cycle(loop, rm["period_s"], u0.copy(), mode0.copy(), lc0 - t_start, {"event": section_kind, "start_time_s": t_start},
                 M[:m, :m].copy(), rm["DP"].copy(), mult, out["events"], out["segments"], M.copy(), history[-1], len(history) - 1, mag,
                 {"t_start": t_start, "key0": key0, "newton_history": history, "dperiod_du": rm["dperiod_du"]})
