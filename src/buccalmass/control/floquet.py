"""The closed-loop feeding cycle as a hybrid dynamical system: shooting, Floquet multipliers with
saltation matrices, the infinitesimal phase response curve, the response of the period to a load.

Method (docs/cycles.md).  Between events the closed loop (:mod:`buccalmass.control.logic`) is a
smooth ODE in the continuous state

    u = [X, a_I2, a_I1I3, F_M, g, c_1 .. c_k, eps]      (m, -, -, N, -, s ..., N)

(the quasi-static form's state without V, which is algebraic; c_i the clocks of the neurons a
timer reads, c' = 1; eps the magnitude of the load, eps' = 0) in one *mode*: the Boolean
controller's state (comparators, neurons), the hinge's mechanical mode (protracting on the
protraction branch, stuck, retracting on the retraction branch: the Filippov rule of
:func:`buccalmass.dynamics.quasi_static_velocity_loaded`), and whether each activation sits on
its lower bound (eq 6b's a >= floor).  Modes change at *events*, zeros of a switching function
h(u) (a comparator's, f+ or f- of the hinge, a - floor), located by SciPy's ``solve_ivp`` on its
dense output.  With the vector fields f- before and f+ after the event and R the event's reset of
the state (clocks of neurons that changed set to 0), the first-order change of a perturbation
across the event is the saltation matrix (Aizerman & Gantmacher 1958; Leine & Nijmeijer 2004)

    S = R_u + (f+ - R_u f-) grad(h)^T / (grad(h)^T f-),

and the monodromy matrix of a cycle is the product of the flows' fundamental matrices and the
saltation matrices in order.  Its eigenvalues are the Floquet multipliers (one is 1, along the
flow).  The variational equations Phi' = J Phi are integrated with the state, J by central
differences of the mode's vector field (the vector field of a mode is the model's own equations,
its velocity the root of the force balance on the mode's hinge branch, continued smoothly past
the mode's boundary so that differences at a boundary stay on one branch).

Why our own integrator: the package's compiled engine (:mod:`buccalmass.control.kernel`) locates
the same events but carries no variational equations and no fixed mode; this module integrates
the same right-hand side (the physics functions the engine calls) with SciPy, whose dense output
and events give the event times and states the saltation matrices need.  The engine runs the
transient from rest to near the cycle (:func:`engine_transient`: its state and event log give
the start, shortly before a section crossing), so that only the last stretch and the shooting's
periods run here.  The engine is also the independent check: the period of
:func:`periodic_orbit` equals the period of a long engine run (tests/test_cycle.py).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np
from numba import njit

from ..dynamics import activation_inputs, initial_state
from ..errors import InputError, SolverError
from ..forces import i1i3_active_axial_force, muscle_axial_force_slope, muscle_axial_forces, muscle_state
from ..hinge import hinge_elastic_force, maxwell_force_rate
from ..muscle import active_fraction
from ..params import Parameters
from .loads import grasp_rate
from .logic import (
    MAX_SWEEPS,
    N_LOOP_STATE,
    init_comparators,
    load_values,
    motor_outputs,
    needs_mechanics,
    refresh_comparators,
    signal_values,
    switching,
    update_neurons,
)
from .spec import LOAD_RAMP, LOAD_SEAWEED, SIG_TIME, SIG_TIME_IN_STATE, Controller, Load, compile_controller, load_controller, load_load

__all__ = ["HybridLoop", "Cycle", "periodic_orbit", "cycle_report", "continue_cycle", "STATE_NAMES", "STATE_UNITS"]

#: Names and units of the physical continuous state (clocks follow, named by their neuron).
STATE_NAMES = ("x_m", "a_i2", "a_i1i3", "maxwell_force_n", "grasp")
STATE_UNITS = ("m", "1", "1", "N", "1")
PROTRACT, STICK, RETRACT = 1, 0, -1
MODE_NAMES = {PROTRACT: "protracting", STICK: "stuck", RETRACT: "retracting"}
_NEG_INF = -1e300
#: Relative tolerance of the transient that gives the shooting its first guess [-] (Newton then
#: works at the loop's tolerance).
TRANSIENT_RTOL = 1e-7
#: Events fire when a switching function exceeds this [its unit: BML, N, -] rather than 0, so that
#: one resting exactly at 0 (the net force at rest with the muscles silent) is not a crossing.
EVENT_OFFSET = 1e-13
#: Largest speed of the velocity solve [m/s] (as :data:`buccalmass.dynamics.MAX_SPEED`).
_MAX_SPEED = 10.0


# --------------------------------------------------------------------------- compiled vector field of one mode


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
            if hi > _MAX_SPEED:
                return math.nan
    else:
        lo, hi = -1e-6, 0.0
        while _balance(state, lo, elastic, fm, p) < 0.0:
            hi = lo
            lo *= 4.0
            if lo < -_MAX_SPEED:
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
def _branch_forces(u, n, load_kind, lp, mag_index, attached, p):
    """(f+, f-) [N]: the net force at rest on the protraction / retraction branch with the load
    (the Filippov tests of :func:`buccalmass.dynamics.quasi_static_velocity_loaded`)."""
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
def _velocity(u, n, mode, load_kind, lp, mag_index, attached, p):
    a0 = p.activation_offset
    if mode == 0:
        return 0.0
    l_p, l_r, l_h = _loads(u, n, load_kind, lp, mag_index, attached)
    x = u[0]
    state = muscle_state(x, active_fraction(u[1], a0), active_fraction(u[2], a0), p)
    xh = x - p.hinge_zero_position
    if mode == 1:
        return _branch_velocity(state, hinge_elastic_force(xh, 1.0, p) - l_p, u[3], p)
    return _branch_velocity(state, hinge_elastic_force(xh, 0.0, p) - l_r, u[3], p)


@njit(cache=True)
def _field(u, n, n_clk, mode, pin2, pin13, f2hz, f13hz, gcmd, load_kind, lp, mag_index, attached, grasp_tau, p, out):
    """du/dt [SI per s] in one mode (module docstring)."""
    v = _velocity(u, n, mode, load_kind, lp, mag_index, attached, p)
    u2, u13 = activation_inputs(f2hz, f13hz, p)
    beta, tau = p.activation_beta, p.activation_time_constant
    w = 1.0 if mode == 1 else (0.0 if mode == -1 else 0.5)  # hinge.protraction_weight(v, 0) of the mode
    out[0] = v
    out[1] = 0.0 if pin2 else (u2 - (beta + (1.0 - beta) * u2) * u[1]) / tau  # [1] eq 6b, off its bound
    out[2] = 0.0 if pin13 else (u13 - (beta + (1.0 - beta) * u13) * u[2]) / tau  # [1] eq 6b
    out[3] = maxwell_force_rate(u[0] - p.hinge_zero_position, v, u[3], w, p)
    out[4] = grasp_rate(u[4], gcmd, grasp_tau)
    for i in range(n_clk):
        out[5 + i] = 1.0
    out[n - 1] = 0.0


@njit(cache=True)
def _field_jacobian(u, n, n_clk, mode, pin2, pin13, f2hz, f13hz, gcmd, load_kind, lp, mag_index, attached, grasp_tau, p, steps,
                    f0, jac):
    """The field ``f0`` and its Jacobian ``jac`` (central differences with ``steps`` [state units])."""
    _field(u, n, n_clk, mode, pin2, pin13, f2hz, f13hz, gcmd, load_kind, lp, mag_index, attached, grasp_tau, p, f0)
    up = u.copy()
    fp = np.empty(n)
    fm = np.empty(n)
    for j in range(n):
        h = steps[j]
        up[j] = u[j] + h
        _field(up, n, n_clk, mode, pin2, pin13, f2hz, f13hz, gcmd, load_kind, lp, mag_index, attached, grasp_tau, p, fp)
        up[j] = u[j] - h
        _field(up, n, n_clk, mode, pin2, pin13, f2hz, f13hz, gcmd, load_kind, lp, mag_index, attached, grasp_tau, p, fm)
        up[j] = u[j]
        for i in range(n):
            jac[i, j] = (fp[i] - fm[i]) / (2.0 * h)


@njit(cache=True)
def _augmented_rhs(y, n, n_clk, mode, pin2, pin13, f2hz, f13hz, gcmd, load_kind, lp, mag_index, attached, grasp_tau, p, steps):
    """d/dt of [u, Phi] (Phi row-major, Phi' = J Phi)."""
    u = y[:n].copy()
    f0 = np.empty(n)
    jac = np.empty((n, n))
    _field_jacobian(u, n, n_clk, mode, pin2, pin13, f2hz, f13hz, gcmd, load_kind, lp, mag_index, attached, grasp_tau, p, steps, f0, jac)
    phi = y[n:].reshape((n, n))
    out = np.empty(n + n * n)
    out[:n] = f0
    out[n:] = (jac @ phi).reshape(n * n)
    return out


@njit(cache=True)
def _plain_rhs(y, n, n_clk, mode, pin2, pin13, f2hz, f13hz, gcmd, load_kind, lp, mag_index, attached, grasp_tau, p):
    out = np.empty(n)
    _field(y[:n].copy(), n, n_clk, mode, pin2, pin13, f2hz, f13hz, gcmd, load_kind, lp, mag_index, attached, grasp_tau, p, out)
    return out


@njit(cache=True)
def _loop_state(u, n, n_clk, mode, load_kind, lp, mag_index, attached, p):
    """The engine's closed-loop state [X, V, a_I2, a_I1I3, F_M, g] of ``u`` (V of the mode)."""
    y = np.empty(N_LOOP_STATE)
    y[0] = u[0]
    y[1] = _velocity(u, n, mode, load_kind, lp, mag_index, attached, p)
    y[2] = u[1]
    y[3] = u[2]
    y[4] = u[3]
    y[5] = u[4]
    return y


# --------------------------------------------------------------------------- the hybrid system in Python


def _as_controller(controller) -> Controller:
    if isinstance(controller, Controller):
        return controller
    if isinstance(controller, str) or hasattr(controller, "__fspath__"):
        return load_controller(controller)
    raise InputError(f"cycle: controller must be a Controller, a built-in name or a TOML path, got {type(controller).__name__}")


def _as_load(load) -> Load | None:
    if load is None or isinstance(load, Load):
        return load
    if isinstance(load, str) or hasattr(load, "__fspath__"):
        return load_load(load)
    raise InputError(f"cycle: load must be a Load, a built-in name or a TOML path, got {type(load).__name__}")


@dataclass
class Mode:
    """The discrete state: comparators, neurons, the hinge's mode, the activations' bounds."""

    comp_state: np.ndarray
    neurons: np.ndarray
    mech: int
    pin2: bool
    pin13: bool

    def copy(self) -> "Mode":
        """An independent copy."""
        return Mode(self.comp_state.copy(), self.neurons.copy(), self.mech, self.pin2, self.pin13)

    def key(self) -> tuple:
        """The controller's part of the mode, hashable (comparators, neurons)."""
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

    ``controller``: a Controller or name/TOML; ``load``: a Load, name/TOML, or None (then the
    load family is a static force eps x g, the Chiel lab's kinetic-model load with its ramp
    complete, at magnitude ``load_n`` [N]); ``thresholds``: comparator values
    {name: value} [signal units].  The load's magnitude eps [N] is ``force_n`` of a ramp
    (held, ramp complete) or ``grasp_force_n`` of a seaweed.
    """

    def __init__(self, controller, params: Parameters | None = None, *, load=None, load_n: float | None = None,
                 thresholds: dict | None = None, rtol: float = 1e-10):
        self.controller = _as_controller(controller)
        ld = _as_load(load)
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
        self.n_clk = len(self.clock_neurons)
        self.n = 5 + self.n_clk + 1
        self.n_phys = 5 + self.n_clk
        self.on, self.off, self.sign = cc.thr_on[0].copy(), cc.thr_off[0].copy(), cc.comp_sign
        self.mech_needed = needs_mechanics(cc.comp_signal)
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
        """Names of the physical continuous state (units: :data:`STATE_UNITS`, clocks [s])."""
        return list(STATE_NAMES) + [f"clock_{self.cc.neuron_names[k]}_s" for k in self.clock_neurons]

    def attached(self, mode: Mode) -> bool:
        """Whether a seaweed is held (its reserved neuron is on) in ``mode``."""
        return self.cc.load_neuron >= 0 and mode.neurons[self.cc.load_neuron] == 1

    def drive(self, mode: Mode):
        """(I2 [Hz], I1/I3 [Hz], grasp command [-]) of ``mode``'s neurons."""
        return motor_outputs(mode.neurons, self.cc.motor)

    def args(self, mode: Mode) -> tuple:
        """The compiled vector field's arguments in ``mode``."""
        f2, f13, gcmd = self.drive(mode)
        return (self.n, self.n_clk, mode.mech, mode.pin2, mode.pin13, f2, f13, gcmd, self.load_kind, self.lp, self.mag_index,
                self.attached(mode), self.cc.grasp_tau, self.p)

    def field(self, u, mode: Mode) -> np.ndarray:
        """du/dt in ``mode`` [state units per s]."""
        return _plain_rhs(np.asarray(u, float), *self.args(mode))

    def jacobian(self, u, mode: Mode) -> np.ndarray:
        """d(du/dt)/du in ``mode`` (central differences) [1/s in state units]."""
        f0 = np.empty(self.n)
        jac = np.empty((self.n, self.n))
        _field_jacobian(np.asarray(u, float), *self.args(mode), self.steps, f0, jac)
        return jac

    def _lp_eff(self, u):
        q = self.lp.copy()
        if self.mag_index >= 0:
            q[self.mag_index] = u[self.n - 1]
        return q

    def last_change(self, t, u, base):
        """Times of the neurons' last changes [s]: ``base``, with the clocks' neurons at t - c."""
        out = base.copy()
        for i, k in enumerate(self.clock_neurons):
            out[k] = t - u[5 + i]
        return out

    def signals(self, t, u, mode: Mode, last_change) -> np.ndarray:
        """Each comparator's signal at (t, u) (:func:`buccalmass.control.logic.signal_values`) [signal units]."""
        y = _loop_state(np.asarray(u, float), self.n, self.n_clk, mode.mech, self.load_kind, self._lp_eff(u), self.mag_index,
                        self.attached(mode), self.p)
        sig = np.empty(self.cc.comp_signal.size)
        signal_values(t, y, self.cc.comp_signal, self.cc.comp_arg, self.last_change(t, u, last_change), self.mech_needed,
                      self.load_kind, self._lp_eff(u), self.attached(mode), self.p, sig)
        return sig

    def branch_forces(self, u, mode: Mode):
        """(f+, f-) at u [N] (the hinge's Filippov tests, with the load)."""
        return _branch_forces(np.asarray(u, float), self.n, self.load_kind, self.lp, self.mag_index, self.attached(mode), self.p)

    def mech_mode(self, u, mode: Mode) -> int:
        """The hinge's mode at u by the engine's Filippov rule (PROTRACT, STICK or RETRACT)."""
        fp, fm = self.branch_forces(u, mode)
        protract, retract = fp > 0.0, fm < 0.0
        if protract and retract:
            protract = fp >= -fm
            retract = not protract
        return PROTRACT if protract else (RETRACT if retract else STICK)

    def set_bounds(self, u, mode: Mode) -> None:
        """Whether each activation sits on its lower bound with the drive pushing it down."""
        f2, f13, _ = self.drive(mode)
        u2, u13 = activation_inputs(f2, f13, self.p)
        beta = self.p.activation_beta
        mode.pin2 = bool(u[1] <= self.floor2 + 1e-12 and u2 - (beta + (1 - beta) * u2) * u[1] <= 0.0)
        mode.pin13 = bool(u[2] <= self.floor13 + 1e-12 and u13 - (beta + (1 - beta) * u13) * u[2] <= 0.0)

    def settle(self, t, u, mode: Mode, last_change) -> tuple[np.ndarray, list]:
        """The controller's update at an event (:func:`buccalmass.control.kernel`'s rule:
        comparators with a positive switching function flip, neurons update synchronously, repeat),
        then the clocks of changed neurons reset and the hinge's mode and the bounds are set.
        Returns (state after the reset, [(neuron index, value), ...])."""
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
        """All switching functions of ``mode`` at (t, u): negative until their event [-/N].

        Order: the comparators, then the hinge's (leaving protraction: -f+; leaving the stick
        zone forward: f+, backward: -f-; leaving retraction: f-), then the bounds (floor - a)
        of free activations (-1 when it does not apply)."""
        n_c = self.cc.comp_signal.size
        out = np.full(n_c + 4, -1.0)
        sig = self.signals(t, u, mode, last_change)
        for j in range(n_c):
            out[j] = switching(self.sign[j], self.on[j], self.off[j], mode.comp_state[j], sig[j])
        fp, fm = self.branch_forces(u, mode)
        if mode.mech == PROTRACT:
            out[n_c] = -fp
        elif mode.mech == STICK:
            out[n_c] = fp
            out[n_c + 1] = -fm
        else:
            out[n_c + 1] = fm
        if not mode.pin2:
            out[n_c + 2] = self.floor2 - u[1]
        if not mode.pin13:
            out[n_c + 3] = self.floor13 - u[2]
        return out

    def event_kind(self, j: int, mode: Mode) -> str:
        """A name for switching function ``j`` of ``mode``."""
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
        """The engine's initial state (at rest, grasp open) settled at t = 0: (u, mode, last_change)."""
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
            keep_segments: bool = False, max_events: int = 100000, rtol: float | None = None):
        """Integrate from (t0, u0, mode0) until ``stop(event)`` is True or ``t_max`` [s].

        ``rtol``: the relative tolerance of this run (default the loop's).

        Returns dict: ``t``, ``u``, ``mode``, ``last_change`` (the end), ``events`` (list of
        Event), ``phi`` (the fundamental matrix incl. saltations, if ``variational``),
        ``segments`` [(t_a, t_b, dense solution, mode)] if ``keep_segments``, ``stopped``.
        """
        from scipy.integrate import solve_ivp

        n = self.n
        rtol = self.rtol if rtol is None else float(rtol)
        t = float(t0)
        u = np.asarray(u0, float).copy()
        mode = mode0.copy()
        last_change = last_change0.copy()
        phi = (np.eye(n) if phi0 is None else phi0.copy()) if variational else None
        events, segments = [], []
        while t < t_max and len(events) < max_events:
            args = self.args(mode)
            cache = {}

            def sw(tt, yy, mode=mode, lc=last_change, cache=cache):
                key = (tt, yy[0], yy[1], yy[2])
                if key not in cache:
                    cache.clear()
                    cache[key] = self.switching_functions(tt, yy[:n], mode, lc)
                return cache[key]

            evs = []
            for j in range(self.cc.comp_signal.size + 4):
                def ev(tt, yy, j=j, sw=sw):
                    return sw(tt, yy)[j] - EVENT_OFFSET  # strictly past zero: a function resting at 0 is no crossing

                ev.terminal = True
                ev.direction = 1.0
                evs.append(ev)
            if variational:
                y0 = np.concatenate([u, phi.reshape(-1)])
                rhs = lambda tt, yy, args=args: _augmented_rhs(yy, *args, self.steps)  # noqa: E731
                atol = np.concatenate([rtol * self.scale, np.full(n * n, rtol)])
            else:
                y0 = u
                rhs = lambda tt, yy, args=args: _plain_rhs(yy, *args)  # noqa: E731
                atol = rtol * self.scale
            sol = solve_ivp(rhs, (t, t_max), y0, method="DOP853", rtol=rtol, atol=atol, events=evs, dense_output=True)
            if sol.status < 0:
                raise SolverError(f"cycle ({self.controller.name}): {sol.message} at t = {sol.t[-1]:.6g} s")
            if sol.status == 0:
                if keep_segments:
                    segments.append((t, float(sol.t[-1]), sol.sol, mode.copy()))
                t = float(sol.t[-1])
                u = sol.y[:n, -1].copy()
                if variational:
                    phi = sol.y[n:, -1].reshape(n, n).copy()
                break
            hits = [(te[0], j) for j, te in enumerate(sol.t_events) if te.size]
            t_ev, j = min(hits)
            # the first point past the zero on the same dense output (the engine takes the right end of its bracket)
            delta = 0.0
            while evs[j](t_ev + delta, sol.sol(t_ev + delta)) + EVENT_OFFSET <= 0.0:
                delta = max(2.0 * delta, 1e-15 * max(1.0, t_ev))
                if delta > 1e-8:
                    raise SolverError(f"cycle ({self.controller.name}): event {self.event_kind(j, mode)} at t = {t_ev:.9g} s not crossed")
            t_new = float(t_ev + delta)
            y_new = sol.sol(t_new)
            if keep_segments:
                segments.append((t, t_new, sol.sol, mode.copy()))
            u_pre = y_new[:n].copy()
            kind = self.event_kind(j, mode)
            mode_before = mode.copy()
            f_before = self.field(u_pre, mode_before)
            normal = None
            if variational:
                normal = self._normal(t_new, u_pre, mode_before, last_change, j)
            if j < self.cc.comp_signal.size:
                u_post, changes = self.settle(t_new, u_pre, mode, last_change)
            else:
                # a hinge switch or a bound: the state past the zero sets the new mode (in settle),
                # and a comparator's signal may depend on the mode (V, load): the controller settles too
                u_post, changes = self.settle(t_new, u_pre, mode, last_change)
                if (mode.mech, mode.pin2, mode.pin13) == (mode_before.mech, mode_before.pin2, mode_before.pin13):
                    raise SolverError(f"cycle ({self.controller.name}): {kind} at t = {t_new:.9g} s changed no mode")
            S = None
            phi_before = None
            if variational:
                phi_before = y_new[n:].reshape(n, n).copy()
                S = self._saltation(u_pre, u_post, mode_before, mode, normal, f_before)
                phi = S @ phi_before
            events.append(Event(t_new, kind, tuple((self.cc.neuron_names[k], v) for k, v in changes), u_pre, u_post, S, normal,
                                f_before, phi_before, mode_before, mode.copy(), tuple(self.drive(mode))))
            t, u = t_new, u_post
            if stop is not None and stop(events[-1]):
                return {"t": t, "u": u, "mode": mode, "last_change": last_change, "events": events, "phi": phi,
                        "segments": segments, "stopped": True}
        return {"t": t, "u": u, "mode": mode, "last_change": last_change, "events": events, "phi": phi, "segments": segments,
                "stopped": False}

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


# --------------------------------------------------------------------------- the periodic orbit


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


def _i2_onset(loop: HybridLoop):
    """A predicate: the event is a comparator crossing at which the I2 drive rises from 0."""
    def is_onset(ev: Event) -> bool:
        return ev.drive_after[0] > 0 and motor_outputs(ev.mode_before.neurons, loop.cc.motor)[0] == 0 and ev.kind.startswith("comparator:")
    return is_onset


def engine_transient(loop: HybridLoop, magnitude: float, cycles: int, t_max: float):
    """The loop's transient from rest run by the compiled engine (:func:`buccalmass.control.simulate_closed_loop`).

    Runs ``t_max`` [s] at the loop's tolerance (the compiled engine takes ~0.05 s for 100 s: as
    many cycles as fit, so that the start is as close to the cycle as the slowest transient
    allows), needs more than ``cycles`` onsets of I2's drive in that time, then runs again to the
    midpoint t_e [s] between the last onset and the neuron change before it (no event at t_e).
    The mode at t_e is rebuilt from the engine's state and event log: the neurons and their last changes from the log, the hinge's mode and
    the bounds from the state (:meth:`HybridLoop.mech_mode`, :meth:`HybridLoop.set_bounds`), each
    comparator's state from its signal where that is past one threshold, and, where the signal is
    between its two thresholds (hysteresis), the one assignment with which the controller's
    neurons are a fixed point.  Returns (t_e, u, mode, last_change) or None when the engine
    finds fewer cycles or the comparators are not determined (the caller then integrates the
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


def periodic_orbit(loop: HybridLoop, *, magnitude: float | None = None, transient_cycles: int = 6, t_transient: float = 120.0,
                   tol: float = 1e-10, max_newton: int = 12, guess=None, period_max: float = 60.0, engine: bool = True) -> Cycle:
    """The periodic orbit by shooting on the Poincare section of I2's drive onset.

    The section is the comparator event at which the controller's I2 drive rises from 0 (the
    cycle onset of :func:`buccalmass.control.cycles.cycle_table`).  From the engine's resting
    start, a transient gives the guess: with ``engine`` (default) the compiled engine runs
    ``t_transient`` [s] (at least ``transient_cycles`` cycles in it) up to shortly before the last
    section crossing in that time (:func:`engine_transient`), and only the stretch from there to
    the crossing runs in this module's integrator; without it (or when the engine's end state does
    not fix the controller's mode), ``transient_cycles`` cycles (at most ``t_transient`` [s]) at
    rtol :data:`TRANSIENT_RTOL` run here (or
    ``guess`` = (u0, mode0, last_change0) of a nearby cycle); then Newton on the return map
    P(u0) - u0 = 0, its Jacobian DP = R_u (I - f- n^T / n^T f-) Phi from the variational
    equations, to ``tol`` in the scaled state.

    Raises
    ------
    SolverError
        If no cycle: the run stalls (no section crossing within ``period_max`` [s]) or Newton
        does not converge.
    """
    mag = loop.magnitude0 if magnitude is None else float(magnitude)
    onset = _i2_onset(loop)
    if guess is None:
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
        u0, mode0, lc0, t_start = out["u"], out["mode"], out["last_change"], out["t"]
        section_kind = ev.kind
        key0 = ev.mode_before.key()
    else:
        u0, mode0, lc0, t_start, section_kind, key0 = guess
        u0 = u0.copy()
        u0[loop.n - 1] = mag
    n, m = loop.n, loop.n_phys
    residual = math.inf
    history = []
    for it in range(max_newton + 1):
        def ret(ev, key0=key0, section_kind=section_kind):
            return ev.kind == section_kind and ev.mode_before.key() == key0 and onset(ev)

        out = loop.run(t_start, u0, mode0, lc0, t_max=t_start + period_max, variational=True, stop=ret, keep_segments=True)
        if not out["stopped"]:
            raise SolverError(f"cycle ({loop.controller.name}): no return to the section ({section_kind}) within {period_max:g} s: "
                              "the cycle is lost (stall or a different behaviour)")
        last = out["events"][-1]
        u1 = out["u"]
        r = (u1 - u0)[:m] / loop.scale[:m]
        residual = float(np.max(np.abs(r)))
        history.append(residual)
        # DP = R_u Pi Phi(T-): projection along f- onto the section, then the reset
        phi_pre = last.phi_before
        Pi = np.eye(n) - np.outer(last.field_before, last.normal) / float(last.normal @ last.field_before)
        R = np.eye(n)
        for i in range(loop.n_clk):
            if last.u_after[5 + i] == 0.0 and last.u_before[5 + i] != 0.0:
                R[5 + i, 5 + i] = 0.0  # the section event resets this clock
        DP = R @ Pi @ phi_pre
        if residual < tol or it == max_newton or (it >= 2 and residual > 0.5 * history[-2] and residual < 1e3 * tol):
            break  # converged, or at the integration's noise floor
        if it >= 3 and history[-1] > history[-2] > history[-3]:
            break  # diverging: no cycle near the guess
        A = DP[:m, :m] - np.eye(m)
        try:
            delta = np.linalg.solve(A, -(u1 - u0)[:m])
        except np.linalg.LinAlgError:
            raise SolverError(f"cycle ({loop.controller.name}): a multiplier is 1 (DP - I singular): the cycle is not isolated") from None
        u0 = u0.copy()
        u0[:m] += delta
        if not np.all(np.isfinite(u0)):
            break
    if residual > max(tol, 1e-8):
        raise SolverError(f"cycle ({loop.controller.name}): shooting did not converge (residual {residual:.2g} after {it} Newton steps)")
    period = out["t"] - t_start
    M = out["phi"]
    mult = np.linalg.eigvals(M[:m, :m])
    mult = mult[np.argsort(-np.abs(mult))]
    # shift times to start at 0
    return Cycle(loop, float(period), u0.copy(), mode0.copy(), lc0 - t_start, {"event": section_kind, "start_time_s": t_start},
                 M[:m, :m].copy(), DP.copy(), mult, out["events"], out["segments"], M.copy(), residual, it, mag,
                 {"t_start": t_start, "key0": key0, "newton_history": history})


# --------------------------------------------------------------------------- responses


def period_sensitivity(cyc: Cycle) -> dict:
    """The linear response of the cycle to its load magnitude eps [N] (augmented variational
    equations, eps' = 0): the shift of the fixed point dU0/deps, the period's dT/deps [s/N] and
    every event time's dt_k/deps [s/N] (the local timing response, lTRC, per event)."""
    loop = cyc.loop
    n, m = loop.n, loop.n_phys
    DP = cyc.return_jacobian
    A = DP[:m, :m] - np.eye(m)
    du0 = np.zeros(n)
    du0[:m] = np.linalg.solve(A, -DP[:m, n - 1])
    du0[n - 1] = 1.0
    times = []
    for ev in cyc.events:
        d = ev.phi_before @ du0
        times.append(-float(ev.normal @ d) / float(ev.normal @ ev.field_before))
    return {"du0_deps": du0, "dtimes_deps": np.array(times), "dperiod_deps": times[-1]}


def durations(cyc: Cycle, dtimes=None) -> dict:
    """Durations of one cycle [s] (and their derivatives if ``dtimes`` = dt_k/deps [s/N] given):
    ``period_s``; ``i2_burst_s`` (I2's drive on), ``i1i3_burst_s`` (I1/I3's drive on),
    ``inward_movement_s`` (the hinge retracting, V < 0), ``outward_movement_s`` (V > 0)."""
    loop = cyc.loop
    t0 = cyc.extras["t_start"]
    ev = cyc.events
    times = np.array([e.time_s - t0 for e in ev])
    d = np.zeros(len(ev)) if dtimes is None else np.asarray(dtimes)
    T = times[-1]
    dT = d[-1]
    out = {}

    def total(on_at_start: bool, switch_on, switch_off):
        val, der = 0.0, 0.0
        on, t_on, dt_on = on_at_start, 0.0, 0.0
        for k, e in enumerate(ev):
            if not on and switch_on(e):
                on, t_on, dt_on = True, times[k], d[k]
            elif on and switch_off(e):
                val += times[k] - t_on
                der += d[k] - dt_on
                on = False
        if on:
            val += T - t_on
            der += dT - dt_on
        return val, der

    f2_0, f13_0, _ = motor_outputs(cyc.mode0.neurons, loop.cc.motor)
    out["period_s"] = (T, dT)
    out["i2_burst_s"] = total(f2_0 > 0, lambda e: e.drive_after[0] > 0, lambda e: e.drive_after[0] == 0)
    out["i1i3_burst_s"] = total(f13_0 > 0, lambda e: e.drive_after[1] > 0, lambda e: e.drive_after[1] == 0)
    out["inward_movement_s"] = total(cyc.mode0.mech == RETRACT, lambda e: e.mode_after.mech == RETRACT and e.mode_before.mech != RETRACT,
                                     lambda e: e.mode_before.mech == RETRACT and e.mode_after.mech != RETRACT)
    out["outward_movement_s"] = total(cyc.mode0.mech == PROTRACT, lambda e: e.mode_after.mech == PROTRACT and e.mode_before.mech != PROTRACT,
                                      lambda e: e.mode_before.mech == PROTRACT and e.mode_after.mech != PROTRACT)
    return out


def orbit_samples(cyc: Cycle, n_samples: int = 400) -> dict:
    """The orbit on a uniform grid of one period: ``t_s`` [s from the section], ``u`` (samples x
    n), ``x_bml``, ``v_m_s``, ``f_i1i3_active_n``, ``phi`` (the fundamental matrix at each
    sample, incl. the saltations before it), ``segment`` index."""
    loop = cyc.loop
    t0 = cyc.extras["t_start"]
    ts = np.linspace(0.0, cyc.period_s, n_samples, endpoint=False)
    n = loop.n
    U = np.empty((ts.size, n))
    PHI = np.empty((ts.size, n, n))
    seg_index = np.empty(ts.size, dtype=int)
    v = np.empty(ts.size)
    fa = np.empty(ts.size)
    segs = cyc.segments
    k = 0
    for i, t in enumerate(ts + t0):
        while k + 1 < len(segs) and t >= segs[k][1]:
            k += 1
        ta, tb, sol, mode = segs[k]
        y = sol(min(max(t, ta), tb))
        U[i] = y[:n]
        PHI[i] = y[n:].reshape(n, n)
        seg_index[i] = k
        y6 = _loop_state(U[i], n, loop.n_clk, mode.mech, loop.load_kind, loop._lp_eff(U[i]), loop.mag_index, loop.attached(mode), loop.p)
        v[i] = y6[1]
        a0 = loop.p.activation_offset
        fa[i] = i1i3_active_axial_force(muscle_state(U[i, 0], active_fraction(U[i, 1], a0), active_fraction(U[i, 2], a0), loop.p), v[i], loop.p)
    bml, rest = loop.p.buccal_mass_length, loop.p.rest_position
    return {"t_s": ts, "u": U, "x_bml": (U[:, 0] - rest) / bml, "v_m_s": v, "f_i1i3_active_n": fa, "phi": PHI, "segment": seg_index}


def behaviour(cyc: Cycle, samples: dict | None = None) -> dict:
    """What the cycle does, by the paper's criterion (:mod:`buccalmass.control.cycles`): each
    feeding cycle within the period (onset to onset of I2's drive; a period may hold several,
    e.g. a bite then a swallow) is a bite when I1/I3's active impulse up to its peak is positive
    [N s], else a swallow.  Returns ``behaviour`` ("bite", "swallow", or the sequence joined by
    "+"), ``feeding_cycles`` (onsets per period), ``peak_bml`` (the period's highest) and
    per-cycle ``peaks_bml``, ``i1i3_active_impulse_to_peak_ns``."""
    from scipy.integrate import trapezoid  # NumPy has it only from 2.0

    s = samples or orbit_samples(cyc)
    t, x, fa = s["t_s"], s["x_bml"], s["f_i1i3_active_n"]
    acting = s["u"][:, 2] > cyc.loop.p.activation_offset
    onset = _i2_onset(cyc.loop)
    t0 = cyc.extras["t_start"]
    starts = [0.0] + [e.time_s - t0 for e in cyc.events[:-1] if onset(e)]
    bounds = starts + [cyc.period_s]
    kinds, peaks, impulses = [], [], []
    for lo, hi in zip(bounds[:-1], bounds[1:]):
        idx = np.flatnonzero((t >= lo) & (t < hi))
        if idx.size < 2:
            continue
        k = idx[int(np.argmax(x[idx]))]
        sel = idx[idx <= k]
        imp = float(trapezoid(np.where(acting[sel], fa[sel], 0.0), t[sel])) if sel.size > 1 else 0.0
        kinds.append("bite" if imp > 0 else "swallow")
        peaks.append(float(x[k]))
        impulses.append(imp)
    return {"behaviour": "+".join(kinds), "feeding_cycles": len(kinds), "peak_bml": float(np.max(x)), "peaks_bml": peaks,
            "i1i3_active_impulse_to_peak_ns": impulses}


def phase_response(cyc: Cycle, n_samples: int = 200) -> dict:
    """The infinitesimal phase response curve z(t) [s per state unit] at ``n_samples`` times of
    one period: z(0) the left eigenvector of the monodromy for multiplier 1, normalised so that
    z . f = 1 just after the section (a perturbation du advances the cycle by z . du seconds),
    then the adjoint equation z' = -J^T z integrated backward over the cycle with the jumps
    z(t_k-) = S_k^T z(t_k+) at the events (the non-smooth iPRC of Park, Shaw, Chiel & Thomas 2018,
    Wang et al. 2021).

    Returns ``t_s`` [s from the section], ``z`` (samples x n_phys) [s per state unit],
    ``z_load`` (z . df/deps: the phase advance per brief pulse of load [s per N s]).
    """
    from scipy.integrate import solve_ivp

    loop = cyc.loop
    n, m = loop.n, loop.n_phys
    w, vl = np.linalg.eig(cyc.monodromy.T)
    k = int(np.argmin(np.abs(w - 1.0)))
    z = np.real(vl[:, k])
    z = z / float(z @ loop.field(cyc.u0, cyc.mode0)[:m])
    t0 = cyc.extras["t_start"]
    ts = np.linspace(0.0, cyc.period_s, n_samples, endpoint=False) + t0
    Z = np.full((ts.size, m), np.nan)
    zload = np.full(ts.size, np.nan)
    segs, evs = cyc.segments, cyc.events
    zc = z.copy()  # z just after the section event closing the period = z(0+)
    scale = float(np.max(np.abs(z)))
    for si in range(len(segs) - 1, -1, -1):
        ta, tb, sol, mode = segs[si]
        zc = evs[si].saltation[:m, :m].T @ zc  # across the event at the segment's end
        args = loop.args(mode)

        def adj(tt, zz, sol=sol, args=args):
            f0 = np.empty(n)
            jac = np.empty((n, n))
            _field_jacobian(sol(tt)[:n], *args, loop.steps, f0, jac)
            return -jac[:m, :m].T @ zz

        sel = np.flatnonzero((ts >= ta) & (ts < tb))
        if tb <= ta:
            continue
        res = solve_ivp(adj, (tb, ta), zc, method="DOP853", rtol=loop.rtol, atol=loop.rtol * scale, dense_output=True)
        for i in sel:
            Z[i] = res.sol(ts[i])
            jac = loop.jacobian(sol(ts[i])[:n], mode)
            zload[i] = float(Z[i] @ jac[:m, n - 1])
        zc = res.y[:, -1]
    return {"t_s": ts - t0, "z": Z, "z_load": zload, "z0": z}


def cycle_report(cyc: Cycle, *, with_prc: bool = True, n_samples: int = 200) -> dict:
    """The cycle as JSON-ready data (``buccalmass cycle``'s cycle.json)."""
    loop = cyc.loop
    sens = period_sensitivity(cyc)
    dur = durations(cyc, sens["dtimes_deps"])
    samples = orbit_samples(cyc, 400)
    beh = behaviour(cyc, samples)
    out = {
        "controller": loop.controller.name,
        "thresholds": loop.thresholds,
        "load": loop.load_label,
        "load_magnitude_n": cyc.magnitude_n,
        "period_s": cyc.period_s,
        "multipliers": [[float(np.real(z)), float(np.imag(z))] for z in cyc.multipliers],
        "multiplier_moduli": [float(abs(z)) for z in cyc.multipliers],
        "trivial_multiplier_error": float(np.min(np.abs(cyc.multipliers - 1.0))),
        "stable": bool(np.sort(np.abs(cyc.multipliers))[-2] < 1.0) if cyc.multipliers.size > 1 else True,
        "dperiod_dload_s_per_n": float(sens["dperiod_deps"]),
        "durations_s": {k: v[0] for k, v in dur.items()},
        "dduration_dload_s_per_n": {k: v[1] for k, v in dur.items()},
        "section": {"event": cyc.section["event"], "what": "the comparator crossing at which the controller's I2 drive rises from 0",
                    "state_names": loop.state_names(), "state_units": list(STATE_UNITS) + ["s"] * loop.n_clk,
                    "state": cyc.u0[: loop.n_phys].tolist()},
        "behaviour": beh["behaviour"],
        "peak_bml": beh["peak_bml"],
        "feeding_cycles_per_period": beh["feeding_cycles"],
        "peaks_bml": beh["peaks_bml"],
        "i1i3_active_impulse_to_peak_ns": beh["i1i3_active_impulse_to_peak_ns"],
        "shooting_residual": cyc.newton_residual,
        "newton_iterations": cyc.newton_iterations,
        "events": [{"time_s": e.time_s - cyc.extras["t_start"], "kind": e.kind, "changes": [list(c) for c in e.changes]} for e in cyc.events],
        "orbit": {"t_s": samples["t_s"].tolist(), "x_bml": samples["x_bml"].tolist()},
    }
    if with_prc:
        prc = phase_response(cyc, n_samples)
        out["prc"] = {"t_s": prc["t_s"].tolist(), "state_names": loop.state_names(),
                      "z_s_per_unit": prc["z"].tolist(), "z_load_s_per_n_s": prc["z_load"].tolist()}
        # iSRC with one uniform time rescaling: dX/deps at fixed phase [m/N]
        du = np.einsum("kij,j->ki", samples["phi"], sens["du0_deps"])
        fx = np.array([loop.field(samples["u"][i], _mode_at(cyc, samples["segment"][i]))[0] for i in range(samples["t_s"].size)])
        src = du[:, 0] + samples["t_s"] / cyc.period_s * sens["dperiod_deps"] * fx
        out["isrc"] = {"t_s": samples["t_s"].tolist(), "dx_deps_m_per_n": src.tolist(),
                       "rescaling": "uniform (one timing sensitivity dT/deps over the whole cycle)"}
    return out


def _mode_at(cyc, k):
    """The mode of segment ``k`` of a cycle."""
    return cyc.segments[k][3]


# --------------------------------------------------------------------------- continuation of the cycle


def continue_cycle(controller, values, *, parameter: str, params=None, load=None, load_n=None, thresholds=None,
                   rtol: float = 1e-10) -> list[dict]:
    """Natural-parameter continuation of the cycle over ``values`` of ``parameter``: a comparator
    name (its threshold, signal units) or ``load`` (the load magnitude [N]).  Each step starts
    Newton from the previous cycle; where no cycle is found the row says ``lost`` and the next
    value starts afresh from rest.  Rows: value, period_s, multipliers, stable, behaviour,
    peak_bml, status."""
    rows = []
    prev = None
    for v in values:
        thr = dict(thresholds or {})
        mag = load_n
        if parameter == "load":
            mag = float(v)
        else:
            thr[parameter] = float(v)
        try:
            loop = HybridLoop(controller, params, load=load, load_n=mag, thresholds=thr, rtol=rtol)
            guess = None
            if prev is not None:
                c = prev
                guess = (c.u0, c.mode0, c.last_change0 + c.extras["t_start"], c.extras["t_start"], c.section["event"], c.extras["key0"])
            try:
                cyc = periodic_orbit(loop, guess=guess, max_newton=6)
            except SolverError:
                if guess is None:
                    raise
                cyc = periodic_orbit(loop)
            beh = behaviour(cyc)
            rows.append({"value": float(v), "period_s": cyc.period_s,
                         "multipliers": [[float(np.real(z)), float(np.imag(z))] for z in cyc.multipliers],
                         "stable": bool(np.sort(np.abs(cyc.multipliers))[-2] < 1.0), "behaviour": beh["behaviour"],
                         "peak_bml": beh["peak_bml"], "feeding_cycles": beh["feeding_cycles"], "status": "ok"})
            prev = cyc
        except SolverError as exc:
            rows.append({"value": float(v), "period_s": math.nan, "multipliers": [], "stable": False, "behaviour": "",
                         "peak_bml": math.nan, "status": f"lost: {exc}"})
            prev = None
    for a, b in zip(rows, rows[1:]):
        if a["status"] == "ok" and b["status"] == "ok" and a["behaviour"] != b["behaviour"]:
            b["change"] = f"{a['behaviour']} -> {b['behaviour']}"
        elif a["status"] == "ok" and b["status"] != "ok":
            b["change"] = "cycle lost"
        elif a["status"] != "ok" and b["status"] == "ok":
            b["change"] = f"cycle found ({b['behaviour']})"
    return rows


#: Gill & Chiel 2020 (eNeuro 7(3)), loaded vs unloaded swallows, 5 animals: mean and SEM of the
#: relative change [-] (shared/ANIMAL-DATA-NOTES.md).  Compared, never fitted.
GILL_CHIEL_2020 = {
    "period_s": (0.32, 0.09),  # interval between swallows
    "inward_movement_s": (0.60, 0.17),  # duration of the inward (retraction) movement
    "i2_burst_s": (-0.18, 0.08),  # I2 burst duration
    "i1i3_burst_s": (0.69, 0.16),  # B3/B6/B9 burst duration (this model's I1/I3 drive)
}


def loaded_swallow_response(controller, load="seaweed", params=None, *, rtol: float = 1e-10) -> dict:
    """The model's linear and full responses to a load, against Gill & Chiel 2020's loaded swallows.

    The load family is ``load`` (default the tethered, unbreakable seaweed) with its magnitude
    eps (its grasp force for a seaweed) from 0 (unloaded) to the load's own value.  *Linear*:
    (dD/deps at eps = 0) x eps / D for each duration D (:func:`period_sensitivity`,
    :func:`durations`); *full*: the cycle shot again at the load's value, (D_loaded - D) / D.
    Returns {metric: {"unloaded_s", "loaded_s", "linear", "full", "animals_mean", "animals_sem",
    "full_within_1_sem", "full_within_2_sem"}} and the magnitude used."""
    free = HybridLoop(controller, params, load=load, load_n=0.0, rtol=rtol)
    c0 = periodic_orbit(free)
    sens = period_sensitivity(c0)
    d0 = durations(c0, sens["dtimes_deps"])
    loaded = HybridLoop(controller, params, load=load, rtol=rtol)
    eps = loaded.magnitude0
    c1 = periodic_orbit(loaded)
    d1 = durations(c1)
    out = {"controller": free.controller.name, "load": free.load_label, "magnitude_n": eps, "metrics": {}}
    for key, (mean, sem) in GILL_CHIEL_2020.items():
        D0, dD = d0[key]
        full = (d1[key][0] - D0) / D0 if D0 > 0 else math.nan
        out["metrics"][key] = {
            "unloaded_s": D0, "loaded_s": d1[key][0], "linear": dD * eps / D0 if D0 > 0 else math.nan, "full": full,
            "animals_mean": mean, "animals_sem": sem,
            "full_within_1_sem": bool(abs(full - mean) <= sem), "full_within_2_sem": bool(abs(full - mean) <= 2 * sem),
        }
    return out


def _main() -> None:  # pragma: no cover - the numbers of docs/cycles.md
    import json
    import sys

    controllers = sys.argv[1:] or ["reduced-swallow", "boolean-swallow"]
    print(json.dumps([loaded_swallow_response(c) for c in controllers], indent=1))


if __name__ == "__main__":  # pragma: no cover
    _main()
