"""The error contract: each bad value exits 2 with ONE line that names the option (in
the user's words) and leaves nothing behind (some cases in real subprocesses, the rest in this
process, which is faster and checks the same); provenance, --version, --help."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import buccalmass

SRC = str(Path(__file__).resolve().parents[1] / "src")
ENV = {**os.environ, "PYTHONPATH": SRC}

# argv, text the one line must contain; {d} is the case's own scratch folder
BAD = {
    "seed": (["synth", "--seed", "-1", "--behaviour", "bite", "--out", "{d}/o/x.csv"], "--seed -1"),
    "duration-text": (["simulate", "--duration", "abc", "--pulses", "i2=1@0-1", "--out", "{d}/o/x.csv"], "--duration 'abc': not a number"),
    "duration-negative": (["simulate", "--duration", "-1", "--pulses", "i2=1@0-1", "--out", "{d}/o/x.csv"], "--duration must be a positive number of seconds"),
    "dt-zero": (["simulate", "--dt", "0", "--pulses", "i2=1@0-1", "--out", "{d}/o/x.csv"], "--dt: dt (output sample spacing) must be a positive number"),
    "rtol-negative": (["simulate", "--rtol", "-1", "--pulses", "i2=1@0-1", "--out", "{d}/o/x.csv"], "--rtol: tolerance rtol must be between"),
    "params-folder": (["simulate", "--params", "{d}/folder", "--pulses", "i2=1@0-1", "--out", "{d}/o/x.csv"], "is a folder"),
    "missing-out": (["simulate", "--pulses", "i2=1@0-1"], "--out is required"),
    "behaviour": (["synth", "--behavior", "Bite", "--out", "{d}/o/x.csv"], "--behavior 'Bite': is not one of 'bite', 'swallow'"),
    "pulses": (["simulate", "--pulses", "i2=abc", "--out", "{d}/newdir/o.csv"], "--pulses"),
    "folder-stimulus": (["simulate", "--stimulus", "{d}/folder", "--out", "{d}/o/x.csv"], "is a folder"),
    "short-row": (["simulate", "--stimulus", "{d}/short.csv", "--out", "{d}/o/x.csv"], "row 2 is short: no value in column i1i3_hz"),
    "no-header": (["simulate", "--stimulus", "{d}/nohead.csv", "--out", "{d}/o/x.csv"], "has no header line"),
    "reproduce-set": (["reproduce", "--set", "nonsense=1", "--out", "{d}/o"], "--set unknown parameter 'nonsense'"),
    "reproduce-params": (["reproduce", "--params", "{d}/bad.json", "--out", "{d}/o"], "bad.json: malformed parameter file"),
    "timing-map-grid": (["timing-map", "--grid", "ten", "--out", "{d}/o"], "--grid 'ten'"),
    "bifurcation-levels": (["bifurcation", "--levels", "2", "--out", "{d}/o"], "--levels 2"),
    "recording-no-header": (["convert", "{d}/nohead.csv", "--emg", "I2_EMG", "--eng", "BN2_ENG", "--out", "{d}/o/s.csv"], "has no header line"),
    "recording-short-row": (["convert", "{d}/shortrec.csv", "--emg", "I2_EMG", "--eng", "BN2_ENG", "--out", "{d}/o/s.csv"], "row 2 is short: no value in column 'BN2_ENG'"),
    "recording-folder": (["simulate", "--recording", "{d}/folder", "--emg", "I2_EMG", "--eng", "BN2_ENG", "--out", "{d}/o/s.csv"], "is a folder"),
    "slow-recording": (["convert", "{d}/rec1k.csv", "--emg", "I2_EMG", "--eng", "BN2_ENG", "--out", "{d}/o/s.csv"], "needs at least 4000 Hz"),
    # runaway sizes, refused before any work (buccalmass.budget): 8.5e6 samples
    "dt-memory-csv": (["simulate", "--pulses", "i2=20@0-5;i1i3=20@3-8.5", "--quasi-static", "--dt", "1e-6", "--out", "{d}/o/x.csv"],
                      "8,500,001 samples, about 13.6 GB of memory for the .csv output (--max-memory 1 GB)"),
    "dt-memory-nc": (["simulate", "--pulses", "i2=20@0-5;i1i3=20@3-8.5", "--quasi-static", "--dt", "1e-6", "--out", "{d}/o/x.nc"],
                     "raise --max-memory (e.g. --max-memory 3GB)"),
    "dt-memory-closed-loop": (["simulate", "--controller", "boolean-bite", "--duration", "5", "--dt", "1e-6", "--out", "{d}/o/x.nc"],
                              "raise --max-memory"),
    "max-memory-text": (["simulate", "--pulses", "i2=20@0-5", "--max-memory", "lots", "--out", "{d}/o/x.nc"], "--max-memory 'lots': expected a size"),
    "dt-coarse": (["simulate", "--pulses", "i2=20@0-5", "--dt", "100", "--out", "{d}/o/x.csv"],
                  "--dt 100 s gives 2 samples over 5 s: the peak protraction and its time are read from the samples"),
    "pulses-empty-segment": (["simulate", "--pulses", "i2=20@0-5;;i1i3=20@3-8", "--out", "{d}/o/x.csv"], "--pulses pulse 2 is empty"),
    "pulses-trailing-separator": (["simulate", "--pulses", "i2=20@0-5;", "--out", "{d}/o/x.csv"], "--pulses pulse 2 is empty"),
    "pulses-undefined-number": (["simulate", "--pulses", "i2=1_0@0-5", "--out", "{d}/o/x.csv"], "--pulses cannot read 'i2=1_0@0-5'"),
    "animate-fps-zero": (["animate", "--pulses", "i2=20@0-5", "--fps", "0", "--out", "{d}/m.gif"], "--fps must be a positive number"),
    "animate-duration": (["animate", "--pulses", "i2=20@0-5", "--duration", "10000", "--out", "{d}/m.gif"], "the movie would have 250000 frames"),
    "animate-dpi": (["animate", "--pulses", "i2=20@0-5", "--dpi", "1", "--out", "{d}/m.gif"], "--dpi must be a whole number from 20 to 400"),
    "animate-empty-segment": (["animate", "--pulses", "i2=20@0-5;;i1i3=20@3-8", "--out", "{d}/m.gif"], "--pulses pulse 2 is empty"),
}

INPUTS = {"folder", "short.csv", "nohead.csv", "bad.json", "rec1k.csv", "shortrec.csv"}


def _inputs(d: Path) -> None:
    (d / "folder").mkdir()
    (d / "short.csv").write_text("time_s,i2_hz,i1i3_hz\n0,20,0\n1,0\n")
    (d / "nohead.csv").write_text("0,20,0\n1,0,0\n")
    (d / "bad.json").write_text("{not json")
    (d / "shortrec.csv").write_text("time_s,I2_EMG,BN2_ENG\n0,0.001,0.00001\n0.0001,0.002\n0.0002,0.001,0.00002\n")
    rng = np.random.default_rng(0)
    t = np.arange(2000) / 1000.0  # 2 s at 1 kHz
    rows = "\n".join(f"{a:.6f},{b:.9g},{c:.9g}" for a, b, c in zip(t, 1e-3 * rng.standard_normal(t.size), 1e-5 * rng.standard_normal(t.size)))
    (d / "rec1k.csv").write_text("time_s,I2_EMG,BN2_ENG\n" + rows + "\n")


#: Cases also run as real processes (`python -m buccalmass`): the contract holds outside pytest too
#: (typer's own usage error, and a parse error that must not leave the --out folder it names behind;
#: each process costs ~1.5 s of imports, the other cases check the same contract in this process).
IN_A_PROCESS = {"missing-out", "pulses", "dt-memory-csv"}


def _in_this_process(argv, cwd: Path, *, stdout: bool = False):
    """(exit code, stderr) of ``buccalmass ARGV`` run in this process, in folder ``cwd``;
    with ``stdout=True`` (exit code, stderr, stdout)."""
    import contextlib
    import io

    from buccalmass.cli import main

    err, out = io.StringIO(), io.StringIO()
    here = os.getcwd()
    os.chdir(cwd)
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err), pytest.raises(SystemExit) as info:
            main(argv)
            raise SystemExit(0)
    finally:
        os.chdir(here)
    return (info.value.code, err.getvalue(), out.getvalue()) if stdout else (info.value.code, err.getvalue())


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    """Every bad case: those of IN_A_PROCESS as real processes (started at once), the others in this one."""
    procs, out = {}, {}
    for name, (argv, _) in BAD.items():
        d = tmp_path_factory.mktemp(name)
        _inputs(d)
        args = [a.replace("{d}", str(d)) for a in argv]
        if name in IN_A_PROCESS:
            procs[name] = (d, subprocess.Popen([sys.executable, "-m", "buccalmass", *args], env=ENV, cwd=d,
                                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True))
        else:
            out[name] = (*_in_this_process(args, d), d)
    for name, (d, proc) in procs.items():
        _, err = proc.communicate(timeout=300)
        out[name] = (proc.returncode, err, d)
    return out


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_value_is_one_line_exit_2_and_writes_nothing(results, case):
    code, err, d = results[case]
    assert code == 2, err
    assert err.startswith("buccalmass: error: ") and err.count("\n") == 1, err
    assert BAD[case][1] in err, err
    assert "Traceback" not in err and "Usage:" not in err
    assert {p.name for p in d.iterdir()} == INPUTS  # no output file or folder, no temporary file


def _run(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "buccalmass", *args], env=ENV, cwd=cwd, capture_output=True, text=True, timeout=600)


def test_version():
    proc = _run("--version")
    assert proc.returncode == 0 and proc.stdout == f"buccalmass {buccalmass.__version__}\n"


def test_help_keeps_units_and_plain_flags():
    text = _run("simulate", "--help").stdout
    assert "Length of the run [s]" in text and "Output sample spacing [s]" in text
    assert "<bool>" not in text and "BOOLEAN" not in text
    assert "--quasi-static  " in text  # a flag: no value after it
    assert "[Hz/mV]" in _run("convert", "--help").stdout


def test_provenance_after_set(tmp_path):
    import xarray as xr

    argv = ["simulate", "--pulses", "i2=20@0-1", "--quasi-static", "--set", "i2_max_force=0.72"]
    assert _in_this_process([*argv, "--out", "run.nc"], tmp_path)[0] == 0
    assert _in_this_process([*argv, "--out", "run.csv"], tmp_path)[0] == 0
    attrs = xr.open_dataset(tmp_path / "run.nc").attrs
    assert attrs["buccalmass_version"] == buccalmass.__version__
    assert attrs["command"] == "buccalmass " + " ".join(argv) + " --out run.nc"
    assert attrs["parameters"] == "modified" and attrs["parameter_i2_max_force"] == 0.72
    changed = json.loads(attrs["parameters_changed"])
    assert list(changed) == ["i2_max_force"] and changed["i2_max_force"]["default"] == 0.24  # Table 1: F_o I2 0.24 N
    side = json.loads((tmp_path / "run.csv.provenance.json").read_text())
    assert side["command"].endswith("--out run.csv") and side["parameters_changed"]["i2_max_force"]["value"] == 0.72


def test_provenance_of_folder_outputs(tmp_path):
    import xarray as xr

    # in this process (the provenance does not depend on it being a new one; saves a process start)
    code, err, out = _in_this_process(["bifurcation", "--levels", "0.8", "--set", "i1i3_max_force=0.5", "--out", "bf"], tmp_path,
                                      stdout=True)
    assert code == 0, err
    assert "{" not in out and "Frozen" not in out  # no raw Python repr
    attrs = xr.open_dataset(tmp_path / "bf" / "bifurcation_i1i3.nc").attrs
    assert attrs["parameter_i1i3_max_force"] == 0.5 and "--set i1i3_max_force=0.5" in attrs["command"]


def test_provenance_in_report_and_summary():
    from buccalmass.params import Parameters
    from buccalmass.provenance import provenance, provenance_markdown
    from buccalmass.reproduce import build_report

    p = Parameters.default().replace(hinge_f2=2.0 * Parameters.default()["hinge_f2"])
    record = provenance(p, ["reproduce", "--set", "hinge_f2=x"])
    text = build_report(p, {}, [], [], record)
    assert provenance_markdown(record) in text and "`hinge_f2` =" in text
    assert "buccalmass reproduce --set hinge_f2=x" in text


def test_library_warnings_are_one_line_once():
    import textwrap

    script = textwrap.dedent("""
        import warnings
        from buccalmass.cli import _one_line_warnings
        _one_line_warnings()
        for _ in range(3):
            warnings.warn("step size\\n   too small", RuntimeWarning, stacklevel=1)
    """)
    err = subprocess.run([sys.executable, "-c", script], env=ENV, capture_output=True, text=True, timeout=60).stderr
    assert err == "buccalmass: warning: step size too small\n"


def test_equilibria_text_has_one_labelled_coordinate_per_line():
    from buccalmass.analysis.equilibria_report import equilibria_report
    from buccalmass.commands.equilibria import format_equilibria_report
    from buccalmass.params import Parameters

    text = format_equilibria_report(equilibria_report(0.0, 0.8, Parameters.default()))
    body = text.splitlines()[3:]  # after the title and the two lines defining x and X
    assert any(line.strip().startswith("x = ") for line in body) and any(line.strip().startswith("X = ") for line in body)
    for line in body:
        assert not ("BML" in line and "mm" in line), line  # displacement and position never mixed


def test_params_printed_has_its_own_title(tmp_path):
    printed = _in_this_process(["params", "--printed"], tmp_path, stdout=True)[2].splitlines()[0]
    default = _in_this_process(["params"], tmp_path, stdout=True)[2].splitlines()[0]
    assert "as printed" in printed and "defaults" in default and printed.strip() != default.strip()


def test_an_error_after_the_progress_bar_is_one_line_in_a_file(tmp_path):
    """The issue's probe as typed: standard error redirected to a file (not a terminal), where a
    progress bar would leave an empty line before the error."""
    with open(tmp_path / "e.txt", "w") as err:
        code = subprocess.run([sys.executable, "-m", "buccalmass", "animate", "--pulses", "i2=20@0-5", "--fps", "0", "--out", "m.gif"],
                              env=ENV, cwd=tmp_path, stdout=subprocess.DEVNULL, stderr=err, timeout=300).returncode
    text = (tmp_path / "e.txt").read_text()
    assert code == 2 and text == "buccalmass: error: --fps must be a positive number, got 0.0\n", text
    assert {p.name for p in tmp_path.iterdir()} == {"e.txt"}


def test_progress_bar_draws_nothing_off_a_terminal(capsys):
    from buccalmass.progress import progress_bar

    with progress_bar("x", delay_s=0.0) as progress:
        for k in range(3):
            progress(k, 3)
    assert capsys.readouterr().err == ""


def test_compile_notice_once_terminal_or_not(monkeypatch, capsys):
    """With a cold cache the notice goes to standard error (here captured: not a terminal), once per process."""
    import threading

    import buccalmass.commands.common as cli
    import buccalmass.compiled as compiled

    monkeypatch.setattr(compiled, "cache_is_cold", lambda *a, **k: True)
    monkeypatch.setattr(cli, "_compile_notice_shown", False)
    for _ in range(2):
        printed = threading.Event()
        with cli.compile_notice(delay_s=0.0):
            for _ in range(1000):  # wait for the timer's thread (a readiness check, not a timing)
                if cli._compile_notice_shown:
                    printed.set()
                    break
                threading.Event().wait(0.01)
        assert printed.is_set()
    assert capsys.readouterr().err == cli.COMPILE_NOTICE + "\n"


def test_compile_notice_waits_for_a_cold_cache(monkeypatch, capsys):
    import buccalmass.commands.common as cli
    import buccalmass.compiled as compiled

    monkeypatch.setattr(compiled, "cache_is_cold", lambda *a, **k: False)
    monkeypatch.setattr(cli, "_compile_notice_shown", False)
    with cli.compile_notice(delay_s=0.0):
        pass
    assert capsys.readouterr().err == "" and not cli._compile_notice_shown


@pytest.mark.slow
def test_a_first_run_says_it_compiles_in_a_log(tmp_path):
    """A real cold cache (an empty NUMBA_CACHE_DIR), standard error to a pipe: the notice, once, then the result."""
    env = {**ENV, "NUMBA_CACHE_DIR": str(tmp_path / "cache")}
    proc = subprocess.run([sys.executable, "-m", "buccalmass", "simulate", "--pulses", "i2=20@0-1", "--quasi-static", "--out", "r.nc"],
                          env=env, cwd=tmp_path, capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr
    from buccalmass.commands.common import COMPILE_NOTICE

    assert proc.stderr == COMPILE_NOTICE + "\n"


def test_compiled_cache_is_cold_in_an_empty_cache(tmp_path):
    env = {**ENV, "NUMBA_CACHE_DIR": str(tmp_path)}
    script = "from buccalmass.compiled import cache_is_cold; print(cache_is_cold())"
    out = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True, timeout=120).stdout
    assert out == "True\n"
