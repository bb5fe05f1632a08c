"""Throughput of ``buccalmass sweep`` (LocalCluster -> Zarr) against the in-process solver.

Run ``python benchmarks/sweep.py`` (100,000 members by default, ``--members 20000`` for a quicker look,
``--chunk-sizes 256,1024,4096`` to compare task sizes); prints one JSON object.  Both
sides are measured in this run, on this machine, on the same members: a Latin hypercube of
I2's strength F_oI2 in [0.18, 0.30] N, the hinge's A_2 in [19.2, 28.8] N/m and I1/I3's onset
in [1, 5] s, 8.5-s bites (I2 20 Hz 0-5 s, I1/I3 20 Hz from the onset to 8.5 s), summary only.

* ``inprocess_members_per_s``: ``solve_members`` (``buccalmass.solve.simulate``, quasi-static, all cores' numba threads,
  and the end-equilibrium classification every sweep member gets) on the prebuilt members, in this
  process, after a warm-up; the reference: the same work the sweep does;
* ``inprocess_engine_only_members_per_s``: ``simulate`` alone on the same members (no
  end-equilibrium classification), and ``ratio_vs_engine_only`` the sweep against it;
* ``sweep_members_per_s``: members / wall time of the whole command
  (``python -m buccalmass sweep SPEC --out STORE.zarr``) as a user runs it: interpreter start,
  imports, design, store skeleton, LocalCluster start (one single-threaded worker process
  per core), workers loading the compiled engine, all tasks, writes, shutdown;
* ``sweep_run_members_per_s``: the same members over the time the command itself reports
  (``run_sweep``: skeleton, cluster start, tasks; without interpreter start and imports);
* ``cluster_ready_s``, ``tasks_s``, ``shutdown_s``: the command's own phases (start to workers
  ready with the engine loaded, the tasks, closing the cluster); ``tasks_members_per_s``: members
  over ``tasks_s`` (the steady state);
* ``ratio`` = sweep / in-process (what counts: >= 0.9 at 100,000 members, and ``cluster_ready_s``
  <= 3 s, on 2 idle cores), ``ratio_run`` and
  ``ratio_tasks`` likewise.  The load of a shared machine changes during a run, so the sweep
  is run ``--repeat`` times (default 3), each between two in-process references
  (``inprocess_members_per_s_each``), and compared with the mean of its two neighbours;
  ``ratios`` lists every sweep's ratio, ``ratio_median`` is their median, and the other fields
  are those of the median run.

The CPU may be shared with other work: every number is one measurement, noisy in that case
(the median over ``--repeat`` sweeps is the figure to quote).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

SRC = Path(__file__).resolve().parents[1] / "src"
sys.path.insert(0, str(SRC))

SPEC = """
stimulus = "i2=20@0-5;i1i3=20@{{onset_s}}-8.5"
duration_s = 8.5
[design]
kind = "lhs"
n = {n}
seed = 1
[factors]
i2_max_force = [0.18, 0.30]
hinge_a2 = [19.2, 28.8]
onset_s = [1.0, 5.0]
"""


def in_process(spec_path: Path, members: int) -> dict:
    from buccalmass.sweeps.run import build_members, plan_sweep, solve_members
    from buccalmass.sweeps.spec import load_spec

    plan = plan_sweep(load_spec(spec_path), spec_path.parent / "unused.zarr")
    job = plan.job
    t = time.perf_counter()
    stimuli, params = build_members(job, plan.table)
    build_s = time.perf_counter() - t
    solve_members(stimuli[:64], params[:64], job.duration, job.dt, job.form, False)  # warm-up (compiled code loaded)
    t = time.perf_counter()
    out = solve_members(stimuli, params, job.duration, job.dt, job.form, False)
    solve_s = time.perf_counter() - t
    assert (out["status"] == "ok").all()
    # the engine alone, without the end-equilibrium classification the sweep also does
    from buccalmass.solve import SaveAt, simulate

    t = time.perf_counter()
    simulate(stimuli, params, form=job.form, save=SaveAt(dt=job.dt, summary_only=True), duration=job.duration, on_failure="status")
    engine_s = time.perf_counter() - t
    return {"inprocess_members_per_s": members / solve_s, "inprocess_solve_s": solve_s, "build_members_s": build_s,
            "inprocess_with_build_members_per_s": members / (solve_s + build_s),
            "inprocess_engine_only_members_per_s": members / engine_s, "inprocess_engine_only_s": engine_s}


def task_cost(spec_path: Path, sizes: list[int]) -> list[dict]:
    """Per-task cost in this process on one numba thread, as a worker runs it: a whole task
    (read factors, build members, engine, write the chunk, mark it done) against the engine
    alone on the same members.  The difference is the fixed cost a task size must amortise."""
    import numba

    from buccalmass.sweeps import store as st
    from buccalmass.sweeps.run import _factor_attrs, build_members, compute_chunk, plan_sweep, solve_members
    from buccalmass.sweeps.spec import load_spec

    numba.set_num_threads(1)
    spec = load_spec(spec_path)
    out = []
    for size in sizes:
        store = spec_path.parent / f"task-{size}.zarr"
        plan = plan_sweep(spec, store, chunk_size=size)
        st.create_store(store, plan.table, _factor_attrs(spec), plan.attrs, size, None)
        compute_chunk(plan.job, 0)  # warm-up: compiled code, store opened
        t = time.perf_counter()
        compute_chunk(plan.job, 1)
        whole = time.perf_counter() - t
        lo, hi = size, 2 * size
        factors = {k: v[lo:hi] for k, v in plan.table.items()}
        stimuli, params = build_members(plan.job, factors)
        t = time.perf_counter()
        solve_members(stimuli, params, plan.job.duration, plan.job.dt, plan.job.form, False)
        engine = time.perf_counter() - t
        shutil.rmtree(store, ignore_errors=True)
        out.append({"chunk_size": size, "task_s": whole, "engine_s": engine, "fixed_s": whole - engine,
                    "overhead_fraction": (whole - engine) / whole})
    return out


def sweep(spec_path: Path, store: Path, members: int, chunk_size: int | None) -> dict:
    cmd = [sys.executable, "-m", "buccalmass", "sweep", str(spec_path), "--out", str(store)]
    if chunk_size:
        cmd += ["--chunk-size", str(chunk_size)]
    env = dict(os.environ, PYTHONPATH=str(SRC) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    t = time.perf_counter()
    r = subprocess.run(cmd, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - t
    if r.returncode:
        raise SystemExit(f"sweep failed: {r.stderr.strip()}")
    m = re.search(r"computed ([\d,]+) in ([\d.]+) s", r.stdout)
    run_s = float(m[2])
    chunks = re.search(r"tasks of up to (\d+) members", r.stdout)
    ready = float(re.search(r"ready after ([\d.]+) s", r.stdout)[1])
    before_shutdown = float(re.search(r"([\d.]+) s before the cluster's shutdown", r.stdout)[1])
    return {"sweep_wall_s": wall, "sweep_run_s": run_s, "sweep_members_per_s": members / wall,
            "sweep_run_members_per_s": members / run_s, "chunk_size": int(chunks[1]),
            "cluster_ready_s": ready, "tasks_s": before_shutdown - ready, "shutdown_s": run_s - before_shutdown,
            "tasks_members_per_s": members / (before_shutdown - ready)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--members", type=int, default=100_000)
    ap.add_argument("--chunk-sizes", default="", help="comma-separated task sizes to compare (default: the command's choice)")
    ap.add_argument("--repeat", type=int, default=3, help="sweeps to run, each between two in-process references (default 3; the median ratio is reported)")
    ap.add_argument("--task-cost", default="", help="comma-separated task sizes whose fixed cost to measure in-process (e.g. 64,256,1024,4096), then stop")
    args = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="bench-sweep-"))
    try:
        spec = tmp / "bench.toml"
        spec.write_text(SPEC.format(n=args.members))
        if args.task_cost:
            print(json.dumps(task_cost(spec, [int(x) for x in args.task_cost.split(",")]), indent=2))
            return
        result = {"members": args.members, "cores": len(os.sched_getaffinity(0)), "load_average_1min_before": os.getloadavg()[0]}
        sizes = [int(s) for s in args.chunk_sizes.split(",") if s] or [None]
        # in-process, sweep, in-process, sweep, ...: on a shared machine the load changes during a
        # run, so each sweep is compared with the mean of the in-process rates just before and
        # just after it, and with --repeat the median of the ratios is reported
        refs = [in_process(spec, args.members)]
        runs = []
        for _ in range(args.repeat):
            for size in sizes:
                store = tmp / f"bench-{size}.zarr"
                run = sweep(spec, store, args.members, size)
                shutil.rmtree(store, ignore_errors=True)
                runs.append(run)
            refs.append(in_process(spec, args.members))
        per_round = len(sizes)
        for i, run in enumerate(runs):
            before, after = refs[i // per_round], refs[i // per_round + 1]
            ref = 0.5 * (before["inprocess_members_per_s"] + after["inprocess_members_per_s"])
            ref_engine = 0.5 * (before["inprocess_engine_only_members_per_s"] + after["inprocess_engine_only_members_per_s"])
            run["inprocess_members_per_s"] = ref
            run["ratio"] = run["sweep_members_per_s"] / ref
            run["ratio_run"] = run["sweep_run_members_per_s"] / ref
            run["ratio_tasks"] = run["tasks_members_per_s"] / ref
            run["ratio_vs_engine_only"] = run["sweep_members_per_s"] / ref_engine
        result.update({k: v for k, v in refs[0].items() if k != "inprocess_members_per_s"})
        result["inprocess_members_per_s_each"] = [r["inprocess_members_per_s"] for r in refs]
        if per_round == 1:
            ratios = [r["ratio"] for r in runs]
            result["ratios"] = ratios
            result.update(sorted(runs, key=lambda r: r["ratio"])[len(runs) // 2])  # the median run
            result["ratio_median"] = float(np.median(ratios))
        else:
            result["by_chunk_size"] = runs
        result["load_average_1min_after"] = os.getloadavg()[0]
        print(json.dumps({k: (round(v, 3) if isinstance(v, float) else v) for k, v in result.items()}, indent=2))
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
