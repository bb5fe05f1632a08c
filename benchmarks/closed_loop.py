"""Benchmark: the price of closing the loop (issue 14).

Run ``python benchmarks/closed_loop.py`` (``--quick`` for a smaller batch); prints one JSON
object.  Both sides are measured in this run, on this machine, after a warm-up, as medians of
repeated runs:

* ``closed_loop_s``: a batch of closed-loop runs (reduced-swallow with x_on spread over
  0.10-0.32 BML, half of them bites, and boolean-swallow/boolean-bite members), summary only,
  through :func:`buccalmass.control.simulate_closed_loop` (compiled, events located on the
  dense output, members in parallel threads, :mod:`buccalmass.threads`);
* ``replay_s``: the same batch replaying each run's own event times as a prescribed stimulus
  (its I2 and I1/I3 frequencies between events) through the one open-loop entry point
  (:func:`buccalmass.solve.simulate`, quasi-static form, its compiled Dormand-Prince solver,
  summary only), same tolerance;
* ``ratio``: closed_loop_s / replay_s (issue 14: at most 1.5);
* ``max_peak_difference_bml``: closed-loop vs replayed peak (the replay is the same run);
* ``closed_loop_sims_per_s`` with all threads and with one (``..._1_thread``), ``threads``.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import numba
import numpy as np

from buccalmass.control import replay_stimulus, simulate_closed_loop
from buccalmass.control.spec import load_controller
from buccalmass.solve import SaveAt, Tolerances, simulate
from buccalmass.stimulus import Stimulus


def _median_time(fn, repeats):
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def replay_stimuli(ds, controller) -> list[Stimulus]:
    """Each member's controller output as a prescribed stimulus (breakpoints at its events)."""
    return replay_stimulus(ds, controller)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="a smaller batch")
    args = ap.parse_args()
    n = 64 if args.quick else 512
    duration = 30.0
    rtol = 1e-6
    repeats = 3 if args.quick else 5
    groups = {
        "reduced-swallow": ("x_on", np.linspace(0.10, 0.32, n // 2)),
        "boolean-swallow": ("x_stop_swallow", np.linspace(0.10, 0.16, n // 4)),
        "boolean-bite": ("x_stop_bite", np.linspace(0.27, 0.34, n // 4)),
    }
    result = {"members": n, "duration_s": duration, "rtol": rtol, "threads": numba.get_num_threads()}
    closed, replays, stimuli = {}, {}, {}
    for name, (comp, values) in groups.items():
        ctl = load_controller(name)
        run = lambda ctl=ctl, comp=comp, values=values: simulate_closed_loop(ctl, duration=duration, thresholds={comp: values}, rtol=rtol, summary_only=True)  # noqa: E731
        ds = run()  # warm-up (compilation) and the event logs
        closed[name] = (run, ds)
        stimuli[name] = replay_stimuli(ds, ctl)
        replays[name] = lambda s=stimuli[name]: simulate(s, form="quasi-static", tolerances=Tolerances(rtol), save=SaveAt(summary_only=True), duration=duration, on_failure="status")
        replays[name]()  # warm-up
    t_closed = sum(_median_time(closed[k][0], repeats) for k in groups)
    t_replay = sum(_median_time(replays[k], repeats) for k in groups)
    diffs = []
    for name in groups:
        rep = replays[name]()
        diffs.append(float(np.nanmax(np.abs(rep.peak_protraction_bml.values - closed[name][1].peak_protraction_bml.values))))
    result.update(
        closed_loop_s=t_closed,
        replay_s=t_replay,
        ratio=t_closed / t_replay,
        max_peak_difference_bml=max(diffs),
        closed_loop_sims_per_s=n / t_closed,
        replay_sims_per_s=n / t_replay,
        located_events_per_run=float(np.mean([closed[k][1].located_events.values.mean() for k in groups])),
        statuses={k: sorted(set(closed[k][1].status.values.tolist())) for k in groups},
    )
    threads = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        t1 = sum(_median_time(closed[k][0], max(1, repeats // 2)) for k in groups)
    finally:
        numba.set_num_threads(threads)
    result.update(closed_loop_sims_per_s_1_thread=n / t1, parallel_speedup=t1 / t_closed)
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
