"""Single-thread CPU time of the two batches the right-hand side dominates, in the tree on ``PYTHONPATH``.

For A/Bs of changes inside the compiled core: run it once per tree, alternating the trees in one
shell loop (each with its own ``NUMBA_CACHE_DIR``), and compare the numbers; ``NUMBA_NUM_THREADS=1``
is set here before numba loads.  CPU time (``time.process_time``) is what a loaded machine
disturbs least; best of ``--repeat`` after a warm-up.  Prints one JSON object:

* ``bites_ms``: CPU ms per member of 400 quasi-static bites (I2 20 Hz 0-5 s, I1/I3 20 Hz from an
  onset in 1-5 s to 8.5 s, F_oI2 x 0.5-3, as ``benchmarks/compare.py``'s ``batch``), summary only;
* ``swallows_ms``: CPU ms per member of 100 closed-loop reduced-swallow runs of 30 s (x_on
  0.10-0.32 BML, as ``compare.py``'s ``closed_loop --quick``), summary only;
* ``*_steps``, ``*_rhs_evaluations``: the batches' accepted steps and right-hand-side evaluations
  (equal work in both trees makes the times comparable per evaluation).

Example::

    for i in 1 2 3; do for t in /work/main /work/wt/mine; do
        NUMBA_CACHE_DIR=/tmp/nb-$(basename $t) PYTHONPATH=$t/src python benchmarks/cpu_ab.py; done; done
"""

from __future__ import annotations

import argparse
import json
import os
import time

os.environ["NUMBA_NUM_THREADS"] = "1"


def _best(fn, repeat: int) -> float:
    best = float("inf")
    for _ in range(repeat):
        t0 = time.process_time()
        fn()
        best = min(best, time.process_time() - t0)
    return best


def main() -> None:
    """Measure both batches and print the JSON object."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5, help="timed repeats per batch (best is kept)")
    args = parser.parse_args()

    import numpy as np

    import buccalmass
    from buccalmass.control import simulate_closed_loop
    from buccalmass.params import Parameters
    from buccalmass.solve import SaveAt, simulate
    from buccalmass.stimulus import square_pulses

    rng = np.random.default_rng(1)
    base = Parameters.default()
    n = 400
    params = [base.replace(i2_max_force=base["i2_max_force"] * f) for f in rng.uniform(0.5, 3.0, n)]
    stimuli = [square_pulses(i2=[(20.0, 0.0, 5.0)], i1i3=[(20.0, float(t), 8.5)]) for t in rng.uniform(1.0, 5.0, n)]
    bites = lambda: simulate(stimuli, params, form="quasi-static", save=SaveAt(summary_only=True), duration=8.5)  # noqa: E731
    x_on = np.linspace(0.10, 0.32, 100)
    swallows = lambda: simulate_closed_loop("reduced-swallow", duration=30.0, thresholds={"x_on": x_on}, summary_only=True)  # noqa: E731
    out = {"tree": os.path.dirname(os.path.dirname(os.path.dirname(buccalmass.__file__)))}
    for name, fn, members in (("bites", bites, n), ("swallows", swallows, len(x_on))):
        result = fn()  # warm-up (compiles on a new cache)
        out[f"{name}_ms"] = 1e3 * _best(fn, args.repeat) / members
        out[f"{name}_steps"] = int(np.sum(result["steps"].values))
        out[f"{name}_rhs_evaluations"] = int(np.sum(result["rhs_evaluations"].values))
    print(json.dumps(out))


if __name__ == "__main__":
    main()
