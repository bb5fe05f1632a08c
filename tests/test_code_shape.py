"""The code's shape: no function in ``src/buccalmass`` longer than :data:`MAX_LINES` lines.

A function's length is its whole ``def``: from the ``def`` line to its last line, docstring,
comments, blank lines and nested functions included (decorators not). Methods and nested
functions are functions too, each checked on its own. The source is read with :mod:`ast`;
nothing is imported.

A failure lists ``file:line: function: N lines``, one line per function.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "buccalmass"

#: Longest function allowed [lines].
MAX_LINES = 100

# Files other helpers still own (their long functions are split on those branches): checked, but
# expected to fail (a non-strict xfail) until those branches are merged. The lead empties this set
# at merge, after which every file is checked strictly.
PENDING: set = set()


def long_functions(source: str, rel: str, limit: int = MAX_LINES) -> list[str]:
    """``"rel:line: name: N lines"`` for every function of ``source`` longer than ``limit`` lines."""
    out = []
    for node in ast.walk(ast.parse(source, filename=rel)):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            length = node.end_lineno - node.lineno + 1
            if length > limit:
                out.append(f"{rel}:{node.lineno}: {node.name}: {length} lines")
    return sorted(out, key=lambda line: int(line.split(":")[1]))


def _modules() -> list[str]:
    return sorted(p.relative_to(SRC).as_posix() for p in SRC.rglob("*.py"))


def test_no_function_is_longer_than_the_limit():
    lines = [line for rel in _modules() if rel not in PENDING for line in long_functions((SRC / rel).read_text(), rel)]
    assert not lines, f"{len(lines)} function(s) over {MAX_LINES} lines (split them into parts with one job each):\n" + "\n".join(lines)


@pytest.mark.parametrize(
    "rel",
    [pytest.param(rel, marks=pytest.mark.xfail(reason="split on its owner's branch; PENDING is emptied at merge", strict=False))
     for rel in sorted(PENDING)],
)
def test_pending_files_too(rel):
    lines = long_functions((SRC / rel).read_text(), rel)
    assert not lines, "\n".join(lines)


def test_pending_names_only_files_that_exist():
    stale = sorted(PENDING - set(_modules()))
    assert not stale, f"PENDING names files that are not in src/buccalmass: {stale}"


def _function(name: str, lines: int, indent: str = "") -> str:
    """A function of exactly ``lines`` lines: the def, a docstring, pass lines, a return."""
    body = [f'{indent}    """Doc."""'] + [f"{indent}    pass"] * (lines - 3) + [f"{indent}    return 1"]
    return "\n".join([f"{indent}def {name}():", *body]) + "\n"


def test_the_checker_counts_the_whole_def():
    assert long_functions(_function("f", 100), "m.py") == []
    assert long_functions(_function("f", 101), "m.py") == ["m.py:1: f: 101 lines"]
    # a decorator is not counted; a method and a nested function are functions too
    assert long_functions("@staticmethod\n" + _function("f", 100), "m.py") == []
    method = "class C:\n" + _function("g", 101, indent="    ")
    assert long_functions(method, "m.py") == ["m.py:2: g: 101 lines"]
    outer = "def outer():\n" + _function("inner", 101, indent="    ") + "    return inner\n"
    assert long_functions(outer, "m.py") == ["m.py:1: outer: 103 lines", "m.py:2: inner: 101 lines"]
