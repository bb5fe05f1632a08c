"""Price of `buccalmass validate` (compiled cache warm), as a ratio to one closed-loop bite run
measured in the same process: python benchmarks/validate.py"""

import tempfile
import time

from buccalmass.validation.model import closed_loop_run
from buccalmass.validation.report import run_validation

closed_loop_run("reduced-bite")  # compile / load the cache
t0 = time.perf_counter()
closed_loop_run("reduced-bite")
ref = time.perf_counter() - t0
with tempfile.TemporaryDirectory() as d:
    t0 = time.perf_counter()
    run_validation(f"{d}/v")
    total = time.perf_counter() - t0
print(f"reference (one 50-s reduced-bite run): {ref:.3f} s")
print(f"validate: {total:.1f} s = {total / ref:.0f} x the reference")
