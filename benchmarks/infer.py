"""Benchmark of ``buccalmass.inference.infer``: two muscles, one burst each, one 8.5-s trace.

Run ``python benchmarks/infer.py`` (from the repository, ``PYTHONPATH=src``); prints one JSON
object.  Measured in this run, after a warm-up (compiled engine), on this machine:

* ``infer_wall_s``, ``infer_cpu_s``: the whole inference (32 Sobol starts, 3 refined, polish,
  Jacobian, numerical floor, six profiles with verdicts) of I2 20 Hz 0.5-4 s and I1/I3 12 Hz
  3-6.5 s from an 8.5-s trace at 10-ms samples with 0.1 mm of noise; the issue's target is
  10 s on 2 cores;
* ``search_wall_s``: the same without profiles (``profiles=False``: linearised intervals);
* ``engine_wall_s``: wall time spent inside the engine calls of the inference
  (``fitting.problem._engine_positions``, the one call to the solver, timed around every call in this
  run), and ``engine_share``: engine_wall_s / infer_wall_s, the share of the inference that is
  the engine (at most 1 by construction);
* ``evaluations``: model runs the inference made (parameter sets; ``engine_calls``: batches);
  ``engine_ms_per_evaluation``: engine_wall_s over them, the cost of a run as the inference
  makes them (batches of its own sizes, the patterns its search visits, and the floor's
  reference runs at rtol 1e-10 on a 1-ms grid among them);
* ``reference_batch_ms_per_member``: one run of the trace's true pattern through the same
  path (``fitting.model_positions``: quasi-static, rtol 1e-8, 5-ms grid, x only, arrays out) in a
  batch of 64, per member: the cost of a typical member for comparison;
* ``load_average``: the machine's 1-minute load when it ran (other work on the 2 cores inflates
  the wall times).
"""

from __future__ import annotations

import json
import os
import time

import numpy as np

from buccalmass import fitting as F
from buccalmass.fitting import problem as problem_module
from buccalmass import inference as I
from buccalmass.solve import SaveAt, Tolerances, simulate
from buccalmass.stimulus import square_pulses

BURSTS = {"i2": [(20.0, 0.5, 4.0)], "i1i3": [(12.0, 3.0, 6.5)]}


def main() -> dict:
    stim = square_pulses(**BURSTS)
    ds = simulate(stim, form="quasi-static", tolerances=Tolerances(rtol=1e-10), save=SaveAt(dt=1e-2), duration=8.5)
    x = ds["x_m"].values + np.random.default_rng(0).normal(0.0, 1e-4, ds.sizes["time"])
    problem = I.InferProblem([F.make_trace(ds["time"].values, x, "bench")], I.BurstPattern())
    theta = np.array([{"i2_onset_s": 0.5, "i2_duration_s": 3.5, "i2_frequency_hz": 20.0, "i1i3_lag_s": 2.5,
                        "i1i3_duration_s": 3.5, "i1i3_frequency_hz": 12.0}[n] for n in problem.names])
    F.model_positions(problem, np.repeat(theta[None, :], 64, axis=0))  # warm-up: the engine compiled for batches
    t0 = time.perf_counter()
    F.model_positions(problem, np.repeat(theta[None, :], 64, axis=0))
    per_member_ms = 1e3 * (time.perf_counter() - t0) / 64
    engine = {"s": 0.0, "calls": 0}
    untimed = problem_module._engine_positions

    def timed(*args, **kwargs):
        t = time.perf_counter()
        try:
            return untimed(*args, **kwargs)
        finally:
            engine["s"] += time.perf_counter() - t
            engine["calls"] += 1

    t0 = time.perf_counter()
    quick = I.infer(problem, profiles=False)
    search_s = time.perf_counter() - t0
    problem_module._engine_positions = timed  # every model run of the inference passes through this one call
    try:
        t0, c0 = time.perf_counter(), time.process_time()
        result = I.infer(problem)
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    finally:
        problem_module._engine_positions = untimed
    return {
        "infer_wall_s": round(wall, 2),
        "infer_cpu_s": round(cpu, 2),
        "search_wall_s": round(search_s, 2),
        "search_evaluations": quick.n_evaluations,
        "evaluations": result.n_evaluations,
        "engine_calls": engine["calls"],
        "engine_wall_s": round(engine["s"], 2),
        "engine_share": round(engine["s"] / wall, 3),
        "engine_ms_per_evaluation": round(1e3 * engine["s"] / result.n_evaluations, 3),
        "reference_batch_ms_per_member": round(per_member_ms, 3),
        "target_s": 10.0,
        "status": result.status,
        "load_average": os.getloadavg()[0],
        "cores": os.cpu_count(),
        "features": {k: {"estimate": round(v["estimate"], 4), "ci95": [round(c, 4) for c in v["ci95"]], "identified": v["identified"]}
                     for k, v in result.features.items()},
    }


if __name__ == "__main__":
    print(json.dumps(main(), indent=1))
