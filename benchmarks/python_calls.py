"""What the analyses pay per call from Python into the compiled physics, measured in this run.

Run ``python benchmarks/python_calls.py``; prints one JSON object (medians of ``--repeat``
timings of ``--calls`` calls each, microseconds per call):

* ``record_field_us``: reading one field of a parameter record (``p.rest_position``,
  :attr:`buccalmass.params.Parameters.record`) from Python;
* ``net_force_record_us``: :func:`buccalmass.dynamics.net_force` called from Python with the
  record (numba types the record argument on every call);
* ``net_force_row_us``: the same force through :func:`buccalmass.analysis.equilibria._net_force_at`,
  the parameters as a one-element array (:attr:`~buccalmass.params.Parameters.row`);
* ``record_over_row``: the ratio of the two, and ``same_value``: both calls give the same float;
* ``one_run_python_us``: what ``simulate(..., save=SaveAt(summary_only=True), output="arrays")``
  of one 8.5-s bite costs around its compiled core: the same call with ``dopri.run_members``
  replaced by a function that copies a real run's results (every Python call, no integration);
  ``one_run_core_us``: the core itself (``dopri.run_members`` on the same arrays), the two
  alternating; ``python_over_core``: their ratio (the issue's one-bite target, 1.5x the core,
  leaves 0.5).

The equilibria, the timing map's basin-boundary prediction and the continuation call the force
from Python thousands to hundreds of thousands of times (brentq, finite differences), which is why
they take the array form.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time


def _per_call_us(fn, calls: int, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        for _ in range(calls):
            fn()
        times.append((time.perf_counter() - t) / calls)
    return 1e6 * statistics.median(times)


def _one_run(calls: int, repeat: int) -> dict:
    from compare import one_bite_core  # the same bite and core as compare.py's one_bite

    from buccalmass import dopri
    from buccalmass.solve import simulate

    stim, save, core = one_bite_core()
    run = lambda: simulate(stim, form="quasi-static", save=save, output="arrays")  # noqa: E731
    run()
    real = dopri.run_members
    done_works, done_carries = (a.copy() for a in core())

    def copier(lo, hi, *args):  # the kernel's outputs, as the real run left them
        args[-2][:], args[-1][:] = done_works, done_carries

    def python_only():
        dopri.run_members = copier
        try:
            run()
        finally:
            dopri.run_members = real

    python_only()
    py, co = [], []
    for _ in range(repeat):
        py.append(_per_call_us(python_only, calls, 1))
        co.append(_per_call_us(core, calls, 1))
    py_us, core_us = statistics.median(py), statistics.median(co)
    return {"one_run_python_us": py_us, "one_run_core_us": core_us, "python_over_core": py_us / core_us}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--calls", type=int, default=20_000)
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    from buccalmass.analysis.equilibria import _net_force_at
    from buccalmass.dynamics import net_force
    from buccalmass.params import Parameters

    params = Parameters.default()
    p, row = params.record, params.row
    x = p.rest_position + 0.003  # [m], inside the range every analysis scans
    by_record = lambda: net_force(x, 0.0, 0.5, 0.5, 0.0, 1.0, p)  # noqa: E731
    by_row = lambda: _net_force_at(x, 0.0, 0.5, 0.5, 0.0, 1.0, row)  # noqa: E731
    same = by_record() == by_row()  # also the warm-up (compiled code loaded)
    record_us = _per_call_us(by_record, args.calls, args.repeat)
    row_us = _per_call_us(by_row, args.calls, args.repeat)
    field_us = _per_call_us(lambda: p.rest_position, args.calls, args.repeat)
    one_run = _one_run(max(1, args.calls // 20), args.repeat)
    print(json.dumps({"record_field_us": field_us, "net_force_record_us": record_us, "net_force_row_us": row_us,
                      "record_over_row": record_us / row_us, "same_value": bool(same), **one_run, "calls": args.calls,
                      "repeat": args.repeat}, indent=2))


if __name__ == "__main__":
    main()
