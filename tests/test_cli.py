"""The command line: outputs, and one-line errors with exit code 2 and no file left behind."""

import json
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

from cli_helpers import run_cli as run

REQUIRED = ["time_s", "x_m", "x_bml", "y_m", "r_m", "act_i2", "act_i1i3", "f_i2_n", "f_i1i3_n", "f_hinge_n"]




def test_simulate_stimulus_file(tmp_path, capsys):
    stim = tmp_path / "stim.csv"
    stim.write_text("time_s,i2_hz,i1i3_hz\n0,20,0\n3,20,20\n5,0,20\n")
    out = tmp_path / "run.csv"
    code, text, _ = run(["simulate", "--stimulus", str(stim), "--out", str(out), "--duration", "8.5", "--quasi-static"], capsys)
    assert code == 0 and "peak protraction" in text
    frame = pd.read_csv(out)
    assert list(frame.columns[: len(REQUIRED)]) == REQUIRED
    assert frame.time_s.iloc[-1] == 8.5  # --duration
    assert frame.x_bml.max() > 0.53  # the bite protocol reaches biting


def test_csv_keeps_full_precision(tmp_path, capsys):
    out = tmp_path / "run.csv"
    assert run(["simulate", "--pulses", "i2=20@0-2", "--out", str(out), "--quasi-static"], capsys)[0] == 0
    nc = tmp_path / "run.nc"
    assert run(["simulate", "--pulses", "i2=20@0-2", "--out", str(nc), "--quasi-static"], capsys)[0] == 0
    import xarray as xr

    ds = xr.open_dataset(nc)
    frame = pd.read_csv(out, float_precision="round_trip")  # exact on every pandas (2.1 parses the last digit approximately by default)
    assert np.array_equal(frame.x_m.values, ds.x_m.values)  # bit-identical through the CSV
    assert ds.x_m.attrs["units"] == "m"


def test_default_duration_is_the_stimulus(tmp_path, capsys):
    out = tmp_path / "run.csv"
    run(["simulate", "--pulses", "i2=20@0-1.5", "--out", str(out), "--quasi-static"], capsys)
    assert pd.read_csv(out).time_s.iloc[-1] == 1.5


BAD_FILES = {
    "missing column": ("time_s,i2_hz\n0,20\n", "missing column 'i1i3_hz'"),
    "text": ("time_s,i2_hz,i1i3_hz\n0,fast,0\n", "row 1, column i2_hz"),
    "nan": ("time_s,i2_hz,i1i3_hz\n0,20,0\n1,NaN,0\n", "row 2, column i2_hz"),
    "negative": ("time_s,i2_hz,i1i3_hz\n0,20,-5\n", "i1i3_hz must be >= 0 Hz, row 1"),
    "not increasing": ("time_s,i2_hz,i1i3_hz\n0,20,0\n1,0,0\n1,5,0\n", "time_s must increase, row 3"),
    "empty": ("", "empty"),
}


@pytest.mark.parametrize("case", sorted(BAD_FILES))
def test_bad_stimulus_file(tmp_path, capsys, case):
    content, message = BAD_FILES[case]
    stim = tmp_path / "stim.csv"
    stim.write_text(content)
    out = tmp_path / "run.csv"
    code, _, err = run(["simulate", "--stimulus", str(stim), "--out", str(out)], capsys)
    assert code == 2
    assert message in err and str(stim) in err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert not out.exists() and not list(tmp_path.glob(".run.csv*"))


@pytest.mark.parametrize(
    "assignment, message",
    [("nonsense=1", "unknown parameter 'nonsense'"), ("sphere_mass=-1", "sphere_mass must be > 0"), ("sphere_radius=0", "sphere_radius must be > 0")],
)
def test_bad_set(tmp_path, capsys, assignment, message):
    out = tmp_path / "run.csv"
    code, _, err = run(["simulate", "--pulses", "i2=20@0-1", "--set", assignment, "--out", str(out)], capsys)
    assert code == 2 and message in err and err.count("\n") == 1
    assert not out.exists()


def test_set_changes_the_run(tmp_path, capsys):
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    run(["simulate", "--pulses", "i2=20@0-3", "--out", str(a), "--quasi-static"], capsys)
    run(["simulate", "--pulses", "i2=20@0-3", "--out", str(b), "--quasi-static", "--set", "i2_max_force=0.72"], capsys)
    assert pd.read_csv(b).x_bml.max() > pd.read_csv(a).x_bml.max()


def test_params_json(capsys):
    code, text, _ = run(["params", "--json"], capsys)
    table = json.loads(text)
    assert code == 0 and table["sphere_radius"]["unit"] == "m" and "source" in table["hinge_f2"]


def test_usage_error_exit_code(capsys):
    code, _, err = run(["simulate", "--out", "x.csv", "--duration", "abc", "--pulses", "i2=1@0-1"], capsys)
    assert code == 2 and "Traceback" not in err


def test_entry_point_in_a_new_process(tmp_path):
    stim = tmp_path / "stim.csv"
    stim.write_text("time_s,i2_hz,i1i3_hz\n0,20,0\n1,nan,0\n")
    out = tmp_path / "run.csv"
    proc = subprocess.run(
        [sys.executable, "-m", "buccalmass.cli", "simulate", "--stimulus", str(stim), "--out", str(out)],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 2
    assert proc.stderr.startswith("buccalmass: error:") and proc.stderr.count("\n") == 1
    assert not out.exists()


def test_equilibria_command(capsys):
    code, text, _ = run(["equilibria", "--i2", "0", "--i1i3", "0.8", "--json"], capsys)
    report = json.loads(text)
    assert code == 0
    assert [e["stability"] for e in report["equilibria"]] == ["stable", "unstable", "stable"]  # paper Fig 7c


@pytest.mark.parametrize("args, message", [(["--i2", "1.5", "--i1i3", "0"], "between 0 and 1"), (["--i2", "abc", "--i1i3", "0"], "not a number"), (["--i2", "0", "--i1i3", "-0.1"], "between 0 and 1")])
def test_equilibria_bad_arguments(capsys, args, message):
    code, _, err = run(["equilibria", *args], capsys)
    assert code == 2 and message in err and err.count("\n") == 1


@pytest.mark.parametrize("grid, message", [("0", "at least 2"), ("ten", "whole numbers"), ("", "whole numbers")])
def test_timing_map_bad_grid(tmp_path, capsys, grid, message):
    code, _, err = run(["timing-map", "--out", str(tmp_path / "tm"), "--grid", grid], capsys)
    assert code == 2 and message in err
    assert not (tmp_path / "tm" / "timing_map.nc").exists()


def test_recording_path_end_to_end(tmp_path, capsys):
    # synth -> (Neo's .mat reader) -> convert and simulate --recording give the same stimulus
    rec = tmp_path / "bite.mat"
    assert run(["synth", "--behavior", "bite", "--seed", "3", "--out", str(rec)], capsys)[0] == 0
    stim, plot = tmp_path / "stim.csv", tmp_path / "spikes.png"
    code, text, _ = run(["convert", str(rec), "--emg", "I2_EMG", "--eng", "BN2_ENG", "--out", str(stim), "--plot", str(plot)], capsys)
    assert code == 0 and "large" in text and plot.stat().st_size > 0
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    run(["simulate", "--stimulus", str(stim), "--out", str(a), "--quasi-static"], capsys)
    run(["simulate", "--recording", str(rec), "--emg", "I2_EMG", "--eng", "BN2_ENG", "--out", str(b), "--quasi-static"], capsys)
    assert np.array_equal(pd.read_csv(a).x_m.values, pd.read_csv(b).x_m.values)


def test_bad_recording(tmp_path, capsys):
    rec = tmp_path / "rec.csv"
    run(["synth", "--behavior", "swallow", "--seed", "1", "--out", str(rec)], capsys)
    out = tmp_path / "run.csv"
    code, _, err = run(["simulate", "--recording", str(rec), "--emg", "I2_EMG", "--eng", "nope", "--out", str(out)], capsys)
    assert code == 2 and "nope" in err and str(rec) in err and err.count("\n") == 1
    assert not out.exists()


def test_solver_failure_is_one_line_and_leaves_no_file(tmp_path, capsys, monkeypatch):
    from buccalmass import solvers

    def broken(self, problem):
        raw = solvers._raw(problem, np.full((problem.n, problem.time.size, 5), np.nan))
        return raw

    monkeypatch.setattr(solvers.Radau, "solve", broken)
    out = tmp_path / "run.csv"
    code, _, err = run(["simulate", "--pulses", "i2=20@0-1", "--out", str(out)], capsys)
    assert code == 2 and "not finite" in err and err.count("\n") == 1
    assert not out.exists()


@pytest.mark.parametrize(
    "argv, message",
    [
        (["simulate", "--pulses", "i2=20@0-1", "--out", "/dev/null/x.csv"], "cannot create its folder"),
        (["reproduce", "--out", "/dev/null/x"], "cannot create the folder"),
        (["simulate", "--pulses", "i2=20@0-1e9", "--out", "{tmp}/r.csv"], "output samples"),
        (["simulate", "--pulses", "i2=20@0-1", "--dt", "1e-9", "--out", "{tmp}/r.csv"], "output samples"),
        (["simulate", "--pulses", "i2=1e308@0-1", "--out", "{tmp}/r.csv"], "between 0 and 1000 Hz"),
        (["simulate", "--pulses", "i2=20@0-1", "--set", "ring_volume=1e-3", "--out", "{tmp}/r.csv"], "ring_volume must be <= 1e-05"),
        (["simulate", "--pulses", "i2=20@0-1", "--set", "length_tension_g4=0", "--out", "{tmp}/r.csv"], "length_tension_g4 must be > 0, got 0"),
        (["convert", "{tmp}/rec.csv", "--emg", "I2_EMG", "--eng", "BN2_ENG", "--out", "{tmp}/s.csv", "--plot", "{tmp}/p.txt"], "--plot"),
    ],
)
def test_bad_outputs_and_limits_fail_before_any_work(tmp_path, capsys, argv, message):
    (tmp_path / "rec.csv").write_text("time_s,I2_EMG,BN2_ENG\n0,0,0\n")
    argv = [a.replace("{tmp}", str(tmp_path)) for a in argv]
    code, _, err = run(argv, capsys)
    assert code == 2 and message in err and err.count("\n") == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rec.csv"]  # nothing written


def test_output_may_not_overwrite_the_input(tmp_path, capsys):
    stim = tmp_path / "stim.csv"
    stim.write_text("time_s,i2_hz,i1i3_hz\n0,20,0\n1,0,0\n")
    code, _, err = run(["simulate", "--stimulus", str(stim), "--out", str(stim)], capsys)
    assert code == 2 and "also an input" in err
    assert stim.read_text() == "time_s,i2_hz,i1i3_hz\n0,20,0\n1,0,0\n"


def test_one_row_stimulus_needs_a_duration(tmp_path, capsys):
    stim = tmp_path / "stim.csv"
    stim.write_text("time_s,i2_hz,i1i3_hz\n0,20,0\n")
    code, _, err = run(["simulate", "--stimulus", str(stim), "--out", str(tmp_path / "r.csv")], capsys)
    assert code == 2 and "give a duration" in err
    code, _, _ = run(["simulate", "--stimulus", str(stim), "--duration", "1", "--quasi-static", "--out", str(tmp_path / "r.csv")], capsys)
    assert code == 0


def test_output_files_get_the_usual_permissions(tmp_path, capsys):
    import os

    out = tmp_path / "r.csv"
    run(["simulate", "--pulses", "i2=20@0-0.5", "--quasi-static", "--out", str(out)], capsys)
    mask = os.umask(0)
    os.umask(mask)
    assert out.stat().st_mode & 0o777 == 0o666 & ~mask


def test_bifurcation_command(tmp_path, capsys):
    import xarray as xr

    code, _, _ = run(["bifurcation", "--out", str(tmp_path), "--levels", "0,0.8"], capsys)
    assert code == 0 and (tmp_path / "bifurcation.png").stat().st_size > 0
    ds = xr.open_dataset(tmp_path / "bifurcation_i1i3.nc")
    assert ds.sizes["fold"] >= 1  # I1/I3's bistability appears through a fold (paper Fig 7c)
    code, _, err = run(["bifurcation", "--out", str(tmp_path / "b"), "--levels", "x"], capsys)
    assert code == 2 and "not a number" in err
