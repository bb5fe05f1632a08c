"""Parameter table: units, sources, validation, printed values."""

import json

import numpy as np

import pytest

from buccalmass.errors import InputError
from buccalmass.params import PARAMETER_NAMES, SPECS, Parameters


def test_every_parameter_has_unit_symbol_source():
    for spec in SPECS.values():
        assert spec.unit and spec.symbol and spec.source


def test_printed_differs_only_where_documented():
    d, p = Parameters.default(), Parameters.printed()
    differ = {n for n in PARAMETER_NAMES if d[n] != p[n]}
    assert differ == {"activation_rate_constant", "hinge_a1", "hinge_f2", "i1i3_activation_floor"}
    for n in differ:
        assert "Table 1 prints" in SPECS[n].source or "eq 6b prints" in SPECS[n].source


@pytest.mark.parametrize(
    "text, message",
    [
        ("sphere_mass=-1", "sphere_mass must be > 0 kg"),
        ("sphere_radius=0", "sphere_radius must be > 0 m"),
        ("spere_radius=1", "did you mean sphere_radius"),
        ("sphere_radius", "expected NAME=VALUE"),
        ("sphere_radius=abc", "is not a number"),
        ("sphere_radius=nan", "not a finite number"),
    ],
)
def test_bad_assignments(text, message):
    from buccalmass.commands.common import parse_set

    with pytest.raises(InputError, match=message):
        parse_set([text])


def test_replace_is_a_validated_copy():
    p = Parameters.default()
    q = p.replace(i2_max_force=0.72)
    assert q["i2_max_force"] == 0.72 and p["i2_max_force"] == 0.24
    with pytest.raises(ValueError):
        p.values[0] = 1.0  # read-only


def test_parameter_files(tmp_path):
    good = tmp_path / "p.json"
    good.write_text(json.dumps({"i2_max_force": {"value": 0.5}, "sphere_mass": 2e-3}))
    q = Parameters.from_file(good)
    assert (q["i2_max_force"], q["sphere_mass"]) == (0.5, 2e-3)
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(InputError, match="malformed parameter file"):
        Parameters.from_file(bad)
    toml = tmp_path / "p.toml"
    toml.write_text("ring_mass = -3\n")
    with pytest.raises(InputError, match="ring_mass must be > 0"):
        Parameters.from_file(toml)


def test_table_json_round_trip():
    table = Parameters.default().table()
    assert set(table) == set(PARAMETER_NAMES)
    assert json.loads(json.dumps(table))["sphere_radius"] == {"value": 0.005, "unit": "m", "symbol": "R", "source": SPECS["sphere_radius"].source}


def _reordered_table(text: str) -> str:
    """The parameter table with its entries in reverse order (values unchanged)."""
    head, *blocks = text.split("\n[")
    return "\n[".join([head] + [b.rstrip("\n") + "\n" for b in reversed(blocks)])


def test_reordered_table_gives_another_compiled_signature():
    import numba

    from buccalmass.params import PARAMETER_DTYPE

    reordered = np.dtype([(name, np.float64) for name in reversed(PARAMETER_NAMES)], align=True)
    assert numba.typeof(np.zeros(1, PARAMETER_DTYPE)[0]) != numba.typeof(np.zeros(1, reordered)[0])


def test_source_hash_follows_the_source_and_the_table(tmp_path):
    import shutil
    from pathlib import Path

    import buccalmass

    pkg = tmp_path / "buccalmass"
    shutil.copytree(Path(buccalmass.__file__).parent, pkg, ignore=shutil.ignore_patterns("__pycache__"))
    first = buccalmass.source_hash(pkg)
    assert first == buccalmass.source_hash()  # same files, same key
    table = pkg / "data" / "parameters.toml"
    table.write_text(_reordered_table(table.read_text()))
    second = buccalmass.source_hash(pkg)
    (pkg / "summary.py").write_text((pkg / "summary.py").read_text() + "\n# edited\n")
    assert len({first, second, buccalmass.source_hash(pkg)}) == 3


@pytest.mark.slow
def test_reordered_table_gives_the_same_answer_with_the_cache_kept(tmp_path):
    # issue 9: with parameters read by position, swapping two entries of the table and
    # re-running with numba's cache kept gave a bite peak of 0.5587 instead of 0.5673 BML.
    # Here the cache folder is fixed (a user-set NUMBA_CACHE_DIR, so the source-keyed folder
    # does not help) and the table is reordered in place, the .py files untouched.
    import os
    import shutil
    import subprocess
    import sys
    from pathlib import Path

    import buccalmass

    root = tmp_path / "pkg"
    shutil.copytree(Path(buccalmass.__file__).parent, root / "buccalmass", ignore=shutil.ignore_patterns("__pycache__"))
    env = {**os.environ, "PYTHONPATH": str(root), "NUMBA_CACHE_DIR": str(tmp_path / "numba-cache")}
    code = (
        "from buccalmass import simulate; from buccalmass.stimulus import parse_pulses; "
        "r = simulate(parse_pulses('i2=20@0-5;i1i3=20@3-8.5'), form='quasi-static', solver=__import__('buccalmass.solvers').solvers.DOP853()); "
        "print(repr(float(r.peak_protraction_bml)))"
    )

    def bite() -> float:
        out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
        return float(out.stdout.strip().splitlines()[-1])

    before = bite()  # compiles and fills the cache
    table = root / "buccalmass" / "data" / "parameters.toml"
    table.write_text(_reordered_table(table.read_text()))
    after, again = bite(), bite()  # the cache is kept
    assert abs(after - before) < 1e-12 and again == after
    assert before == pytest.approx(0.5684, abs=1e-4)  # measured from this code (issue 9's bite, DOP853 rtol 1e-7; 0.5684 since issue 8's I1/I3 rest state a = 0)
