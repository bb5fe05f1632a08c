"""The compiled engine's cache key follows the engine's source only (buccalmass.source_hash)."""

import shutil
from pathlib import Path

import buccalmass
from buccalmass.compiled import engine_closure


def _copy(tmp_path) -> Path:
    pkg = tmp_path / "buccalmass"
    shutil.copytree(Path(buccalmass.__file__).parent, pkg, ignore=shutil.ignore_patterns("__pycache__"))
    return pkg


def _edit(path: Path) -> None:
    path.write_text(path.read_text() + "\n# edited\n")


def test_the_listed_engine_modules_are_the_import_closure_of_the_compiled_code():
    # the written list (read at every import) against the closure found by parsing the source
    assert tuple(sorted(buccalmass.ENGINE_MODULES)) == engine_closure()


def test_editing_a_module_the_engine_does_not_use_keeps_the_key(tmp_path):
    pkg = _copy(tmp_path)
    key = buccalmass.source_hash(pkg)
    assert key == buccalmass.source_hash()  # same files, same key
    for rel in ("explorer/app.py", "cli.py", "plotting/fig6.py", "movie.py",
                "io.py", "provenance.py", "control/run.py", "sweeps/run.py", "reproduce.py"):
        assert rel not in buccalmass.ENGINE_MODULES
        _edit(pkg / rel)
        assert buccalmass.source_hash(pkg) == key, rel
    assert engine_closure(pkg) == engine_closure()  # none of those edits changed what the engine imports


def test_editing_an_engine_module_or_the_table_changes_the_key(tmp_path):
    pkg = _copy(tmp_path)
    keys = {buccalmass.source_hash(pkg)}
    for rel in ("dynamics.py", "control/kernel.py", "status.py", "data/parameters.toml"):
        _edit(pkg / rel)
        keys.add(buccalmass.source_hash(pkg))
    assert len(keys) == 5


_COMPILES = (
    "import sys\n"
    "from numba.core import event\n"
    "import buccalmass\n"
    "from buccalmass import muscle\n"
    "with event.install_recorder('numba:compile') as rec:\n"
    "    muscle.active_fraction(0.5, 0.1)\n"
    "print(sum(1 for _, ev in rec.buffer if ev.is_start), buccalmass.source_hash())\n"
)


def _compiles(pkg: Path, xdg: Path) -> tuple[int, str]:
    """(functions numba compiled, cache key) in a fresh process importing the package copy ``pkg``,
    its compiled cache in the default place under ``xdg`` (``NUMBA_CACHE_DIR`` unset)."""
    import os
    import subprocess
    import sys

    env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", "PYTHONPATH")}
    env.update(PYTHONPATH=str(pkg.parent), XDG_CACHE_HOME=str(xdg))
    done = subprocess.run([sys.executable, "-c", _COMPILES], env=env, capture_output=True, text=True, timeout=300, cwd=pkg.parent)
    assert done.returncode == 0, done.stderr
    count, key = done.stdout.split()
    return int(count), key


def test_the_compiled_cache_stays_valid_after_editing_a_module_the_engine_does_not_use(tmp_path):
    # numba itself loads the machine code (no compile event), not only the key staying the same
    pkg, xdg = _copy(tmp_path), tmp_path / "xdg"
    first, key = _compiles(pkg, xdg)
    assert first >= 1  # an empty cache: compiled
    assert (xdg / "buccalmass" / "numba" / key).is_dir()
    assert _compiles(pkg, xdg) == (0, key)  # filled: loaded
    for rel in ("cli.py", "explorer/app.py", "io.py", "control/run.py"):
        _edit(pkg / rel)
    assert _compiles(pkg, xdg) == (0, key)  # still loaded from the same cache
    _edit(pkg / "muscle.py")
    again, new_key = _compiles(pkg, xdg)
    assert new_key != key and again >= 1  # an engine edit: a new cache, compiled again
