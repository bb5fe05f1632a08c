"""Benchmark: a closed-loop cycle and its Floquet multipliers (issue: <= 2 s once compiled).

Run ``python benchmarks/cycle.py``; prints one JSON object.  Measured in this run, after a
warm-up (compilation), as medians of 3 repeats, per controller:

* ``cycle_from_guess_s``: :func:`buccalmass.control.floquet.periodic_orbit` started from the
  converged cycle's section state (one period of the state and the variational equations,
  saltation matrices at every event, Newton's check): what a continuation step costs;
* ``cycle_from_rest_s``: the same from the resting state, as ``buccalmass cycle`` runs it: the
  transient in the compiled engine (:func:`buccalmass.control.floquet.engine_transient`), then
  the stretch to the section and Newton in floquet's integrator;
* ``cycle_from_rest_own_transient_s``: from rest with the transient (4 cycles at rtol 1e-7) in
  floquet's own integrator (``engine=False``), for comparison;
* ``engine_one_period_s``: the compiled engine (:func:`buccalmass.control.simulate_closed_loop`)
  over one period at the same tolerance, the reference measured in the same run;
* ``ratio``: cycle_from_guess_s / engine_one_period_s.
The machine is shared: the numbers are rough.
"""

from __future__ import annotations

import json
import statistics
import time

from buccalmass.control import simulate_closed_loop
from buccalmass.control.floquet import HybridLoop, periodic_orbit


def _median(f, repeats=3):
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        f()
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def main() -> None:
    out = {}
    for name in ("reduced-swallow", "boolean-swallow"):
        loop = HybridLoop(name)
        cyc = periodic_orbit(loop, transient_cycles=4)  # warm-up: compiles
        t0 = cyc.extras["t_start"]
        guess = (cyc.u0, cyc.mode0, cyc.last_change0 + t0, t0, cyc.section["event"], cyc.extras["key0"])
        simulate_closed_loop(name, duration=cyc.period_s, rtol=1e-10, summary_only=True)
        g = _median(lambda: periodic_orbit(loop, guess=guess))
        r = _median(lambda: periodic_orbit(HybridLoop(name), transient_cycles=4))
        r_own = _median(lambda: periodic_orbit(HybridLoop(name), transient_cycles=4, engine=False), repeats=1)
        e = _median(lambda: simulate_closed_loop(name, duration=cyc.period_s, rtol=1e-10, summary_only=True))
        out[name] = {"period_s": cyc.period_s, "cycle_from_guess_s": g, "cycle_from_rest_s": r,
                     "cycle_from_rest_own_transient_s": r_own, "engine_one_period_s": e,
                     "ratio": g / e}
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
