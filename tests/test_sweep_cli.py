"""``buccalmass sweep`` with real processes: resume after SIGKILL, a worker killed mid-run,
an external Dask cluster, bad specs, and agreement of members with single runs.

The reference store is made once per module by an uninterrupted run; every other way of
making the same sweep must give the same files with the same bytes.
"""

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from buccalmass.cli import main
from buccalmass.solvers import DormandPrince

DEFAULT_RTOL = DormandPrince.default_tolerances.rtol  # the tolerance sweeps run at (simulate's --rtol default is tighter)

SRC = str(Path(__file__).resolve().parents[1] / "src")
SPEC = """
stimulus = "i2=20@0-5;i1i3=20@{onset_s}-8.5"
duration_s = 8.5
[design]
kind = "lhs"
n = 240
seed = 7
[factors]
i2_max_force = [0.18, 0.30]
hinge_a2 = [19.2, 28.8]
onset_s = [1.0, 5.0]
"""
CHUNK = "15"  # 16 chunks of 15 members


def env():
    e = dict(os.environ)
    e["PYTHONPATH"] = SRC + os.pathsep + e.get("PYTHONPATH", "")
    return e


def sweep_cmd(spec, out, *extra):
    return [sys.executable, "-m", "buccalmass", "sweep", str(spec), "--out", str(out), "--chunk-size", CHUNK, *extra]


def run(cmd, **kw):
    return subprocess.run(cmd, env=env(), capture_output=True, text=True, timeout=300, **kw)


def files(store: Path) -> dict[str, bytes]:
    return {str(p.relative_to(store)): p.read_bytes() for p in sorted(store.rglob("*")) if p.is_file()}


def assert_same_store(a: Path, b: Path):
    fa, fb = files(a), files(b)
    assert sorted(fa) == sorted(fb)  # the same chunk files: nothing missing, nothing extra
    different = [k for k in fa if fa[k] != fb[k]]
    assert not different, f"files differ: {different[:5]}"


def n_done(store: Path) -> int:
    d = store / "chunk_done" / "c"
    return len([p for p in d.iterdir() if not p.name.endswith(".partial")]) if d.is_dir() else 0


def children(pid: int) -> list[int]:
    out = subprocess.run(["ps", "-o", "pid=", "--ppid", str(pid)], capture_output=True, text=True).stdout
    return [int(x) for x in out.split()]


def worker_processes(pid: int) -> list[int]:
    """The local cluster's worker processes under the command ``pid``: started by spawn (their
    own interpreter, ``spawn_main``) or forked from the fork server (children of the
    ``multiprocessing.forkserver`` process, sweeps.cluster.MULTIPROCESSING_METHOD)."""
    out = []
    for k in children(pid):
        line = cmdline(k)
        if "spawn_main" in line:
            out.append(k)
        elif "forkserver" in line:
            out.extend(children(k))
    return out


def alive(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().split(")")[-1].split()[0] != "Z"
    except OSError:
        return False


def cmdline(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode()
    except OSError:
        return ""


def signal_mid_run(spec_file, out: Path, chunks: int, sig: int, wait_s: float, group: bool = False):
    """Start the sweep on one worker, send ``sig`` once ``chunks`` chunks are done (to its whole
    process group if ``group``, as a terminal's Ctrl-C does); returns (the finished process,
    its worker processes as found just before the signal)."""
    proc = subprocess.Popen(sweep_cmd(spec_file, out, "--workers", "1"), env=env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=group)
    try:
        deadline = time.time() + 240
        while n_done(out) < chunks and proc.poll() is None and time.time() < deadline:
            time.sleep(0.005)
        kids = worker_processes(proc.pid)
        assert kids, "no worker processes found"
        os.killpg(proc.pid, sig) if group else proc.send_signal(sig)
        proc.wait(wait_s)
    finally:
        if proc.poll() is None:
            proc.kill()
    return proc, kids


def assert_gone(pids: list[int]) -> None:
    """The processes ``pids`` end within 30 s (the local cluster goes with the command)."""
    deadline = time.time() + 30
    while any(alive(k) for k in pids) and time.time() < deadline:
        time.sleep(0.05)
    assert not any(alive(k) for k in pids)


@pytest.fixture(scope="module")
def spec_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("spec") / "sweep.toml"
    path.write_text(SPEC)
    return path


@pytest.fixture(scope="module")
def reference(spec_file, tmp_path_factory):
    out = tmp_path_factory.mktemp("ref") / "ref.zarr"
    r = run(sweep_cmd(spec_file, out, "--workers", "2"))
    assert r.returncode == 0, r.stderr
    return out


@pytest.mark.slow
def test_store_is_complete_and_says_how_it_was_made(reference):
    ds = xr.open_zarr(reference).load()
    assert ds.sizes["member"] == 240
    assert bool(ds.chunk_done.all())
    assert (ds.status == "ok").all()
    assert np.isfinite(ds.peak_protraction_bml).all()
    for name in ("i2_max_force", "hinge_a2", "onset_s"):
        assert name in ds  # every factor is a variable
    assert ds.i2_max_force.attrs["units"] == "N" and ds.onset_s.attrs["units"] == "s"
    params = json.loads(ds.attrs["parameters"])
    assert params["i2_max_force"] == 0.24  # the full default set: parameters.toml's value
    assert json.loads(ds.attrs["spec"])["design"] == {"kind": "lhs", "n": 240, "seed": 7}
    assert ds.attrs["buccalmass_version"]


@pytest.mark.slow
def test_finished_store_is_left_alone(spec_file, reference):
    before = files(reference)
    r = run(sweep_cmd(spec_file, reference))
    assert r.returncode == 0 and "nothing to do" in r.stdout
    assert files(reference) == before


@pytest.mark.slow
def test_a_different_spec_is_refused(spec_file, reference, tmp_path):
    other = tmp_path / "other.toml"
    other.write_text(SPEC.replace("seed = 7", "seed = 8"))
    before = files(reference)
    r = run(sweep_cmd(other, reference))
    assert r.returncode == 2
    assert r.stderr.strip().count("\n") == 0 and "different spec" in r.stderr and "--overwrite" in r.stderr
    assert files(reference) == before


@pytest.mark.slow
def test_sigkill_then_rerun_gives_the_same_store(spec_file, reference, tmp_path):
    out = tmp_path / "killed.zarr"
    _, kids = signal_mid_run(spec_file, out, 2, signal.SIGKILL, 30)
    done = n_done(out)
    assert 2 <= done < 16, f"the kill came at {done} of 16 chunks; expected mid-run"
    assert_gone(kids)  # the local cluster's worker processes go with the command
    r = run(sweep_cmd(spec_file, out)[:-2])  # without --chunk-size: the store's is used
    assert r.returncode == 0, r.stderr
    assert "chunks already done" in r.stdout
    assert_same_store(out, reference)


@pytest.mark.slow
def test_a_worker_killed_mid_run_loses_and_doubles_nothing(spec_file, reference, tmp_path):
    out = tmp_path / "worker-killed.zarr"
    proc = subprocess.Popen(sweep_cmd(spec_file, out, "--workers", "2"), env=env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    killed = None
    try:
        deadline = time.time() + 240
        while n_done(out) < 1 and proc.poll() is None and time.time() < deadline:
            time.sleep(0.005)
        workers = worker_processes(proc.pid)
        assert workers, "no worker processes found"
        killed = workers[0]
        os.kill(killed, signal.SIGKILL)
        stdout, stderr = proc.communicate(timeout=240)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, stderr
    assert n_done(out) == 16
    assert_same_store(out, reference)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.slow
def test_external_scheduler_and_worker(spec_file, reference, tmp_path):
    port = free_port()
    address = f"tcp://127.0.0.1:{port}"
    e = env()
    e["NUMBA_NUM_THREADS"] = "1"
    scheduler = subprocess.Popen(
        [sys.executable, "-m", "distributed.cli.dask_scheduler", "--host", "127.0.0.1", "--port", str(port), "--dashboard-address", "127.0.0.1:0"],
        env=e, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )
    worker = subprocess.Popen(
        [sys.executable, "-m", "distributed.cli.dask_worker", address, "--nthreads", "1", "--nworkers", "1", "--host", "127.0.0.1", "--dashboard-address", "127.0.0.1:0"],
        env=e, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )
    try:
        out = tmp_path / "external.zarr"
        r = run(sweep_cmd(spec_file, out, "--scheduler", address))
        assert r.returncode == 0, r.stderr
        assert "1 workers" in r.stdout
        assert_same_store(out, reference)
    finally:
        for p in (worker, scheduler):
            p.terminate()
        for p in (worker, scheduler):
            try:
                p.wait(20)
            except subprocess.TimeoutExpired:
                p.kill()


@pytest.mark.slow
def test_members_agree_with_single_simulate_runs(reference, tmp_path):
    ds = xr.open_zarr(reference).load()
    rng = np.random.default_rng(0)
    for k in rng.choice(ds.sizes["member"], size=3, replace=False):
        m = ds.isel(member=int(k))
        out = tmp_path / f"m{k}.nc"
        r = run([
            sys.executable, "-m", "buccalmass", "simulate", "--quasi-static", "--duration", "8.5", "--rtol", repr(DEFAULT_RTOL),
            "--pulses", f"i2=20@0-5;i1i3=20@{float(m.onset_s)!r}-8.5",
            "--set", f"i2_max_force={float(m.i2_max_force)!r}", "--set", f"hinge_a2={float(m.hinge_a2)!r}",
            "--out", str(out),
        ])
        assert r.returncode == 0, r.stderr
        with xr.open_dataset(out, engine="h5netcdf") as single:
            one = {name: float(single[name]) for name in ("peak_protraction_bml", "peak_time_s", "i1i3_protraction_impulse_ns", "i1i3_active_impulse_ns")}
        # the same solver and tolerance on the same 1-ms samples: summary-only and full runs take
        # the same steps (buccalmass.dopri), so the peak agrees to rounding
        assert float(m.peak_protraction_bml) == pytest.approx(one["peak_protraction_bml"], rel=1e-9)
        assert float(m.peak_time_s) == pytest.approx(one["peak_time_s"], abs=1e-12)
        # impulses: the solver's quadrature states vs the trapezoid rule on the samples (docs/numerics.md)
        assert float(m.i1i3_protraction_impulse_ns) == pytest.approx(one["i1i3_protraction_impulse_ns"], rel=5e-3, abs=1e-6)
        assert float(m.i1i3_active_impulse_ns) == pytest.approx(one["i1i3_active_impulse_ns"], rel=5e-3, abs=1e-6)


@pytest.mark.parametrize(
    "text,message",
    [
        ("stimulus = 'i2=20@0-5'\n[design]\nn=2\n[factors]\nno_such=[1, 2]", "unknown parameter 'no_such'"),
        ("stimulus = 'i2=20@0-5'\n[design]\nn=2\n[factors]\ni2_max_force=[0.1, 200]", "i2_max_force must be <= 100"),
        ("stimulus = 'i2=20@0-5'\n[design]\nn=2\n[factors]\n", "[factors] is empty"),
        # the --pulses grammar: an empty pulse is refused when the spec is read, naming the key
        ("stimulus = 'i2=20@0-5;;i1i3=20@{on}-8'\n[design]\nn=2\n[factors]\non=[1, 2]", "stimulus: pulse 2 is empty"),
    ],
)
def test_bad_spec_exits_2_and_writes_nothing(tmp_path, capsys, text, message):
    spec = tmp_path / "bad.toml"
    spec.write_text(text)
    out = tmp_path / "out.zarr"
    with pytest.raises(SystemExit) as info:
        main(["sweep", str(spec), "--out", str(out)])
    assert info.value.code == 2
    err = capsys.readouterr().err.strip()
    assert message in err and err.count("\n") == 0 and str(spec) in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.toml"]


def test_out_must_be_a_zarr_folder(tmp_path, capsys):
    spec = tmp_path / "s.toml"
    spec.write_text("stimulus = 'i2=20@0-5'\n[design]\nn=2\n[factors]\ni2_max_force=[0.1, 0.2]")
    with pytest.raises(SystemExit) as info:
        main(["sweep", str(spec), "--out", str(tmp_path / "out.nc")])
    assert info.value.code == 2 and "*.zarr" in capsys.readouterr().err


@pytest.mark.slow
def test_unreachable_scheduler_exits_2_and_writes_nothing(tmp_path):
    spec = tmp_path / "s.toml"
    spec.write_text(SPEC)
    out = tmp_path / "out.zarr"
    r = run(sweep_cmd(spec, out, "--scheduler", f"tcp://127.0.0.1:{free_port()}"))
    assert r.returncode == 2 and "cannot connect" in r.stderr and r.stderr.strip().count("\n") == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.toml"]


@pytest.mark.slow
def test_sigterm_exits_143_and_the_rerun_finishes(spec_file, reference, tmp_path):
    out = tmp_path / "terminated.zarr"
    proc, kids = signal_mid_run(spec_file, out, 1, signal.SIGTERM, 120)
    assert proc.returncode == 143
    assert_gone(kids)  # the cluster was shut down
    r = run(sweep_cmd(spec_file, out))
    assert r.returncode == 0, r.stderr
    assert_same_store(out, reference)


@pytest.mark.slow
def test_ctrl_c_in_a_terminal_is_one_line_and_the_rerun_finishes(spec_file, reference, tmp_path):
    # Ctrl-C goes to the terminal's whole foreground process group: the command and its local workers
    out = tmp_path / "ctrl-c.zarr"
    proc, kids = signal_mid_run(spec_file, out, 1, signal.SIGINT, 120, group=True)
    err = proc.stderr.read()
    assert proc.returncode == 130, err
    assert "Traceback" not in err and "KeyboardInterrupt" not in err, err
    assert err.strip().splitlines()[-1].startswith("buccalmass: interrupted"), err
    assert_gone(kids)
    # the line's count is a lower bound: chunks running at the interrupt may have finished since
    kept = int(err.split("kept at least ")[1].split(" of ")[0])
    assert 1 <= kept <= n_done(out)
    r = run(sweep_cmd(spec_file, out))
    assert r.returncode == 0, r.stderr
    assert_same_store(out, reference)


def process_group(pgid: int) -> list[int]:
    out = subprocess.run(["ps", "-e", "-o", "pid=,pgid="], capture_output=True, text=True).stdout
    return [int(p) for p, g in (line.split() for line in out.splitlines()) if int(g) == pgid and alive(int(p))]


@pytest.mark.slow
@pytest.mark.parametrize("delay_s", [0.3, 0.8, 1.3])
def test_ctrl_c_while_the_cluster_starts_is_one_line_and_leaves_nothing(spec_file, tmp_path, delay_s):
    # A terminal's Ctrl-C (to the whole process group) while the command imports, builds the
    # design and starts its cluster: the fork server preloading, the scheduler starting in a
    # thread.  (The delays are before the cluster is ready, measured at 1.6-2.8 s after the
    # command starts on the 2-core machine; later, the store's skeleton exists and the
    # interruption keeps it, as in the tests of an interrupted run.)  Before the fixes in signals.py and sweeps/cluster.py this could hang (an import
    # lock left held), print the fork server's KeyboardInterrupt traceback, or be swallowed by
    # Dask's GC callback ("Exception ignored", exit 0).
    out = tmp_path / "early.zarr"
    proc = subprocess.Popen(sweep_cmd(spec_file, out), env=env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True)
    try:
        time.sleep(delay_s)
        os.killpg(proc.pid, signal.SIGINT)
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 130, err
    assert not any(s in err for s in ("Traceback", "KeyboardInterrupt", "Exception ignored")), err
    assert err.strip().splitlines()[-1].startswith("buccalmass: interrupted"), err
    deadline = time.time() + 30  # the fork server and the workers go with the command
    while process_group(proc.pid) and time.time() < deadline:
        time.sleep(0.05)
    assert not process_group(proc.pid)
    assert not [p.name for p in tmp_path.iterdir() if "early.zarr" in p.name]  # "nothing written": no store, no temporary


def _worker_state():
    """Run on a worker: how it came to be (see test_local_workers_are_forked_with_the_engine_loaded)."""
    import dask
    import numba

    import buccalmass
    from buccalmass import dopri

    return {
        "package": buccalmass.__file__,
        "forked_from_preloaded_server": "buccalmass.sweeps.forkserver" in sys.modules,
        "threading_layer": os.environ.get("NUMBA_THREADING_LAYER"),
        "numba_threads": numba.config.NUMBA_NUM_THREADS,
        "kernel_loaded": bool(dopri.run_members.signatures),
        "profiler": dask.config.get("distributed.worker.profile.enabled"),
    }


@pytest.mark.slow
def test_local_workers_are_forked_with_the_engine_loaded():
    """sweeps.forkserver's claim: the local cluster's workers are forked from a server that has
    imported the engine and loaded its compiled code (so no worker loads it again), with one numba
    thread and the fork-safe workqueue layer, running the same copy of the package as this process
    (pytest puts src/ on sys.path; an older copy may be installed); this process keeps its settings."""
    from dask.distributed import Client

    import buccalmass
    from buccalmass.sweeps.cluster import local_cluster

    before = {k: os.environ.get(k) for k in ("NUMBA_THREADING_LAYER", "NUMBA_NUM_THREADS")}
    with local_cluster(1) as cluster, Client(cluster) as client:
        state = client.submit(_worker_state, pure=False).result()
    assert state == {"package": buccalmass.__file__,  # this copy of the package, not another on the default sys.path
                     "forked_from_preloaded_server": True, "threading_layer": "workqueue", "numba_threads": 1, "kernel_loaded": True,
                     "profiler": False}  # LOCAL_CLUSTER_CONFIG reached the worker
    import buccalmass.sweeps.forkserver  # noqa: F401  imported outside the fork server it does nothing

    assert {k: os.environ.get(k) for k in before} == before


@pytest.mark.slow
def test_the_command_runs_a_new_sweep_without_loading_the_engine_or_the_store_libraries(spec_file, tmp_path):
    """docs/sweeps.md, "Start-up": on the local cluster the command's own process plans the sweep
    (a Latin hypercube, without scipy.stats), starts the scheduler and the nannies and collects the
    results, while the fork server and the workers do everything that needs numba and Zarr; this
    process imports none of them (each cost 0.1-1.7 s of its CPU at the start).  The workers, in
    turn, solve into plain arrays and write the store with Zarr: they never import xarray, pandas,
    dask.array or scipy.stats (1.2 s of CPU in the fork server's preload before)."""
    heavy = ("numba", "pandas", "xarray", "zarr", "dask.array", "scipy.stats")
    heavy_on_workers = ("pandas", "xarray", "dask.array", "scipy.stats")
    wrapper = (
        "import atexit, json, sys\n"
        f"atexit.register(lambda: sys.stderr.write('LOADED ' + json.dumps([m for m in {heavy!r} if m in sys.modules]) + '\\n'))\n"
        "from buccalmass.sweeps import cluster\n"
        "close = cluster.ClusterClient.__exit__\n"
        "def loaded_on_workers():\n"
        "    import sys\n"
        f"    return [m for m in {heavy_on_workers!r} if m in sys.modules]\n"
        "def exit_(self, *exc):\n"
        "    seen = sorted({m for ms in self.client.run(loaded_on_workers).values() for m in ms})\n"
        "    sys.stderr.write('WORKERS ' + json.dumps(seen) + '\\n')\n"
        "    return close(self, *exc)\n"
        "cluster.ClusterClient.__exit__ = exit_\n"
        "from buccalmass.cli import main\n"
        "sys.argv = ['buccalmass', *sys.argv[1:]]\n"
        "main()\n"
    )
    out = tmp_path / "light.zarr"
    r = run([sys.executable, "-c", wrapper, "sweep", str(spec_file), "--out", str(out), "--chunk-size", CHUNK, "--workers", "1"])
    assert r.returncode == 0, r.stderr
    assert n_done(out) == 16  # the sweep ran (240 members, 16 chunks)
    lines = r.stderr.splitlines()
    assert [line for line in lines if line.startswith("LOADED ")] == ["LOADED []"], r.stderr
    assert [line for line in lines if line.startswith("WORKERS ")] == ["WORKERS []"], r.stderr


def test_the_fork_server_starts_before_parsing_only_for_a_new_store_on_the_local_cluster(monkeypatch, tmp_path):
    # cluster.start_fork_server_early's rule: `sweep ... --out NEW.zarr` without --scheduler or
    # --help; anything else waits for the command's own checks (start_fork_server replaced here)
    from buccalmass.sweeps import cluster

    started = []
    monkeypatch.setattr(cluster, "start_fork_server", lambda: started.append(True))
    monkeypatch.setattr("atexit.register", lambda f: None)
    new, old = str(tmp_path / "new.zarr"), tmp_path / "old.zarr"
    old.mkdir()
    cases = {
        ("sweep", "s.toml", "--out", new): True,
        ("sweep", "s.toml", f"--out={new}", "--workers", "1"): True,
        ("sweep", "s.toml", "--out", new, "--scheduler", "tcp://127.0.0.1:1"): False,
        ("sweep", "s.toml", "--out", new, "--scheduler=tcp://127.0.0.1:1"): False,
        ("sweep", "s.toml", "--out", new, "--help"): False,
        ("sweep", "s.toml", "--out", str(old)): False,  # may be complete: no work
        ("sweep", "s.toml", "--out", str(tmp_path / "new.txt")): False,  # refused by the command
        ("sweep", "s.toml"): False,
        ("sensitivity", "s.toml", "--out", new): False,
        (): False,
    }
    for argv, expected in cases.items():
        started.clear()
        assert cluster.start_fork_server_early(argv) is expected and bool(started) is expected, argv


@pytest.mark.slow
@pytest.mark.parametrize("bad", [["--workers", "-1"], ["--no-such-option"], ["--chunk-size", "x"]])
def test_bad_input_after_an_early_fork_server_leaves_no_process(spec_file, tmp_path, bad):
    # the fork server started before parsing (a new store, no --scheduler) is ended at exit
    # when the command refuses its arguments: nothing of the command is left running
    out = tmp_path / "bad.zarr"
    proc = subprocess.Popen(sweep_cmd(spec_file, out, *bad), env=env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 2, err
    assert len(err.strip().splitlines()) == 1 and err.startswith("buccalmass: error:"), err
    assert not process_group(proc.pid)  # at once: not after the server's 2-s preload
    assert not out.exists()


def test_local_cluster_settings_leave_yours_alone(monkeypatch):
    # LOCAL_CLUSTER_CONFIG is applied only to keys your Dask config files and DASK_* environment
    # variables leave unset: the profiler you turn on stays on, the rest is the command's
    import copy

    import dask

    from buccalmass.sweeps.cluster import LOCAL_CLUSTER_CONFIG, _apply_local_cluster_config

    monkeypatch.setenv("DASK_DISTRIBUTED__WORKER__PROFILE__ENABLED", "True")
    saved = copy.deepcopy(dask.config.config)
    try:
        dask.config.refresh()  # as in a new process: the environment read into the config
        _apply_local_cluster_config()
        assert dask.config.get("distributed.worker.profile.enabled") is True  # yours
        for key in ("distributed.worker.memory.monitor-interval", "distributed.admin.system-monitor.interval"):
            assert dask.config.get(key) == LOCAL_CLUSTER_CONFIG[key]
    finally:
        dask.config.config.clear()
        dask.config.config.update(saved)
