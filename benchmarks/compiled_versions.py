"""Compiled versions: how many machine-code versions of each compiled function a first run makes.

Run ``python benchmarks/compiled_versions.py`` (``--against REF`` also measures a reference
commit, checked out with ``git worktree add --detach`` into a temporary folder and removed at the
end; ``--signatures`` lists each version's argument types).  Prints one JSON object.

Each tree is measured in one fresh process with an empty ``NUMBA_CACHE_DIR`` (a temporary
folder) and ``PYTHONPATH`` the tree's ``src``, running the steps of the per-kernel report of
``benchmarks/compile_time.py`` (:data:`compile_time.STEPS`: a bite through ``simulate`` with its
Dataset, a summary-only batch, a closed loop, a closed loop with a load).  Then, for every
compiled function defined in a ``buccalmass`` module (a numba dispatcher), the number of
versions it holds (``len(dispatcher.signatures)``: numba compiles one per distinct tuple of
argument types, a literal integer or a module constant passed as an argument being a type of
its own), their total and the number of functions; and numba's compile events
(``numba.core.event``, kind ``numba:compile``, emitted for each version compiled, not for one
loaded from the cache): how many, and the compile time of the functions compiled at top level
(their callees' compiling counted in them), the sum over the steps [s].

A version costs ~70-90 ms of CPU to compile however small its function (docs/performance.md,
"Compile budget"); the count is exact and the same on every machine, the times are not (the
machine is often shared: CPU time under load, one process, one run).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import compile_time  # noqa: E402  (the steps and the reference checkout of the compile benchmark)


def dispatchers() -> dict:
    """Every numba dispatcher defined in an imported ``buccalmass`` module, by qualified name."""
    from numba.core.dispatcher import Dispatcher

    found = {}
    for name, module in sorted(sys.modules.items()):
        if not (name == "buccalmass" or name.startswith("buccalmass.")) or module is None:
            continue
        for attr, obj in vars(module).items():
            if isinstance(obj, Dispatcher) and getattr(obj.py_func, "__module__", None) == name:
                found[f"{name.removeprefix('buccalmass.')}.{attr}"] = obj
    return found


def worker(signatures: bool) -> dict:
    """Run the steps in this process; the versions per compiled function and the compile events."""
    from numba.core import event

    events, compile_s, steps = 0, 0.0, {}
    cpu0 = time.process_time()
    for name in compile_time.STEPS:
        with event.install_recorder("numba:compile") as rec:
            t0 = time.process_time()
            compile_time._step(name)
            cpu = time.process_time() - t0
        n = sum(1 for _, ev in rec.buffer if ev.is_start)
        s = sum(seconds for _, seconds in compile_time.top_level_compiles(rec.buffer))
        steps[name] = {"cpu_s": round(cpu, 2), "compile_events": n, "compiled_s": round(s, 2)}
        events += n
        compile_s += s
    versions = {name: len(d.signatures) for name, d in dispatchers().items() if d.signatures}
    out = {
        "versions": sum(versions.values()),
        "functions": len(versions),
        "compile_events": events,
        "compiled_s": round(compile_s, 2),
        "process_cpu_s": round(time.process_time() - cpu0, 2),
        "steps": steps,
        "more_than_one": {name: n for name, n in sorted(versions.items()) if n > 1},
        "per_function": dict(sorted(versions.items())),
    }
    if signatures:
        # a parameter record's type lists its 57 fields: shortened to Record(...)
        out["signatures"] = {name: [re.sub(r"Record\(\[.*?\], \d+, \w+\)", "Record(...)", str(s)) for s in d.signatures]
                             for name, d in sorted(dispatchers().items()) if len(d.signatures) > 1}
    return out


def measure(tree: Path, signatures: bool) -> dict:
    """One fresh process of :func:`worker` for the tree at ``tree``, its cache empty."""
    with tempfile.TemporaryDirectory(prefix="compiled-versions-") as cache:
        env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_OPT", "NUMBA_CACHE_DIR", "PYTHONPATH")}
        env.update(NUMBA_CACHE_DIR=cache, PYTHONPATH=str(tree / "src"))
        argv = [sys.executable, __file__, "--worker"] + (["--signatures"] if signatures else [])
        done = subprocess.run(argv, env=env, capture_output=True, text=True)
        if done.returncode != 0:
            raise RuntimeError(f"worker for {tree} exited {done.returncode}: {done.stderr.strip()[-800:]}")
        return json.loads(done.stdout.strip().splitlines()[-1])


def main() -> None:
    if "--worker" in sys.argv:
        print(json.dumps(worker("--signatures" in sys.argv)))
        return
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--against", default=None, help="git ref of a reference to measure too")
    ap.add_argument("--signatures", action="store_true", help="list the argument types of functions with several versions")
    args = ap.parse_args()
    report = {"load_average_start": os.getloadavg()[0], "cpu_count": os.cpu_count()}
    report["this"] = measure(compile_time.TREE, args.signatures)
    if args.against:
        checkout, sha = compile_time._checkout(args.against)
        try:
            report["reference"] = {"ref": args.against, "sha": sha, **measure(checkout, args.signatures)}
        finally:
            compile_time._remove(checkout)
        ref = report["reference"]
        report["this_minus_reference"] = {k: report["this"][k] - ref[k] for k in ("versions", "functions", "compile_events")}
        report["compiled_s_this_over_reference"] = round(report["this"]["compiled_s"] / ref["compiled_s"], 2)
    report["load_average_end"] = os.getloadavg()[0]
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
