"""benchmarks/compare_summary.py: two reproduce summaries compared number by number."""

import importlib.util
from pathlib import Path

_spec = importlib.util.spec_from_file_location("compare_summary", Path(__file__).parents[1] / "benchmarks" / "compare_summary.py")
compare_summary = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(compare_summary)


def test_equal_within_the_tolerance_and_differences_named():
    a = {"fig6": {"peak": 0.45, "n": 3, "label": "bite", "curve": [1.0, 2.0]}, "provenance": {"command": "x"}, "elapsed_s": 30.0}
    same = {"fig6": {"peak": 0.45 + 5e-10, "n": 3, "label": "bite", "curve": [1.0, 2.0 + 1e-9]}, "provenance": {"command": "y"}, "elapsed_s": 50.0}
    out = compare_summary.compare(a, same, 1e-9)
    assert out["equal"] and out["numbers"] == 4  # provenance and the wall time are not compared
    other = {"fig6": {"peak": 0.46, "n": 3, "label": "swallow", "curve": [1.0, 2.0]}, "extra": 1}
    out = compare_summary.compare(a, other, 1e-9)
    assert not out["equal"]
    assert [d["path"] for d in out["differences"]] == ["fig6.label", "fig6.peak"] and out["only_in_one"] == ["extra"]
    # above 1 the tolerance is relative: 1e-9 of 1000 is 1e-6
    assert compare_summary.compare({"x": 1000.0}, {"x": 1000.0 + 5e-7}, 1e-9)["equal"]
    assert not compare_summary.compare({"x": 1.0}, {"x": float("nan")}, 1e-9)["equal"]
