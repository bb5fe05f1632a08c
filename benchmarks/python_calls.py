"""What the analyses pay per call from Python into the compiled physics, measured in this run.

Run ``python benchmarks/python_calls.py``; prints one JSON object (medians of ``--repeat``
timings of ``--calls`` calls each, microseconds per call):

* ``record_field_us``: reading one field of a parameter record (``p.rest_position``,
  :attr:`buccalmass.params.Parameters.record`) from Python;
* ``net_force_record_us``: :func:`buccalmass.dynamics.net_force` called from Python with the
  record (numba types the record argument on every call);
* ``net_force_row_us``: the same force through :func:`buccalmass.analysis.equilibria._net_force_at`,
  the parameters as a one-element array (:attr:`~buccalmass.params.Parameters.row`);
* ``record_over_row``: the ratio of the two, and ``same_value``: both calls give the same float.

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
    print(json.dumps({"record_field_us": field_us, "net_force_record_us": record_us, "net_force_row_us": row_us,
                      "record_over_row": record_us / row_us, "same_value": bool(same), "calls": args.calls,
                      "repeat": args.repeat}, indent=2))


if __name__ == "__main__":
    main()
