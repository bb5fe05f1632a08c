"""Dask worker preload: load the compiled engine when the worker starts, not in its first task.

The local cluster of ``buccalmass sweep`` preloads this module (``preload=``) so that each
worker imports the engine and loads its compiled code (numba's cache) while the client is
still writing the store's skeleton.  On a cluster of your own:
``dask worker ADDRESS --preload buccalmass.sweeps.worker`` (optional; tasks load it anyway).
"""

from __future__ import annotations


def warm_up() -> None:
    """Load the compiled code a sweep task runs (numba's cache): two tiny members through
    :func:`.run.solve_members`, the bite and the continuation to the end equilibrium."""
    import numba

    from ..params import Parameters
    from ..stimulus import parse_pulses
    from .run import solve_members

    numba.set_num_threads(1)
    bite = parse_pulses("i2=20@0-0.01")
    params = [Parameters.default()] * 2
    solve_members(bite, params, duration=0.01, dt=0.01, form="quasi-static", time_courses=False)


def dask_setup(worker) -> None:  # the preload hook Dask calls on worker start
    """Dask's preload hook, called as each worker starts: load the compiled code (:func:`warm_up`).

    A worker of ``buccalmass sweep``'s own local cluster also ignores SIGINT (the command
    handles Ctrl-C for the whole sweep).

    Parameters
    ----------
    worker : distributed.Worker
        The starting worker (unused).
    """
    import os
    import signal
    import threading

    from .cluster import LOCAL_WORKER_ENV

    if os.environ.get(LOCAL_WORKER_ENV) == "1" and threading.current_thread() is threading.main_thread():
        # A worker of `buccalmass sweep`'s own cluster shares the terminal's process group, so
        # Ctrl-C reaches it too; it ignores it: the command stops the sweep, keeps the finished
        # chunks, closes the cluster and exits 130 (without this every worker printed a
        # KeyboardInterrupt traceback).  Workers of a cluster of your own keep their Ctrl-C.
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    warm_up()
