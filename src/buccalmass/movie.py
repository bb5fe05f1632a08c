"""Movies of a run: the cut-through of :mod:`buccalmass.plotting.cutaway`, frame by frame.

A movie of a run of duration D [s] at ``fps`` frames per second played ``speed`` times
faster than real time has round(D fps / speed) frames; frame k shows the model at
t_0 + k speed / fps (the run's variables interpolated linearly between samples).
MP4 is encoded with H.264 by the ffmpeg binary that ``imageio-ffmpeg`` ships in its
wheel (no system ffmpeg); GIF by Pillow.  Both are written atomically.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Callable, Sequence

import numpy as np
import xarray as xr

from .errors import InputError
from .io import atomic_path
from .params import Parameters
from .stimulus import Stimulus

__all__ = ["MOVIE_SUFFIXES", "check_dpi", "frame_times", "reference_lines", "load_run", "simulate_run", "movie_frames", "write_movie"]

MOVIE_SUFFIXES = (".mp4", ".gif")
#: Largest number of frames a movie may have (an hour at 25 fps would be 90,000).
MAX_FRAMES = 20_000
#: Relative tolerance of the simulated runs: ``buccalmass simulate``'s default ``--rtol`` [-].
SIMULATE_RTOL = 1e-7
#: Sample spacing of the simulated runs: ``buccalmass simulate``'s default ``--dt`` [s].
SIMULATE_DT_S = 1e-3
_RUN_VARIABLES = ("x_m", "x_bml", "act_i2", "act_i1i3", "f_i2_n", "f_i1i3_n", "f_hinge_n")


def frame_times(start_s: float, duration_s: float, fps: float, speed: float) -> np.ndarray:
    """Times shown by the frames [s]: round(duration fps / speed) frames, speed / fps apart.

    Parameters
    ----------
    start_s : float
        Time of the first frame [s].
    duration_s : float
        Model time the movie covers [s].
    fps : float
        Movie frames per second [1/s].
    speed : float
        Model seconds per movie second [-].

    Returns
    -------
    numpy.ndarray
        The frames' model times [s]; InputError if none, or more than :data:`MAX_FRAMES`.

    >>> frame_times(0.0, 2.0, 25, 1.0).size, float(frame_times(0.0, 2.0, 25, 2.0)[1])
    (50, 0.08)
    """
    for name, value in (("fps", fps), ("speed", speed)):
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
            raise InputError(f"--{name} must be a positive number, got {value!r}")
    n = int(round(duration_s * fps / speed))
    if n < 1:
        raise InputError(f"the movie would have no frame: {duration_s:g} s at --fps {fps:g} and --speed {speed:g}; lower --speed")
    if n > MAX_FRAMES:
        raise InputError(f"the movie would have {n} frames (at most {MAX_FRAMES}); raise --speed or lower --fps")
    return start_s + np.arange(n) * (speed / fps)


def check_dpi(dpi: int) -> None:
    """Refuse a resolution outside 20 to 400 dots per inch [1/in] (80 gives 1120 x 480 px).

    Parameters
    ----------
    dpi : int
        Resolution [1/in].

    Raises
    ------
    InputError
        When ``dpi`` is not a whole number from 20 to 400.
    """
    if isinstance(dpi, bool) or not isinstance(dpi, (int, np.integer)) or not 20 <= dpi <= 400:
        raise InputError(f"--dpi must be a whole number from 20 to 400, got {dpi!r}")


def reference_lines(params: Parameters) -> list[tuple[str, float, str]]:
    """Lines drawn on the displacement trace: (label, displacement [BML], line style).

    The I1/I3 transition (the ring plane, Fig 4e) and the equilibria at the paper's
    maximal activations (Fig 7b, c): I2 alone and I1/I3 alone.

    Parameters
    ----------
    params : Parameters
        The model's parameters [SI units].

    Returns
    -------
    list of (str, float, str or tuple)
        Label, displacement from rest [BML] and matplotlib line style of each line.
    """
    from .analysis.equilibria import maximal_activations
    from .analysis.equilibria_report import equilibria_list
    from .analysis.protocols import transition_bml

    a2, a13 = maximal_activations(params)
    lines = [(f"I1/I3 transition {transition_bml(params):.2f}", transition_bml(params), ":")]
    for e in equilibria_list(a2, 0.0, params):
        if e["stability"] in ("stable", "neutral") and e["position_bml"] > 0.05:  # a point, or a zone at its middle
            what = "stable" if e["kind"] == "point" else f"zone {e['lo_bml']:.2f}-{e['hi_bml']:.2f}"
            lines.append((f"I2 max: {what}", e["position_bml"], "-."))
    for e in equilibria_list(0.0, a13, params):
        if e["kind"] == "point" and e["position_bml"] > 0.05:
            style = "--" if e["stability"] != "stable" else (0, (1, 1))
            lines.append((f"I1/I3 max: {e['stability']} {e['position_bml']:.2f}", e["position_bml"], style))
    return lines


def load_run(path: str | Path) -> xr.Dataset:
    """Read a run written by ``buccalmass simulate`` (``.nc`` or ``.csv``).

    Parameters
    ----------
    path : str or Path
        The run's file.

    Returns
    -------
    xarray.Dataset
        Its time courses over ``time`` [s], in the units of :mod:`buccalmass.schema`; InputError
        if the file is not such a run.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: no such file")
    suffix = path.suffix.lower()
    try:
        if suffix in (".nc", ".netcdf"):
            ds = xr.open_dataset(path, engine="h5netcdf").load()
        elif suffix == ".csv":
            import pandas as pd

            # the run's values bit for bit: pandas 3.1 parses exactly by default (and deprecates the
            # option); before, only "round_trip" does
            version = tuple(int(part) for part in pd.__version__.split(".")[:2])
            exact = {} if version >= (3, 1) else {"float_precision": "round_trip"}
            frame = pd.read_csv(path, **exact)
            if "time_s" not in frame.columns:
                raise InputError(f"{path}: no column time_s (not a run written by buccalmass simulate)")
            ds = xr.Dataset({c: ("time", frame[c].to_numpy(dtype=float)) for c in frame.columns if c != "time_s"},
                            coords={"time": frame["time_s"].to_numpy(dtype=float)})
        else:
            raise InputError(f"{path}: a run is .nc or .csv, not {path.suffix!r}")
    except InputError:
        raise
    except Exception as exc:  # malformed files of either kind
        raise InputError(f"{path}: cannot read as a run ({type(exc).__name__}: {exc})") from None
    missing = [v for v in _RUN_VARIABLES if v not in ds]
    if missing:
        raise InputError(f"{path}: missing {', '.join(missing)} (not a run written by buccalmass simulate)")
    t = ds["time"].values
    if t.size < 2 or not np.all(np.diff(t) > 0) or not np.all(np.isfinite(ds["x_m"].values)):
        raise InputError(f"{path}: time must increase over at least two samples and x_m be finite")
    return ds


def simulate_run(stimulus: Stimulus, params: Parameters, duration: float | None = None) -> xr.Dataset:
    """The run a movie shows: the quasi-static form, compiled solver, with the tolerance and
    sampling of ``buccalmass simulate --quasi-static`` (rtol 1e-7, 1 ms), so that a run file
    written by that command and its stimulus give the same movie.

    Parameters
    ----------
    stimulus : Stimulus
        Stimulation frequencies over time [Hz].
    params : Parameters
        The model's parameters [SI units].
    duration : float, optional
        Length of the run [s]; default the stimulus's end.

    Returns
    -------
    xarray.Dataset
        :func:`buccalmass.solve.simulate`'s result, sampled every :data:`SIMULATE_DT_S` [s].
    """
    from .solve import SaveAt, Tolerances, simulate

    return simulate(stimulus, params, form="quasi-static", tolerances=Tolerances(SIMULATE_RTOL), save=SaveAt(dt=SIMULATE_DT_S),
                    duration=duration)


def movie_frames(run: xr.Dataset, params: Parameters, times: np.ndarray, *, references=(), title: str = "",
                 dpi: int = 80):
    """Yield each frame as an (height, width, 3) uint8 array (:class:`~buccalmass.plotting.cutaway.MovieFrame`).

    Parameters
    ----------
    run : xarray.Dataset
        Time courses over ``time`` [s] (:func:`load_run`, :func:`simulate_run`).
    params : Parameters
        The run's parameters (geometry, equilibria) [SI units].
    times : numpy.ndarray
        Model times of the frames [s] (:func:`frame_times`).
    references : sequence
        Lines on the displacement trace (:func:`reference_lines`).
    title : str
        The movie's title.
    dpi : int
        Resolution [1/in]: 80 gives 1120 x 480 px.

    Yields
    ------
    numpy.ndarray
        One frame per entry of ``times``, shape (height, width, 3), dtype uint8 (RGB).
    """
    from .plotting.cutaway import CutawayGeometry, MovieFrame

    from .analysis.equilibria_report import equilibria_list

    frame = MovieFrame(run, CutawayGeometry.from_params(params), references, title, dpi=dpi)
    time_s = run["time"].values
    act_i2, act_i1i3 = run["act_i2"].values, run["act_i1i3"].values
    equilibria = {}  # by activations: frames at rest or with a muscle held share them
    for t in times:
        # the equilibria at the activations of this moment (where the sphere would settle if they were held)
        a2 = min(max(float(np.interp(t, time_s, act_i2)), 0.0), 1.0)
        a13 = min(max(float(np.interp(t, time_s, act_i1i3)), 0.0), 1.0)
        if (a2, a13) not in equilibria:
            equilibria[a2, a13] = equilibria_list(a2, a13, params)
        frame.draw(float(t), equilibria[a2, a13])
        yield frame.rgb()


def _mp4_encoder():
    try:
        import imageio_ffmpeg

        imageio_ffmpeg.get_ffmpeg_exe()
    except Exception as exc:
        raise InputError(f"MP4 encoding is unavailable ({type(exc).__name__}: {exc}); write a .gif instead (--out movie.gif)") from None
    return imageio_ffmpeg


def write_movie(run: xr.Dataset, params: Parameters, path: str | Path, *, fps: float = 25.0, speed: float = 1.0,
                dpi: int = 80, title: str = "", references: Sequence | None = None,
                progress: Callable[[int, int], None] | None = None, format: str | None = None) -> int:
    """Write the movie of ``run`` to ``path`` (``.mp4`` or ``.gif``), atomically; return the number of frames.

    Parameters
    ----------
    run : xarray.Dataset
        Time courses over ``time`` [s] (``x_m`` [m], ``x_bml`` [BML], activations [-], forces [N]).
    params : Parameters
        The run's parameters (for the geometry and the reference lines).
    path : str or pathlib.Path
        The movie file, ``.mp4`` or ``.gif``.
    fps : float
        Frames per second of the movie [1/s].
    speed : float
        Model seconds per movie second [-].
    dpi : int
        Resolution: 80 gives 1120 x 480 px.
    title : str
        The movie's title, drawn on every frame.
    references : sequence, optional
        Reference lines (:func:`reference_lines` by default).
    progress : callable, optional
        Called as ``progress(done, total)`` after each frame.
    format : {"mp4", "gif"}, optional
        The format; default from the suffix of ``path``.

    Returns
    -------
    int
        The number of frames written.

    Raises
    ------
    InputError
        For another suffix or format, a ``dpi`` out of range, or ``fps`` and ``speed`` that
        give no frame or too many (:func:`frame_times`).
    """
    path = Path(path)
    suffix = f".{format.lower()}" if format else path.suffix.lower()
    if suffix not in MOVIE_SUFFIXES:
        raise InputError(f"--out {path}: use .mp4 or .gif")
    check_dpi(dpi)
    t = run["time"].values
    times = frame_times(float(t[0]), float(t[-1] - t[0]), fps, speed)
    refs = reference_lines(params) if references is None else references
    frames = movie_frames(run, params, times, references=refs, title=title, dpi=int(dpi))
    total = times.size

    def counted():
        for k, rgb in enumerate(frames, 1):
            yield rgb
            if progress is not None:
                progress(k, total)

    with atomic_path(path) as tmp:
        if suffix == ".mp4":
            ffmpeg = _mp4_encoder()
            stream = counted()
            first = next(stream)
            h, w = first.shape[:2]
            writer = ffmpeg.write_frames(str(tmp), (w, h), fps=fps, codec="libx264", pix_fmt_in="rgb24",
                                         pix_fmt_out="yuv420p", macro_block_size=2, quality=7,
                                         output_params=["-f", "mp4"], ffmpeg_log_level="error")
            writer.send(None)
            try:
                writer.send(first)
                for rgb in stream:
                    writer.send(rgb)
            finally:
                writer.close()
        else:
            from PIL import Image

            def paletted(rgb):
                return Image.fromarray(rgb).quantize(colors=255, method=Image.Quantize.FASTOCTREE, dither=Image.Dither.NONE)

            stream = counted()
            first = paletted(next(stream))
            first.save(tmp, format="GIF", save_all=True, append_images=(paletted(f) for f in stream),
                       duration=1000.0 / fps, loop=0, optimize=False)
    return total
