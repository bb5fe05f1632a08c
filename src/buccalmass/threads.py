"""A batch's members across threads: one compiled kernel over ranges of members.

Each batch kernel of the package (:func:`buccalmass.dopri.run_members`,
:func:`buccalmass.solve._derived_jobs`, :func:`buccalmass.control.kernel.run_batch`,
:func:`buccalmass.control.kernel._mechanics_jobs`) is a serial numba function over jobs
``lo <= j < hi`` compiled with ``nogil=True``.  :func:`run_ranges` cuts ``0 .. n`` into
:data:`CHUNKS_PER_THREAD` contiguous blocks per thread, and each thread (the calling one
included) takes the next block when it has finished one: a dynamic schedule, so members of
unequal cost even out.  The thread count is numba's, as for ``numba.prange``:
:func:`numba.get_num_threads` (``NUMBA_NUM_THREADS``, :func:`numba.set_num_threads`; a
sweep's workers set 1 and run everything in their own thread).

Why not ``prange`` (numba's parfors): compiling a parfor (its passes and its gufunc wrapper)
cost 1.5-4.3 s per kernel on a cold start, for a loop of one line; the four kernels took
about 7 s of CPU more than their serial versions (one cold process each, 2 cores:
the closed-loop kernel 23.1 s -> 18.0 s, the open loop 15.8 s -> 14.0 s;
CHANGELOG.md, "Fourth pass").  Threads from :mod:`concurrent.futures` run the same
machine code with the GIL released.
"""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor
from typing import Callable

import numpy as np

__all__ = ["run_ranges", "ranges", "CHUNKS_PER_THREAD"]

#: Blocks of jobs per thread (:func:`run_ranges`): enough to even out members of unequal cost,
#: few enough to cost nothing next to integrating a member (~0.3 ms): a whole call with an empty
#: kernel, two threads, 2-64 jobs, took 21-23 us.
CHUNKS_PER_THREAD = 4


def ranges(n: int, k: int) -> list[tuple[int, int]]:
    """``0 .. n`` in ``min(k, n)`` contiguous ranges whose lengths differ by at most one.

    Parameters
    ----------
    n : int
        Number of jobs.
    k : int
        Number of ranges wanted (at least 1, at most ``n`` are made).

    Returns
    -------
    list of tuple of int
        ``(lo, hi)`` pairs, half-open, covering ``0 .. n`` in order.

    Examples
    --------
    >>> ranges(10, 3)
    [(0, 3), (3, 6), (6, 10)]
    >>> ranges(2, 4)
    [(0, 1), (1, 2)]
    """
    k = max(1, min(int(k), int(n)))
    return [(i * n // k, (i + 1) * n // k) for i in range(k)]


def run_ranges(kernel: Callable, n: int, *args, threads: int | None = None) -> None:
    """Call ``kernel(lo, hi, *args)`` on blocks covering jobs ``0 .. n``, in parallel threads.

    ``kernel`` is a numba function compiled with ``nogil=True`` that writes its results into
    arrays in ``args`` (each job its own part, so the threads never write the same element).
    ``threads``: how many (default :func:`numba.get_num_threads`); one: a single call
    ``kernel(0, n, *args)`` in the calling thread.  Otherwise the calling thread and
    ``threads - 1`` threads of a pool kept by the process (:func:`_pool`) take blocks until none
    is left (the first call with new argument types runs its first block alone, so that numba
    compiles in one thread); an exception in any block is raised here after every thread has
    stopped.

    Parameters
    ----------
    kernel : callable
        ``kernel(lo, hi, *args)``, compiled with ``nogil=True``; returns nothing.
    n : int
        Number of jobs.
    *args
        The kernel's further arguments (its input and output arrays).
    threads : int, optional
        Number of threads; :func:`numba.get_num_threads` when None.
    """
    if n <= 0:
        return
    if threads is None:
        import numba

        threads = numba.get_num_threads()
    if threads <= 1 or n == 1:
        kernel(0, n, *args)
        return
    # dynamic schedule: CHUNKS_PER_THREAD blocks per thread, each thread taking the next block
    # when it is done (members differ in cost: a bite takes more steps than a swallow)
    blocks = iter(ranges(n, threads * CHUNKS_PER_THREAD))
    key = _types_key(kernel, args)
    if key not in _SEEN:
        # the first call with these types: its first block alone, in this thread, so that numba
        # compiles (or loads from its cache) in one thread only.  A Ctrl-C that cut a compile short
        # in one thread while another went on compiling left numba's state half-built: "No object
        # yet for Library ..." or a crash at exit instead of exit 130 (tests/test_threads.py)
        kernel(*next(blocks), *args)
        _SEEN.add(key)

    def work():
        for lo, hi in blocks:  # next() on a list iterator is atomic under the GIL
            kernel(lo, hi, *args)

    helpers = min(threads, n) - 1
    pool = _pool(helpers)
    futures = [pool.submit(work) for _ in range(helpers)]
    try:
        work()
    finally:
        for future in futures:
            future.result()


def _types_key(kernel: Callable, args: tuple) -> tuple:
    """``kernel`` and its arguments' types as numba tells them apart (an array's dtype,
    dimensions, layout and write flag; a scalar's Python type): one key per compiled version.
    Not numba's own ``typeof``: for a parameter record it takes ~0.3 ms, as long as a small batch."""
    return (id(kernel), tuple(
        (a.dtype, a.ndim, a.flags.c_contiguous, a.flags.f_contiguous, a.flags.writeable) if isinstance(a, np.ndarray) else type(a)
        for a in args))


#: Kernels and argument types :func:`run_ranges` has run in this process (:func:`_types_key`).
_SEEN: set = set()


_POOL: tuple[int, int, ThreadPoolExecutor] | None = None  # (process id, threads, pool)


def _pool(threads: int) -> ThreadPoolExecutor:
    """The process's pool of at least ``threads`` threads, kept between calls (starting threads
    for every call cost ~0.1 ms each, ~5 % of one run's Dataset); a new one after a fork (a
    sweep's workers are forked) or when more threads are asked for."""
    global _POOL
    if _POOL is None or _POOL[0] != os.getpid() or _POOL[1] < threads:
        if _POOL is not None and _POOL[0] == os.getpid():
            _POOL[2].shutdown(wait=False)  # its idle threads end; work already given to it finishes
        _POOL = (os.getpid(), threads, ThreadPoolExecutor(max_workers=threads, thread_name_prefix="buccalmass-batch"))
    return _POOL[2]
