"""The closed loop as a hybrid dynamical system: modes, events, saltation matrices.

Between events the closed loop (:mod:`buccalmass.control.logic`) is a smooth ODE in the
continuous state u (:mod:`buccalmass.control.mode_field`) in one *mode*: the Boolean
controller's state (comparators, neurons), the hinge's mechanical mode (protracting, stuck,
retracting) and whether each activation sits on its lower bound.  Modes change at *events*,
zeros of a switching function h(u), located by the compiled integrator
(:mod:`buccalmass.control.variational`).  With the vector fields f- before and f+ after the
event and R the event's reset of the state (clocks of neurons that changed set to 0), the
first-order change of a perturbation across the event is the saltation matrix (Aizerman &
Gantmacher 1958; Leine & Nijmeijer 2004)

    S = R_u + (f+ - R_u f-) grad(h)^T / (grad(h)^T f-),

derived for this model's switches in docs/cycles.md.  The controller's update at an event is
the engine's rule (:mod:`buccalmass.control.kernel`), run here in Python on the compiled
controller functions: events are few per cycle, the integration between them is compiled.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..dopri import C_H, C_T, EVENT, MAX_STEPS, NOT_FINITE, OK, STEP_TOO_SMALL, fresh_carry
from ..dynamics import activation_inputs, initial_state
from ..errors import InputError, SolverError
from ..params import Parameters
from .logic import MAX_SWEEPS, init_comparators, motor_outputs, needs_mechanics, refresh_comparators, update_neurons
from .run import as_controller, as_load
from .mode_field import (
    N_HINGE_BOUND_FUNCTIONS,
    PROTRACT,
    RETRACT,
    STICK,
    branch_forces,
    comparator_signals,
    mode_field,
    mode_field_jacobian,
    mode_velocity,
    switching_functions,
)
from .spec import LOAD_RAMP, LOAD_SEAWEED, SIG_TIME, SIG_TIME_IN_STATE, Controller, Load, compile_controller
from .variational import BUFFER_FULL, dense_states, integrate_mode, new_record

__all__ = ["HybridLoop", "Mode", "Event", "DenseOutput", "STATE_NAMES", "STATE_UNITS", "MODE_NAMES"]

#: Names and units of the physical continuous state (clocks follow, named by their neuron).
STATE_NAMES = ("x_m", "a_i2", "a_i1i3", "maxwell_force_n", "grasp")
STATE_UNITS = ("m", "1", "1", "N", "1")
MODE_NAMES = {PROTRACT: "protracting", STICK: "stuck", RETRACT: "retracting"}
STATUS_NAMES = {MAX_STEPS: "the maximum number of steps reached", NOT_FINITE: "a non-finite state",
                STEP_TOO_SMALL: "the step size fell below its floor"}
#: Steps per block of a segment's dense-output record (blocks are added as needed).
RECORD_CHUNK = 2048
#: Largest number of step attempts in one mode's stretch.
MAX_SEGMENT_STEPS = 2_000_000


class DenseOutput:
    """One mode's stretch, at any time within it: the recorded steps' continuous extension.

    Parameters
    ----------
    chunks : list of tuple
        (step record of :func:`buccalmass.control.variational.new_record`, steps in it).
    """

    def __init__(self, chunks):
        parts = [tuple(a[:m] for a in rec) for rec, m in chunks if m > 0]
        if not parts:
            rec, _ = chunks[0]
            parts = [tuple(a[:0] for a in rec)]
        self.record = tuple(np.ascontiguousarray(np.concatenate([p[i] for p in parts])) for i in range(7))
        self.n_steps = int(self.record[0].size)

    def __call__(self, t: float) -> np.ndarray:
        """The integrated vector at one time.

        Parameters
        ----------
        t : float
            Time [s] within the stretch.

        Returns
        -------
        ndarray
            [u, Phi] or u [SI].
        """
        return self.at(np.array([float(t)]))[0]

    def at(self, times) -> np.ndarray:
        """The integrated vector at several times.

        Parameters
        ----------
        times : array_like
            Times [s] within the stretch.

        Returns
        -------
        ndarray
            (times x size) [SI].
        """
        if self.n_steps == 0:
            raise SolverError("cycle: a mode's stretch has no step (an event at its start)")
        return dense_states(np.asarray(times, float), self.record, self.n_steps)


@dataclass
class Mode:
    """The discrete state: comparators, neurons, the hinge's mode, the activations' bounds."""

    comp_state: np.ndarray
    neurons: np.ndarray
    mech: int
    pin2: bool
    pin13: bool

    def copy(self) -> "Mode":
        """An independent copy.

        Returns
        -------
        Mode
            The copy.
        """
        return Mode(self.comp_state.copy(), self.neurons.copy(), self.mech, self.pin2, self.pin13)

    def key(self) -> tuple:
        """The controller's part of the mode, hashable.

        Returns
        -------
        tuple
            (comparator states, neurons) as bytes.
        """
        return (self.comp_state.tobytes(), self.neurons.tobytes())


@dataclass(frozen=True)
class Event:
    """One event of a traced orbit: time [s], what (``comparator:NAME``, ``hinge:A->B``,
    ``bound:a_i2``/``bound:a_i1i3``), the neurons that changed (name, value), the states before
    and after, the saltation matrix, the surface's gradient and the field before."""

    time_s: float
    kind: str
    changes: tuple
    u_before: np.ndarray
    u_after: np.ndarray
    saltation: np.ndarray | None
    normal: np.ndarray | None
    field_before: np.ndarray | None
    phi_before: np.ndarray | None
    mode_before: Mode
    mode_after: Mode
    drive_after: tuple


class HybridLoop:
    """A controller (+ load) on the model as a hybrid system (module docstring).

    The load's magnitude eps [N] is ``force_n`` of a ramp (held, ramp complete) or
    ``grasp_force_n`` of a seaweed.

    Parameters
    ----------
    controller : Controller or str
        A Controller, or a built-in controller's name or a TOML file.
    params : Parameters, optional
        The model's parameters (SI units); the defaults when None.
    load : Load or str, optional
        A Load, or a built-in load's name or a TOML file; None gives the static force eps x g
        (the Chiel lab's kinetic-model load with its ramp complete) at magnitude ``load_n``.
    load_n : float, optional
        The static load's magnitude [N] when ``load`` is None.
    thresholds : dict, optional
        Comparator values {name: value} [the signal's unit], one value each.
    rtol : float
        Relative tolerance of the integrations [-].
    """

    def __init__(self, controller, params: Parameters | None = None, *, load=None, load_n: float | None = None,
                 thresholds: dict | None = None, rtol: float = 1e-10):
        self.controller = as_controller(controller)
        ld = as_load(load)
        self.params = params or Parameters.default()
        self.p = self.params.record
        thr = self.controller.thresholds(**(thresholds or {}))
        if any(a.size != 1 for a in thr.values()):
            raise InputError("cycle: give one value per threshold")
        self.thresholds = {k: float(v[0]) for k, v in thr.items()}
        if ld is None:
            ld = Load("static", "ramp", force_n=0.0, ramp_start_s=0.0, ramp_end_s=1e-9, source="static load eps x g")
            self.load_label = "static"
        else:
            self.load_label = ld.name
            if ld.kind == "seaweed" and math.isfinite(ld.strength_n):
                raise InputError(f"cycle: load {ld.name} breaks (strength {ld.strength_n:g} N); a cycle needs an unbreakable load "
                                 "(strength_n = inf), e.g. the built-in 'seaweed'")
        self.load = ld
        cc = compile_controller(self.controller, ld, 1, {k: np.array([v]) for k, v in self.thresholds.items()})
        self.cc = cc
        if np.any(cc.comp_signal == SIG_TIME):
            raise InputError(f"cycle: controller {self.controller.name} reads time_s: not autonomous, no periodic orbit")
        if cc.input_times.size > 1:
            raise InputError(f"cycle: controller {self.controller.name} has sensory inputs that change in time; a cycle needs constant inputs")
        self.load_kind = cc.load_kind
        self.lp = cc.load_params.copy()
        if self.load_kind == LOAD_RAMP:
            self.lp[1], self.lp[2] = -2.0, -1.0  # ramp complete at every time: a static load
            self.mag_index = 0
            self.magnitude0 = float(ld.force_n)
        elif self.load_kind == LOAD_SEAWEED:
            self.mag_index = 3
            self.magnitude0 = float(ld.grasp_force_n)
        else:
            self.mag_index = -1
            self.magnitude0 = 0.0
        if load_n is not None:
            if not (isinstance(load_n, (int, float)) and math.isfinite(load_n) and load_n >= 0):
                raise InputError(f"cycle: load magnitude must be a number >= 0 N, got {load_n!r}")
            self.magnitude0 = float(load_n)
        self.clock_neurons = sorted({int(a) for a, s in zip(cc.comp_arg, cc.comp_signal) if s == SIG_TIME_IN_STATE})
        self.clock_array = np.array(self.clock_neurons, dtype=np.int64)
        self.n_clk = len(self.clock_neurons)
        self.n = 5 + self.n_clk + 1
        self.n_phys = 5 + self.n_clk
        self.on, self.off, self.sign = cc.thr_on[0].copy(), cc.thr_off[0].copy(), cc.comp_sign
        self.mech_needed = bool(needs_mechanics(cc.comp_signal))
        self.comp_names = [c.name for c in self.controller.comparators] + ["_seaweed_break", "_seaweed_low", "_seaweed_open"][: cc.comp_signal.size - len(self.controller.comparators)]
        self.rtol = float(rtol)
        bml = self.p.buccal_mass_length
        scale = np.array([bml, 1.0, 1.0, 0.1, 1.0] + [1.0] * self.n_clk + [0.1])
        self.scale = scale
        self.steps = 1e-7 * scale
        self.atol = self.rtol * scale
        self.floor2 = -self.p.activation_offset
        self.floor13 = self.p.i1i3_activation_floor
        self.inputs_now = cc.input_values[0].copy()

    # ---------------------------------------------------------------- pieces

    def state_names(self) -> list[str]:
        """Names of the physical continuous state.

        Returns
        -------
        list of str
            One per component (units: :data:`STATE_UNITS`, then the clocks [s]).
        """
        return list(STATE_NAMES) + [f"clock_{self.cc.neuron_names[k]}_s" for k in self.clock_neurons]

    def attached(self, mode: Mode) -> bool:
        """Whether a seaweed is held (its reserved neuron is on).

        Parameters
        ----------
        mode : Mode
            The discrete state.

        Returns
        -------
        bool
            True if held.
        """
        return self.cc.load_neuron >= 0 and mode.neurons[self.cc.load_neuron] == 1

    def drive(self, mode: Mode):
        """The motor outputs of the mode's neurons.

        Parameters
        ----------
        mode : Mode
            The discrete state.

        Returns
        -------
        tuple of float
            (I2 [Hz], I1/I3 [Hz], grasp command [-]).
        """
        return motor_outputs(mode.neurons, self.cc.motor)

    def args(self, mode: Mode) -> tuple:
        """The compiled vector field's arguments in a mode.

        Parameters
        ----------
        mode : Mode
            The discrete state.

        Returns
        -------
        tuple
            ``fargs`` of :func:`buccalmass.control.mode_field.mode_field`.
        """
        f2, f13, gcmd = self.drive(mode)
        return (self.n, self.n_clk, int(mode.mech), bool(mode.pin2), bool(mode.pin13), float(f2), float(f13), float(gcmd),
                int(self.load_kind), self.lp, int(self.mag_index), bool(self.attached(mode)), float(self.cc.grasp_tau), self.p)

    def switch_args(self, mode: Mode, last_change) -> tuple:
        """The compiled switching functions' arguments in a mode.

        Parameters
        ----------
        mode : Mode
            The discrete state.
        last_change : ndarray
            Time of each neuron's last change [s] (the clocks' neurons are read from the state).

        Returns
        -------
        tuple
            ``sargs`` of :func:`buccalmass.control.mode_field.comparator_signals`.
        """
        return (mode.comp_state, self.cc.comp_signal, self.cc.comp_arg, self.clock_array, np.asarray(last_change, float),
                self.mech_needed, self.sign, self.on, self.off, self.floor2, self.floor13)

    def field(self, u, mode: Mode) -> np.ndarray:
        """du/dt in a mode.

        Parameters
        ----------
        u : array_like
            The continuous state [SI].
        mode : Mode
            The discrete state.

        Returns
        -------
        ndarray
            [state units per s].
        """
        out = np.empty(self.n)
        mode_field(np.asarray(u, float), self.args(mode), out)
        return out

    def jacobian(self, u, mode: Mode) -> np.ndarray:
        """d(du/dt)/du in a mode (central differences).

        Parameters
        ----------
        u : array_like
            The continuous state [SI].
        mode : Mode
            The discrete state.

        Returns
        -------
        ndarray
            (n x n) [1/s in state units].
        """
        f0 = np.empty(self.n)
        jac = np.empty((self.n, self.n))
        mode_field_jacobian(np.asarray(u, float), self.args(mode), self.steps, f0, jac)
        return jac

    def velocity(self, u, mode: Mode) -> float:
        """The sphere's velocity in a mode.

        Parameters
        ----------
        u : array_like
            The continuous state [SI].
        mode : Mode
            The discrete state.

        Returns
        -------
        float
            V [m/s].
        """
        return float(mode_velocity(np.asarray(u, float), self.args(mode)))

    def signals(self, t, u, mode: Mode, last_change) -> np.ndarray:
        """Each comparator's signal (:func:`buccalmass.control.logic.signal_values`).

        Parameters
        ----------
        t : float
            Time [s].
        u : array_like
            The continuous state [SI].
        mode : Mode
            The discrete state.
        last_change : ndarray
            Time of each neuron's last change [s].

        Returns
        -------
        ndarray
            [signal units].
        """
        sig = np.empty(self.cc.comp_signal.size)
        comparator_signals(float(t), np.asarray(u, float), self.args(mode), self.switch_args(mode, last_change), sig)
        return sig

    def branch_forces(self, u, mode: Mode):
        """The hinge's Filippov tests with the load.

        Parameters
        ----------
        u : array_like
            The continuous state [SI].
        mode : Mode
            The discrete state.

        Returns
        -------
        tuple of float
            (f+, f-) [N].
        """
        return branch_forces(np.asarray(u, float), self.args(mode))

    def mech_mode(self, u, mode: Mode) -> int:
        """The hinge's mode at u by the engine's Filippov rule.

        Parameters
        ----------
        u : array_like
            The continuous state [SI].
        mode : Mode
            The discrete state (its neurons: the load held or not).

        Returns
        -------
        int
            PROTRACT, STICK or RETRACT.
        """
        fp, fm = self.branch_forces(u, mode)
        protract, retract = fp > 0.0, fm < 0.0
        if protract and retract:
            protract = fp >= -fm
            retract = not protract
        return PROTRACT if protract else (RETRACT if retract else STICK)

    def set_bounds(self, u, mode: Mode) -> None:
        """Set in ``mode`` whether each activation sits on its lower bound with the drive pushing it down.

        Parameters
        ----------
        u : array_like
            The continuous state [SI].
        mode : Mode
            The discrete state, updated.
        """
        f2, f13, _ = self.drive(mode)
        u2, u13 = activation_inputs(f2, f13, self.p)
        beta = self.p.activation_beta
        mode.pin2 = bool(u[1] <= self.floor2 + 1e-12 and u2 - (beta + (1 - beta) * u2) * u[1] <= 0.0)
        mode.pin13 = bool(u[2] <= self.floor13 + 1e-12 and u13 - (beta + (1 - beta) * u13) * u[2] <= 0.0)

    def settle(self, t, u, mode: Mode, last_change) -> tuple[np.ndarray, list]:
        """The controller's update at an event, then the resets and the new mechanical mode.

        :mod:`buccalmass.control.kernel`'s rule: comparators with a positive switching function
        flip, neurons update synchronously, repeat; then the clocks of changed neurons reset and
        the hinge's mode and the bounds are set.

        Parameters
        ----------
        t : float
            Time [s].
        u : array_like
            The continuous state [SI].
        mode : Mode
            The discrete state, updated.
        last_change : ndarray
            Time of each neuron's last change [s], updated.

        Returns
        -------
        tuple
            (state after the reset [SI], [(neuron index, value), ...]).
        """
        u = np.asarray(u, float).copy()
        changes = []
        for _ in range(MAX_SWEEPS):
            sig = self.signals(t, u, mode, last_change)
            flips = refresh_comparators(sig, self.sign, self.on, self.off, mode.comp_state)
            old = mode.neurons.copy()
            if update_neurons(mode.comp_state, mode.neurons, self.inputs_now, self.cc.terms, self.cc.term_owner) < 0:
                raise SolverError(f"cycle ({self.controller.name}): the controller chatters at t = {t:.6g} s")
            changed = np.flatnonzero(mode.neurons != old)
            for k in changed:
                changes.append((int(k), int(mode.neurons[k])))
                last_change[k] = t
                if k in self.clock_neurons:
                    u[5 + self.clock_neurons.index(k)] = 0.0
            if changed.size == 0 and flips == 0:
                break
        else:
            raise SolverError(f"cycle ({self.controller.name}): the controller chatters at t = {t:.6g} s")
        mode.mech = self.mech_mode(u, mode)
        self.set_bounds(u, mode)
        return u, changes

    def switching_functions(self, t, u, mode: Mode, last_change) -> np.ndarray:
        """All switching functions of a mode, negative until their event
        (:func:`buccalmass.control.mode_field.switching_functions`).

        Parameters
        ----------
        t : float
            Time [s].
        u : array_like
            The continuous state [SI].
        mode : Mode
            The discrete state.
        last_change : ndarray
            Time of each neuron's last change [s].

        Returns
        -------
        ndarray
            Comparators, then the hinge's two and the two bounds [signal units, N, -].
        """
        out = np.empty(self.cc.comp_signal.size + N_HINGE_BOUND_FUNCTIONS)
        switching_functions(float(t), np.asarray(u, float), self.args(mode), self.switch_args(mode, last_change), out)
        return out

    def event_kind(self, j: int, mode: Mode) -> str:
        """A name for a switching function.

        Parameters
        ----------
        j : int
            Its index (:meth:`switching_functions`).
        mode : Mode
            The discrete state.

        Returns
        -------
        str
            ``comparator:NAME``, ``hinge:A->B`` or ``bound:a_i2`` / ``bound:a_i1i3``.
        """
        n_c = self.cc.comp_signal.size
        if j < n_c:
            return f"comparator:{self.comp_names[j]}"
        if j == n_c:
            return "hinge:protracting->stuck" if mode.mech == PROTRACT else "hinge:stuck->protracting"
        if j == n_c + 1:
            return "hinge:stuck->retracting" if mode.mech == STICK else "hinge:retracting->stuck"
        return "bound:a_i2" if j == n_c + 2 else "bound:a_i1i3"

    # ---------------------------------------------------------------- integration

    def start(self, magnitude: float | None = None):
        """The engine's initial state (at rest, grasp open), the controller settled at t = 0.

        Parameters
        ----------
        magnitude : float, optional
            The load's magnitude [N] (default the loop's).

        Returns
        -------
        tuple
            (u [SI], Mode, last change of each neuron [s]).
        """
        y = initial_state(self.p)  # the engine's start: at rest, activations at their bounds; the grasp open (g = 0)
        u = np.zeros(self.n)
        u[:4] = y[[0, 2, 3, 4]]
        u[self.n - 1] = self.magnitude0 if magnitude is None else magnitude
        mode = Mode(np.zeros(self.cc.comp_signal.size, np.int8), self.cc.neuron_init.copy(), STICK, False, False)
        mode.mech = self.mech_mode(u, mode)
        last_change = np.zeros(self.cc.neuron_init.size)
        sig = self.signals(0.0, u, mode, last_change)
        init_comparators(sig, self.sign, self.on, mode.comp_state)
        u, _ = self.settle(0.0, u, mode, last_change)
        return u, mode, last_change

    def run(self, t0, u0, mode0: Mode, last_change0, *, t_max: float, variational: bool = False, stop=None, phi0=None,
            keep_segments: bool = False, max_events: int = 100000, rtol: float | None = None) -> dict:
        """Integrate from (t0, u0, mode0) until ``stop(event)`` is True or ``t_max``.

        Each mode's stretch runs in compiled code (:func:`buccalmass.control.variational.integrate_mode`);
        at each event the controller settles here and, with ``variational``, the saltation
        matrix updates the fundamental matrix.

        Parameters
        ----------
        t0 : float
            Start time [s].
        u0 : array_like
            Start state [SI].
        mode0 : Mode
            Start mode.
        last_change0 : ndarray
            Time of each neuron's last change [s].
        t_max : float
            End time [s].
        variational : bool
            Integrate the fundamental matrix too.
        stop : callable, optional
            ``stop(event) -> bool``: end after this event.
        phi0 : ndarray, optional
            Start fundamental matrix (n x n) [-] (default the identity).
        keep_segments : bool
            Keep each mode's dense output.
        max_events : int
            Largest number of events.
        rtol : float, optional
            Relative tolerance of this run [-] (default the loop's).

        Returns
        -------
        dict
            ``t`` [s], ``u``, ``mode``, ``last_change`` (the end), ``events`` (list of
            :class:`Event`), ``phi`` (the fundamental matrix incl. saltations, if
            ``variational``), ``segments`` [(t_a [s], t_b [s], :class:`DenseOutput`, mode)] if
            ``keep_segments``, ``stopped``.
        """
        n = self.n
        rtol = self.rtol if rtol is None else float(rtol)
        t = float(t0)
        u = np.asarray(u0, float).copy()
        mode = mode0.copy()
        last_change = last_change0.copy()
        phi = (np.eye(n) if phi0 is None else phi0.copy()) if variational else None
        events, segments = [], []
        h = 0.0
        stopped = False
        while t < t_max and len(events) < max_events:
            status, t_new, y_new, h, dense = self._segment(t, u, phi, mode, last_change, t_max, rtol, h)
            if keep_segments:
                segments.append((t, t_new, dense, mode.copy()))
            if status != EVENT:
                t, u = t_new, y_new[:n].copy()
                if variational:
                    phi = y_new[n:].reshape(n, n).copy()
                break
            event, u, phi = self._event(t_new, y_new, mode, last_change, variational)
            events.append(event)
            t = t_new
            if stop is not None and stop(event):
                stopped = True
                break
        return {"t": t, "u": u, "mode": mode, "last_change": last_change, "events": events, "phi": phi, "segments": segments,
                "stopped": stopped}

    def _segment(self, t, u, phi, mode: Mode, last_change, t_max, rtol, h):
        """One mode's stretch in compiled code: (status, end time [s], end vector, next step [s], dense output)."""
        n = self.n
        if phi is None:
            work, atol = u.copy(), rtol * self.scale
        else:
            work = np.concatenate([u, phi.reshape(-1)])
            atol = np.concatenate([rtol * self.scale, np.full(n * n, rtol)])
        k = np.empty((7, work.size))
        carry = fresh_carry()
        carry[C_T] = t
        carry[C_H] = h
        fargs, sargs = self.args(mode), self.switch_args(mode, last_change)
        chunks = []
        while True:
            record = new_record(RECORD_CHUNK, work.size)
            status, m = integrate_mode(work, k, carry, float(t_max), fargs, sargs, self.steps, n, rtol, atol, record, 0, MAX_SEGMENT_STEPS)
            chunks.append((record, m))
            if status != BUFFER_FULL:
                break
        if status not in (OK, EVENT):
            raise SolverError(f"cycle ({self.controller.name}): {STATUS_NAMES.get(status, status)} at t = {carry[C_T]:.6g} s "
                              f"({MODE_NAMES[mode.mech]})")
        return status, float(carry[C_T]), work, float(carry[C_H]), DenseOutput(chunks)

    def _event(self, t, y, mode: Mode, last_change, variational: bool):
        """The event at (t, y): which switching function, the controller's update, the saltation
        matrix.  Updates ``mode`` and ``last_change``; returns (Event, state after, Phi after)."""
        n = self.n
        u_pre = y[:n].copy()
        j = int(np.argmax(self.switching_functions(t, u_pre, mode, last_change)))
        kind = self.event_kind(j, mode)
        mode_before = mode.copy()
        f_before = self.field(u_pre, mode_before)
        normal = self._normal(t, u_pre, mode_before, last_change, j) if variational else None
        # a comparator flips, or the hinge or a bound changes its mode (set in settle from the state
        # past the zero); a comparator's signal may depend on the mode (V, load): the controller settles
        u_post, changes = self.settle(t, u_pre, mode, last_change)
        if j >= self.cc.comp_signal.size and (mode.mech, mode.pin2, mode.pin13) == (mode_before.mech, mode_before.pin2, mode_before.pin13):
            raise SolverError(f"cycle ({self.controller.name}): {kind} at t = {t:.9g} s changed no mode")
        S = phi_before = phi = None
        if variational:
            phi_before = y[n:].reshape(n, n).copy()
            S = self._saltation(u_pre, u_post, mode_before, mode, normal, f_before)
            phi = S @ phi_before
        event = Event(t, kind, tuple((self.cc.neuron_names[k], v) for k, v in changes), u_pre, u_post, S, normal, f_before, phi_before,
                      mode_before, mode.copy(), tuple(self.drive(mode)))
        return event, u_post, phi

    def _normal(self, t, u, mode: Mode, last_change, j) -> np.ndarray:
        """grad h_j at u (central differences; h_j the event's switching function of ``mode``)."""
        g = np.empty(self.n)
        for i in range(self.n):
            e = np.zeros(self.n)
            e[i] = self.steps[i] * 10
            hp = self.switching_functions(t, u + e, mode, last_change)[j]
            hm = self.switching_functions(t, u - e, mode, last_change)[j]
            g[i] = (hp - hm) / (2 * e[i])
        return g

    def _saltation(self, u_pre, u_post, mode_before, mode_after, normal, f_before) -> np.ndarray:
        """S = R_u + (f+ - R_u f-) grad(h)^T / (grad(h)^T f-) (module docstring)."""
        n = self.n
        R = np.eye(n)
        for i in range(self.n_clk):
            if u_post[5 + i] == 0.0 and u_pre[5 + i] != 0.0:
                R[5 + i, 5 + i] = 0.0  # a clock reset at the event
        f_after = self.field(u_post, mode_after)
        denom = float(normal @ f_before)
        if denom == 0.0 or not math.isfinite(denom):
            raise SolverError(f"cycle ({self.controller.name}): an event is not transversal (grazing), no saltation matrix")
        return R + np.outer(f_after - R @ f_before, normal) / denom


