"""Benchmark of the whole ``buccalmass reproduce`` command: this tree beside another commit.

Run ``python benchmarks/reproduce.py`` (``--against REF``, default ``main``, or ``--other-tree
PATH``, a checkout made beforehand; ``--repeat N``, default 3); prints one JSON object.  Each tree runs ``python -m buccalmass reproduce --out
DIR`` in a fresh process with ``PYTHONPATH`` at its ``src``; one warm-up run of each first (the
compiled code cached), then ``--repeat`` rounds alternating the two trees (other, this, other,
this, ...).  The other commit is checked out once into ``~/.cache/buccalmass/bench/<sha>``
(:func:`trees.checkout`).

Keys: ``this_s`` and ``other_s`` (each run's wall time [s], measured around the process),
their medians, ``ratio_this_over_other`` (of the medians; < 1 is faster), ``cpu_this_s``,
``cpu_other_s`` and ``cpu_ratio_this_over_other`` (the process's user + system CPU time [s],
less sensitive to other work on the machine; the batch engine's threads add theirs),
``elapsed_s_this``/``elapsed_s_other`` (the command's own ``elapsed_s`` in summary.json: the
analyses and the files, without the interpreter's start and the imports), ``outputs`` (of the
last run of each: which files are byte for byte the same, and whether summary.json agrees
apart from ``elapsed_s`` and the command line), and the load average at the start and the end
(other work on the 2 cores inflates the wall times: compare only the ratios of one run).
"""

from __future__ import annotations

import argparse
import filecmp
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from trees import ROOT, checkout  # noqa: E402


def _children_cpu_s() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def _reproduce(src: str, out: Path) -> tuple[float, float, float]:
    """(wall time [s], CPU time [s], summary.json's elapsed_s [s]) of one ``reproduce`` into ``out``."""
    env = {**os.environ, "PYTHONPATH": src}
    start, cpu = time.perf_counter(), _children_cpu_s()
    subprocess.run([sys.executable, "-m", "buccalmass", "reproduce", "--out", str(out)], env=env, check=True,
                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    wall, cpu = time.perf_counter() - start, _children_cpu_s() - cpu
    return wall, cpu, json.loads((out / "summary.json").read_text())["elapsed_s"]


def _summary_without_timing(path: Path) -> dict:
    summary = json.loads(path.read_text())
    summary.pop("elapsed_s")
    summary["provenance"].pop("command", None)
    return summary


def compare_outputs(a: Path, b: Path) -> dict:
    """Which files of two ``reproduce`` folders are the same (report.md apart from its command line).

    Parameters
    ----------
    a, b : Path
        The two output folders.

    Returns
    -------
    dict
        ``{file: True/False}`` and ``summary.json`` (equal apart from ``elapsed_s`` and the command).
    """
    out = {}
    for name in sorted(p.name for p in a.iterdir()):
        if name == "summary.json":
            out[name] = _summary_without_timing(a / name) == _summary_without_timing(b / name)
        elif name == "report.md":
            def text(p):
                return [line for line in p.read_text().splitlines() if not line.startswith("- command:")]
            out[name] = text(a / name) == text(b / name)
        else:
            out[name] = (b / name).exists() and filecmp.cmp(a / name, b / name, shallow=False)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--against", default="main", help="commit to compare with (default main; 'merge-base': with main)")
    ap.add_argument("--other-tree", type=Path, default=None,
                    help="an existing checkout to compare with instead of --against (e.g. from git worktree add)")
    ap.add_argument("--repeat", type=int, default=3, help="rounds after the warm-up (default 3)")
    args = ap.parse_args()
    if args.other_tree is not None:
        git = ["git", "-C", str(args.other_tree), "rev-parse", "HEAD"]
        sha, other_src = subprocess.run(git, capture_output=True, text=True, check=True).stdout.strip(), str(args.other_tree / "src")
    else:
        sha, other_tree = checkout(args.against)
        other_src = str(other_tree / "src")
    trees = {"other": other_src, "this": str(ROOT / "src")}
    load_start = os.getloadavg()
    runs: dict = {"this": [], "other": []}
    with tempfile.TemporaryDirectory(prefix="bench-reproduce-") as tmp:
        for name, src in trees.items():  # warm-up: compiled code loaded or compiled
            _reproduce(src, Path(tmp) / f"warm-{name}")
        for _ in range(args.repeat):
            for name, src in trees.items():
                runs[name].append(_reproduce(src, Path(tmp) / name))
        outputs = compare_outputs(Path(tmp) / "other", Path(tmp) / "this")
    med = {name: statistics.median(r[0] for r in rs) for name, rs in runs.items()}
    cpu = {name: statistics.median(r[1] for r in rs) for name, rs in runs.items()}
    print(json.dumps({
        "other_commit": sha,
        "this_s": [round(r[0], 2) for r in runs["this"]],
        "other_s": [round(r[0], 2) for r in runs["other"]],
        "median_this_s": round(med["this"], 2),
        "median_other_s": round(med["other"], 2),
        "ratio_this_over_other": round(med["this"] / med["other"], 3),
        "cpu_this_s": [round(r[1], 2) for r in runs["this"]],
        "cpu_other_s": [round(r[1], 2) for r in runs["other"]],
        "cpu_ratio_this_over_other": round(cpu["this"] / cpu["other"], 3),
        "elapsed_s_this": [round(r[2], 2) for r in runs["this"]],
        "elapsed_s_other": [round(r[2], 2) for r in runs["other"]],
        "outputs_same": outputs,
        "loadavg_start": load_start,
        "loadavg_end": os.getloadavg(),
        "cpus": os.cpu_count(),
    }, indent=2))


if __name__ == "__main__":
    main()
