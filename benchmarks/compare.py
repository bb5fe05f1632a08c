"""Side by side: this tree against another commit (default be0823f), measured in the same run.

Run ``python benchmarks/compare.py`` (``--quick`` for smaller batches, ``--tasks a,b`` for some
of them, ``--against REF``).  The other commit is checked out once (``trees.checkout``: a
``git worktree`` kept under ``~/.cache/buccalmass/bench``); every measurement runs in a fresh
process per tree (``PYTHONPATH`` the tree's ``src``, its own ``NUMBA_CACHE_DIR`` under ``~/.cache/buccalmass/compare/<sha>``, so the
trees never share compiled code), the trees alternating task by task.  A task whose tree's
cache is new runs once untimed first (it compiles).  Prints one JSON object: per task, both
trees' numbers and the ratios ``this / other`` (> 1 faster for rates, < 1 faster for times).

Tasks (the public API both trees have):

* ``batch``: quasi-static bites (I2 20 Hz 0-5 s, I1/I3 20 Hz from an onset in 1-5 s to 8.5 s,
  F_oI2 x 0.5-3), summary only, all threads: ``sims_per_s``; and, this tree only, the largest
  relative peak error of 16 of them against SciPy's DOP853 at rtol 1e-10 (the reference);
* ``closed_loop``: reduced-swallow, 30 s, x_on spread over 0.10-0.32 BML (1,000 members),
  summary only: ``sims_per_s``;
* ``one_bite``: one 8.5-s bite through ``simulate(..., save=SaveAt(summary_only=True))``
  against its compiled core (``dopri.run_members`` on the same arrays): ``simulate_ms``,
  ``core_ms``, ``ratio``; and the same call returning the summary as arrays
  (``output="arrays"``, no xarray Dataset), where the tree has it: ``arrays_ms``,
  ``arrays_core_ms``, ``arrays_ratio``; each call alternates with the core (medians);
* ``commands``: ``timing-map --grid 40``, the README's ``fit`` example, ``sensitivity
  sensitivity-hinge --n 256`` and ``reproduce``, each as one CLI call in the worker process:
  ``wall_s``, the members its solvers integrated and the time spent inside them (counted by
  wrapping the solver classes' ``solve``; a sweep's Dask workers are counted from its store),
  ``ideal_s`` = members / the ``batch`` throughput of the same tree in this run, and
  ``wall_over_ideal``.  Not default tasks: ``command:infer`` (the README's ``infer`` example) and
  ``command:continue`` (a two-parameter continuation of the equilibria, ``continue --parameter
  act_i1i3 --second act_i2``: no simulations, so ``wall_s`` only).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
TREE = HERE.parent
DEFAULT_AGAINST = "be0823f"
BITE = "i2=20@0-5;i1i3=20@3-8.5"


# --------------------------------------------------------------------------- the worker (runs inside one tree)


def _medians(fns, repeats: int) -> list[float]:
    """Median wall time [s] of each of ``fns``, called in turn ``repeats`` times (alternating)."""
    times = [[] for _ in fns]
    for _ in range(repeats):
        for fn, ts in zip(fns, times):
            t0 = time.perf_counter()
            fn()
            ts.append(time.perf_counter() - t0)
    return [sorted(ts)[len(ts) // 2] for ts in times]


def _bite_batch(n: int):
    import numpy as np

    from buccalmass.params import Parameters
    from buccalmass.stimulus import square_pulses

    rng = np.random.default_rng(1)
    base = Parameters.default()
    params = [base.replace(i2_max_force=base["i2_max_force"] * f) for f in rng.uniform(0.5, 3.0, n)]
    stimuli = [square_pulses(i2=[(20.0, 0.0, 5.0)], i1i3=[(20.0, float(t), 8.5)]) for t in rng.uniform(1.0, 5.0, n)]
    return stimuli, params


def task_batch(quick: bool) -> dict:
    import numpy as np

    from buccalmass.solve import SaveAt, Tolerances, simulate
    from buccalmass.solvers import DOP853

    n = 400 if quick else 4000
    stimuli, params = _bite_batch(n)
    run = lambda: simulate(stimuli, params, form="quasi-static", save=SaveAt(summary_only=True), duration=8.5)  # noqa: E731
    simulate(stimuli[:8], params[:8], form="quasi-static", save=SaveAt(summary_only=True), duration=8.5)  # warm
    wall = _medians([run], 3 if quick else 2)[0]
    out = {"members": n, "wall_s": wall, "sims_per_s": n / wall}
    if os.environ.get("COMPARE_ACCURACY") == "1":
        peaks = run()["peak_protraction_bml"].values[:16]
        ref = simulate(stimuli[:16], params[:16], form="quasi-static", solver=DOP853(), tolerances=Tolerances(1e-10, 1e-10),
                       save=SaveAt(dt=1e-3), duration=8.5)["peak_protraction_bml"].values
        out["max_rel_peak_error_vs_dop853_1e-10"] = float(np.max(np.abs(peaks - ref) / np.abs(ref)))
    return out


def task_closed_loop(quick: bool) -> dict:
    import numpy as np

    from buccalmass.control import simulate_closed_loop

    n = 100 if quick else 1000
    x_on = np.linspace(0.10, 0.32, n)
    simulate_closed_loop("reduced-swallow", duration=30.0, thresholds={"x_on": x_on[:4]}, summary_only=True)  # warm
    wall = _medians([lambda: simulate_closed_loop("reduced-swallow", duration=30.0, thresholds={"x_on": x_on}, summary_only=True)],
                    3 if quick else 2)[0]
    return {"members": n, "wall_s": wall, "sims_per_s": n / wall}


def one_bite_core():
    """(the bite's stimulus, its ``SaveAt(summary_only=True)``, the compiled core of its
    ``simulate`` call: ``dopri.run_members`` on the solver's own arrays, so it does the same work;
    the core returns its ``works`` and ``carries``).  Shared with ``python_calls.py``."""
    import numpy as np

    from buccalmass import dopri
    from buccalmass.dynamics import N_STATE
    from buccalmass.params import Parameters
    from buccalmass.solve import SaveAt, _problem
    from buccalmass.solvers import DormandPrince
    from buccalmass.stimulus import parse_pulses

    stim, save = parse_pulses(BITE), SaveAt(summary_only=True)
    solver = DormandPrince()
    pb = _problem([stim], [Parameters.default()], "quasi-static", solver, None, save, None, None)
    atol = solver._atol(pb)  # noqa: SLF001  the solver's own arrays
    states, works, carries = np.full((1, 1, N_STATE), np.nan), np.empty((1, 2, dopri.N_WORK)), np.empty((1, dopri.N_CARRY))

    def core():
        dopri.run_members(0, 1, pb.P, pb.y0, pb.edges, pb.f_i2, pb.f_i1i3, pb.n_seg, pb.time, pb.tolerances.rtol, atol,
                          solver.max_steps, True, states, works, carries)
        return works, carries

    core()
    return stim, save, core


def task_one_bite(quick: bool) -> dict:
    from buccalmass.solve import simulate

    stim, save, core = one_bite_core()
    call = lambda: simulate(stim, form="quasi-static", save=save)  # noqa: E731
    call()
    arrays = lambda: simulate(stim, form="quasi-static", save=save, output="arrays")  # noqa: E731
    try:
        arrays()
    except TypeError:  # a tree without output=
        arrays = None
    repeats = 20 if quick else 60
    # each call alternates with the core, so that each ratio compares times taken under the same
    # conditions (this machine's speed drifts within seconds); the two calls in separate loops (a
    # Dataset's construction before each arrays call would evict the arrays call's Python from the
    # caches)
    sim, cor = _medians([call, core], repeats)
    out = {"simulate_ms": 1e3 * sim, "core_ms": 1e3 * cor, "ratio": sim / cor}
    if arrays is None:
        return out
    arr, cor_arrays = _medians([arrays, core], repeats)
    return {**out, "arrays_ms": 1e3 * arr, "arrays_core_ms": 1e3 * cor_arrays, "arrays_ratio": arr / cor_arrays}


class _Counter:
    """Wraps the solver classes' ``solve`` (and the closed loop's one kernel call): members and seconds."""

    def __init__(self):
        import buccalmass.solvers as S

        self.members = 0
        self.seconds = 0.0
        for cls in (S.DormandPrince, S._Scipy):  # noqa: SLF001
            self._wrap(cls)

    def _wrap(self, cls):
        original = cls.solve
        counter = self

        def solve(solver, problem, *a, **k):
            t0 = time.perf_counter()
            try:
                return original(solver, problem, *a, **k)
            finally:
                counter.seconds += time.perf_counter() - t0
                counter.members += problem.n

        cls.solve = solve


def _cli(argv: list[str]) -> None:
    from buccalmass.cli import main

    try:
        main(argv)
    except SystemExit as exc:
        if exc.code not in (0, None):
            raise RuntimeError(f"buccalmass {' '.join(argv)} exited with {exc.code}") from None


def task_command(name: str, quick: bool) -> dict:
    work = Path(tempfile.mkdtemp(prefix=f"compare-{name}-"))
    os.chdir(work)
    argv = {
        "timing-map": ["timing-map", "--grid", "12" if quick else "40", "--out", "tm"],
        "fit": ["fit", "--data", "bite.csv", "--pulses", BITE, "--free", "i2_max_force=0.1:0.5", "--free", "i1i3_max_force=0.3:1.2",
                "--free", "hinge_e1=1:10", "--offset", "--out", "fit-out"],
        "sensitivity": ["sensitivity", "sensitivity-hinge", "--method", "sobol", "--n", "32" if quick else "256", "--out", "sa"],
        "reproduce": ["reproduce", "--out", "rep"],
        "infer": ["infer", "--data", "burst.csv", "--out", "infer-out"],  # the README's example; not a default task
        # no simulations (equilibria continued): wall time only, not in the default tasks
        "continue": ["continue", "--parameter", "act_i1i3", "--range", "0,1", "--second", "act_i2", "--second-range", "0,1", "--out", "cont"],
    }[name]
    if name == "fit":
        _cli(["simulate", "--pulses", BITE, "--set", "i2_max_force=0.3", "--quasi-static", "--out", "bite.csv"])
    if name == "infer":
        _cli(["simulate", "--pulses", "i2=20@0.5-2.5;i1i3=12@2-4", "--quasi-static", "--dt", "0.02", "--out", "burst.csv"])
    counter = _Counter()
    t0 = time.perf_counter()
    _cli(argv)
    wall = time.perf_counter() - t0
    out = {"wall_s": wall, "members": counter.members, "solver_s": counter.seconds}
    if name == "sensitivity":
        import xarray as xr

        with xr.open_zarr(work / "sa" / "samples.zarr") as ds:
            out["members"] = int(ds.sizes["member"])
        out["solver_s"] = None  # integrated in the sweep's worker processes: not counted here
    if name == "reproduce":
        out["summary_json"] = str(work / "rep" / "summary.json")
    return out


def worker(task: str, quick: bool) -> dict:
    if task == "batch":
        return task_batch(quick)
    if task == "closed_loop":
        return task_closed_loop(quick)
    if task == "one_bite":
        return task_one_bite(quick)
    return task_command(task.removeprefix("command:"), quick)


# --------------------------------------------------------------------------- the driver


def _cache_dir(key: str) -> Path:
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return base / "buccalmass" / "compare" / key


def _run(tree: Path, cache: Path, task: str, quick: bool, accuracy: bool = False) -> dict:
    env = dict(os.environ, PYTHONPATH=str(tree / "src"), NUMBA_CACHE_DIR=str(cache), COMPARE_ACCURACY="1" if accuracy else "0")
    # numba keys its cache files by the source file's path: the marker is per tree path, so a cache
    # filled from another checkout of the same commit does not count as warm
    marker = cache / f".warm-{task}-{hashlib.sha1(str(tree).encode()).hexdigest()[:12]}"
    if not marker.exists():  # the first run of a task compiles (and fills the cache): untimed
        subprocess.run([sys.executable, str(Path(__file__).resolve()), "--worker", task] + (["--quick"] if quick else []), env=env,
                       check=True, capture_output=True, text=True)
        cache.mkdir(parents=True, exist_ok=True)
        marker.touch()
    done = subprocess.run([sys.executable, str(Path(__file__).resolve()), "--worker", task] + (["--quick"] if quick else []), env=env,
                          capture_output=True, text=True)
    if done.returncode != 0:
        return {"error": (done.stderr.strip().splitlines() or ["?"])[-1]}
    return json.loads(done.stdout.strip().splitlines()[-1])


def _ratio(a, b):
    return None if not a or not b else a / b


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--against", default=DEFAULT_AGAINST, help="git ref to compare with (default %(default)s)")
    ap.add_argument("--quick", action="store_true", help="smaller batches and grids")
    ap.add_argument("--tasks", default="batch,closed_loop,one_bite,command:timing-map,command:fit,command:sensitivity,command:reproduce")
    ap.add_argument("--this", default=None, help="git ref for this side (default: the working tree as it is)")
    ap.add_argument("--worker", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.worker:
        print(json.dumps(worker(args.worker, args.quick)))
        return
    from trees import checkout  # beside this script

    sha, other = checkout(args.against)
    this_tree = TREE
    if args.this is not None:  # a commit of this side, so edits made while it runs do not enter the measurement
        this_tree = checkout(args.this)[1]
    this_key = "this-" + subprocess.check_output([sys.executable, "-c", "import buccalmass; print(buccalmass.source_hash())"],
                                                 env=dict(os.environ, PYTHONPATH=str(this_tree / "src")), text=True).strip()
    trees = {"this": (this_tree, _cache_dir(this_key)), args.against: (other, _cache_dir(sha))}
    tasks = [t for t in args.tasks.split(",") if t]
    if any(t.startswith("command:") for t in tasks) and "batch" not in tasks:
        tasks.insert(0, "batch")  # the commands' ideal needs each tree's throughput
    report = {"against": f"{args.against} ({sha[:10]})", "load_average_start": os.getloadavg()[0], "cpu_count": os.cpu_count(),
              "quick": args.quick, "tasks": {}}
    for task in tasks:
        res = {name: _run(tree, cache, task, args.quick, accuracy=(task == "batch" and name == "this")) for name, (tree, cache) in trees.items()}
        a, b = res["this"], res[args.against]
        if task in ("batch", "closed_loop"):
            res["ratio_sims_per_s"] = _ratio(a.get("sims_per_s"), b.get("sims_per_s"))
        elif task == "one_bite":
            res["ratio_simulate_ms"] = _ratio(a.get("simulate_ms"), b.get("simulate_ms"))
        else:
            for name in trees:
                r = res[name]
                rate = report["tasks"]["batch"][name].get("sims_per_s")
                if "wall_s" in r and rate and r.get("members"):
                    r["ideal_s"] = r["members"] / rate
                    r["wall_over_ideal"] = r["wall_s"] / r["ideal_s"]
            res["ratio_wall_s"] = _ratio(a.get("wall_s"), b.get("wall_s"))
        report["tasks"][task] = res
        print(json.dumps({task: res}), file=sys.stderr, flush=True)
    rep = report["tasks"].get("command:reproduce", {})
    files = [rep.get(name, {}).get("summary_json") for name in trees]
    if all(files):
        from compare_summary import compare_files  # beside this script

        report["reproduce_summary_json"] = compare_files(*files, tolerance=1e-9)
    report["load_average_end"] = os.getloadavg()[0]
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
