"""Is the compiled model already built?  (numba's on-disk cache, ``@njit(cache=True)``)

The model's functions are compiled by numba on first use and cached on disk
beside the source (``__pycache__/*.nbi`` index and ``*.nbc`` data files).  A cold
cache (a fresh install, or after the source changed) costs tens of seconds on the
first command; :func:`cache_is_cold` lets the command line say so before it starts.

It reads each cached dispatcher's index the way numba does when it loads one
(numba's ``IndexDataCacheFile._load_index``, which returns an empty index when the
file is missing, from another numba version, or stale against the source file's
time stamp).  That is a private numba interface: if it is not there (another numba
version), the answer falls back to "are there index files at all".
"""

from __future__ import annotations

import importlib
import sys
from pathlib import Path
from typing import Iterable

__all__ = ["cache_is_cold", "engine_closure", "COMPILED_MODULES", "COLD_FRACTION"]


def engine_closure(root: str | Path | None = None) -> tuple[str, ...]:
    """The files of the package folder ``root`` (default this package) the compiled engine is
    built from, found from the source: the modules whose text has ``@njit`` functions and, transitively,
    every package module they import at module level (not those imported inside a function or
    under ``if TYPE_CHECKING``: compiled code sees only module-level names), and the package's
    ``__init__.py``.

    Parameters
    ----------
    root : str or pathlib.Path, optional
        A package folder; this package's when None.

    Returns
    -------
    tuple of str
        Paths relative to ``root``, sorted; what :data:`buccalmass.ENGINE_MODULES` lists.
    """
    import ast

    root = Path(root or Path(__file__).resolve().parent)
    files = {p.relative_to(root).as_posix(): p for p in root.rglob("*.py") if "__pycache__" not in p.parts}

    def module_file(parts: list[str]) -> str | None:
        for candidate in ("/".join(parts) + ".py", "/".join(parts + ["__init__"]) + ".py"):
            if candidate in files:
                return candidate
        return None

    def imported(rel: str) -> set[str]:
        here = rel.split("/")[:-1]  # the package of a module, or of an __init__ itself
        out = set()
        statements = list(ast.parse(files[rel].read_text(encoding="utf-8")).body)
        while statements:
            node = statements.pop()
            if isinstance(node, ast.If) and "TYPE_CHECKING" not in ast.unparse(node.test):
                statements += node.body + node.orelse
            elif isinstance(node, ast.Try):
                statements += node.body
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    base = here[: len(here) - (node.level - 1)] + (node.module.split(".") if node.module else [])
                elif (node.module or "").startswith("buccalmass"):
                    base = node.module.split(".")[1:]
                else:
                    continue
                for alias in node.names:
                    target = module_file(base + [alias.name]) or module_file(base)
                    if target:
                        out.add(target)
            elif isinstance(node, ast.Import):
                for alias in node.names:
                    if alias.name.startswith("buccalmass."):
                        target = module_file(alias.name.split(".")[1:])
                        if target:
                            out.add(target)
        return out

    todo = [rel for rel, p in files.items() if "@njit" in p.read_text(encoding="utf-8") and rel != "compiled.py"]
    seen = {"__init__.py"}
    while todo:
        rel = todo.pop()
        if rel not in seen:
            seen.add(rel)
            todo += sorted(imported(rel))
    return tuple(sorted(seen))

#: Modules holding ``@njit(cache=True)`` functions of the model (others are found once imported).
COMPILED_MODULES = (
    "buccalmass.geometry",
    "buccalmass.muscle",
    "buccalmass.hinge",
    "buccalmass.forces",
    "buccalmass.dynamics",
    "buccalmass.summary",
    "buccalmass.dopri",
    "buccalmass.solve",
)


def _dispatchers(modules: Iterable[str]):
    from numba.core.registry import CPUDispatcher

    seen = set()
    names = list(modules) + [m for m in sys.modules if m.startswith("buccalmass.")]
    for name in names:
        if name in seen:
            continue
        seen.add(name)
        try:
            module = importlib.import_module(name)
        except Exception:  # noqa: BLE001  a module that cannot be imported has nothing cached
            continue
        for value in vars(module).values():
            if isinstance(value, CPUDispatcher) and getattr(value, "__module__", None) == name:
                yield value


def _is_cold(dispatcher) -> bool:
    if dispatcher.signatures:  # compiled (or loaded) in this process already
        return False
    if dispatcher.targetoptions.get("inline") == "always":  # copied into its callers, never cached on its own
        return False
    if not dispatcher._can_compile:  # noqa: SLF001
        return False
    try:
        cache = dispatcher._cache  # noqa: SLF001  numba internals, see the module docstring
        index = cache._cache_file._load_index()  # noqa: SLF001
    except Exception:  # noqa: BLE001
        source = Path(dispatcher.py_func.__code__.co_filename)
        stem = f"{source.stem}.{dispatcher.py_func.__qualname__}"
        return not any((source.parent / "__pycache__").glob(f"{stem}-*.nbi"))
    if cache.__class__.__name__ == "NullCache":
        return False
    return not index


#: Fraction of the compiled functions without a cache entry above which the cache counts as cold.
#: Not 0: a few functions are never compiled on their own from a command (the full-output sampler
#: a summary-only command never calls, functions only tests call), so a warm cache still lacks them;
#: the ``inline="always"`` ones, copied into their callers, are not counted.
COLD_FRACTION = 0.25


def cache_is_cold(modules: Iterable[str] = COMPILED_MODULES) -> bool:
    """Whether the next command will spend tens of seconds compiling.

    Parameters
    ----------
    modules : iterable of str
        The modules whose compiled functions are looked at (default: the model's).

    Returns
    -------
    bool
        True if more than :data:`COLD_FRACTION` of their compiled functions have no usable cache
        entry on disk; False also when that cannot be told.
    """
    try:
        flags = [_is_cold(d) for d in _dispatchers(modules)]
    except Exception:  # noqa: BLE001  a question about speed must never stop a command
        return False
    return bool(flags) and sum(flags) > COLD_FRACTION * len(flags)
