"""The package's import graph: no cycles, no arrow up the layers, every module importable alone.

The graph is read from the source (:mod:`ast`): every ``import`` of a buccalmass module,
at module level or inside a function (a lazy import is still a dependency), except those
under ``if TYPE_CHECKING:`` (annotations only) and those of a module's own parent packages
(a package is always imported before its modules, so such an import never loads anything).

:data:`KNOWN` lists the edges that still close a cycle, each with the module's owner and the
fix; the lead removes an entry once the fix is merged, and the test then keeps it out.

:data:`LAYERS` declares each module's layer (README, "Layout"); a module imports only from its
own layer or a lower one.
"""

import ast
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1] / "src" / "buccalmass"

#: Edges (importer, imported) that close a cycle today, and the fix.
KNOWN: dict = {}


#: The layers, lowest first, and the modules of each (a package's entry covers its modules, the
#: longest matching name wins).  A module imports only from its own layer or a lower one.
LAYERS: tuple[tuple[str, tuple[str, ...]], ...] = (
    # plumbing without physics: errors, signals, worker threads, progress, the compile cache, paper data
    ("base", ("errors", "signals", "threads", "progress", "compiled", "reference")),
    # the physics and its parameters
    ("model", ("params", "geometry", "muscle", "hinge", "forces", "dynamics")),
    # one entry point (solve), its solvers and compiled kernels, inputs, output schema, checks, files
    ("engine", (
        "dopri", "solvers", "solve", "schema", "status", "stimulus", "timegrid", "summary", "checks",
        "budget", "io", "provenance",
        "control", "control.spec", "control.logic", "control.loads", "control.kernel", "control.run",
        "control.reference", "control.io", "control.mode_field", "control.variational",
    )),
    # what is computed from runs: analyses, fits, inference, sweeps, validation, recordings
    ("analysis", (
        "analysis", "calibration", "fitting", "inference", "sweeps", "validation", "recordings",
        "control.cycles", "control.floquet", "control.hybrid", "control.orbit", "control.responses",
        "control.cycle_branch",
    )),
    # figures, movies, the explorer and the written reports
    ("presentation", ("plotting", "movie", "explorer", "reproduce", "validation.report", "control.report")),
    # the command line: the typer app (cli) and the command bodies (commands)
    ("commands", ("", "__main__", "cli", "commands", "control.cli")),
)


def _layer(module: str) -> int:
    """The index in :data:`LAYERS` of ``module`` (a full name, ``buccalmass.x.y``)."""
    short = module.removeprefix("buccalmass").removeprefix(".")
    best, found = -1, None
    for k, (_, names) in enumerate(LAYERS):
        for name in names:
            if (short == name or short.startswith(name + ".")) and len(name) > best:
                best, found = len(name), k
    if found is None:
        raise KeyError(f"{module}: in no layer; add it to LAYERS (tests/test_imports.py) and README's Layout")
    return found


def _upward(edges: dict[str, set[str]]) -> list[str]:
    """Every import of a module from a higher layer, as text."""
    names = [n for n, _ in LAYERS]
    return sorted(
        f"{a} ({names[_layer(a)]}) imports {b} ({names[_layer(b)]})"
        for a, targets in edges.items() for b in targets if _layer(b) > _layer(a)
    )


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT.parent).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = {_module_name(p): p for p in sorted(ROOT.rglob("*.py"))}


def _imports(name: str, path: Path) -> set[str]:
    """The buccalmass modules ``name`` imports (see the module docstring for what counts)."""
    package = name.split(".") if path.name == "__init__.py" else name.split(".")[:-1]
    found: set[str] = set()

    def add(target: str, names=()) -> None:
        for alias in names:
            if f"{target}.{alias}" in MODULES:
                found.add(f"{target}.{alias}")
                return
        if target in MODULES:
            found.add(target)

    class Visitor(ast.NodeVisitor):
        def visit_If(self, node):
            if isinstance(node.test, ast.Name) and node.test.id == "TYPE_CHECKING":
                for child in node.orelse:
                    self.visit(child)
                return
            self.generic_visit(node)

        def visit_Import(self, node):
            for alias in node.names:
                add(alias.name)

        def visit_ImportFrom(self, node):
            base = package[: len(package) - node.level + 1] if node.level else []
            target = ".".join(base + ([node.module] if node.module else [])) if node.level else node.module or ""
            for alias in node.names:
                add(target, [alias.name])

    Visitor().visit(ast.parse(path.read_text(encoding="utf-8")))
    if name == "buccalmass.cli":  # cli imports each command's module by its name when it runs (cli._call)
        found |= {m for m in MODULES if m.startswith("buccalmass.commands.")}
    ancestors = {".".join(name.split(".")[:k]) for k in range(1, name.count(".") + 1)}
    return {m for m in found if m != name and m not in ancestors}


def _cycles(edges: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan's algorithm)."""
    index, low, stack, on, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(edges[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    sys.setrecursionlimit(max(sys.getrecursionlimit(), 10 * len(edges)))
    for v in sorted(edges):
        if v not in index:
            visit(v)
    return out


def test_the_graph_finds_a_planted_cycle():
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def test_no_import_cycles_but_the_known_ones():
    edges = {name: _imports(name, path) for name, path in MODULES.items()}
    for importer, imported in KNOWN:
        assert imported in edges[importer], f"known edge {importer} -> {imported} is gone: remove it from KNOWN"
        edges[importer].discard(imported)
    assert _cycles(edges) == []


def test_known_edges_still_close_their_cycle():
    """An entry of KNOWN stays only while it is needed: with it the cycle is there."""
    edges = {name: _imports(name, path) for name, path in MODULES.items()}
    cycles = _cycles(edges)
    for importer, imported in KNOWN:
        assert any(importer in c and imported in c for c in cycles), f"{importer} -> {imported} closes no cycle now"


def test_every_module_has_a_layer():
    names = [n for n, _ in LAYERS]
    assert {_module_name(ROOT / "fitting" / "search.py"), "buccalmass.plotting.fit"} <= set(MODULES)  # the map's names are modules
    assert [names[_layer(m)] for m in ("buccalmass.hinge", "buccalmass.control.run", "buccalmass.control.floquet",
                                       "buccalmass.validation.report", "buccalmass")] == [
        "model", "engine", "analysis", "presentation", "commands"]  # the longest matching entry wins
    for name in MODULES:
        _layer(name)  # raises for a module in no layer


def test_the_layering_finds_a_planted_upward_import():
    assert _upward({"buccalmass.muscle": {"buccalmass.solve"}, "buccalmass.solve": {"buccalmass.muscle"}}) == [
        "buccalmass.muscle (model) imports buccalmass.solve (engine)"]


def test_no_module_imports_from_a_higher_layer():
    edges = {name: _imports(name, path) for name, path in MODULES.items()}
    assert _upward(edges) == []


@pytest.mark.slow
def test_each_module_imports_alone():
    """A fresh interpreter imports each module by itself (no reliance on another module loaded
    first); two at a time (the machine's cores)."""
    from concurrent.futures import ThreadPoolExecutor

    env = {**os.environ, "PYTHONPATH": str(ROOT.parent)}

    def attempt(name):
        proc = subprocess.run([sys.executable, "-c", f"import {name}"], capture_output=True, text=True, timeout=600, env=env)
        return name, proc.returncode, (proc.stderr.strip().splitlines() or [""])[-1]

    with ThreadPoolExecutor(2) as pool:
        failed = [(name, last) for name, code, last in pool.map(attempt, sorted(MODULES)) if code != 0]
    assert failed == []
