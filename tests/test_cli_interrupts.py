"""Interrupts and partial output (issue 13), in real subprocesses: SIGINT and SIGTERM mid-run exit
130/143 with one line, write nothing, and leave an earlier complete output as it was."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

SRC = str(Path(__file__).resolve().parents[1] / "src")


def _start(args, cwd):
    env = {**os.environ, "PYTHONPATH": SRC + os.pathsep + os.environ.get("PYTHONPATH", "")}
    return subprocess.Popen(
        [sys.executable, "-m", "buccalmass", *args], cwd=cwd, env=env,
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )


def _handler_installed(pid: int) -> bool:
    """True once the process catches SIGTERM (cli.main installed its handlers): /proc/PID/status SigCgt."""
    try:
        text = Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return False
    for line in text.splitlines():
        if line.startswith("SigCgt:"):
            return bool(int(line.split()[1], 16) >> (signal.SIGTERM - 1) & 1)
    return False


def _interrupt(proc, sig, settle_s=2.0, timeout_s=300.0):  # generous: a signal waits for a numba compile step to end
    deadline = time.monotonic() + timeout_s
    while not _handler_installed(proc.pid):
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline, "the command never installed its signal handlers"
        time.sleep(0.05)
    time.sleep(settle_s)  # well into the computation (each command runs for > 10 s)
    assert proc.poll() is None, "finished before the signal: the test needs a longer run"
    proc.send_signal(sig)
    out, err = proc.communicate(timeout=timeout_s)
    return proc.returncode, out, err


def _snapshot(folder: Path) -> dict:
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


COMMANDS = {
    "reproduce": ["reproduce", "--out", "OUT"],
    "timing-map": ["timing-map", "--out", "OUT", "--grid", "60"],
}


@pytest.mark.slow
@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_interrupt_writes_nothing(tmp_path, command, sig, code):
    args = [a.replace("OUT", "out") for a in COMMANDS[command]]
    rc, _, err = _interrupt(_start(args, tmp_path), sig)
    assert rc == code
    assert err.strip().splitlines()[-1] == "buccalmass: interrupted; nothing written"
    assert err.count("\n") == 1 and "Traceback" not in err
    assert sorted(p.name for p in tmp_path.iterdir()) == []  # no folder, no temporary folder


@pytest.mark.slow
@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_earlier_output_survives_an_interrupted_rerun(tmp_path, command):
    out = tmp_path / "out"
    out.mkdir()
    # stands in for a previous complete run: atomic_directory never reads what is there
    (out / "report.md").write_text("previous complete run\n")
    (out / "timing_map.nc").write_bytes(b"previous")
    before = _snapshot(out)
    args = [a.replace("OUT", "out") for a in COMMANDS[command]]
    rc, _, err = _interrupt(_start(args, tmp_path), signal.SIGTERM)
    assert rc == 143 and err.count("\n") == 1
    assert _snapshot(out) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]  # no .out.*.part left


@pytest.mark.slow  # a real process and a signal, like the rest of this file (CI's slow run)
def test_sigterm_during_simulate(tmp_path):
    # the full form over a long stimulus runs for minutes: interrupted, nothing is written
    # (--dt 0.1: 20,001 samples, inside the output budget; at the default 1 ms the command refuses
    # the 3 GB output before it starts, exit 2)
    proc = _start(["simulate", "--pulses", "i2=20@0-5", "--duration", "2000", "--dt", "0.1", "--out", "d/run.csv"], tmp_path)
    rc, _, err = _interrupt(proc, signal.SIGTERM, settle_s=0.5)
    assert rc == 143 and err == "buccalmass: interrupted; nothing written\n"
    assert list(tmp_path.iterdir()) == []
