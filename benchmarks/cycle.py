"""Benchmark: a closed-loop cycle and its Floquet multipliers, once compiled (target <= 2 s).

Run ``python benchmarks/cycle.py [CONTROLLER ...]`` (default all five built-ins); prints one JSON
object.  Measured in this run, after a warm-up (compilation), as medians of 3 repeats, per
controller:

* ``cycle_from_rest_s``: :func:`buccalmass.control.floquet.periodic_orbit` from the resting
  state, as ``buccalmass cycle`` runs it: the transient in the compiled engine
  (:func:`buccalmass.control.floquet.engine_transient`), the stretch to the section, then
  Newton with the variational equations and the saltation matrices (compiled integration,
  :mod:`buccalmass.control.variational`) and the multipliers;
* ``cycle_from_guess_s``: the same started from the converged cycle's section state (one period
  of the state and the variational equations, Newton's check): what a continuation step costs;
* ``prc_s``: :func:`buccalmass.control.floquet.phase_response` (the adjoint over one period, 200 phases);
* ``engine_one_period_s``: the compiled engine (:func:`buccalmass.control.simulate_closed_loop`)
  over one period at the same tolerance, the reference measured in the same run;
* ``ratio_from_guess`` = cycle_from_guess_s / engine_one_period_s.

The machine is shared (2 cores, several jobs): the numbers are loaded and rough.
"""

from __future__ import annotations

import json
import statistics
import sys
import time

from buccalmass.control import simulate_closed_loop
from buccalmass.control.floquet import HybridLoop, periodic_orbit, phase_response

BUILT_INS = ("reduced-bite", "reduced-swallow", "boolean-bite", "boolean-swallow", "boolean-reject")


def _median(f, repeats=3):
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        f()
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def measure(name: str) -> dict:
    """The timings of one controller (module docstring) [s]."""
    loop = HybridLoop(name)
    cyc = periodic_orbit(loop, transient_cycles=4)  # warm-up: compiles
    phase_response(cyc, 20)
    t0 = cyc.extras["t_start"]
    guess = (cyc.u0, cyc.mode0, cyc.last_change0 + t0, t0, cyc.section["event"], cyc.extras["key0"])
    simulate_closed_loop(name, duration=cyc.period_s, rtol=1e-10, summary_only=True)
    r = _median(lambda: periodic_orbit(HybridLoop(name), transient_cycles=4))
    g = _median(lambda: periodic_orbit(loop, guess=guess))
    prc = _median(lambda: phase_response(cyc, 200))
    e = _median(lambda: simulate_closed_loop(name, duration=cyc.period_s, rtol=1e-10, summary_only=True))
    return {"period_s": cyc.period_s, "cycle_from_rest_s": r, "cycle_from_guess_s": g, "prc_s": prc, "engine_one_period_s": e,
            "ratio_from_guess": g / e}


def main() -> None:
    names = sys.argv[1:] or list(BUILT_INS)
    print(json.dumps({name: measure(name) for name in names}, indent=1))


if __name__ == "__main__":
    main()
