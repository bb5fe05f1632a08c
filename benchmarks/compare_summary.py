"""Compare two ``reproduce`` summary.json files number by number.

``python benchmarks/compare_summary.py A/summary.json B/summary.json [--tolerance 1e-9]`` prints
one JSON object: how many numbers were compared, how many differ by more than the tolerance
(|a - b| > tolerance x max(1, |a|, |b|): absolute for numbers below 1, relative above), the
largest difference, and each difference with its path (``figures.fig6.peak``); text values must
be equal, keys present in one file only are listed.  Not compared: the ``provenance`` record
(command line, version) and ``elapsed_s`` (the run's wall time).  Exit code 1 if anything differs.
"""

from __future__ import annotations

import argparse
import json
import math
import sys

IGNORED = ("provenance", "elapsed_s")


def _walk(a, b, path: str, out: dict, tolerance: float) -> None:
    if isinstance(a, dict) and isinstance(b, dict):
        for key in sorted(set(a) | set(b)):
            sub = f"{path}.{key}" if path else str(key)
            if key in IGNORED and not path:
                continue
            if key not in a or key not in b:
                out["only_in_one"].append(sub)
                continue
            _walk(a[key], b[key], sub, out, tolerance)
    elif isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            out["differences"].append({"path": path, "a": f"list of {len(a)}", "b": f"list of {len(b)}"})
            return
        for i, (x, y) in enumerate(zip(a, b)):
            _walk(x, y, f"{path}[{i}]", out, tolerance)
    elif isinstance(a, (int, float)) and isinstance(b, (int, float)) and not isinstance(a, bool) and not isinstance(b, bool):
        out["numbers"] += 1
        if math.isnan(a) and math.isnan(b):
            return
        diff = abs(a - b)
        scale = max(1.0, abs(a), abs(b))
        if not diff <= tolerance * scale:  # NaN against a number differs
            out["differences"].append({"path": path, "a": a, "b": b, "difference": diff})
        if math.isfinite(diff):
            out["largest_difference"] = max(out["largest_difference"], diff / scale)
    elif a != b:
        out["differences"].append({"path": path, "a": a, "b": b})


def compare(a: dict, b: dict, tolerance: float = 1e-9) -> dict:
    """The comparison of two parsed summary.json objects (see the module docstring)."""
    out = {"tolerance": tolerance, "numbers": 0, "largest_difference": 0.0, "differences": [], "only_in_one": []}
    _walk(a, b, "", out, tolerance)
    out["equal"] = not out["differences"] and not out["only_in_one"]
    return out


def compare_files(path_a: str, path_b: str, tolerance: float = 1e-9) -> dict:
    with open(path_a, encoding="utf-8") as fa, open(path_b, encoding="utf-8") as fb:
        return compare(json.load(fa), json.load(fb), tolerance)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("a")
    ap.add_argument("b")
    ap.add_argument("--tolerance", type=float, default=1e-9)
    args = ap.parse_args()
    result = compare_files(args.a, args.b, args.tolerance)
    print(json.dumps(result, indent=2))
    sys.exit(0 if result["equal"] else 1)


if __name__ == "__main__":
    main()
