"""``buccalmass animate``: frame counts, the sphere found in the pixels where x_m puts it,
MP4 and GIF read back, and a run file and its stimulus giving the same movie."""

import numpy as np
import pandas as pd
import pytest

import imageio.v3 as iio

from buccalmass.cli import main
from buccalmass.movie import frame_times
from buccalmass.plotting import cutaway
from cli_helpers import run_cli as run

STIM = "time_s,i2_hz,i1i3_hz\n0,20,0\n1.5,20,20\n3,0,20\n4,0,0\n"  # 4 s: I2 protracts, I1/I3 joins
FPS, SPEED = 2.5, 1.0  # 10 frames per movie: enough for the frame count, first and peak frames




@pytest.fixture(scope="module")
def movies(tmp_path_factory):
    """The same 4-s run as a run file, and its movies from the run file and from the stimulus."""
    import contextlib
    import io

    d = tmp_path_factory.mktemp("movies")
    (d / "stim.csv").write_text(STIM)

    def cli(argv):
        with contextlib.redirect_stdout(io.StringIO()), pytest.raises(SystemExit) as info:
            main(argv)
            raise SystemExit(0)
        assert info.value.code == 0, argv

    cli(["simulate", "--quasi-static", "--stimulus", str(d / "stim.csv"), "--out", str(d / "run.csv")])
    common = ["--fps", str(FPS), "--speed", str(SPEED)]
    cli(["animate", str(d / "run.csv"), "--out", str(d / "from_run.gif"), *common])
    cli(["animate", "--stimulus", str(d / "stim.csv"), "--out", str(d / "from_stim.gif"), *common])
    cli(["animate", "--stimulus", str(d / "stim.csv"), "--out", str(d / "from_stim.mp4"), *common])
    return d


@pytest.mark.parametrize("duration, fps, speed, frames", [(8.5, 25, 1.0, 212), (8.5, 25, 0.5, 425), (4.0, 10, 2.0, 20), (12.0, 5, 1.0, 60)])
def test_frame_times_count_is_duration_fps_over_speed(duration, fps, speed, frames):
    t = frame_times(0.0, duration, fps, speed)
    assert t.size == frames  # independent derivation: round(duration * fps / speed)
    assert np.allclose(np.diff(t), speed / fps)


def test_movie_files_have_duration_fps_over_speed_frames(movies):
    n = round(4.0 * FPS / SPEED)  # independent derivation: 4-s stimulus
    gif = iio.imread(movies / "from_run.gif", index=None)
    mp4 = iio.imread(movies / "from_stim.mp4", index=None, plugin="FFMPEG")
    assert gif.shape[0] == n and mp4.shape[0] == n
    assert gif.shape[1:3] == mp4.shape[1:3] == (480, 1120)  # FIGURE_SIZE_IN at BASE_DPI


def _sphere_centre_px(frame, tolerance=40):
    """Centroid (column, row) of the pixels of the sphere's colour inside the cut-through."""
    h, w = frame.shape[:2]
    left, bottom, width, height = cutaway.CUTAWAY_RECT
    c0, c1 = int(left * w), int((left + width) * w)
    r0, r1 = int((1 - bottom - height) * h), int((1 - bottom) * h)
    sub = frame[r0:r1, c0:c1, :3].astype(int)
    target = np.array([int(cutaway.SPHERE_COLOUR[i:i + 2], 16) for i in (1, 3, 5)])
    rows, cols = np.nonzero(np.abs(sub - target).max(axis=2) <= tolerance)
    assert rows.size > 1000, "no sphere in the frame"
    return c0 + cols.mean(), r0 + rows.mean()


def _expected_px(x_mm, shape):
    """Pixel of the point (x_mm, 0) by the documented layout (not matplotlib's transforms)."""
    h, w = shape[:2]
    left, bottom, width, height = cutaway.CUTAWAY_RECT
    (x0, x1), (y0, y1) = cutaway.CUTAWAY_XLIM_MM, cutaway.CUTAWAY_YLIM_MM
    col = left * w + (x_mm - x0) / (x1 - x0) * width * w
    row = h - (bottom * h + (0.0 - y0) / (y1 - y0) * height * h)
    return col - 0.5, row - 0.5  # pixel centres


@pytest.mark.parametrize("name, tolerance", [("from_run.gif", 40), ("from_stim.mp4", 60)])
def test_sphere_sits_where_x_m_says_first_and_peak_frame(movies, name, tolerance):
    run_file = pd.read_csv(movies / "run.csv")
    frames = iio.imread(movies / name, index=None, plugin="pillow" if name.endswith(".gif") else "FFMPEG")
    k_peak = int(round(run_file.time_s[run_file.x_bml.idxmax()] * FPS / SPEED))
    k_peak = min(k_peak, frames.shape[0] - 1)
    assert k_peak > 5  # the sphere has moved well away from its start
    for k in (0, k_peak):
        x_mm = 1e3 * np.interp(k * SPEED / FPS, run_file.time_s, run_file.x_m)
        col, row = _sphere_centre_px(frames[k], tolerance)
        ecol, erow = _expected_px(x_mm, frames[k].shape)
        assert abs(col - ecol) < 2.0 and abs(row - erow) < 2.0, (k, col, ecol, row, erow)
    # and it moved by what x_m says: 20 px/mm
    moved = _sphere_centre_px(frames[k_peak], tolerance)[0] - _sphere_centre_px(frames[0], tolerance)[0]
    dx = 1e3 * (np.interp(k_peak * SPEED / FPS, run_file.time_s, run_file.x_m) - run_file.x_m[0])
    assert moved == pytest.approx(20.0 * dx, abs=2.0)


def test_run_file_and_stimulus_give_the_same_movie(movies):
    a = iio.imread(movies / "from_run.gif", index=None)
    b = iio.imread(movies / "from_stim.gif", index=None)
    assert a.shape == b.shape and np.array_equal(a, b)


def test_bad_inputs_exit_2_and_write_nothing(tmp_path, capsys):
    out = tmp_path / "m.avi"
    code, _, err = run(["animate", "--pulses", "i2=20@0-1", "--out", str(out)], capsys)
    assert code == 2 and "use one of .mp4, .gif" in err and not out.exists()
    out = tmp_path / "m.gif"
    code, _, err = run(["animate", "--pulses", "i2=20@0-1", "--stimulus", "s.csv", "--out", str(out)], capsys)
    assert code == 2 and "exactly one of" in err and not out.exists()
    code, _, err = run(["animate", "--pulses", "i2=20@0-1", "--fps", "0", "--out", str(out)], capsys)
    assert code == 2 and "--fps must be a positive number" in err and not out.exists()
    assert list(tmp_path.iterdir()) == []  # no temporary file left either


def test_mp4_unavailable_says_so_and_suggests_gif(tmp_path, capsys, monkeypatch):
    import imageio_ffmpeg

    def missing():
        raise RuntimeError("No ffmpeg exe could be found")

    monkeypatch.setattr(imageio_ffmpeg, "get_ffmpeg_exe", missing)
    out = tmp_path / "m.mp4"
    code, _, err = run(["animate", "--pulses", "i2=20@0-1", "--out", str(out)], capsys)
    assert code == 2 and "MP4 encoding is unavailable" in err and ".gif" in err
    assert len(err.strip().splitlines()) == 1 and not out.exists()


@pytest.mark.slow  # a real process and a signal (CI's slow run)
def test_sigterm_mid_movie_exits_143_and_leaves_nothing(tmp_path):
    import os
    import signal
    import subprocess
    import sys
    import time
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    out = tmp_path / "long.gif"
    env = dict(os.environ, PYTHONPATH=str(root / "src"))
    proc = subprocess.Popen([sys.executable, "-m", "buccalmass", "animate", "--pulses", "i2=20@0-8", "--fps", "50",
                             "--speed", "0.25", "--dpi", "40", "--out", str(out)], env=env, cwd=tmp_path,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    deadline = time.time() + 120
    while not list(tmp_path.glob(".long.gif.*.part")) and time.time() < deadline and proc.poll() is None:
        time.sleep(0.05)  # wait until frames are being written
    assert proc.poll() is None, proc.communicate()
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 143, err
    assert list(tmp_path.iterdir()) == []  # neither the movie nor its temporary file


def test_frames_share_the_equilibria_of_equal_activations(monkeypatch):
    """Equal activations (at rest, before the stimulation) are solved once, and the frames are
    those drawn with each frame's own equilibria."""
    import xarray as xr

    from buccalmass.analysis import equilibria_report
    from buccalmass.movie import movie_frames
    from buccalmass.params import Parameters
    from buccalmass.plotting.cutaway import STATE_VARIABLES, CutawayGeometry, MovieFrame

    params = Parameters.default()
    t = np.linspace(0.0, 2.0, 201)
    act = np.clip(t - 1.0, 0.0, None)  # at rest for the first second, then rising
    run = xr.Dataset({name: ("time", np.zeros_like(t)) for name in STATE_VARIABLES}, coords={"time": t})
    run["x_m"] = ("time", np.full_like(t, params["rest_position"]))
    run["act_i2"], run["act_i1i3"] = ("time", act), ("time", 0.5 * act)
    times = np.linspace(0.0, 2.0, 9)  # five frames at rest
    calls = []
    solve = equilibria_report.equilibria_list
    monkeypatch.setattr(equilibria_report, "equilibria_list", lambda *a: calls.append(a) or solve(*a))
    frames = list(movie_frames(run, params, times, dpi=20))
    assert len(calls) == 5  # (0, 0) once, then the four rising frames
    fresh = MovieFrame(run, CutawayGeometry.from_params(params), (), "", dpi=20)
    for k, time in enumerate(times):
        fresh.draw(float(time), solve(float(np.interp(time, t, act)), float(np.interp(time, t, 0.5 * act)), params))
        assert np.array_equal(fresh.rgb(), frames[k])
