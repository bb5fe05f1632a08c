"""Compile budget: what the first runs compile, and for how long (docs/performance.md).

Run ``python benchmarks/compile_time.py``; prints one JSON object.  Two fresh processes with an
empty numba cache (a temporary ``NUMBA_CACHE_DIR``): the first compiles, the second loads the
same functions from the cache.  Each runs the steps below in order, and reports per step its
wall time and, from numba's compile events (``numba.core.event``, kind ``numba:compile``), the
compile time of each function compiled at top level (its callees inlined or compiled inside
it count towards it), largest first:

* ``import``: ``import buccalmass.solve``;
* ``open_loop``: one quasi-static bite with its Dataset (``simulate(..., form="quasi-static")``);
* ``open_loop_batch``: 4 bites, summary only (the parallel batch path);
* ``closed_loop``: ``simulate(load_controller("reduced-bite"), form="quasi-static", duration=2)``;
* ``closed_loop_load``: reduced-swallow with the breakable seaweed (a comparator on the load).

Also the cache's size and its number of compiled versions (index entries).  The machine is
shared: numbers are rough, rerun on idle cores for the record.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

STEPS = ("import", "open_loop", "open_loop_batch", "closed_loop", "closed_loop_load")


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


def worker() -> dict:
    from numba.core import event

    out = {}
    for name in STEPS:
        with event.install_recorder("numba:compile") as rec:
            t0 = time.perf_counter()
            _step(name)
            wall = time.perf_counter() - t0
        starts, depth, top = {}, 0, []
        for ts, ev in rec.buffer:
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
        top.sort(key=lambda x: -x[1])
        out[name] = {"wall_s": round(wall, 2), "compiled_s": round(sum(t for _, t in top), 2),
                     "functions": [[n, round(t, 2)] for n, t in top[:12]]}
    return out


def main() -> None:
    if "--worker" in sys.argv:
        print(json.dumps(worker()))
        return
    src = Path(__file__).resolve().parents[1] / "src"
    with tempfile.TemporaryDirectory(prefix="compile-time-") as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache, PYTHONPATH=str(src))
        report = {"load_average_start": os.getloadavg()[0], "cpu_count": os.cpu_count()}
        for phase in ("cold", "warm"):
            t0 = time.perf_counter()
            done = subprocess.run([sys.executable, __file__, "--worker"], env=env, capture_output=True, text=True, check=True)
            report[phase] = {"process_s": round(time.perf_counter() - t0, 2), **json.loads(done.stdout.strip().splitlines()[-1])}
        files = [p for p in Path(cache).rglob("*") if p.is_file()]
        report["cache_mb"] = round(sum(p.stat().st_size for p in files) / 1e6, 1)
        report["cache_data_files"] = sum(1 for p in files if p.suffix == ".nbc")
        report["load_average_end"] = os.getloadavg()[0]
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
