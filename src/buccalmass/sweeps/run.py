"""Running a sweep: chunks of members through :func:`buccalmass.solve.simulate`, as Dask tasks, into the store.

The client (the ``buccalmass sweep`` command) checks the spec and builds the design, then
submits one task per chunk of members that is not yet marked done.  For a new store the
first task writes its skeleton (:func:`write_skeleton`), and each chunk task gets its
members' factors with it; resuming, a task reads them from the store.  Each task
(:func:`compute_chunk`, on a Dask worker) runs its members through the solver
(:func:`solve_members`, the one place that calls it), waits for the skeleton if it is new,
writes its chunk-aligned region of every output directly into the store, and marks the
chunk done.  Nothing is gathered on the client but a member count per task.

Clusters (:mod:`.cluster`): by default a :class:`dask.distributed.LocalCluster` with one single-threaded
worker process per core (numba set to one thread per task, so the machine is not
oversubscribed); or any running Dask scheduler (``--scheduler tcp://HOST:PORT``).  A task
whose worker dies is rerun by the scheduler (``distributed.scheduler.allowed-failures``),
one that raises is retried (``retries``); either way the chunk is rewritten whole with the
same bytes and marked done once.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Mapping

import numpy as np

from ..errors import InputError, SolverError
from ..signals import Interrupted
from ..timegrid import output_grid  # numba-free: the command plans without loading the engine
from .cluster import ClusterClient
from .spec import THRESHOLD_PREFIX, SweepSpec, check_out, design_table, member_stimulus
from . import store as st

__all__ = ["solve_members", "compute_chunk", "run_sweep", "chunk_size_for", "SweepJob", "sweep_duration", "DEFAULT_CHUNK"]

#: Members per task (and per zarr chunk) of a summary-only sweep, at most.  Chosen by measurement
#: (benchmarks/sweep.py --chunk-sizes, docs/sweeps.md "Throughput"): a task of about 4,000
#: members runs about 2 s on one core, so the per-task cost (scheduling, the client's and
#: scheduler's share of the same cores, opening the store, writing) is small, while 1,024 gave
#: a lower throughput on 2 cores.
DEFAULT_CHUNK = 4096
#: At least this many tasks per sweep, so small sweeps still spread over the workers.
MIN_TASKS = 16
#: The number of tasks is a multiple of this (the chunks shrunk to match): with 1, 2 or 4
#: workers every worker then gets the same number of equal tasks, and none idles through the
#: last one while another computes it.  A function of the sweep only, never of the cluster, so
#: that a resumed run cuts the same chunks.
TASK_MULTIPLE = 4
#: Bytes of one time-course chunk (one variable) at most, which bounds a task's memory.
TIME_COURSE_CHUNK_BYTES = 4 * 2**20
#: Retries of a task that raised (a dead worker's task is rerun by the scheduler anyway).
TASK_RETRIES = 2


def chunk_size_for(n_members: int, n_times: int | None = None) -> int:
    """Members per task for a sweep of ``n_members`` (a function of the sweep only, never of
    the cluster, so a resumed run cuts the same chunks) [-].

    Parameters
    ----------
    n_members : int
        Members of the sweep.
    n_times : int, optional
        Time-course samples per member; None (or 0) when the sweep saves no time courses.

    Returns
    -------
    int
        Members per chunk, >= 1: at most ``DEFAULT_CHUNK``, small enough for ``MIN_TASKS``
        tasks, with time courses at most ``TIME_COURSE_CHUNK_BYTES`` per course; then shrunk
        so that the number of chunks is a multiple of ``TASK_MULTIPLE`` where whole members
        allow it (every summary-only sweep of more than 225 members).
    """
    size = min(DEFAULT_CHUNK, max(1, math.ceil(n_members / MIN_TASKS)))
    if n_times:
        size = min(size, max(1, TIME_COURSE_CHUNK_BYTES // (8 * n_times)))
    tasks = -(-n_members // size)
    tasks = min(max(n_members, 1), -(-tasks // TASK_MULTIPLE) * TASK_MULTIPLE)
    size = max(1, math.ceil(n_members / tasks))
    return size


def sweep_duration(spec: SweepSpec, table: Mapping[str, np.ndarray]) -> float:
    """The runs' common length [s]: ``duration_s``, else the latest end of any member's stimulus.

    Parameters
    ----------
    spec : SweepSpec
        The sweep's specification.
    table : mapping of str to numpy.ndarray
        Each factor's value per member (placeholders in a pulse's end field are read here).

    Returns
    -------
    float
        The duration [s], > 0.

    Raises
    ------
    InputError
        When the stimulus ends at 0 s and no ``duration_s`` is given.
    """
    if spec.duration_s is not None:
        return spec.duration_s
    if spec.stimulus is not None:
        end = spec.stimulus.end_s
    else:
        from .members import PulseTemplate

        # a pulse's end is its last field: a number or a placeholder's name
        ends = [b for *_, b in PulseTemplate.parse(spec.stimulus_template, f"{spec.where}: stimulus").pulses]
        end = max(float(np.max(table[b])) if isinstance(b, str) else b for b in ends)
    if end <= 0:
        raise InputError(f"{spec.where}: the stimulus ends at 0 s: give duration_s")
    return float(end)


@dataclass(frozen=True)
class SweepJob:
    """What a task needs besides its members' factors (small; sent with every task)."""

    store: str
    factor_names: tuple[str, ...]
    factor_kinds: tuple[str, ...]
    base_values: np.ndarray
    template: str | None
    stimulus: Any
    duration: float
    dt: float
    form: str
    time_courses: bool
    chunk_size: int
    n_members: int
    numba_threads: int = 1
    digest: str = ""  # of the store's "spec" attribute: tells a replaced store from the old one
    skeleton_event: str | None = None  # a new store: the Dask Event set once its skeleton is written (write_skeleton)
    controller: Any = None  # closed loop: a buccalmass.control.spec.Controller (then no stimulus)
    load: Any = None  # closed loop: a buccalmass.control.spec.Load or None

    def chunk_members(self, chunk: int) -> tuple[int, int]:
        """The members ``lo:hi`` of chunk ``chunk`` (the last chunk may be shorter).

        Parameters
        ----------
        chunk : int
            Chunk index, 0-based.

        Returns
        -------
        lo, hi : int
            Half-open range of member indices.
        """
        lo = chunk * self.chunk_size
        return lo, min(self.n_members, lo + self.chunk_size)


#: Relative tolerance [-] of the continuation that finds the equilibrium a member ends in
#: (:func:`buccalmass.analysis.settling.end_attractors`; the Fig 6 report uses 1e-8).
#: Measured on the first 2,048 members of benchmarks/sweep.py's design (2 threads, 03:35 UTC):
#: the settled positions differ from those at 1e-8 by at most 5.0e-5 BML at 1e-5 (4.7e-4 at
#: 1e-4, 5.1e-6 at 1e-6), no label changes, and the continuation takes 48 steps per member
#: (66 at 1e-6; the members' own runs 57).  5e-5 BML is below the error of the run's own end
#: state at the sweep's rtol 1e-6 (relative peak error up to 3.8e-4, docs/performance.md).
END_EQUILIBRIUM_RTOL = 1e-5


def solve_members(stimuli, params, duration: float, dt: float, form: str, time_courses: bool) -> dict[str, np.ndarray]:
    """Run members through :func:`buccalmass.solve.simulate`: the one call of the solver in the sweep code.

    Parameters
    ----------
    stimuli : Stimulus or list of Stimulus
        One for all members, or one per member [Hz].
    params : list of Parameters
        One per member (SI units).
    duration : float
        Length of every run [s].
    dt : float
        Output sample spacing [s] (the peak is taken over these samples).
    form : str
        ``"quasi-static"`` (the compiled Dormand-Prince) or ``"full"`` (SciPy Radau, with the
        solve layer's self-checks; much slower).
    time_courses : bool
        Also return the :data:`~buccalmass.sweeps.store.TIME_COURSES` on :func:`buccalmass.timegrid.output_grid`.

    Returns
    -------
    dict
        ``{name: array}`` for :data:`~buccalmass.sweeps.store.OUTPUTS` (and time courses), member first.
    """
    from ..analysis.settling import end_attractors
    from ..solve import SaveAt, simulate

    # plain arrays, not a Dataset: a worker process never imports xarray (docs/sweeps.md, "Throughput")
    res = simulate(stimuli, params, form=form, save=SaveAt(dt=dt, summary_only=not time_courses), duration=duration,
                   on_failure="status", output="arrays")
    out = {name: res[name] for name in st.OUTPUTS if name not in st.END_EQUILIBRIUM}  # status, message: object (the schema's)
    # the equilibrium each run ends in: its final state continued at its final activations
    # (one compiled batch per chunk; failed members, with NaN final states, give NaN and "")
    ok = out["status"] == "ok"
    start = [np.where(ok, out[k], np.nan) for k in ("final_x_bml", "final_act_i2", "final_act_i1i3", "final_maxwell_force_n")]
    out["end_equilibrium_bml"], out["end_attractor"] = end_attractors(
        *start, list(params), rtol=END_EQUILIBRIUM_RTOL, on_failure="status")
    if time_courses:
        for name in st.TIME_COURSES:
            out[name] = np.ascontiguousarray(res[name])
    return out


def solve_closed_loop_members(controller, load, thresholds: Mapping[str, np.ndarray], params, duration: float, dt: float) -> dict[str, np.ndarray]:
    """Run closed-loop members through :func:`buccalmass.solve.simulate` (the one call of the
    solver for closed-loop sweeps): ``ClosedLoop(controller, load, thresholds)``, quasi-static,
    failures as status, in batches of :data:`CLOSED_LOOP_BATCH` members whose time courses give
    the behaviour of every cycle and are then dropped.

    Parameters
    ----------
    controller, load : Controller, Load or None
        The closed loop (:mod:`buccalmass.control.spec`).
    thresholds : mapping
        Comparator name -> one threshold per member [the comparator's signal unit].
    params : list of Parameters
        One per member (SI units).
    duration : float
        Length of every run [s].
    dt : float
        Output sample spacing [s] (the peak is taken over these samples).

    Returns
    -------
    dict
        ``{name: array}`` for :data:`~buccalmass.sweeps.store.CLOSED_LOOP_OUTPUTS`, member first.
    """
    from ..control.cycles import periods_from_events
    from ..control.spec import compile_controller

    params = list(params)
    thresholds = {k: np.asarray(v, dtype=float) for k, v in thresholds.items()}
    parts = [_closed_loop_batch(controller, load, {k: v[lo:lo + CLOSED_LOOP_BATCH] for k, v in thresholds.items()},
                                params[lo:lo + CLOSED_LOOP_BATCH], duration, dt)
             for lo in range(0, len(params), CLOSED_LOOP_BATCH)]
    out = {name: np.concatenate([p[name] for p in parts]) for name in parts[0] if not name.startswith("event_")}
    cc = compile_controller(controller, load)
    periods = [p for part in parts for p in periods_from_events(
        cc, part["event_time_s"], part["event_neuron"], part["event_value"], part["n_events"], duration)]
    out["n_cycles"] = np.array([p.size for p in periods], dtype=np.int64)
    out["cycle_period_s"] = np.array([p[-1] if p.size else np.nan for p in periods])
    out["mean_cycle_period_s"] = np.array([p.mean() if p.size else np.nan for p in periods])
    return out


#: Closed-loop members run with their time courses (for the behaviour of every cycle) in
#: batches of this many, so that the samples held at once stay small: a 60-s member at the
#: default 1-ms spacing is 8.3 MB of samples (measured), 16 members about 130 MB.
CLOSED_LOOP_BATCH = 16


def _closed_loop_batch(controller, load, thresholds, params, duration: float, dt: float) -> dict[str, np.ndarray]:
    """One batch of :func:`solve_closed_loop_members`: the summary, the event log and the number
    of bite, swallow and rejection cycles of each member (:func:`buccalmass.control.cycles.cycle_table`
    on its time courses; -1 for a failed member)."""
    from ..control.cycles import BEHAVIOURS, cycle_table
    from ..control.spec import ClosedLoop
    from ..solve import SaveAt, simulate

    loop = ClosedLoop(controller, load=load, thresholds=thresholds)
    ds = simulate(loop, params, form="quasi-static", duration=duration, save=SaveAt(dt=dt), on_failure="status")
    out = {name: np.asarray(ds[name].values) for name in
           ("status", "message", "peak_protraction_bml", "n_events", "steps", "rhs_evaluations", "event_time_s", "event_neuron", "event_value")}
    out["status"] = out["status"].astype(object)
    out["message"] = out["message"].astype(object)
    for behaviour in BEHAVIOURS:
        out[f"n_{behaviour}_cycles"] = np.full(len(params), -1, dtype=np.int64)
    for k in np.flatnonzero(out["status"] == "ok"):
        kinds = cycle_table(ds.isel(member=int(k)))["behaviour"].to_numpy()
        for behaviour in BEHAVIOURS:
            out[f"n_{behaviour}_cycles"][k] = int(np.sum(kinds == behaviour))
    return out


def build_members(job: SweepJob, factors: Mapping[str, np.ndarray]):
    """(stimuli, params) of the members whose factor values are ``factors`` (see :mod:`.members`).

    Parameters
    ----------
    job : SweepJob
        The sweep's task description.
    factors : mapping of str to numpy.ndarray
        Each factor's value per member of the chunk, shape (n,).

    Returns
    -------
    stimuli : Stimulus or list of Stimulus or None
        One stimulus for all members, one per member (a template with placeholders), or None
        for the closed loop (its controller makes the stimulus).
    params : list of Parameters
        One set per member.
    """
    from .members import PulseTemplate, build_parameters

    n = len(next(iter(factors.values())))
    kinds = dict(zip(job.factor_names, job.factor_kinds))
    params = build_parameters(job.base_values, {k: v for k, v in factors.items() if kinds[k] == "parameter"}, n)
    placeholders = {k: v for k, v in factors.items() if kinds[k] == "placeholder"}
    if job.controller is not None:
        stimuli = None  # the controller makes the stimulus
    elif job.template is None:
        stimuli = job.stimulus
    elif not placeholders:
        stimuli = member_stimulus(job.template, {})
    else:
        stimuli = PulseTemplate.parse(job.template).build(placeholders, n)
    return stimuli, params


def compute_chunk(job: SweepJob, chunk: int, factors: Mapping[str, np.ndarray] | None = None) -> int:
    """A Dask task: compute chunk ``chunk`` of the sweep and write it into the store; returns its members.

    ``factors``: the chunk's factor values (``{name: (members,)}``), as the client built them
    for a new store; None: read them from the store (a resumed sweep).  With
    ``job.skeleton_event`` the task computes first and waits for the store's skeleton
    (:func:`write_skeleton`, another task) only before it writes.

    Parameters
    ----------
    job : SweepJob
        The sweep's task description.
    chunk : int
        Chunk index, 0-based.
    factors : mapping of str to numpy.ndarray, optional
        The chunk's factor values, each shape (members,); read from the store when None.

    Returns
    -------
    int
        Number of members computed and written.
    """
    import numba

    numba.set_num_threads(max(1, min(job.numba_threads, numba.config.NUMBA_NUM_THREADS)))
    lo, hi = job.chunk_members(chunk)
    path = Path(job.store)
    if factors is None:
        factors = st.read_factors(path, job.factor_names, lo, hi, job.digest)
    stimuli, params = build_members(job, factors)
    if job.controller is not None:
        thresholds = {name[len(THRESHOLD_PREFIX):]: v for name, v in factors.items() if name.startswith(THRESHOLD_PREFIX)}
        outputs = solve_closed_loop_members(job.controller, job.load, thresholds, params, job.duration, job.dt)
    else:
        outputs = solve_members(stimuli, params, job.duration, job.dt, job.form, job.time_courses)
    if job.skeleton_event is not None:
        from distributed import Event

        Event(job.skeleton_event).wait()
    st.write_chunk(path, lo, hi, chunk, outputs, job.digest)
    return hi - lo


def write_skeleton(event: str, *store_args) -> None:
    """A Dask task: write a new store's skeleton (:func:`.store.create_store` with ``store_args``),
    then set the Dask Event ``event`` that the chunk tasks wait for before they write.

    A worker does this, not the command: its process has Zarr loaded already (the fork server's
    preload), while the command's would import it first.  Written like every skeleton: in a
    temporary folder renamed into place.

    Written once per run: if ``event`` is set already, this run's skeleton exists and chunks
    may be in it, and the task does nothing.  (Dask reruns a finished task whose result was
    held by a worker that died, while the client still holds its future: rewriting the
    skeleton then would wipe the chunks written since.  Seen in the killed-worker test.)

    Parameters
    ----------
    event : str
        Name of the Dask Event set once the skeleton exists.
    *store_args
        The arguments of :func:`.store.create_store`.
    """
    from distributed import Event

    done = Event(event)
    if done.is_set():
        return
    st.create_store(*store_args)
    done.set()


def _factor_attrs(spec: SweepSpec) -> dict[str, dict[str, str]]:
    from ..params import SPECS

    out = {}
    for f in spec.factors:
        if f.kind == "parameter":
            s = SPECS[f.name]
            out[f.name] = {"units": s.unit, "long_name": f"parameter {f.name} ({s.symbol})", "factor": "parameter"}
        elif f.kind == "threshold":
            c = spec.controller.comparator(f.name[len(THRESHOLD_PREFIX):])
            out[f.name] = {"units": f.unit, "long_name": f"threshold of comparator {c.name} of controller {spec.controller.name} "
                           f"({c.signal} {c.direction})", "factor": "threshold"}
        else:
            what = "frequency" if f.unit == "Hz" else "time"
            out[f.name] = {"units": f.unit, "long_name": f"stimulus placeholder {{{f.name}}} ({what})", "factor": "placeholder"}
    return out


def _outputs(spec: SweepSpec):
    """The store's summary outputs: open loop :data:`~.store.OUTPUTS`, closed loop :data:`~.store.CLOSED_LOOP_OUTPUTS`."""
    return st.CLOSED_LOOP_OUTPUTS if spec.closed_loop else st.OUTPUTS


def _solver_description(form: str) -> str:
    from ..solvers import default_solver

    solver = default_solver(form)
    tol = solver.default_tolerances
    return f"buccalmass.solve.simulate, form {form}: {getattr(solver, 'name', type(solver).__name__)}, rtol {tol.rtol:g}, atol_scale {tol.atol_scale_value:g}"


def store_attrs(spec: SweepSpec, duration: float, chunk_size: int) -> dict[str, Any]:
    """The store's attributes: how it was made (no time stamps or run-specific values).

    Parameters
    ----------
    spec : SweepSpec
        The sweep's specification.
    duration : float
        The runs' length [s].
    chunk_size : int
        Members per chunk.

    Returns
    -------
    dict
        JSON-serialisable attributes: the spec (canonical JSON and its TOML), version,
        parameters [SI] and their units, factors, design, size, layout, form, solver,
        ``duration_s`` [s], ``output_interval_s`` [s] and the stimulus.
    """
    from .. import __version__

    base = spec.base_parameters()
    return {
        "title": "buccalmass sweep",
        "spec": spec.canonical_json(),
        "spec_toml": spec.source_text,
        "buccalmass_version": __version__,
        "parameters": st.attrs_json(base.as_dict()),
        "parameter_units": st.attrs_json({n: e["unit"] for n, e in base.table().items()}),
        "factors": list(spec.factor_names),
        "design": spec.design,
        "n_members": spec.n_members,
        "chunk_size": chunk_size,
        "layout_version": st.LAYOUT_VERSION,
        "form": spec.form,
        "solver": ("buccalmass.solve.simulate(ClosedLoop(...)): the closed loop's compiled Dormand-Prince 5(4) with located events, rtol 1e-06"
                   if spec.closed_loop else _solver_description(spec.form)),
        "duration_s": duration,
        "output_interval_s": spec.dt,
        "stimulus": (f"closed loop: controller {spec.controller.name}, load {spec.load.name if spec.load else 'none'} (in spec)"
                     if spec.closed_loop else spec.stimulus_template if spec.stimulus_template is not None
                     else "stimulus_file (breakpoints in spec)"),
    }


def _same_maker(existing: Mapping[str, Any], wanted: Mapping[str, Any]) -> str | None:
    """None if the store was made the way ``wanted`` says, else what differs."""
    for key in st.MAKER_KEYS:
        if existing.get(key) != wanted.get(key):
            return {"spec": "from a different spec", "buccalmass_version": f"by buccalmass {existing.get(key)}",
                    "parameters": "with other default parameters", "chunk_size": "with another chunk size",
                    "layout_version": "with another store layout"}[key]
    return None


@dataclass
class SweepPlan:
    """A checked sweep ready to run (made before any work)."""

    spec: SweepSpec
    out: Path
    job: SweepJob
    attrs: dict[str, Any]
    table: dict[str, np.ndarray]
    times: np.ndarray | None
    n_chunks: int
    existing: Mapping[str, Any] | None


def plan_sweep(spec: SweepSpec, out: Path, overwrite: bool = False, chunk_size: int | None = None) -> SweepPlan:
    """Check everything and build the design; raises InputError (nothing written) on any problem.

    Parameters
    ----------
    spec : SweepSpec
        The sweep's specification.
    out : pathlib.Path
        The store (``*.zarr``).
    overwrite : bool
        Replace a store made from another spec, instead of refusing.
    chunk_size : int, optional
        Members per chunk; by default the existing store's (resuming) or :func:`chunk_size_for`.

    Returns
    -------
    SweepPlan
        The checked plan.

    Raises
    ------
    InputError
        For bad output paths, out-of-range members, too many samples, a store made otherwise
        (without ``overwrite``), or ``chunk_size`` < 1.
    """
    out = check_out(out)
    from .members import check_design

    table = design_table(spec)
    check_design(spec, table)
    duration = sweep_duration(spec, table)
    times = output_grid(duration, spec.dt) if spec.time_courses else None
    from ..timegrid import MAX_OUTPUT_SAMPLES

    if duration / spec.dt > MAX_OUTPUT_SAMPLES:
        raise InputError(f"{spec.where}: {duration:g} s at one sample every {spec.dt:g} s is too many samples (limit {MAX_OUTPUT_SAMPLES:,}); raise [save] dt")
    existing = st.open_existing(out)
    if chunk_size is None:
        if existing is not None and not overwrite and existing.get("spec") == spec.canonical_json():
            chunk_size = int(existing["chunk_size"])  # resuming: the chunks the store was made with
        else:
            chunk_size = chunk_size_for(spec.n_members, None if times is None else times.size)
    elif chunk_size < 1:
        raise InputError(f"--chunk-size must be >= 1, got {chunk_size}")
    attrs = store_attrs(spec, duration, chunk_size)
    if existing is not None and not overwrite:
        differs = _same_maker(existing, attrs)
        if differs:
            raise InputError(f"--out {out}: the store there was made {differs}; use --overwrite to replace it, or another --out")
    if existing is None:
        from ..io import check_writable

        check_writable(out)  # the parent folder exists (or is made) and takes new files
    base = spec.base_parameters()
    job = SweepJob(
        store=str(out.resolve()), factor_names=spec.factor_names, factor_kinds=tuple(f.kind for f in spec.factors),
        base_values=np.array(base.values), template=spec.stimulus_template, stimulus=spec.stimulus,
        duration=duration, dt=spec.dt, form=spec.form, time_courses=spec.time_courses,
        chunk_size=chunk_size, n_members=spec.n_members, controller=spec.controller, load=spec.load,
        digest=hashlib.sha256((attrs["spec"] + str(attrs["chunk_size"]) + attrs["buccalmass_version"]).encode()).hexdigest()[:16],
    )
    return SweepPlan(spec, out, job, attrs, table, times, -(-spec.n_members // chunk_size), None if overwrite else existing)


def run_sweep(
    plan: SweepPlan,
    *,
    scheduler: str | None = None,
    workers: int | None = None,
    echo: Callable[[str], None] = print,
    progress: bool = True,
    cluster: "ClusterClient | None" = None,
    t0: float | None = None,
) -> dict[str, Any]:
    """Run the chunks of ``plan`` that are not done yet; returns a summary ``{members, computed, seconds, ...}``.

    Parameters
    ----------
    plan : SweepPlan
        From :func:`plan_sweep`.
    scheduler : str, optional
        Address of a running Dask scheduler; a new local cluster when None.
    workers : int, optional
        Worker processes of the local cluster.
    echo : callable
        Called with each line of progress text.
    progress : bool
        Show a progress bar.
    cluster : ClusterClient, optional
        A local cluster already starting (:meth:`ClusterClient.connect_in_background`, so that
        the workers start while the client builds the design); the caller closes it.
    t0 : float, optional
        The ``time.perf_counter()`` the times reported are counted from [s]; now when None.

    Returns
    -------
    dict
        ``members``, ``computed`` (members computed in this run), ``chunks``, ``seconds`` [s]
        and, when anything ran, ``compute_seconds`` [s].

    Raises
    ------
    SolverError
        When a task fails, or chunks are not marked done after the run.
    Interrupted
        On Ctrl-C or SIGTERM, saying how many chunks are kept.
    """
    t0 = time.perf_counter() if t0 is None else t0
    out = plan.out
    n = plan.spec.n_members
    if plan.existing is not None:
        st.remove_partial_files(out)
        done = st.done_chunks(out)
        if done.all():
            echo(f"{out}: complete ({n:,} members in {plan.n_chunks} chunks); nothing to do")
            return {"members": n, "computed": 0, "chunks": plan.n_chunks, "seconds": time.perf_counter() - t0}
    import contextlib

    with contextlib.nullcontext(cluster) if cluster is not None else ClusterClient(scheduler, workers) as cluster:
        client = _connect(cluster, scheduler)
        job, skeleton, todo = _first_tasks(plan, client, cluster)
        already = plan.n_chunks - len(todo)
        _announce(plan, client, job, todo, echo, t0)
        factors = [_chunk_factors(plan, c) if plan.existing is None else None for c in todo]
        futures = [skeleton] if skeleton is not None else []
        futures += client.map(compute_chunk, [job] * len(todo), todo, factors, retries=TASK_RETRIES, pure=False)
        members_todo = sum(hi - lo for lo, hi in map(job.chunk_members, todo))
        bar = _progress(members_todo) if progress and _stderris_terminal() else None
        computed = _collect(futures, skeleton, bar, plan, already)
        # every chunk marked done, read where the store is written (a worker has Zarr loaded)
        not_done = client.submit(_chunks_not_done, out, pure=False).result()
        compute_seconds = time.perf_counter() - t0
    seconds = time.perf_counter() - t0
    if not_done:
        raise SolverError(f"{out}: {not_done} chunks not marked done after the run; run the same command again to finish them")
    return {"members": n, "computed": computed, "chunks": plan.n_chunks, "seconds": seconds, "compute_seconds": compute_seconds}


def _connect(cluster: ClusterClient, scheduler: str | None):
    """The cluster's Dask client: at once for a scheduler's address (a bad one is bad input, found
    before anything is written), else once the local cluster (perhaps started already) is up."""
    if scheduler:
        return cluster.connect()
    cluster.connect_in_background()  # unless started already
    return cluster.wait()


def _first_tasks(plan: SweepPlan, client, cluster: ClusterClient):
    """(job, skeleton future or None, chunks to run): for a new store the skeleton is the first
    task and every chunk is to run; resuming, the chunks not marked done."""
    out = plan.out
    if plan.existing is not None:
        return plan.job, None, [int(c) for c in np.flatnonzero(~st.done_chunks(out))]
    import uuid

    job = dataclasses.replace(plan.job, skeleton_event=f"buccalmass-skeleton-{uuid.uuid4().hex}")
    st.remove_skeleton_leftovers(out)  # of an earlier run that was killed while writing one
    cluster.after_close(lambda: st.remove_skeleton_leftovers(out))  # a skeleton task cut short by the close
    skeleton = client.submit(write_skeleton, job.skeleton_event, out, plan.table, _factor_attrs(plan.spec), plan.attrs,
                             job.chunk_size, plan.times, _outputs(plan.spec), priority=10, retries=TASK_RETRIES, pure=False)
    return job, skeleton, list(range(plan.n_chunks))


def _announce(plan: SweepPlan, client, job: SweepJob, todo: list[int], echo: Callable[[str], None], t0: float) -> None:
    """The lines said before the tasks run: chunks already done, the dashboard, workers and tasks."""
    already = plan.n_chunks - len(todo)
    if already:
        echo(f"{plan.out}: resuming, {already} of {plan.n_chunks} chunks already done")
    echo(f"Dask dashboard: {client.dashboard_link}")
    info = client.scheduler_info()
    slots = sum(w.get("nthreads", 1) for w in info.get("workers", {}).values())
    echo(f"{len(info.get('workers', {}))} workers, {slots} threads (ready after {time.perf_counter() - t0:.1f} s); "
         f"{len(todo)} tasks of up to {job.chunk_size} members")


def _collect(futures: list, skeleton, bar, plan: SweepPlan, already: int) -> int:
    """Wait for every task; return the members computed [-].  A failed task is a SolverError; an
    interrupt keeps the chunks marked done (the rerun finishes) and says how many."""
    from dask.distributed import as_completed

    computed = finished = 0
    try:
        for future in as_completed(futures):
            try:
                members = future.result()
            except Exception as exc:
                what = "writing the store's skeleton" if future is skeleton else "sweep task"
                raise SolverError(f"{what} failed: {type(exc).__name__}: {exc}") from None
            if future is skeleton:
                continue
            computed += members
            finished += 1
            if bar is not None:
                bar[0].update(bar[1], completed=computed)
    except Interrupted as exc:  # the chunks marked done are kept on purpose: the rerun finishes
        # at least: a task already running on a worker still writes its chunk while the cluster closes
        kept = max(already + finished, _chunks_done_now(plan.out))
        raise exc.keeping(f"at least {kept} of {plan.n_chunks} chunks in {plan.out}; run the same command again to finish") from None
    finally:
        if bar is not None:
            bar[0].stop()
        for f in futures:
            f.cancel()
    return computed


def _chunk_factors(plan: SweepPlan, chunk: int) -> dict[str, np.ndarray]:
    """The factor values of chunk ``chunk``'s members, as the skeleton stores them (float64)."""
    lo, hi = plan.job.chunk_members(chunk)
    return {name: np.asarray(plan.table[name][lo:hi], dtype=float) for name in plan.job.factor_names}


def _chunks_done_now(out: Path) -> int:
    """The chunks marked done in the store at ``out`` (0 if its skeleton is not there yet), read
    here: the client may not have heard yet of a chunk a worker has just finished."""
    import contextlib

    with contextlib.suppress(Exception):
        if Path(out).exists():
            return int(st.done_chunks(out).sum())
    return 0


def _chunks_not_done(out: Path) -> int:
    """A task: the number of chunks of the store at ``out`` not marked done."""
    return int((~st.done_chunks(out)).sum())


def _stderris_terminal() -> bool:
    """A bar only on a terminal: written to a log, rich ends it with an empty line."""
    from ..progress import is_terminal

    return is_terminal(sys.stderr)


def _progress(total: int):
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

    bar = Progress(TextColumn("sweep"), BarColumn(), MofNCompleteColumn(), TextColumn("members"), TimeElapsedColumn(), TimeRemainingColumn())
    task = bar.add_task("sweep", total=total)
    bar.start()
    return bar, task
