"""Atomic output: files and folders appear whole or not at all (buccalmass.io)."""

import pytest

from buccalmass.errors import InputError
from buccalmass.io import atomic_directory, atomic_path, check_writable
from buccalmass.signals import Interrupted


def test_atomic_directory_moves_a_new_folder_into_place(tmp_path):
    out = tmp_path / "a" / "b"
    with atomic_directory(out) as tmp:
        assert tmp.parent == out.parent and not out.exists()
        (tmp / "x.txt").write_text("x")
        (tmp / "sub").mkdir()
        (tmp / "sub" / "y.txt").write_text("y")
    assert (out / "x.txt").read_text() == "x" and (out / "sub" / "y.txt").read_text() == "y"
    assert sorted(p.name for p in out.parent.iterdir()) == ["b"]


def test_atomic_directory_replaces_its_files_and_keeps_others(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "report.md").write_text("old")
    (out / "mine.txt").write_text("the user's")
    (out / "sub").mkdir()
    (out / "sub" / "old.txt").write_text("old")
    with atomic_directory(out) as tmp:
        (tmp / "report.md").write_text("new")
        (tmp / "sub").mkdir()
        (tmp / "sub" / "new.txt").write_text("new")
    assert (out / "report.md").read_text() == "new" and (out / "mine.txt").read_text() == "the user's"
    assert sorted(p.name for p in (out / "sub").iterdir()) == ["new.txt"]  # a folder is replaced whole
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]
    assert sorted(p.name for p in out.iterdir()) == ["mine.txt", "report.md", "sub"]


@pytest.mark.parametrize("error", [RuntimeError("boom"), Interrupted()])
def test_atomic_directory_leaves_nothing_on_failure(tmp_path, error):
    previous = tmp_path / "kept"
    previous.mkdir()
    (previous / "report.md").write_text("complete")
    for out in (tmp_path / "new" / "deeper", previous):
        with pytest.raises(type(error)):
            with atomic_directory(out) as tmp:
                (tmp / "report.md").write_text("half")
                raise error
    assert sorted(p.name for p in tmp_path.iterdir()) == ["kept"]  # "new/" created for it is gone too
    assert (previous / "report.md").read_text() == "complete"


def test_atomic_path_removes_the_folders_it_made_on_failure(tmp_path):
    with pytest.raises(Interrupted):
        with atomic_path(tmp_path / "d" / "e" / "f.csv") as tmp:
            tmp.write_text("half")
            raise Interrupted()
    assert list(tmp_path.iterdir()) == []


def test_check_writable_creates_nothing(tmp_path):
    check_writable(tmp_path / "new" / "x.csv")
    check_writable(tmp_path / "newdir", directory=True)
    assert list(tmp_path.iterdir()) == []
    (tmp_path / "file").write_text("")
    with pytest.raises(InputError, match="exists and is not a folder"):
        check_writable(tmp_path / "file", directory=True)
    with pytest.raises(InputError, match="cannot create its folder"):
        check_writable(tmp_path / "file" / "x.csv")


def test_atomic_directory_on_the_current_folder(tmp_path, monkeypatch):
    work = tmp_path / "work"
    work.mkdir()
    (work / "mine.txt").write_text("the user's")
    monkeypatch.chdir(work)
    with atomic_directory(".") as tmp:
        assert tmp.parent == tmp_path  # beside the folder, not inside it
        (tmp / "report.md").write_text("new")
    assert sorted(p.name for p in work.iterdir()) == ["mine.txt", "report.md"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["work"]


def test_jsonable_gives_strict_json_of_numpy_results():
    import json

    import numpy as np

    from buccalmass.io import jsonable

    value = {1: np.float64("nan"), "a": (np.int64(2), np.bool_(True), np.float32(0.5), float("inf"))}
    out = jsonable(value)
    # expected by hand: keys made str, tuples made lists, NumPy scalars Python ones, NaN/inf None
    assert out == {"1": None, "a": [2, True, 0.5, None]}
    assert [type(v) for v in out["a"][:3]] == [int, bool, float]
    json.dumps(out, allow_nan=False)  # strict JSON: raises on NaN/inf left in
