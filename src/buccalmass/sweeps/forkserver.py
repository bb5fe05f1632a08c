"""Imported once by the local cluster's fork server: the engine's compiled code, loaded before any worker is forked.

:func:`buccalmass.sweeps.cluster.local_cluster` starts its workers with the "forkserver" method and
lists this module first in the server's preload (:data:`buccalmass.sweeps.cluster.FORKSERVER_PRELOAD`),
so every worker is forked with numba's machine code already loaded from its cache (about 1 s per
worker on the 2-core machine, paid once instead of once per worker).

Two numba settings are fixed here, before numba is imported, because they cannot change later:

* ``NUMBA_NUM_THREADS=1``: each worker is one process with one task thread;
* ``NUMBA_THREADING_LAYER=workqueue``: numba's own thread pool, which may be forked after use.
  The OpenMP layer aborts a forked child that uses it ("fork() called from a process already
  using GNU OpenMP"); with one thread per worker the layer makes no difference to speed.

Only this server process and the workers forked from it see these settings; the command's own
process (and a cluster of your own) keep theirs.

The fork server is recognised by :data:`buccalmass.sweeps.cluster.FORK_SERVER_ENV`, which
:func:`buccalmass.sweeps.cluster.start_fork_server` sets in the environment the server is started
with, and which the server removes here once it has read it.  Imported anywhere else
(documentation tools, ``pytest --doctest-modules``) it does nothing.
"""

from __future__ import annotations

import os

from .cluster import FORK_SERVER_ENV


def _in_fork_server() -> bool:
    """True in the fork server :func:`buccalmass.sweeps.cluster.start_fork_server` started
    (``FORK_SERVER_ENV`` names this process's parent), which then forgets the mark."""
    marked = os.environ.pop(FORK_SERVER_ENV, None)
    return marked is not None and marked == str(os.getppid())


if _in_fork_server():
    os.environ["NUMBA_NUM_THREADS"] = "1"
    os.environ["NUMBA_THREADING_LAYER"] = "workqueue"

    from .worker import warm_up

    warm_up()
