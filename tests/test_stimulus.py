"""Stimulus tables, CSV reading and the inline pulse form."""

import numpy as np
import pytest

from buccalmass.errors import InputError
from buccalmass.stimulus import Stimulus, parse_pulses, read_stimulus_csv, square_pulses


def test_piecewise_constant_lookup():
    s = square_pulses(i2=[(20.0, 1.0, 2.0)])
    f2, f13 = s.frequencies_at(np.array([0.5, 1.0, 1.5, 2.0, 3.0]))
    assert f2.tolist() == [0.0, 20.0, 20.0, 0.0, 0.0] and f13.tolist() == [0.0] * 5


def test_pulses_overlap_and_format():
    with pytest.raises(InputError, match="overlap"):
        parse_pulses("i2=20@0-5;i2=10@4-6")
    with pytest.raises(InputError, match="cannot read"):
        parse_pulses("i3=20@0-5")
    with pytest.raises(InputError, match="start < end"):
        parse_pulses("i2=20@5-1")
    with pytest.raises(InputError, match="pulse 2 is empty"):
        parse_pulses("i2=20@0-5;;i1i3=20@3-8")
    with pytest.raises(InputError, match="cannot read"):
        parse_pulses("i2=20@0-{end}")  # placeholders belong to a sweep's template only


@pytest.mark.parametrize(
    "content, message",
    [
        ("time_s,i2_hz\n0,1\n", "missing column 'i1i3_hz'"),
        ("time_s,i2_hz,i1i3_hz\n0,abc,0\n", "row 1, column i2_hz: 'abc' is not a finite number"),
        ("time_s,i2_hz,i1i3_hz\n0,1,0\n1,nan,0\n", "row 2, column i2_hz"),
        ("time_s,i2_hz,i1i3_hz\n0,-1,0\n", "i2_hz must be >= 0 Hz, row 1"),
        ("time_s,i2_hz,i1i3_hz\n0,1,0\n2,1,0\n1,1,0\n", "time_s must increase, row 3"),
        ("", "empty"),
        ("time_s,i2_hz,i1i3_hz\n", "no data rows"),
    ],
)
def test_bad_stimulus_files(tmp_path, content, message):
    path = tmp_path / "stim.csv"
    path.write_text(content)
    with pytest.raises(InputError, match=message) as info:
        read_stimulus_csv(path)
    assert str(path) in str(info.value) and "\n" not in str(info.value)


def test_csv_round_trip_full_precision(tmp_path):
    s = Stimulus([0.0, 1 / 3, 2.0], [20.0, np.pi, 0.0], [0.0, np.e, 1e-17])
    s.write_csv(tmp_path / "s.csv")
    r = read_stimulus_csv(tmp_path / "s.csv")
    for name in ("time_s", "i2_hz", "i1i3_hz"):
        assert np.array_equal(getattr(r, name), getattr(s, name))
