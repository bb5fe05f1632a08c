"""Closed-loop runs: the Python front end of the compiled kernel, and the run's Dataset.

:func:`simulate_closed_loop` is the one call a user makes; every call of the compiled kernel
is in :func:`_integrate_compiled` (one function, so that moving onto the unified solve
pipeline of issue 9 - ``buccalmass.solve.simulate(controller, params, ...)`` - is a change
in one place).
"""

from __future__ import annotations

import math
from typing import Literal, Mapping, Sequence

import numpy as np
import xarray as xr

from ..dynamics import S_A_I1I3, S_A_I2, S_FM, S_X, initial_state
from ..errors import InputError, SolverError
from ..params import Parameters, record_array
from ..threads import run_ranges
from .kernel import N_INFO, OK, STALLED, STATUS_MESSAGES, STATUS_NAMES, run_batch, sample_mechanics
from .logic import N_LOOP_STATE, S_GRASP
from .spec import CompiledController, Controller, Load, compile_controller, load_controller, load_load

__all__ = ["simulate_closed_loop", "event_table", "replay_stimulus", "DEFAULT_RTOL", "LOOP_STATE_SCALE"]

#: Default relative tolerance [-] (the open-loop engine's default, :data:`buccalmass.engine.DEFAULT_RTOL`).
DEFAULT_RTOL = 1e-6
#: Typical size of each closed-loop state (X 1 cm, V 1 cm/s, a 1, F_M 1 N, g 1): atol = rtol x scale.
LOOP_STATE_SCALE = np.array([1e-2, 1e-2, 1.0, 1.0, 1.0, 1.0])


def _as_controller(controller) -> Controller:
    if isinstance(controller, Controller):
        return controller
    if isinstance(controller, str) or hasattr(controller, "__fspath__"):
        return load_controller(controller)
    raise InputError(f"controller must be a Controller, a built-in name or a TOML path, got {type(controller).__name__}")


def _as_load(load) -> Load | None:
    if load is None or isinstance(load, Load):
        return load
    if isinstance(load, str) or hasattr(load, "__fspath__"):
        return load_load(load)
    raise InputError(f"load must be a Load, a built-in name or a TOML path, got {type(load).__name__}")


def initial_loop_state(p) -> np.ndarray:
    """The model's resting state (:func:`buccalmass.dynamics.initial_state`) with the grasp open (g = 0)."""
    return np.append(initial_state(p), 0.0)


def _integrate_compiled(cc: CompiledController, P: np.ndarray, duration: float, t_out: np.ndarray, rtol: float,
                        max_steps: int, max_events: int, summary_only: bool):
    """The one call of the compiled closed-loop kernel (:func:`buccalmass.control.kernel.run_batch`)."""
    n = P.shape[0]
    Y0 = np.ascontiguousarray(np.stack([initial_loop_state(P[b]) for b in range(n)]))
    states = np.full((1 if summary_only else n, 1 if summary_only else t_out.size, N_LOOP_STATE), np.nan)
    drive = np.full((1 if summary_only else n, 1 if summary_only else t_out.size, 3), np.nan)
    ev_t = np.full((n, max_events), np.nan)
    ev_n = np.full((n, max_events), -1, dtype=np.int64)
    ev_v = np.zeros((n, max_events), dtype=np.int8)
    info = np.zeros((n, N_INFO))
    run_ranges(
        run_batch, n, P, Y0, cc.neuron_init, cc.comp_signal, cc.comp_arg, cc.comp_sign, cc.thr_on, cc.thr_off, cc.terms, cc.term_owner,
        cc.input_times, cc.input_values, cc.motor, cc.load_kind, cc.load_params, cc.load_neuron, cc.grasp_tau, cc.stall_time,
        float(duration), t_out, float(rtol), rtol * LOOP_STATE_SCALE, int(max_steps), bool(summary_only),
        states, drive, ev_t, ev_n, ev_v, info,
    )
    return states, drive, ev_t, ev_n, ev_v, info


def simulate_closed_loop(
    controller: Controller | str,
    params: Parameters | Sequence[Parameters] | None = None,
    duration: float = 30.0,
    *,
    load: Load | str | None = None,
    thresholds: Mapping[str, Sequence[float] | float] | None = None,
    rtol: float = DEFAULT_RTOL,
    output_interval: float = 1e-3,
    summary_only: bool = False,
    max_steps: int = 1_000_000,
    max_events: int = 4096,
    on_failure: Literal["raise", "status"] = "status",
) -> xr.Dataset:
    """Simulate the quasi-static model driven by a closed-loop controller, batched and compiled.

    Parameters
    ----------
    controller : Controller or str
        A :class:`~buccalmass.control.spec.Controller`, a built-in name (``reduced-bite``,
        ``reduced-swallow``, ``boolean-bite``, ``boolean-swallow``, ``boolean-reject``) or a TOML file.
    params : Parameters or sequence of Parameters, optional
        One parameter set or one per member; default :meth:`Parameters.default`.
    duration : float
        Length of every run [s].
    load : Load or str, optional
        External load (:class:`~buccalmass.control.spec.Load`, a built-in name or a TOML file).
    thresholds : mapping, optional
        Per-member comparator thresholds ``{name: value or values}`` [signal units]; with
        more than one value, the batch has one member per value.
    rtol : float
        Relative tolerance [-]; atol = rtol x :data:`LOOP_STATE_SCALE`.
    output_interval : float
        Spacing of the output samples [s].
    summary_only : bool
        No time courses (peak, event log, status and counts only).
    max_steps, max_events : int
        Limits per member (steps accepted + rejected; neuron changes logged).
    on_failure : {"status", "raise"}
        ``"status"``: members that fail carry ``status``/``message``; ``"raise"``: SolverError.

    Returns
    -------
    xarray.Dataset
        Dimension ``member`` when a batch (else none); ``time`` unless ``summary_only``;
        ``event`` for the event log (``event_time_s`` [s], ``event_neuron``, ``event_value``,
        padded with NaN / "" / -1); per member ``status`` (ok, stalled, chattering, ...),
        ``message``, ``n_events``, ``steps``, ``rhs_evaluations``, ``peak_protraction_bml``.
    """
    ctl = _as_controller(controller)
    ld = _as_load(load)
    if on_failure not in ("raise", "status"):
        raise InputError(f"on_failure must be 'raise' or 'status', got {on_failure!r}")
    for name, value in (("duration", duration), ("rtol", rtol), ("output_interval", output_interval)):
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not (math.isfinite(value) and value > 0):
            raise InputError(f"{name} must be a positive number, got {value!r}")
    if duration / output_interval > 1e7:
        raise InputError(f"duration / output_interval = {duration / output_interval:.3g} samples: raise output_interval (at most 1e7)")
    if params is None:
        params = Parameters.default()
    param_list = [params] if isinstance(params, Parameters) else list(params)
    if not param_list or not all(isinstance(q, Parameters) for q in param_list):
        raise InputError("params must be a Parameters or a non-empty sequence of them")
    thr = ctl.thresholds(**(thresholds or {}))
    sizes = {a.size for a in thr.values()} - {1}
    n_t = sizes.pop() if sizes else 1
    if sizes:
        raise InputError("thresholds: give every comparator the same number of values (or one)")
    batch = not isinstance(params, Parameters) or n_t > 1 or any(a.size > 1 for a in thr.values())
    n = max(len(param_list), n_t)
    if len(param_list) not in (1, n):
        raise InputError(f"{len(param_list)} parameter sets and {n_t} threshold values: give equal numbers, or one of either")
    cc = compile_controller(ctl, ld, n, thr)
    P = record_array([param_list[b if len(param_list) > 1 else 0] for b in range(n)])
    n_out = int(math.floor(duration / output_interval + 1e-9))
    t_out = np.append(np.arange(n_out + 1) * output_interval, duration) if n_out * output_interval < duration * (1 - 1e-12) else np.arange(n_out + 1) * output_interval
    states, drive, ev_t, ev_n, ev_v, info = _integrate_compiled(cc, P, duration, t_out, rtol, max_steps, max_events, summary_only)
    ds = _dataset(cc, P, param_list, t_out, states, drive, ev_t, ev_n, ev_v, info, duration, rtol, output_interval, summary_only)
    failed = [b for b in range(n) if int(info[b, 0]) not in (OK, STALLED)]
    if failed and on_failure == "raise":
        b = failed[0]
        msg = str(ds["message"].values if not batch else ds["message"].values[b])
        raise SolverError(f"closed loop ({ctl.name}){'' if not batch else f', member {b} of {n}'}: {msg}")
    if not batch:
        ds = ds.isel(member=0, drop=True)
    return ds


def _dataset(cc, P, param_list, t_out, states, drive, ev_t, ev_n, ev_v, info, duration, rtol, dt, summary_only) -> xr.Dataset:
    n = P.shape[0]
    status = info[:, 0].astype(np.int64)
    messages = np.array([STATUS_MESSAGES[s].format(t=info[b, 1], gap=info[b, 5]) for b, s in enumerate(status)], dtype=object)
    n_ev = info[:, 4].astype(np.int64)
    m = max(1, int(n_ev.max()) if n else 1)
    names = np.array(cc.neuron_names + ("",), dtype=object)
    ev_names = names[np.where(ev_n[:, :m] >= 0, ev_n[:, :m], len(cc.neuron_names))]
    ds = xr.Dataset(coords={"member": ("member", np.arange(n), {"long_name": "batch member"}), "neuron": ("neuron", np.array(cc.neuron_names, dtype=object))})
    variables = {
        "status": ("member", np.array(STATUS_NAMES, dtype=object)[status], {"long_name": "outcome: ok, stalled, chattering or a solver failure"}),
        "message": ("member", messages, {"long_name": "readable reason of the outcome"}),
        "steps": ("member", info[:, 2].astype(np.int64), {"units": "1", "long_name": "integration steps (accepted and rejected)"}),
        "rhs_evaluations": ("member", info[:, 3].astype(np.int64), {"units": "1", "long_name": "right-hand-side evaluations"}),
        "n_events": ("member", n_ev, {"units": "1", "long_name": "neuron changes in the event log"}),
        "located_events": ("member", info[:, 7].astype(np.int64), {"units": "1", "long_name": "state events located on the dense output"}),
        "longest_quiet_s": ("member", info[:, 5], {"units": "s", "long_name": "longest time without a neuron change"}),
        "peak_protraction_bml": ("member", info[:, 6], {"units": "BML", "long_name": "largest displacement from rest over the output samples"}),
        "event_time_s": (("member", "event"), ev_t[:, :m], {"units": "s", "long_name": "time of a neuron change (located to 1e-10 s)"}),
        "event_neuron": (("member", "event"), ev_names, {"long_name": "neuron that changed"}),
        "event_value": (("member", "event"), ev_v[:, :m].astype(np.int8), {"units": "1", "long_name": "its new value (0/1)"}),
    }
    for j, c in enumerate(cc.controller.comparators):
        variables[f"threshold_{c.name}"] = ("member", cc.thr_on[:, j].copy(), {"units": _unit(c.signal), "long_name": f"threshold of comparator {c.name} ({c.signal} {c.direction})"})
    if not summary_only:
        bml = P["buccal_mass_length"][:, None]
        rest = P["rest_position"][:, None]
        a0 = P["activation_offset"][:, None]
        mech = sample_mechanics(states, t_out, cc.load_kind, cc.load_params, np.ascontiguousarray(drive[:, :, 2]), P)
        x = states[:, :, S_X]
        act = lambda a: np.where(np.isnan(a), np.nan, np.maximum(a - a0, 0.0))  # eq 6c: Act = max(a - a_0, 0)
        data = {
            "x_m": (x, "m", "sphere centre relative to the I1/I3 ring plane, anterior positive"),
            "x_bml": ((x - rest) / bml, "BML", "displacement from rest in buccal-mass lengths, anterior positive"),
            "v_m_s": (mech[:, :, 0], "m/s", "sphere velocity, anterior positive"),
            "act_i2": (act(states[:, :, S_A_I2]), "1", "I2 activation Act (eq 6c)"),
            "act_i1i3": (act(states[:, :, S_A_I1I3]), "1", "I1/I3 activation Act (eq 6c)"),
            "y_m": (mech[:, :, 6], "m", "I1/I3 torus major radius"),
            "r_m": (mech[:, :, 7], "m", "I1/I3 torus tube radius"),
            "f_i2_n": (mech[:, :, 4], "N", "axial force of I2 on the sphere (direct, eq 11a, and through the ring, eq 11b)"),
            "f_hinge_n": (mech[:, :, 5], "N", "axial force of the hinge on the sphere (in a stick zone the reaction)"),
            "f_i1i3_n": (mech[:, :, 1], "N", "axial force of I1/I3 on the sphere (eq 11b)"),
            "f_i1i3_active_n": (mech[:, :, 3], "N", "active part of I1/I3's axial force (Act LT FV; without the passive tension)"),
            "load_n": (mech[:, :, 2], "N", "force of the external load on the odontophore, anterior positive"),
            "grasp": (states[:, :, S_GRASP], "1", "grasp state g"),
            "maxwell_force_n": (states[:, :, S_FM], "N", "force in the hinge's Maxwell element"),
            "i2_hz": (drive[:, :, 0], "Hz", "I2 stimulation frequency from the controller"),
            "i1i3_hz": (drive[:, :, 1], "Hz", "I1/I3 stimulation frequency from the controller"),
            "seaweed_attached": (drive[:, :, 2], "1", "seaweed held in the tether (1) or broken (0)"),
        }
        ds = ds.assign_coords(time=("time", t_out, {"units": "s", "long_name": "time"}))
        for k, (v, unit, desc) in data.items():
            variables[k] = (("member", "time"), np.ascontiguousarray(v, dtype=float), {"units": unit, "long_name": desc})
    ds = ds.assign(variables)
    ds.attrs.update(
        controller=cc.controller.name,
        load=cc.load.name if cc.load is not None else "none",
        form="quasi-static",
        engine="numba Dormand-Prince 5(4), dense output, state events located on it (buccalmass.control.kernel)",
        rtol=rtol,
        output_interval_s=dt,
        duration_s=duration,
        summary_only=int(bool(summary_only)),
        event_time_tolerance_s=1e-10,
        parameters=param_list[0].label,
        buccal_mass_length_m=float(P["buccal_mass_length"][0]),
        rest_position_m=float(P["rest_position"][0]),
    )
    return ds


def _unit(signal: str) -> str:
    from .spec import SIGNALS

    return SIGNALS[signal][1]


def event_table(ds: xr.Dataset):
    """The event log of a single run as a DataFrame (``time_s, neuron, value``)."""
    import pandas as pd

    if "member" in ds.dims:
        raise InputError("event_table: select one member first (ds.isel(member=k))")
    n = int(ds["n_events"])
    return pd.DataFrame({
        "time_s": ds["event_time_s"].values[:n].astype(float),
        "neuron": ds["event_neuron"].values[:n].astype(str),
        "value": ds["event_value"].values[:n].astype(int),
    })


def replay_stimulus(run: xr.Dataset, controller: Controller | str):
    """The motor output of a closed-loop run as a prescribed open-loop stimulus.

    ``run`` is :func:`simulate_closed_loop`'s Dataset of ``controller`` (the same controller);
    its event log gives the neurons' states, and the motor map their I2 and I1/I3 frequencies
    [Hz], from each event on.  Returns a :class:`buccalmass.stimulus.Stimulus` (a list of them,
    one per member, for a batch).  Replaying it with :func:`buccalmass.solve.simulate` runs the
    same drive open loop, e.g. in the full inertial form, which the closed loop does not
    integrate (docs/control.md); the grasp command and any load are not part of an open-loop
    stimulus and are dropped.
    """
    from ..stimulus import Stimulus

    cc = compile_controller(_as_controller(controller))
    index = {name: k for k, name in enumerate(cc.neuron_names)}
    batch = "member" in run.dims
    out = []
    for b in range(run.sizes["member"] if batch else 1):
        r = run.isel(member=b) if batch else run
        n = int(r.n_events)
        state = cc.neuron_init.astype(float)
        drive = {0.0: state @ cc.motor[:, :2]}  # time [s] -> (I2, I1/I3) [Hz] after every event at that time
        for t, who, value in zip(r.event_time_s.values[:n], r.event_neuron.values[:n], r.event_value.values[:n]):
            if str(who) not in index:
                raise InputError(f"replay_stimulus: the run's event log names neuron {who!r}, which controller {cc.name!r} does not have")
            state[index[str(who)]] = value
            drive[float(t)] = state @ cc.motor[:, :2]
        times = np.array(sorted(drive))
        freqs = np.array([drive[t] for t in times])
        out.append(Stimulus(times, freqs[:, 0], freqs[:, 1]))
    return out if batch else out[0]
