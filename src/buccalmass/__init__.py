"""buccalmass: kinetic model of the Aplysia buccal mass (Sutton et al. 2004).

The one entry point is :func:`buccalmass.solve.simulate` (also ``buccalmass.simulate``).

Importing the package first points numba's on-disk cache at a folder keyed by a
hash of the source the compiled engine is built from (:data:`ENGINE_MODULES`, the modules
holding compiled functions and every module they import at module level, and
``data/parameters.toml``, whose table is the parameter record's layout),
``~/.cache/buccalmass/numba/<hash>``, unless the user has set ``NUMBA_CACHE_DIR``: an edit
of that source, or a changed parameter table, can never load machine code compiled from
other source, and an edit elsewhere (the command line, the explorer, the plots) keeps the
compiled engine (docs/numerics.md, "Compiled code").  :data:`ENGINE_MODULES` is a written
list, so computing the key reads 25 files and parses none; a test checks it against the
import closure found from the source (:func:`buccalmass.compiled.engine_closure`).
"""

from __future__ import annotations

import hashlib
import os
import sys
from pathlib import Path

__version__ = "0.1.0"
__all__ = ["simulate", "Tolerances", "SaveAt", "source_hash", "ENGINE_MODULES", "__version__"]

#: The source files the compiled engine is built from, relative to the package folder: every
#: module with ``@njit`` functions and every package module those import at module level (their
#: functions are inlined or called, their constants compiled in), transitively; and this file,
#: which holds the list.  The cache key (:func:`source_hash`) hashes these and the parameter table.
ENGINE_MODULES = (
    "__init__.py",
    "analysis/equilibria.py",
    "analysis/static.py",
    "checks.py",
    "control/kernel.py",
    "control/loads.py",
    "control/logic.py",
    "control/mode_field.py",
    "control/spec.py",
    "control/variational.py",
    "dopri.py",
    "dynamics.py",
    "errors.py",
    "forces.py",
    "geometry.py",
    "hinge.py",
    "muscle.py",
    "params.py",
    "schema.py",
    "solve.py",
    "solvers.py",
    "status.py",
    "stimulus.py",
    "summary.py",
    "threads.py",
    "timegrid.py",
)


def source_hash(root: str | Path | None = None) -> str:
    """Hex digest (16 characters) of the compiled engine's source: the files of
    :data:`ENGINE_MODULES` and data/parameters.toml; a missing file counts as empty.

    Parameters
    ----------
    root : str or pathlib.Path, optional
        A package folder; this package's when None.

    Returns
    -------
    str
        The first 16 hex digits of the SHA-256 of those files (names and contents).
    """
    root = Path(root or Path(__file__).resolve().parent)
    digest = hashlib.sha256()
    for rel in ENGINE_MODULES + ("data/parameters.toml",):
        path = root / rel
        digest.update(rel.encode())
        digest.update(path.read_bytes() if path.is_file() else b"")
    return digest.hexdigest()[:16]


def _set_numba_cache_dir() -> None:
    """Key numba's cache by :func:`source_hash`, before any function is compiled."""
    if os.environ.get("NUMBA_CACHE_DIR"):
        return  # the user's choice wins
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    path = str(base / "buccalmass" / "numba" / source_hash())
    os.environ["NUMBA_CACHE_DIR"] = path
    if "numba" in sys.modules:  # numba read its configuration already: tell it too
        sys.modules["numba"].config.CACHE_DIR = path


_set_numba_cache_dir()


def __getattr__(name: str):
    # lazy: ``import buccalmass`` stays cheap (the CLI's --help, the parameter table)
    if name in ("simulate", "Tolerances", "SaveAt"):
        from . import solve

        return getattr(solve, name)
    raise AttributeError(f"module 'buccalmass' has no attribute {name!r}")
