"""The Dask cluster a sweep runs on: a LocalCluster started by the command, or one of yours.

Kept apart from :mod:`.run` (which imports Zarr) so that the command can start the
local cluster's fork server (:func:`start_fork_server`) before it imports anything heavy.

* :func:`local_cluster`: one single-threaded worker process per core, forked from a fork server
  that has loaded the engine (:mod:`.forkserver`);
* :class:`ClusterClient`: a Client on ``--scheduler ADDRESS`` or on a new local cluster, started
  in the background while the command builds the design and the store's skeleton.
"""

from __future__ import annotations

import os
import signal
import sys
from pathlib import Path

from ..errors import InputError


#: How the local cluster starts its worker processes (``distributed.worker.multiprocessing-method``):
#: "forkserver" forks every worker from one server process that has imported Dask and loaded
#: the engine's compiled code once (:data:`FORKSERVER_PRELOAD`, :mod:`.forkserver`), instead of
#: starting a fresh interpreter per worker that loads it again ("spawn", Dask's default).
#: Measured on the 2-core machine: docs/sweeps.md, "Throughput".
MULTIPROCESSING_METHOD = "forkserver"
#: Modules the fork server imports before forking workers; :mod:`.forkserver` first, since it
#: sets numba's thread count and threading layer before numba is imported.  Not xarray (nor
#: pandas, nor the dask.array an xarray Dataset imports): the workers' solver returns plain
#: arrays and the store's skeleton is written with Zarr (CHANGELOG.md, "Start-up, sixth pass").
FORKSERVER_PRELOAD = ("buccalmass.sweeps.forkserver", "distributed", "zarr")
#: Set in the environment of the local cluster's workers (:func:`local_cluster`).
LOCAL_WORKER_ENV = "BUCCALMASS_LOCAL_WORKER"
#: Set in the environment the fork server starts with (:func:`start_fork_server`): this process's
#: id, by which the server knows itself when it imports :mod:`.forkserver`.
FORK_SERVER_ENV = "BUCCALMASS_FORK_SERVER"

#: Dask settings of the local cluster (:func:`local_cluster`), each applied only where you have
#: not set it yourself (a ``DASK_...`` environment variable or a Dask config file of yours
#: wins).  They turn off monitoring that costs CPU the members need: each worker's statistical
#: profiler (a thread sampling the task thread's stack every 10 ms, for the dashboard's Profile
#: page), the nannies' memory polls (every 100 ms) and the system monitors (every 500 ms).
#: Measured on the 2-core machine, 20,000 members, two runs each: the workers' CPU time
#: 25.5 -> 24.1 s, the tasks' wall time 13.5 -> 12.8 s (docs/sweeps.md).
#: Profile a sweep with ``DASK_DISTRIBUTED__WORKER__PROFILE__ENABLED=True``.
LOCAL_CLUSTER_CONFIG = {
    "distributed.worker.profile.enabled": False,
    "distributed.worker.memory.monitor-interval": "1s",
    "distributed.admin.system-monitor.interval": "2s",
}


def _apply_local_cluster_config() -> None:
    """Set :data:`LOCAL_CLUSTER_CONFIG` in this process's Dask config, key by key, unless your
    config files or ``DASK_*`` environment variables set that key (the nannies hand this config
    to their workers)."""
    import dask

    yours = dask.config.collect()  # config files and environment, without the libraries' defaults
    for key, value in LOCAL_CLUSTER_CONFIG.items():
        if dask.config.get(key, default=None, config=yours) is None:
            dask.config.set({key: value})


def start_fork_server() -> None:
    """Set the local cluster's start method and, for "forkserver", start the fork server now.

    Its preload (:data:`FORKSERVER_PRELOAD`: Dask, Zarr and the engine's compiled code,
    about 2 s) then runs on the other core while this process reads the design and writes the
    store's skeleton, instead of after the scheduler has started.  Calling it again does nothing.
    """
    import multiprocessing
    import multiprocessing.forkserver
    import multiprocessing.resource_tracker

    if MULTIPROCESSING_METHOD == "forkserver":
        # the context Dask's nannies use (multiprocessing's one fork server); Dask sets its own
        # preload list on it later, which does nothing once the server is running
        multiprocessing.get_context("forkserver").set_forkserver_preload(list(FORKSERVER_PRELOAD))
        # The server imports its preload with the interpreter's default sys.path, not this
        # process's (Python 3.11 passes sys_path to it but does not use it): without this it
        # could import another copy of buccalmass (an older installed one beside a source
        # checkout on sys.path), which the workers forked from it would then run.
        home = str(Path(sys.modules["buccalmass"].__file__).resolve().parents[1])
        saved = os.environ.get("PYTHONPATH")
        os.environ["PYTHONPATH"] = home + (os.pathsep + saved if saved else "")
        os.environ[FORK_SERVER_ENV] = str(os.getpid())  # the server knows itself by it (.forkserver)
        # The server and every worker forked from it are born with SIGINT blocked (a blocked
        # signal stays blocked across fork and exec): a terminal's Ctrl-C reaches the whole
        # process group, and this command alone handles it (closes the cluster, exits 130);
        # without this a Ctrl-C during the server's preload or a worker's start printed their
        # KeyboardInterrupt tracebacks.  Blocked, not ignored, here: a Ctrl-C in the moment of
        # the spawn is delivered to this process right after.
        # (multiprocessing's resource tracker is started first: starting it unblocks SIGINT.)
        multiprocessing.resource_tracker.ensure_running()
        old_mask = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
        before = _children()
        try:
            # what Process.start() calls first (multiprocessing.forkserver's public ensure_running)
            multiprocessing.forkserver.ensure_running()
        finally:
            signal.pthread_sigmask(signal.SIG_SETMASK, old_mask)
            os.environ.pop(FORK_SERVER_ENV, None)
            _fork_server_pids.update(_children() - before)
            if saved is None:
                del os.environ["PYTHONPATH"]
            else:
                os.environ["PYTHONPATH"] = saved
    import dask  # after the server has started: Dask's import (~0.15 s) then runs beside its preload

    dask.config.set({"distributed.worker.multiprocessing-method": MULTIPROCESSING_METHOD})


def starts_before_the_plan(scheduler: str | None, out) -> bool:
    """Whether a sweep into ``out`` starts its local cluster before it plans: a new store
    (``*.zarr``, not there yet) and no ``--scheduler``.  The workers then load the engine while
    the command builds and checks the design; a store that exists may be complete (no work, no
    cluster).  The one rule for :func:`start_fork_server_early` and the ``sweep`` command.

    Parameters
    ----------
    scheduler : str or None
        The ``--scheduler`` address; None for the local cluster.
    out : str or pathlib.Path
        The sweep's output (``--out``).

    Returns
    -------
    bool
        True for a new ``*.zarr`` store on the local cluster.
    """
    return scheduler is None and str(out).endswith(".zarr") and not Path(out).exists()


def start_fork_server_early(argv) -> bool:
    """Start the fork server before the command line is parsed, when ``argv`` (the arguments
    after the program's name) asks for a sweep of a new store on the local cluster: ``sweep SPEC
    --out NEW.zarr``, without ``--scheduler`` or ``--help``.  True if it was started.

    Parsing the command line (the typer app, its click commands and their options) takes about
    0.4 s of the command's start, and the server's preload (about 2 s) is the longest step
    before the workers can take tasks (CHANGELOG.md, "Start-up, sixth pass").  The command
    checks its arguments as always; if it then ends without starting the local cluster (bad
    input, Ctrl-C, an existing store), :func:`_stop_unused_fork_server` ends the server at exit
    rather than leave it finishing its preload.

    Parameters
    ----------
    argv : sequence of str
        The command line after the program's name.

    Returns
    -------
    bool
        Whether the fork server was started.
    """
    args = list(argv)
    if not args or args[0] != "sweep" or any(a in ("--help", "-h") or a.startswith("--scheduler") for a in args):
        return False
    out = next((args[i + 1] for i, a in enumerate(args[:-1]) if a == "--out"), None)
    out = out or next((a[len("--out="):] for a in args if a.startswith("--out=")), None)
    if not out or not starts_before_the_plan(None, out):
        return False
    import atexit

    start_fork_server()
    atexit.register(_stop_unused_fork_server)
    return True


#: Set once :func:`local_cluster` has started workers from the fork server.
_fork_server_used = False
#: Process ids of the fork server :func:`start_fork_server` started (the children that appeared
#: while it ran: the server alone, the resource tracker having been started before).
_fork_server_pids: set[int] = set()


def _children() -> set[int]:
    """Process ids of this process's children (psutil, a dependency of Dask's distributed)."""
    import psutil

    return {child.pid for child in psutil.Process().children()}


def _stop_unused_fork_server() -> None:
    """At exit: end a fork server that no local cluster used (:func:`start_fork_server_early`).

    It would end by itself once its preload is done (it notices that this process has gone),
    but it would spend that preload's CPU first (about 2 s on one core)."""
    if _fork_server_used:
        return
    for pid in _fork_server_pids:
        try:
            os.kill(pid, signal.SIGKILL)
            os.waitpid(pid, 0)
        except (OSError, ChildProcessError):
            pass


def _skip_dask_preload_list() -> None:
    """Tell Dask that the fork server's preload is set (it is: :func:`start_fork_server`).

    The first nanny to start a worker calls ``distributed.utils.get_mp_context``, which, for
    "forkserver", imports NumPy, pandas and lz4 in this process to build a preload list for the
    server, and hands it to ``set_forkserver_preload``, where it does nothing once the server is
    running.  Pandas alone is about 0.2 s of CPU on the 2-core machine (0.6-0.7 s of wall time
    at the start of a sweep, sharing the process with the design's imports), spent while the
    scheduler and the nannies waited (CHANGELOG.md, "Start-up, fifth pass").  Dask keeps the
    "done" flag in a module attribute; if a later Dask renames it, this does nothing and Dask
    imports them again.
    """
    import distributed.utils

    if MULTIPROCESSING_METHOD == "forkserver" and hasattr(distributed.utils, "_forkserver_preload_set"):
        distributed.utils._forkserver_preload_set = True


def local_cluster(workers: int | None):
    """A LocalCluster: ``workers`` single-threaded processes (default: one per core), numba on one thread each.

    Parameters
    ----------
    workers : int or None
        Number of worker processes; one per core available to this process when None.

    Returns
    -------
    dask.distributed.LocalCluster
        The cluster, its workers preloading :mod:`buccalmass.sweeps.worker`, dashboard on a free
        local port.
    """
    from dask.distributed import LocalCluster

    n = workers or len(os.sched_getaffinity(0))
    env = {"NUMBA_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1",
           LOCAL_WORKER_ENV: "1"}  # the workers leave Ctrl-C to this command (worker.dask_setup)
    global _fork_server_used
    start_fork_server()
    _fork_server_used = True
    _skip_dask_preload_list()
    _apply_local_cluster_config()
    return LocalCluster(
        n_workers=n, threads_per_worker=1, processes=True, dashboard_address="127.0.0.1:0",
        env=env, silence_logs=50, preload=["buccalmass.sweeps.worker"],
    )


class ClusterClient:
    """Context manager: :meth:`connect` gives a Client on ``scheduler`` or on a new LocalCluster;
    both are closed on exit."""

    def __init__(self, scheduler: str | None, workers: int | None):
        """Nothing is started until :meth:`connect` or :meth:`connect_in_background`.

        Parameters
        ----------
        scheduler : str or None
            Address of a running Dask scheduler; None for a new local cluster.
        workers : int or None
            Worker processes of the local cluster (:func:`local_cluster`); ignored with a
            ``scheduler``.
        """
        self.scheduler, self.workers = scheduler, workers
        self.cluster = self.client = None
        self._pool = self._future = None
        self._after_close = []

    def __enter__(self):
        return self

    def connect_in_background(self) -> None:
        """Start :meth:`connect` in a thread (once; a second call does nothing); :meth:`wait`
        returns its Client."""
        from concurrent.futures import ThreadPoolExecutor

        if self._future is not None:
            return
        if not self.scheduler:
            start_fork_server()  # at once, in this thread: the server's preload is the longest step
        self._pool = ThreadPoolExecutor(1, thread_name_prefix="buccalmass-cluster")
        self._future = self._pool.submit(self.connect)

    def wait(self):
        """The Client of :meth:`connect_in_background`, once it is connected.

        Returns
        -------
        dask.distributed.Client
            The connected client; :meth:`connect`'s exception is raised here.
        """
        return self._future.result()

    def after_close(self, callback) -> None:
        """Call ``callback()`` on exit, once the client and the cluster are closed.

        Parameters
        ----------
        callback : callable
            Called with no arguments.
        """
        self._after_close.append(callback)

    def connect(self):
        """Connect: a Client on the scheduler, or a new :func:`local_cluster` and a Client on it.

        Returns
        -------
        dask.distributed.Client
            The client, also kept as :attr:`client`.

        Raises
        ------
        InputError
            When the scheduler cannot be reached within 10 s, or no worker joins it within 30 s.
        """
        from dask.distributed import Client

        if self.scheduler:
            try:
                self.client = Client(self.scheduler, timeout="10s")
            except (OSError, TimeoutError) as exc:
                raise InputError(f"--scheduler {self.scheduler}: cannot connect ({exc})") from None
            if not self.client.scheduler_info().get("workers"):
                try:
                    self.client.wait_for_workers(1, timeout=30)
                except TimeoutError:
                    raise InputError(f"--scheduler {self.scheduler}: no workers joined within 30 s; start some with `dask worker {self.scheduler}`") from None
        else:
            self.cluster = local_cluster(self.workers)
            self.client = Client(self.cluster)
        return self.client

    def __exit__(self, *exc):
        import contextlib

        if self._future is not None:
            # interrupted while the cluster was starting: let it finish starting, so it can be closed
            with contextlib.suppress(BaseException):
                self._future.result()
            self._pool.shutdown()
        if self.client is not None:
            with contextlib.suppress(Exception):
                self.client.close()
        if self.cluster is not None:
            with contextlib.suppress(Exception):
                self.cluster.close()
        for callback in self._after_close:
            callback()
        return False
