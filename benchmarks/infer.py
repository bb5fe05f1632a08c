"""Benchmark of ``buccalmass.inference.infer``: two muscles, one burst each, one 8.5-s trace.

Run ``python benchmarks/infer.py`` (from the repository, ``PYTHONPATH=src``); prints one JSON
object.  Measured in this run, after a warm-up (compiled engine), on this machine:

* ``infer_wall_s``, ``infer_cpu_s``: the whole inference (32 Sobol starts, 3 refined, polish,
  Jacobian, numerical floor, six profiles with verdicts) of I2 20 Hz 0.5-4 s and I1/I3 12 Hz
  3-6.5 s from an 8.5-s trace at 10-ms samples with 0.1 mm of noise; the issue's target is
  10 s on 2 cores;
* ``search_wall_s``: the same without profiles (``profiles=False``: linearised intervals);
* ``reference_batch_ms_per_member``: one simulation of the trace's pattern at the inference's
  settings (rtol 1e-8, 5-ms grid) in a batch of 64, per member, and ``infer_in_batch_members``:
  infer_wall_s over it (the inference's cost in batched simulations), ``evaluations``: model runs
  it made (so ``evaluations x reference`` / ``infer_wall_s`` is the share of the engine);
* ``load_average``: the machine's 1-minute load when it ran (other work on the 2 cores inflates
  the wall times).
"""

from __future__ import annotations

import json
import os
import time

import numpy as np

from buccalmass import fitting as F
from buccalmass import inference as I
from buccalmass.solve import SaveAt, Tolerances, simulate
from buccalmass.stimulus import square_pulses

BURSTS = {"i2": [(20.0, 0.5, 4.0)], "i1i3": [(12.0, 3.0, 6.5)]}


def main() -> dict:
    stim = square_pulses(**BURSTS)
    ds = simulate(stim, form="quasi-static", tolerances=Tolerances(rtol=1e-10), save=SaveAt(dt=1e-2), duration=8.5)
    x = ds["x_m"].values + np.random.default_rng(0).normal(0.0, 1e-4, ds.sizes["time"])
    problem = I.InferProblem([F.make_trace(ds["time"].values, x, "bench")], I.BurstPattern())
    qs = dict(form="quasi-static", tolerances=Tolerances(rtol=F.FIT_RTOL), save=SaveAt(dt=F.MODEL_DT), duration=8.5)
    simulate([stim] * 64, **qs)  # warm-up: the engine compiled for batches
    t0 = time.perf_counter()
    simulate([stim] * 64, **qs)
    per_member_ms = 1e3 * (time.perf_counter() - t0) / 64
    t0, c0 = time.perf_counter(), time.process_time()
    quick = I.infer(problem, profiles=False)
    search_s = time.perf_counter() - t0
    t0, c0 = time.perf_counter(), time.process_time()
    result = I.infer(problem)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    return {
        "infer_wall_s": round(wall, 2),
        "infer_cpu_s": round(cpu, 2),
        "search_wall_s": round(search_s, 2),
        "search_evaluations": quick.n_evaluations,
        "evaluations": result.n_evaluations,
        "reference_batch_ms_per_member": round(per_member_ms, 3),
        "infer_in_batch_members": round(1e3 * wall / per_member_ms),
        "engine_share_estimate": round(result.n_evaluations * per_member_ms / 1e3 / wall, 2),
        "target_s": 10.0,
        "status": result.status,
        "load_average": os.getloadavg()[0],
        "cores": os.cpu_count(),
        "features": {k: {"estimate": round(v["estimate"], 4), "ci95": [round(c, 4) for c in v["ci95"]], "identified": v["identified"]}
                     for k, v in result.features.items()},
    }


if __name__ == "__main__":
    print(json.dumps(main(), indent=1))
