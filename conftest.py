"""Collection rules for the whole repository (tests/conftest.py has the tests' fixtures).

``--doctest-modules`` (pyproject.toml) imports every module under src/ to look for examples,
on every pytest-xdist worker.  A module whose source has no ``>>>`` has none, so it is not
imported for that: the modules with examples are still all collected, and the tests import
the rest where they use them.  (Both workers importing the whole package took about 2 s of
each worker's start, 1 s of it the explorer's Panel; docs/performance.md, "The test suite".)
"""

from pathlib import Path

SRC = Path(__file__).resolve().parent / "src"


def pytest_ignore_collect(collection_path: Path, config):
    if collection_path.suffix == ".py" and SRC in collection_path.resolve().parents:
        return ">>>" not in collection_path.read_text(encoding="utf-8")
    return None  # everything else: pytest's own rules
