"""Benchmark of ``buccalmass.fitting.fit``: three free parameters, one 8.5-s trace.

Run ``python benchmarks/fit.py`` (from the repository, ``PYTHONPATH=src``); prints one JSON
object.  Measured in this run, after a warm-up, on this machine:

* ``fit_wall_s``, ``fit_cpu_s``: the whole fit (16 Sobol starts, 3 refined, polish, Jacobian,
  three profiles with verdicts) of i2_max_force, i1i3_max_force, hinge_e1 to the paper's bite
  (I2 20 Hz 0-5 s, I1/I3 20 Hz 3-8.5 s) at 1-ms samples with 0.1 mm of noise; the issue's
  target is under 60 s on 2 cores;
* ``reference_single_sim_ms``: one simulation of the same bite at the fit's settings (the
  engine, rtol 1e-8, 5-ms output grid), and ``reference_batch_ms_per_member`` in a batch of 16;
* ``fit_in_single_sims``: fit_wall_s / reference_single_sim_ms (the fit's cost in simulations),
  and ``evaluations`` (model runs the fit made);
* ``load_average``: the machine's 1-minute load when the fit ran (other work on the 2 cores
  inflates the wall times; ``fit_cpu_s`` is less sensitive).

``--check-interpolation`` adds the two numbers the method rests on (docs/fitting.md): the
largest error of x interpolated linearly from the 5-ms grid against the 1-ms grid [m], and the
relative difference of central-difference derivatives dx/dF_o,I2 with steps 0.17 % and 0.33 %
at engine tolerances 1e-6 and 1e-8 (the finite-difference noise).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time

import numpy as np

from buccalmass import fitting as F
from buccalmass.solve import SaveAt, Tolerances, simulate
from buccalmass.params import Parameters
from buccalmass.stimulus import parse_pulses

BITE = "i2=20@0-5;i1i3=20@3-8.5"


def _median_ms(fn, repeat=7):
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return 1e3 * statistics.median(times)


def check_interpolation() -> dict:
    stim = parse_pulses(BITE)
    p = Parameters.default()
    qs = dict(form="quasi-static", tolerances=Tolerances(rtol=F.FIT_RTOL), duration=8.5)
    fine = simulate(stim, p, save=SaveAt(dt=1e-3), **qs)
    coarse = simulate(stim, p, save=SaveAt(dt=F.MODEL_DT), **qs)
    err = np.abs(np.interp(fine.time.values, coarse.time.values, coarse.x_m.values) - fine.x_m.values).max()
    out = {"interpolation_error_m": float(err), "model_dt_s": F.MODEL_DT}
    d = 0.4e-3  # 0.17 % of F_o,I2 = 0.24 N
    sets = [p.replace(i2_max_force=0.24 + k * d) for k in range(-2, 3)]
    for rtol in (1e-6, F.FIT_RTOL):
        x = simulate(stim, sets, form="quasi-static", tolerances=Tolerances(rtol=rtol), save=SaveAt(dt=F.MODEL_DT), duration=8.5).x_m.values
        h, h2 = (x[3] - x[1]) / (2 * d), (x[4] - x[0]) / (4 * d)
        out[f"fd_relative_difference_rtol_{rtol:g}"] = float(np.abs(h - h2).max() / np.abs(h).max())
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check-interpolation", action="store_true")
    args = parser.parse_args()

    stim = parse_pulses(BITE)
    truth = Parameters.default()
    data = simulate(stim, truth, form="quasi-static", tolerances=Tolerances(rtol=1e-10), save=SaveAt(dt=1e-3), duration=8.5)
    rng = np.random.default_rng(0)
    x = data.x_m.values + rng.normal(0.0, 1e-4, data.sizes["time"])
    trace = F.make_trace(data.time.values, x, "bite")
    free = [F.free_parameter("i2_max_force", 0.1, 0.5), F.free_parameter("i1i3_max_force", 0.3, 1.2), F.free_parameter("hinge_e1", 1.0, 10.0)]
    problem = F.FitProblem([trace], [stim], free)

    # reference, same run: the engine at the fit's settings (warm-up first: compiled-code cache)
    one = lambda: F.model_positions(problem, [[0.24, 0.72, 4.0]])  # noqa: E731
    one()
    single_ms = _median_ms(one)
    batch_ms = _median_ms(lambda: F.model_positions(problem, np.tile([0.24, 0.72, 4.0], (16, 1))), repeat=3) / 16

    load = os.getloadavg()[0]
    t0, c0 = time.perf_counter(), time.process_time()
    result = F.fit(problem)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    report = {
        "fit_wall_s": round(wall, 2),
        "fit_cpu_s": round(cpu, 2),
        "under_a_minute": wall < 60.0,
        "status": result.status,
        "evaluations": result.n_evaluations,
        "reference_single_sim_ms": round(single_ms, 2),
        "reference_batch_ms_per_member": round(batch_ms, 2),
        "fit_in_single_sims": round(1e3 * wall / single_ms, 1),
        "estimates": {e.name: [e.estimate, e.stderr, e.identified] for e in result.parameters},
        "truth": {f.name: truth[f.name] for f in free},
        "load_average": round(load, 2),
        "cpu_count": os.cpu_count(),
    }
    if args.check_interpolation:
        report.update(check_interpolation())
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
