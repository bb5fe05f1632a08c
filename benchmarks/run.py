"""Benchmarks of the compiled solver against the SciPy reference (issues 5, 9).

Run ``python benchmarks/run.py`` (``--quick`` for a smaller batch); prints one
JSON object.  Everything is measured in this run, after a warm-up, on this
machine: the reference too.  Wall times are medians of repeated runs.

Keys (the issue's list first):

* ``single_sim_ms``: one 8.5-s bite (I2 20 Hz 0-5 s, I1/I3 20 Hz 3-8.5 s) through
  ``simulate(bite, form="quasi-static", save=SaveAt(summary_only=True))``, the whole Python call;
* ``single_sim_dataset_ms``: the same bite with the full 1-ms Dataset;
* ``single_sim_core_ms``: the compiled integration alone (summary);
* ``reference_single_sim_ms``: SciPy DOP853 (quasi-static form) of the bite at the
  compiled solver's tolerance; ``reference_tight_single_sim_ms`` at 1e-10;
* ``speedup_vs_reference``: reference / single_sim_ms;
  ``speedup_vs_reference_same_output``: reference / single_sim_dataset_ms;
* ``batch_sims_per_s``: 10,000 bites with F_oI2 x U(0.5, 3), I1/I3 onset U(1, 5) s,
  hinge stiffness x U(0.8, 1.2), summary only, all threads; ``batch_sims_per_s_1_thread``;
* ``max_rel_peak_error``: largest |peak - peak_ref| / peak_ref over a sample of the
  batch, the reference at rtol 1e-10;
* ``peak_memory_mb``: the process's peak resident set size;
* ``cold_start``: a new Python process importing the engine and running one bite
  (compiled code cached), with its parts;
* ``scaling``: throughput against batch size, and cost against simulated duration;
* ``side_by_side`` (unless ``--against none``): the batch throughput, one bite
  (summary) and one bite (Dataset) measured for this tree and for another commit
  (``--against REF``, default :data:`BASE_COMMIT`, the last commit before issue 9; checked out once into
  ``~/.cache/buccalmass/bench/<sha>``, so its compiled code is cached), each in a
  fresh process, alternating twice (A B A B, the better of each), with the ratios
  ``this / other`` (> 1 is faster for sims/s, < 1 is faster for ms).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import statistics
import subprocess
import sys
import time

import numba
import numpy as np

from buccalmass import dopri
from buccalmass.params import Parameters, scale_hinge_stiffness
from buccalmass.solve import SaveAt, Tolerances, _problem, simulate
from buccalmass.solvers import DOP853, DormandPrince
from buccalmass.stimulus import square_pulses

DEFAULT_RTOL = DormandPrince.default_tolerances.rtol
SUMMARY = SaveAt(summary_only=True)


def simulate_batch(stimuli, params=None, summary_only=True):
    return simulate(stimuli, params, form="quasi-static", save=SUMMARY if summary_only else SaveAt())


def simulate_fast(stimulus):
    return simulate(stimulus, form="quasi-static")


def reference(stimulus, params=None, rtol=DEFAULT_RTOL):
    return simulate(stimulus, params, form="quasi-static", solver=DOP853(), tolerances=Tolerances(rtol))

BITE = dict(i2=[(20.0, 0.0, 5.0)], i1i3=[(20.0, 3.0, 8.5)])


def median_ms(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return 1e3 * statistics.median(times)


def batch_inputs(n: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    base = Parameters.default()
    fo = base["i2_max_force"] * rng.uniform(0.5, 3.0, n)
    hinge = rng.uniform(0.8, 1.2, n)
    onset = rng.uniform(1.0, 5.0, n)
    params = [scale_hinge_stiffness(base.replace(i2_max_force=f), h) for f, h in zip(fo, hinge)]
    stimuli = [square_pulses(i2=[(20.0, 0.0, 5.0)], i1i3=[(20.0, t, 8.5)]) for t in onset]
    return stimuli, params


COLD = r"""
import time, json
t0 = time.perf_counter()
import numpy, scipy.integrate, xarray, numba
t1 = time.perf_counter()
from buccalmass.solve import simulate
from buccalmass.stimulus import parse_pulses
t2 = time.perf_counter()
run = simulate(parse_pulses("i2=20@0-5;i1i3=20@3-8.5"), form="quasi-static")
t3 = time.perf_counter()
run = simulate(parse_pulses("i2=20@0-5;i1i3=20@3-8.5"), form="quasi-static")
t4 = time.perf_counter()
print(json.dumps(dict(import_dependencies_s=t1 - t0, import_buccalmass_s=t2 - t1, first_run_s=t3 - t2, second_run_s=t4 - t3)))
"""


def cold_start() -> dict:
    t = time.perf_counter()
    res = subprocess.run([sys.executable, "-c", COLD], capture_output=True, text=True, check=True)
    wall = time.perf_counter() - t
    parts = json.loads(res.stdout.strip().splitlines()[-1])
    return {"total_wall_s": wall, **parts}


def core_ms(bite, repeat: int) -> tuple[float, int]:
    """The compiled integration of one bite alone (summary only) [ms], and its rhs evaluations."""
    solver = DormandPrince()
    pr = _problem([bite], [Parameters.default()], "quasi-static", solver, None, SUMMARY, None, None)
    atol = np.append(pr.tolerances.atol, DEFAULT_RTOL * np.ones(dopri.N_WORK - 5))
    work, states, none = np.empty((2, dopri.N_WORK)), np.empty((1, 5)), np.array([-1.0, 0.0, 0.0])
    out = {}

    def run():
        carry = dopri.new_carry(work, pr.y0[0])
        dopri.advance(pr.P[0], work, carry, pr.edges[0], pr.f_i2[0], pr.f_i1i3[0], pr.n_seg[0], pr.time, DEFAULT_RTOL, atol,
                      100_000, True, np.inf, none, states)
        out["nfev"] = int(carry[dopri.C_NFEV])

    ms = median_ms(run, repeat)
    return ms, out["nfev"]


#: The last commit before issue 9's one solve pipeline (two drivers, positional parameters).
BASE_COMMIT = "8da24e7"

SIDE = r"""
import json, statistics, sys, time
import numpy as np
from buccalmass.params import Parameters
from buccalmass.stimulus import square_pulses
try:  # the one entry point (issue 9)
    from buccalmass.params import scale_hinge_stiffness
    from buccalmass.solve import SaveAt, simulate
    def batch(stimuli, params): return simulate(stimuli, params, form="quasi-static", save=SaveAt(summary_only=True))
    def single(stim): return simulate(stim, form="quasi-static", save=SaveAt(summary_only=True))
    def dataset(stim): return simulate(stim, form="quasi-static")
except ImportError:  # before issue 9
    from buccalmass.engine import scale_hinge_stiffness, simulate_batch, simulate_fast
    def batch(stimuli, params): return simulate_batch(stimuli, params, summary_only=True)
    def single(stim): return simulate_batch(stim, summary_only=True)
    def dataset(stim): return simulate_fast(stim)
n, repeat = int(sys.argv[1]), int(sys.argv[2])
rng = np.random.default_rng(0)
base = Parameters.default()
fo, hinge, onset = base["i2_max_force"] * rng.uniform(0.5, 3.0, n), rng.uniform(0.8, 1.2, n), rng.uniform(1.0, 5.0, n)
params = [scale_hinge_stiffness(base.replace(i2_max_force=f), h) for f, h in zip(fo, hinge)]
stimuli = [square_pulses(i2=[(20.0, 0.0, 5.0)], i1i3=[(20.0, t, 8.5)]) for t in onset]
bite = square_pulses(i2=[(20.0, 0.0, 5.0)], i1i3=[(20.0, 3.0, 8.5)])
single(bite); dataset(bite); batch(stimuli[:4], params[:4])
def med(fn, k):
    ts = []
    for _ in range(k):
        t = time.perf_counter(); fn(); ts.append(time.perf_counter() - t)
    return 1e3 * statistics.median(ts)
out = {"single_sim_ms": med(lambda: single(bite), repeat), "single_sim_dataset_ms": med(lambda: dataset(bite), max(3, repeat // 4))}
t = time.perf_counter(); batch(stimuli, params); out["batch_sims_per_s"] = n / (time.perf_counter() - t)
print(json.dumps(out))
"""


def side_by_side(ref: str, n: int, repeat: int) -> dict:
    """This tree against commit ``ref``, each in fresh processes, alternating (module docstring)."""
    from trees import checkout  # beside this script

    sha, other_tree = checkout(ref)
    other_src = str(other_tree / "src")
    this_src = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "src")
    runs: dict = {"this": [], "other": []}
    for _ in range(2):
        for name, src in (("other", other_src), ("this", this_src)):
            env = {**os.environ, "PYTHONPATH": src}
            res = subprocess.run([sys.executable, "-c", SIDE, str(n), str(repeat)], env=env, capture_output=True, text=True, check=True)
            runs[name].append(json.loads(res.stdout.strip().splitlines()[-1]))
    best = {name: {"batch_sims_per_s": max(r["batch_sims_per_s"] for r in rs),
                   "single_sim_ms": min(r["single_sim_ms"] for r in rs),
                   "single_sim_dataset_ms": min(r["single_sim_dataset_ms"] for r in rs)} for name, rs in runs.items()}
    ratios = {key: best["this"][key] / best["other"][key] for key in best["this"]}
    return {"other_commit": sha, "batch_size": n, "this": best["this"], "other": best["other"], "ratio_this_over_other": ratios}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="1,000-member batch, fewer repeats")
    ap.add_argument("--batch-size", type=int, default=None)
    ap.add_argument("--against", default=BASE_COMMIT,
                    help="commit to measure side by side (default: the last commit before issue 9; 'merge-base': with main; 'none': skip)")
    ap.add_argument("--side-by-side-only", action="store_true", help="only the side-by-side comparison")
    args = ap.parse_args()
    n_batch = args.batch_size or (1000 if args.quick else 10_000)
    repeat = 5 if args.quick else 21
    load_start = os.getloadavg()

    if args.side_by_side_only:
        print(json.dumps(side_by_side(args.against, n_batch, repeat), indent=2))
        return
    bite = square_pulses(**BITE)
    base = Parameters.default()
    # warm-up: compile or load every compiled function
    simulate_fast(bite)
    simulate_batch([bite, bite], summary_only=True)
    simulate_batch(bite, [base, base])
    reference(bite)

    out: dict = {}
    out["single_sim_ms"] = median_ms(lambda: simulate_batch(bite, summary_only=True), repeat)
    out["single_sim_dataset_ms"] = median_ms(lambda: simulate_fast(bite), repeat)
    out["single_sim_core_ms"], out["single_sim_rhs_evaluations"] = core_ms(bite, repeat)
    out["reference_single_sim_ms"] = median_ms(lambda: reference(bite), max(3, repeat // 4))
    out["reference_tight_single_sim_ms"] = median_ms(lambda: reference(bite, rtol=1e-10), max(3, repeat // 4))
    out["speedup_vs_reference"] = out["reference_single_sim_ms"] / out["single_sim_ms"]
    out["speedup_vs_reference_same_output"] = out["reference_single_sim_ms"] / out["single_sim_dataset_ms"]

    stimuli, params = batch_inputs(n_batch)
    threads = numba.get_num_threads()
    t = time.perf_counter()
    batch = simulate_batch(stimuli, params, summary_only=True)
    out["batch_size"] = n_batch
    out["batch_sims_per_s"] = n_batch / (time.perf_counter() - t)
    out["batch_threads"] = threads
    out["batch_failed"] = int((batch.status != "ok").sum())
    out["batch_mean_rhs_evaluations"] = float(batch.rhs_evaluations.mean())
    numba.set_num_threads(1)
    m = min(n_batch, 2000)
    t = time.perf_counter()
    simulate_batch(stimuli[:m], params[:m], summary_only=True)
    out["batch_sims_per_s_1_thread"] = m / (time.perf_counter() - t)
    numba.set_num_threads(threads)
    out["parallel_efficiency"] = out["batch_sims_per_s"] / (threads * out["batch_sims_per_s_1_thread"])

    sample = np.random.default_rng(1).choice(n_batch, size=10 if args.quick else 25, replace=False)
    errors = []
    for k in sample:
        ref = float(reference(stimuli[k], params[k], rtol=1e-10).peak_protraction_bml)
        errors.append(abs(float(batch.peak_protraction_bml[k]) - ref) / ref)
    out["max_rel_peak_error"] = max(errors)
    out["rel_peak_error_sample_size"] = len(errors)

    scaling_batch = {}
    for size in (1, 10, 100, 1000) + (() if args.quick else (10_000,)):
        s, q = stimuli[:size], params[:size]
        scaling_batch[str(size)] = size / (median_ms(lambda: simulate_batch(s, q, summary_only=True), max(1, min(repeat, 1000 // size))) / 1e3)
    scaling_duration = {}
    for duration in (2.0, 4.25, 8.5, 17.0):
        stim = square_pulses(i2=[(20.0, 0.0, 5.0 * duration / 8.5)], i1i3=[(20.0, 3.0 * duration / 8.5, duration)])
        res = simulate_batch(stim, summary_only=True)
        scaling_duration[str(duration)] = {
            "summary_ms": median_ms(lambda: simulate_batch(stim, summary_only=True), repeat),
            "dataset_ms": median_ms(lambda: simulate_fast(stim), max(3, repeat // 4)),
            "steps": int(np.atleast_1d(res.steps.values)[0]),
        }
    out["scaling"] = {"batch_size_sims_per_s": scaling_batch, "duration_s": scaling_duration}
    out["peak_memory_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    out["cold_start"] = cold_start()
    if args.against != "none":
        out["side_by_side"] = side_by_side(args.against, n_batch, repeat)
    out["rtol"] = DEFAULT_RTOL
    out["machine"] = {
        "cpu": _cpu_name(),
        "cpus": os.cpu_count(),
        "python": platform.python_version(),
        "numba": numba.__version__,
        "numpy": np.__version__,
        "threading_layer": numba.threading_layer(),
        "loadavg_start": load_start,
        "loadavg_end": os.getloadavg(),
    }
    print(json.dumps(out, indent=2))


def _cpu_name() -> str:
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor()


if __name__ == "__main__":
    main()
