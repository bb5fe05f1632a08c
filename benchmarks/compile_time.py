"""Compile budget: what the first runs cost, beside a reference commit (docs/performance.md).

Run ``python benchmarks/compile_time.py`` (``--against REF``, default ``main``; ``--rounds N``;
``--kernels`` adds the per-kernel compile times; ``--no-reference`` measures this tree alone).
Prints one JSON object.  Every measurement is one fresh ``buccalmass`` command process, its
wall time and its CPU time (user + system, of the process and its children, as ``/usr/bin/time``
reports them), with ``PYTHONPATH`` the tree's ``src`` and ``NUMBA_CACHE_DIR`` a folder of its own:

* ``cold_simulate``: an empty cache, ``buccalmass simulate --pulses "i2=20@0-5;i1i3=20@3-8"
  --quasi-static --out x.csv`` (the first command after installing);
* ``cold_closed_loop``: an empty cache, ``buccalmass simulate --controller reduced-bite
  --duration 10 --out cl.csv``;
* ``closed_loop_after_simulate``: the closed-loop command in the cache the first simulate left;
* ``warm_simulate``: the first command again, the cache filled (``--rounds`` x 3 runs, median).

The reference commit is checked out with ``git worktree add --detach`` into a temporary folder
(removed at the end); the two trees alternate measurement by measurement, so both see the same
machine.  Ratios: each median against the target of docs/performance.md ("Compile budget") and
against the reference (``this / reference``, < 1 faster).  ``NUMBA_OPT`` and ``NUMBA_CACHE_DIR``
of the calling shell are not passed on: each tree runs with its own defaults.

``--kernels``: two more fresh processes of this tree with an empty cache (the first compiles,
the second loads), each running the steps of :data:`STEPS` in order, with per step its wall
time and, from numba's compile events (``numba.core.event``, kind ``numba:compile``), the
compile time of each function compiled at top level (its callees inlined or compiled inside it
count towards it), largest first; and the cache's size and number of compiled data files.

The machine is often shared: wall times under load are several times an idle machine's, CPU
times less so; rerun on idle cores for the record.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
TREE = HERE.parent
BITE_CLI = "i2=20@0-5;i1i3=20@3-8"

#: Targets [s] (wall, 2 idle cores): the first simulate, the first closed loop, a warm simulate.
TARGETS = {"cold_simulate": 10.0, "cold_closed_loop": 15.0, "warm_simulate": 1.2}

STEPS = ("import", "open_loop", "open_loop_batch", "closed_loop", "closed_loop_load")


# --------------------------------------------------------------------------- per kernel (--kernels)


def _step(name: str):
    if name == "import":
        import buccalmass.solve  # noqa: F401

        return
    from buccalmass.solve import SaveAt, simulate
    from buccalmass.stimulus import parse_pulses

    bite = parse_pulses("i2=20@0-5;i1i3=20@3-8.5")
    if name == "open_loop":
        simulate(bite, form="quasi-static")
    elif name == "open_loop_batch":
        simulate([bite] * 4, form="quasi-static", save=SaveAt(summary_only=True))
    elif name == "closed_loop":
        from buccalmass.control import load_controller

        simulate(load_controller("reduced-bite"), form="quasi-static", duration=2.0)
    elif name == "closed_loop_load":
        from buccalmass.control import simulate_closed_loop

        simulate_closed_loop("reduced-swallow", duration=2.0, load="seaweed-breakable")


def top_level_compiles(buffer) -> list[tuple[str, float]]:
    """(function, seconds) of each function compiled at top level in a numba event recorder's
    ``buffer`` (kind ``numba:compile``): its callees compiled inside it count towards it."""
    starts, depth, top = {}, 0, []
    for ts, ev in buffer:
        key = id(ev.data.get("dispatcher")), str(ev.data.get("args"))
        if ev.is_start:
            starts[key] = (ts, depth)
            depth += 1
        else:
            depth -= 1
            t_start, d = starts.pop(key, (ts, 1))
            if d == 0:
                disp = ev.data.get("dispatcher")
                top.append((f"{getattr(disp, '__module__', '?')}.{getattr(disp, '__name__', '?')}", ts - t_start))
    return top


def worker() -> dict:
    """Run :data:`STEPS` in this process; per step its wall time [s] and top-level compile times [s]."""
    from numba.core import event

    out = {}
    for name in STEPS:
        with event.install_recorder("numba:compile") as rec:
            t0 = time.perf_counter()
            _step(name)
            wall = time.perf_counter() - t0
        top = sorted(top_level_compiles(rec.buffer), key=lambda x: -x[1])
        out[name] = {"wall_s": round(wall, 2), "compiled_s": round(sum(t for _, t in top), 2),
                     "functions": [[n, round(t, 2)] for n, t in top[:12]]}
    return out


def kernels(env: dict) -> dict:
    """The per-kernel report of this tree: a cold process, then a warm one, in one empty cache."""
    with tempfile.TemporaryDirectory(prefix="compile-time-") as cache:
        env = dict(env, NUMBA_CACHE_DIR=cache, PYTHONPATH=str(TREE / "src"))
        report = {}
        for phase in ("cold", "warm"):
            t0 = time.perf_counter()
            done = subprocess.run([sys.executable, __file__, "--worker"], env=env, capture_output=True, text=True, check=True)
            report[phase] = {"process_s": round(time.perf_counter() - t0, 2), **json.loads(done.stdout.strip().splitlines()[-1])}
        files = [p for p in Path(cache).rglob("*") if p.is_file()]
        report["cache_mb"] = round(sum(p.stat().st_size for p in files) / 1e6, 1)
        report["cache_data_files"] = sum(1 for p in files if p.suffix == ".nbc")
    return report


# --------------------------------------------------------------------------- whole processes


def _command(task: str, out: Path) -> list[str]:
    if task in ("cold_simulate", "warm_simulate"):
        return ["simulate", "--pulses", BITE_CLI, "--quasi-static", "--out", str(out / "x.csv")]
    return ["simulate", "--controller", "reduced-bite", "--duration", "10", "--out", str(out / "cl.csv")]


def timed(argv: list[str], env: dict) -> tuple[float, float]:
    """(wall [s], CPU [s] = user + system of the process and its children) of one command."""
    t0 = time.perf_counter()
    proc = subprocess.Popen(argv, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t0
    proc.returncode = os.waitstatus_to_exitcode(status)
    err = proc.stderr.read()
    proc.stderr.close()
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(argv)} exited {proc.returncode}: {err.strip()[-500:]}")
    return wall, usage.ru_utime + usage.ru_stime


def measure(tree: Path, task: str, scratch: Path) -> tuple[float, float]:
    """One measurement of ``task`` for the tree at ``tree`` (its caches under ``scratch``)."""
    env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_OPT", "NUMBA_CACHE_DIR", "PYTHONPATH")}
    env["PYTHONPATH"] = str(tree / "src")
    cache = scratch / "cache"
    if task in ("cold_simulate", "cold_closed_loop"):
        shutil.rmtree(cache, ignore_errors=True)
    elif task == "closed_loop_after_simulate":
        shutil.rmtree(cache, ignore_errors=True)
        timed([sys.executable, "-m", "buccalmass", *_command("cold_simulate", scratch)], dict(env, NUMBA_CACHE_DIR=str(cache)))
    elif not cache.exists():
        timed([sys.executable, "-m", "buccalmass", *_command(task, scratch)], dict(env, NUMBA_CACHE_DIR=str(cache)))
    env["NUMBA_CACHE_DIR"] = str(cache)
    return timed([sys.executable, "-m", "buccalmass", *_command(task, scratch)], env)


def _checkout(ref: str) -> tuple[Path, str]:
    sha = subprocess.check_output(["git", "-C", str(TREE), "rev-parse", ref], text=True).strip()
    path = Path(tempfile.mkdtemp(prefix=f"compile-time-{sha[:8]}-")) / "tree"
    subprocess.run(["git", "-C", str(TREE), "worktree", "add", "--detach", str(path), sha], check=True, capture_output=True)
    return path, sha


def _remove(path: Path) -> None:
    subprocess.run(["git", "-C", str(TREE), "worktree", "remove", "--force", str(path)], capture_output=True)
    shutil.rmtree(path.parent, ignore_errors=True)


def _summary(samples: list[tuple[float, float]]) -> dict:
    walls, cpus = [w for w, _ in samples], [c for _, c in samples]
    return {"wall_s": round(statistics.median(walls), 2), "cpu_s": round(statistics.median(cpus), 2),
            "wall_all": [round(w, 2) for w in walls], "cpu_all": [round(c, 2) for c in cpus]}


def processes(trees: dict[str, Path], rounds: int, tasks: tuple[str, ...]) -> dict:
    """Every task for every tree, ``rounds`` times, alternating the trees measurement by measurement."""
    scratch = Path(tempfile.mkdtemp(prefix="compile-time-runs-"))
    samples: dict = {name: {task: [] for task in tasks} for name in trees}
    try:
        for task in tasks:
            repeats = rounds * 3 if task == "warm_simulate" else rounds
            for _ in range(repeats):
                for name, tree in trees.items():
                    (scratch / name).mkdir(exist_ok=True)
                    samples[name][task].append(measure(tree, task, scratch / name))
                    print(f"{task} {name}: wall {samples[name][task][-1][0]:.2f} s, CPU {samples[name][task][-1][1]:.2f} s", file=sys.stderr)
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
    out = {name: {task: _summary(s) for task, s in per.items()} for name, per in samples.items()}
    ratios = {}
    for task in tasks:
        this = out["this"][task]
        row = {}
        if task in TARGETS:
            row["wall_over_target"] = round(this["wall_s"] / TARGETS[task], 2)
        if "reference" in out:
            ref = out["reference"][task]
            row["wall_this_over_reference"] = round(this["wall_s"] / ref["wall_s"], 2)
            row["cpu_this_over_reference"] = round(this["cpu_s"] / ref["cpu_s"], 2)
        ratios[task] = row
    out["ratios"] = ratios
    out["targets_wall_s"] = TARGETS
    return out


def main() -> None:
    if "--worker" in sys.argv:
        print(json.dumps(worker()))
        return
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--against", default="main", help="git ref of the reference (default %(default)s)")
    ap.add_argument("--no-reference", action="store_true", help="measure this tree only")
    ap.add_argument("--rounds", type=int, default=1, help="cold measurements per task and tree (warm: 3 per round)")
    ap.add_argument("--tasks", default="cold_simulate,cold_closed_loop,closed_loop_after_simulate,warm_simulate")
    ap.add_argument("--kernels", action="store_true", help="also the per-kernel compile times of this tree")
    args = ap.parse_args()
    report = {"load_average_start": os.getloadavg()[0], "cpu_count": os.cpu_count()}
    trees, checkout = {"this": TREE}, None
    if not args.no_reference:
        checkout, sha = _checkout(args.against)
        trees["reference"] = checkout
        report["reference"] = {"ref": args.against, "sha": sha}
    try:
        report.update(processes(trees, max(1, args.rounds), tuple(args.tasks.split(","))))
        if args.kernels:
            env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_OPT", "NUMBA_CACHE_DIR")}
            report["kernels"] = kernels(env)
    finally:
        if checkout is not None:
            _remove(checkout)
    report["load_average_end"] = os.getloadavg()[0]
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
