"""buccalmass.threads: a batch's jobs split over threads, each job run exactly once, errors
and thread counts as documented (the batch kernels' own results: tests/test_solve.py, batch
member = single run bitwise; tests/test_sweep_closed_loop.py, closed-loop members)."""

import multiprocessing
import threading

import numba
import numpy as np
import pytest
from numba import njit

from buccalmass.threads import CHUNKS_PER_THREAD, ranges, run_ranges


@njit(nogil=True)
def _count(lo, hi, hits):
    for j in range(lo, hi):
        hits[j] += 1


@njit(nogil=True)
def _fail_past(lo, hi, first_bad):
    if hi > first_bad:
        raise ValueError("job past the limit")


@pytest.mark.parametrize("n", [1, 2, 3, 7, 64, 1001])
@pytest.mark.parametrize("k", [1, 2, 3, 8])
def test_ranges_tile_the_jobs_in_balanced_contiguous_blocks(n, k):
    parts = ranges(n, k)
    assert len(parts) == min(n, k)
    assert parts[0][0] == 0 and parts[-1][1] == n
    assert all(a[1] == b[0] for a, b in zip(parts, parts[1:]))  # contiguous, no gap, no overlap
    sizes = [hi - lo for lo, hi in parts]
    assert min(sizes) >= 1 and max(sizes) - min(sizes) <= 1  # prange's static split: equal blocks


@pytest.mark.parametrize("threads", [1, 2, 3])
@pytest.mark.parametrize("n", [0, 1, 5, 1000])
def test_every_job_runs_exactly_once(threads, n):
    hits = np.zeros(n, dtype=np.int64)
    run_ranges(_count, n, hits, threads=threads)
    assert np.array_equal(hits, np.ones(n, dtype=np.int64))


def test_an_error_in_another_thread_reaches_the_caller():
    with pytest.raises(ValueError, match="job past the limit"):
        run_ranges(_fail_past, 10, 8, threads=2)


def test_the_thread_count_is_numbas():
    calls = []

    def kernel(lo, hi):
        calls.append((lo, hi, threading.current_thread() is threading.main_thread()))

    before = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        run_ranges(kernel, 6)
        assert calls == [(0, 6, True)]  # one thread: one call, in the caller's thread
    finally:
        numba.set_num_threads(before)
    calls.clear()
    run_ranges(kernel, 6, threads=2)
    # two threads: CHUNKS_PER_THREAD blocks each, at most one block per job, taken in order
    assert sorted((lo, hi) for lo, hi, _ in calls) == ranges(6, 2 * CHUNKS_PER_THREAD)


def _in_forked_child(queue):
    hits = np.zeros(100, dtype=np.int64)
    run_ranges(_count, 100, hits, threads=2)
    queue.put(int(hits.sum()))


def test_a_forked_process_gets_its_own_pool():
    # the parent's pool threads do not exist in a forked child (a sweep's workers are forked):
    # the child must start its own instead of waiting on the parent's forever
    run_ranges(_count, 10, np.zeros(10, dtype=np.int64), threads=2)  # the parent's pool exists
    ctx = multiprocessing.get_context("fork")
    queue = ctx.Queue()
    child = ctx.Process(target=_in_forked_child, args=(queue,))
    child.start()
    child.join(60)
    alive = child.is_alive()
    if alive:
        child.kill()
    assert not alive and child.exitcode == 0
    assert queue.get(timeout=5) == 100


def test_the_first_call_with_new_types_runs_its_first_block_alone_in_the_calling_thread():
    # numba compiles (or loads its cache) in that call: in one thread, never two at once
    import time

    calls = []

    def kernel(lo, hi, a):
        start = time.monotonic()
        time.sleep(0.01)
        calls.append((lo, threading.current_thread() is threading.main_thread(), start, time.monotonic()))

    for dtype in (np.float64, np.float32):  # new types each time (a new compiled version for numba)
        calls.clear()
        run_ranges(kernel, 8, np.zeros(3, dtype=dtype), threads=2)
        first = min(calls, key=lambda c: c[2])
        assert first[0] == 0 and first[1]  # block 0, in the caller's thread ...
        assert all(c[2] >= first[3] for c in calls if c is not first)  # ... before any other block started
