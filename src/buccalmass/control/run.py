"""Closed-loop runs: the Python front end of the compiled kernel, and the run's Dataset.

A controller is one more kind of input of the one entry point,
``buccalmass.solve.simulate(controller, params, form="quasi-static", duration=...)``: this
package registers :func:`simulate_input` as the runner of its Controller and ClosedLoop inputs
(:func:`buccalmass.solve.register_online_input`, in ``control/__init__.py``), so
:mod:`buccalmass.solve` never imports this package.
:func:`simulate_closed_loop` is the same run with the closed loop's own options spelled out;
every call of the compiled kernel is in :func:`_integrate_compiled`.  The Dataset is built from
the one output schema (:func:`buccalmass.schema.build_dataset`) with the open loop's derived
outputs (:func:`buccalmass.dynamics.sample_row_into`), summary (:func:`buccalmass.solve.sample_summary`)
and outcomes (:mod:`buccalmass.status`).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Literal, Mapping, Sequence

import numpy as np

from .. import status as outcome
from ..dynamics import N_STATE, initial_state, initial_states
from ..errors import InputError, SolverError
from ..params import PARAMETER_NAMES, Parameters, record_array
from ..schema import build_dataset
from ..solvers import STATE_SCALE, DormandPrince, Tolerances
from ..threads import run_ranges
from ..status import MAX_EVENTS
from .kernel import CONTROLLER_FIELDS, I_EVENTS, I_FINAL, I_GAP, I_LOCATED, I_NFEV, I_PEAK, I_STATUS, I_STEPS, I_T_FAIL, N_INFO, run_batch, sample_mechanics
from .logic import N_LOOP_STATE, S_GRASP
from .spec import CompiledController, Controller, Load, compile_controller, load_controller, load_load

if TYPE_CHECKING:  # annotations only: xarray is imported where the Dataset is built
    import xarray as xr

__all__ = ["simulate_closed_loop", "simulate_input", "event_table", "replay_stimulus", "as_controller", "as_load", "DEFAULT_RTOL",
           "DEFAULT_MAX_STEPS", "LOOP_STATE_SCALE"]

#: Default relative tolerance [-] (the compiled open-loop solver's, :class:`buccalmass.solvers.DormandPrince`).
DEFAULT_RTOL = 1e-6
#: Default step limit per member (a 30-s swallow takes a few thousand steps).
DEFAULT_MAX_STEPS = 1_000_000
#: Typical size of each closed-loop state: the open loop's :data:`buccalmass.solvers.STATE_SCALE`
#: (X 1 cm, V 1 cm/s, a 1, F_M 1 N) and the grasp state g (1): atol = atol_scale x scale.
LOOP_STATE_SCALE = np.append(STATE_SCALE, 1.0)


def as_controller(controller) -> Controller:
    """The controller named by ``controller``.

    Parameters
    ----------
    controller : Controller, str or path-like
        A controller, a built-in preset's name or a TOML file.

    Returns
    -------
    Controller
        The controller (read and checked when given by name or file).
    """
    if isinstance(controller, Controller):
        return controller
    if isinstance(controller, str) or hasattr(controller, "__fspath__"):
        return load_controller(controller)
    raise InputError(f"controller must be a Controller, a built-in name or a TOML path, got {type(controller).__name__}")


def as_load(load) -> Load | None:
    """The load named by ``load``.

    Parameters
    ----------
    load : Load, str, path-like or None
        A load, a built-in preset's name or a TOML file; None for no load.

    Returns
    -------
    Load or None
        The load (read and checked when given by name or file), None for none.
    """
    if load is None or isinstance(load, Load):
        return load
    if isinstance(load, str) or hasattr(load, "__fspath__"):
        return load_load(load)
    raise InputError(f"load must be a Load, a built-in name or a TOML path, got {type(load).__name__}")


def initial_loop_state(p) -> np.ndarray:
    """The model's resting state (:func:`buccalmass.dynamics.initial_state`) with the grasp open (g = 0).

    Parameters
    ----------
    p : numpy.record
        Parameter record.

    Returns
    -------
    numpy.ndarray
        (X [m], V [m/s], a_I2 [-], a_I1I3 [-], F_M [N], g [-]).
    """
    return np.append(initial_state(p), 0.0)


#: Event-log rows per member of the first pass of :func:`_integrate_compiled` (a 30-s swallow logs
#: about 25 neuron changes); members that fill them are run again with the whole ``max_events``.
FIRST_EVENT_ROWS = 256


def _integrate_compiled(cc: CompiledController, P: np.ndarray, duration: float, t_out: np.ndarray, rtol: float, atol: np.ndarray,
                        max_steps: int, max_events: int, summary_only: bool):
    """The one call of the compiled closed-loop kernel (:func:`buccalmass.control.kernel.run_batch`).

    The event log is sized to what the runs log, not to the limit: a first pass with
    :data:`FIRST_EVENT_ROWS` rows per member, and the members that end there with
    ``max_events`` (outcome MAX_EVENTS) again with ``max_events`` rows (a run is deterministic:
    the same run, with room for its log).  At the limit of 4,096 rows, 1,000 members' logs
    were 70 MB to allocate and fill, 7 % of a 30-s batch.
    """
    n = P.shape[0]
    Y0 = np.zeros((n, N_LOOP_STATE))  # initial_loop_state of every member, as arrays
    Y0[:, :N_STATE] = initial_states(P)
    states = np.full((1 if summary_only else n, 1 if summary_only else t_out.size, N_LOOP_STATE), np.nan)
    drive = np.full((1 if summary_only else n, 1 if summary_only else t_out.size, 3), np.nan)
    limits = (float(duration), float(rtol), int(max_steps), bool(summary_only))
    arrays = controller_arrays(cc)
    atol = np.ascontiguousarray(atol, dtype=float)

    def run(rows, members, P, Y0, thr_on, thr_off, states, drive):
        ev_t = np.full((members, rows), np.nan)
        ev_n = np.full((members, rows), -1, dtype=np.int64)
        ev_v = np.zeros((members, rows), dtype=np.int8)
        info = np.zeros((members, N_INFO))
        run_ranges(run_batch, members, P, Y0, thr_on, thr_off, arrays, t_out, atol, limits, states, drive, ev_t, ev_n, ev_v, info)
        return ev_t, ev_n, ev_v, info

    first = min(FIRST_EVENT_ROWS, max_events)
    ev_t, ev_n, ev_v, info = run(first, n, P, Y0, cc.thr_on, cc.thr_off, states, drive)
    again = np.flatnonzero((info[:, I_STATUS] == MAX_EVENTS) & (info[:, I_EVENTS] >= first)) if first < max_events else np.array([], int)
    if again.size:
        grow = lambda a, fill: np.concatenate((a, np.full((n, max_events - first), fill, dtype=a.dtype)), axis=1)  # noqa: E731
        ev_t, ev_n, ev_v = grow(ev_t, np.nan), grow(ev_n, -1), grow(ev_v, 0)
        sub = (lambda a: a) if summary_only else (lambda a: np.ascontiguousarray(a[again]))  # noqa: E731
        s2, d2 = sub(states), sub(drive)
        out = run(max_events, again.size, np.ascontiguousarray(P[again]).view(np.recarray), Y0[again],
                  np.ascontiguousarray(cc.thr_on[again]), np.ascontiguousarray(cc.thr_off[again]), s2, d2)
        ev_t[again], ev_n[again], ev_v[again], info[again] = out
        if not summary_only:
            states[again], drive[again] = s2, d2
    return states, drive, ev_t, ev_n, ev_v, info


def controller_arrays(cc: CompiledController) -> tuple:
    """The compiled controller's arrays as the kernel takes them, scalars typed once (int, float).

    Parameters
    ----------
    cc : CompiledController
        The compiled controller and load.

    Returns
    -------
    tuple
        Its fields in the order of :data:`buccalmass.control.kernel.CONTROLLER_FIELDS`.
    """
    values = {name: getattr(cc, name) for name in CONTROLLER_FIELDS}
    values["load_kind"], values["load_neuron"] = int(values["load_kind"]), int(values["load_neuron"])
    values["grasp_tau"], values["stall_time"] = float(values["grasp_tau"]), float(values["stall_time"])
    return tuple(values[name] for name in CONTROLLER_FIELDS)


def simulate_input(loop, params, *, form, solver, tolerances, save, duration, on_failure, progress, output) -> xr.Dataset:
    """``buccalmass.solve.simulate(loop, params, ...)`` for a closed-loop input (a
    :class:`~buccalmass.control.spec.Controller` or :class:`~buccalmass.control.spec.ClosedLoop`):
    the same arguments, handed over the same way (tolerances with their ``atol_scale``, the
    step limit of a :class:`~buccalmass.solvers.DormandPrince` solver, the output spacing).

    Parameters
    ----------
    loop : Controller or ClosedLoop
        The controller (with its load and thresholds).
    params : Parameters or sequence of Parameters or None
        Model parameters.
    form : str
        Must be ``"quasi-static"``.
    solver : DormandPrince or None
        Its ``max_steps`` is the step limit.
    tolerances : Tolerances or None
        rtol [-] and atol_scale [-].
    save : SaveAt
        Output spacing [s] or summary only.
    duration : float
        Length of the run [s].
    on_failure : {"raise", "status"}
        What a failed member does.
    progress : callable or None
        ``progress(done, total)``, called once at the end.
    output : str
        Must be ``"dataset"``.

    Returns
    -------
    xarray.Dataset
        As :func:`simulate_closed_loop`.
    """
    from .spec import ClosedLoop

    loop = loop if isinstance(loop, ClosedLoop) else ClosedLoop(loop)
    if output != "dataset":
        raise InputError("a closed-loop controller returns a Dataset (its event log has its own dimensions): pass output='dataset'")
    if solver is not None and not isinstance(solver, DormandPrince):
        raise InputError("a closed-loop controller runs on the compiled Dormand-Prince solver (events located on its dense output): "
                         "pass no solver, or solver=DormandPrince(max_steps=...)")
    if form != "quasi-static":
        # the closed loop (compiled kernel and SciPy reference) integrates only the quasi-static form,
        # whose force balance carries the load; the full form has no load term (docs/control.md)
        raise InputError(f"form={form!r} with a controller: the closed loop integrates only the quasi-static form (where its load enters "
                         "the force balance); pass form='quasi-static', or replay the run's motor output in the full form: "
                         "simulate(buccalmass.control.replay_stimulus(run, controller), form='full', duration=...)")
    if duration is None:
        raise InputError("a closed-loop controller needs duration=SECONDS")
    if save.courses is not None:
        # the closed loop has no quadratures: its summary (the impulses) needs the derived courses anyway
        raise InputError("SaveAt(courses=...) with a controller: the closed loop builds every time course (its summary needs "
                         "them); pass courses=None and select the variables from the Dataset")
    if tolerances is not None and not isinstance(tolerances, Tolerances):
        raise InputError(f"tolerances must be a Tolerances, got {type(tolerances).__name__}")
    tol = tolerances or DormandPrince.default_tolerances
    ds = simulate_closed_loop(
        loop.controller, params, duration, load=loop.load, thresholds=dict(loop.thresholds), rtol=tol.rtol,
        atol_scale=tol.atol_scale_value, output_interval=save.dt, summary_only=save.summary_only, on_failure=on_failure,
        max_steps=DEFAULT_MAX_STEPS if solver is None else solver.max_steps,
    )
    if progress is not None:  # one compiled call for the whole batch: done at once
        n = ds.sizes.get("member", 1)
        progress(n, n)
    return ds


def simulate_closed_loop(
    controller: Controller | str,
    params: Parameters | Sequence[Parameters] | None = None,
    duration: float = 30.0,
    *,
    load: Load | str | None = None,
    thresholds: Mapping[str, Sequence[float] | float] | None = None,
    rtol: float = DEFAULT_RTOL,
    atol_scale: float | None = None,
    output_interval: float = 1e-3,
    summary_only: bool = False,
    max_steps: int = DEFAULT_MAX_STEPS,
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
        Relative tolerance [-].
    atol_scale : float, optional
        Absolute tolerances atol = atol_scale x :data:`LOOP_STATE_SCALE` (the meaning of
        :class:`buccalmass.solvers.Tolerances`); default ``rtol``.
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
        The variables of the one output schema (:mod:`buccalmass.schema`: those of an open-loop
        run, and :data:`~buccalmass.schema.LOOP_COURSES`, :data:`~buccalmass.schema.LOOP_SUMMARY`,
        the event log :data:`~buccalmass.schema.EVENT_LOG`) and ``threshold_<comparator>``;
        dimension ``member`` when a batch (else none); ``time`` unless ``summary_only``;
        ``event`` for the event log (padded with NaN / "" / -1); per member ``status`` (ok,
        stalled, chattering, ...: :mod:`buccalmass.status`) and ``message``.
    """
    ctl = as_controller(controller)
    ld = as_load(load)
    if on_failure not in ("raise", "status"):
        raise InputError(f"on_failure must be 'raise' or 'status', got {on_failure!r}")
    for name, value in (("duration", duration), ("rtol", rtol), ("output_interval", output_interval)):
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not (math.isfinite(value) and value > 0):
            raise InputError(f"{name} must be a positive number, got {value!r}")
    tol = Tolerances(rtol, atol_scale)  # the bounds every solver honours
    if isinstance(max_steps, bool) or not isinstance(max_steps, (int, np.integer)) or max_steps < 1:
        raise InputError(f"max_steps must be a positive integer, got {max_steps!r}")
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
    atol = tol.atol_scale_value * LOOP_STATE_SCALE
    states, drive, ev_t, ev_n, ev_v, info = _integrate_compiled(cc, P, duration, t_out, tol.rtol, atol, max_steps, max_events, summary_only)
    codes = info[:, I_STATUS].astype(np.int64)
    messages = [outcome.message(c, t=info[b, I_T_FAIL], max_steps=max_steps, gap=info[b, I_GAP]) for b, c in enumerate(codes)]
    failed = [b for b in range(n) if int(codes[b]) in outcome.FAILURES]
    if failed and on_failure == "raise":
        b = failed[0]
        raise SolverError(f"closed loop ({ctl.name}){'' if not batch else f', member {b} of {n}'}: {messages[b]}")
    return _dataset(cc, P, param_list, t_out, states, drive, ev_t, ev_n, ev_v, info, codes, messages, duration, tol, output_interval,
                    summary_only, max_steps, single=not batch)


def _dataset(cc, P, param_list, t_out, states, drive, ev_t, ev_n, ev_v, info, codes, messages, duration, tol, dt, summary_only,
             max_steps, single) -> xr.Dataset:
    """The run's Dataset, from the one output schema (:func:`buccalmass.schema.build_dataset`)."""
    from ..solve import FAILED_NAN, final_state_summary, sample_summary, state_courses

    n = P.shape[0]
    failed = np.array([int(c) in outcome.FAILURES for c in codes])
    n_ev = info[:, I_EVENTS].astype(np.int64)
    m = max(1, int(n_ev.max()) if n else 1)
    names = np.array(cc.neuron_names + ("",), dtype=object)
    events = {
        "event_time_s": ev_t[:, :m],
        "event_neuron": names[np.where(ev_n[:, :m] >= 0, ev_n[:, :m], len(cc.neuron_names))],
        "event_value": ev_v[:, :m],
    }
    courses = {}
    if not summary_only:
        derived = sample_mechanics(states, t_out, cc.load_kind, cc.load_params, np.ascontiguousarray(drive[:, :, 2]), P)
        courses = state_courses(states, derived, P, drive[:, :, 0], drive[:, :, 1])
        courses["grasp"] = states[:, :, S_GRASP]
        courses["seaweed_attached"] = drive[:, :, 2]
    quad = {"peak_protraction_bml": info[:, I_PEAK].copy()}
    summary = sample_summary(t_out if courses else None, courses or None, P, n, quad)
    summary.update(final_state_summary(info[:, I_FINAL:I_FINAL + N_LOOP_STATE], P))
    for name in FAILED_NAN:
        summary[name][failed] = np.nan
    from ..summary import i1i3_protracts

    summary["i1i3_protracts"] = np.array([i1i3_protracts(x) and not f for x, f in zip(summary["i1i3_protraction_impulse_ns"], failed)])
    for name in ("integration_error_bml", "form_difference_bml", "form_difference_time_s"):
        summary[name] = np.full(n, np.nan)  # the self-checks of the full form: not run on the quasi-static closed loop
    summary.update(
        status=np.array([outcome.name(c) for c in codes], dtype=object), message=np.array(messages, dtype=object),
        steps=info[:, I_STEPS].astype(np.int64), rhs_evaluations=info[:, I_NFEV].astype(np.int64),
        n_events=n_ev, located_events=info[:, I_LOCATED].astype(np.int64), longest_quiet_s=info[:, I_GAP].copy(),
    )
    if courses and failed.any():
        for v in courses.values():
            v[failed] = np.nan
    member_variables = {
        f"threshold_{c.name}": (cc.thr_on[:, j].copy(), {"units": _unit(c.signal), "long_name": f"threshold of comparator {c.name} ({c.signal} {c.direction})"})
        for j, c in enumerate(cc.controller.comparators)
    }
    if len(param_list) > 1:
        flat = np.stack([q.values for q in param_list])
        for k in np.flatnonzero(np.any(flat != flat[:1], axis=0)):
            member_variables[f"param_{PARAMETER_NAMES[k]}"] = (flat[:, k].copy(), {"long_name": f"parameter {PARAMETER_NAMES[k]}"})
    attrs = dict(
        controller=cc.controller.name,
        load=cc.load.name if cc.load is not None else "none",
        form="quasi-static",
        solver="numba Dormand-Prince 5(4), dense output, state events located on it (buccalmass.control.kernel)",
        rtol=float(tol.rtol),
        atol_scale=float(tol.atol_scale_value),
        max_steps=int(max_steps),
        dt_s=float(dt),
        duration_s=float(duration),
        summary_only=int(bool(summary_only)),
        event_time_tolerance_s=1e-10,
        parameters=param_list[0].label,
        buccal_mass_length_m=float(P["buccal_mass_length"][0]),
        rest_position_m=float(P["rest_position"][0]),
    )
    return build_dataset(None if summary_only else t_out, courses, summary, single=single, member_variables=member_variables,
                         attrs=attrs, events=events, coords={"neuron": ("neuron", np.array(cc.neuron_names, dtype=object))})


def _unit(signal: str) -> str:
    from .spec import SIGNALS

    return SIGNALS[signal][1]


def event_table(ds: xr.Dataset):
    """The event log of a single run as a DataFrame.

    Parameters
    ----------
    ds : xarray.Dataset
        A closed-loop run of one member.

    Returns
    -------
    pandas.DataFrame
        Columns ``time_s`` [s], ``neuron``, ``value`` (0/1), one row per logged change.
    """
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

    Parameters
    ----------
    run : xarray.Dataset
        A closed-loop run of ``controller``.
    controller : Controller or str
        The controller (a built-in name or a TOML path).

    Returns
    -------
    Stimulus or list of Stimulus
        The motor output [Hz] from each event on; one per member for a batch.
    """
    from ..stimulus import Stimulus

    cc = compile_controller(as_controller(controller))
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
