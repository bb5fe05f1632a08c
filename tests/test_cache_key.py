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
