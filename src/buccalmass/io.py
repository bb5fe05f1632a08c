"""File output that never leaves a partial or corrupted file behind.

Everything the package writes goes through :func:`atomic_path` (write to a
temporary file in the same folder, then rename over the target), so a failure
midway leaves no output file at all; a command that writes several files writes
them into :func:`atomic_directory` (a temporary folder beside the target, moved
into place at the end), so an interrupted run leaves the previous complete output
as it was.  :func:`check_writable` lets a command find out, before it computes
anything, that it will be able to write its output; it creates nothing.  A file without a
place for metadata (CSV) gets its provenance record in a sidecar ``<file>.provenance.json``
(:func:`sidecar_path`), written with it by :func:`atomic_path_with_sidecar`: both or neither.
Problems with the file system are reported as
:class:`~buccalmass.errors.InputError` naming the path.
"""

from __future__ import annotations

import contextlib
import json
import os
import tempfile
from pathlib import Path
from typing import Iterator

from .errors import InputError
from .signals import deferred_signals, note_written

#: Temporary folders of the atomic_directory blocks now open (their files are not outputs yet).
_ACTIVE_FOLDERS: list[Path] = []

__all__ = [
    "atomic_directory",
    "atomic_path",
    "atomic_path_with_sidecar",
    "atomic_write_text",
    "check_writable",
    "header_is_data",
    "jsonable",
    "sidecar_path",
    "write_png",
    "write_run",
    "write_sidecar",
]


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _make_parent(path: Path) -> list[Path]:
    """Create the missing folders above ``path``; return those created (outermost first)."""
    missing = [d for d in reversed(path.parents) if not d.exists()]
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"{path}: cannot create its folder ({exc.strerror or exc})") from None
    return missing


def _remove_empty(folders: list[Path]) -> None:
    """Remove folders we created, innermost first, if they are still empty."""
    for folder in reversed(folders):
        with contextlib.suppress(OSError):
            folder.rmdir()


def _existing_ancestor(path: Path) -> Path:
    for candidate in (path, *path.parents):
        if candidate.exists():
            return candidate
    return Path(".")


def check_writable(path: str | Path, *, directory: bool = False) -> Path:
    """Raise :class:`InputError` now if ``path`` (a file, or a folder with
    ``directory=True``) could not be written later.

    Nothing is created: missing folders are made only when the output is written
    (:func:`atomic_path`, :func:`atomic_directory`), after every input has been
    checked, so a bad value never leaves an empty output folder behind.

    Parameters
    ----------
    path : str or Path
        The output file or folder.
    directory : bool
        ``path`` is a folder.

    Returns
    -------
    Path
        ``path`` as a Path.
    """
    path = Path(path)
    what = "the folder" if directory else "its folder"
    if directory:
        if path.exists() and not path.is_dir():
            raise InputError(f"{path}: exists and is not a folder")
        start = path
    else:
        if path.is_dir():
            raise InputError(f"{path}: is a folder, not a file")
        start = path.parent
    base = _existing_ancestor(start)
    if not base.is_dir():
        raise InputError(f"{path}: cannot create {what} ({base} is not a folder)")
    try:
        fd, probe = tempfile.mkstemp(prefix=".buccalmass-probe.", dir=base)
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        verb = "write there" if base == start else f"create {what}"
        raise InputError(f"{path}: cannot {verb} ({exc.strerror or exc})") from None
    return path


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it to ``path`` on success.

    On any exception (and on an interrupt, :class:`buccalmass.signals.Interrupted`)
    the temporary file is removed, folders created for it are removed again, and
    ``path`` is untouched.  The file gets the usual permissions (0666 less the umask).

    Parameters
    ----------
    path : str or Path
        The output file.

    Yields
    ------
    Path
        The temporary path to write to.
    """
    path = Path(path)
    created = _make_parent(path)
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".part", dir=path.parent)
    except OSError as exc:
        _remove_empty(created)
        raise InputError(f"{path}: cannot write ({exc.strerror or exc})") from None
    os.close(fd)
    tmp_path = Path(tmp)
    done = False
    try:
        yield tmp_path
        os.chmod(tmp_path, 0o666 & ~_umask())
        with deferred_signals():
            os.replace(tmp_path, path)
            done = True
            if not any(path.is_relative_to(d) for d in _ACTIVE_FOLDERS):  # a file of a folder still being made is not kept
                note_written(path)
    except OSError as exc:
        raise InputError(f"{path}: cannot write ({exc.strerror or exc})") from None
    finally:
        with contextlib.suppress(FileNotFoundError):
            tmp_path.unlink()
        if not done:
            _remove_empty(created)


@contextlib.contextmanager
def atomic_directory(path: str | Path) -> Iterator[Path]:
    """Yield a temporary folder beside ``path``; move its contents into ``path`` on success.

    For commands that write several files: write them all into the yielded
    folder.  When the block ends normally the folder becomes ``path`` (one rename
    if ``path`` does not exist or is empty; otherwise each new entry replaces the
    one of the same name, other files in ``path`` are left alone), with SIGINT and
    SIGTERM held during the moves.  On any exception or interrupt the temporary
    folder is deleted and ``path``, with a previous complete output, is untouched.

    Parameters
    ----------
    path : str or Path
        The output folder.

    Yields
    ------
    Path
        The temporary folder to write into.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> out = pathlib.Path(tempfile.mkdtemp()) / "figures"
    >>> with atomic_directory(out) as tmp:
    ...     _ = (tmp / "a.txt").write_text("a")
    >>> sorted(p.name for p in out.iterdir())
    ['a.txt']
    >>> import shutil; shutil.rmtree(out.parent)
    """
    import shutil

    given = Path(path)
    path = Path(os.path.abspath(given))  # "." or "out/.." have a real name and parent
    if path.exists() and not path.is_dir():
        raise InputError(f"{given}: exists and is not a folder")
    created = _make_parent(path)
    try:
        try:
            tmp = Path(tempfile.mkdtemp(prefix=f".{path.name}.", suffix=".part", dir=path.parent))
        except OSError:
            if not path.is_dir():
                raise
            # the parent is not writable (e.g. --out . in a home folder): a hidden folder inside
            # the target works the same, since its entries are moved into the target one by one
            tmp = Path(tempfile.mkdtemp(prefix=".buccalmass.", suffix=".part", dir=path))
    except OSError as exc:
        _remove_empty(created)
        raise InputError(f"{given}: cannot create the folder ({exc.strerror or exc})") from None
    done = False
    _ACTIVE_FOLDERS.append(tmp)
    try:
        yield tmp
        with deferred_signals():
            _move_into_place(tmp, path)
            done = True
            note_written(given)
    except OSError as exc:
        raise InputError(f"{given}: cannot write ({exc.strerror or exc})") from None
    finally:
        _ACTIVE_FOLDERS.remove(tmp)
        shutil.rmtree(tmp, ignore_errors=True)
        if not done:
            _remove_empty(created)


def _move_into_place(tmp: Path, path: Path) -> None:
    mode = 0o777 & ~_umask()
    os.chmod(tmp, mode)
    if tmp.parent != path.parent:  # the temporary folder is inside the target
        for entry in sorted(tmp.iterdir()):
            _replace_entry(entry, path / entry.name, path)
        return
    if not path.exists() or (path.is_dir() and not any(path.iterdir())):
        if path.exists():
            path.rmdir()
        os.rename(tmp, path)
        return
    for entry in sorted(tmp.iterdir()):
        _replace_entry(entry, path / entry.name, path)


def _replace_entry(entry: Path, target: Path, folder: Path) -> None:
    """Move ``entry`` to ``target`` (in ``folder``), replacing a file or a whole folder there."""
    import shutil

    if entry.is_dir() and target.is_dir():
        old = Path(tempfile.mkdtemp(prefix=f".{entry.name}.", suffix=".old", dir=folder))
        os.rename(target, old / entry.name)
        os.rename(entry, target)
        shutil.rmtree(old, ignore_errors=True)
    else:
        os.replace(entry, target)


def check_out_folder(out: Path, marker: str) -> None:
    """Fail before any work if ``out`` cannot receive the outputs (a new folder, an empty one,
    or one holding a previous output with ``marker``, e.g. ``fit.json``); writes nothing.

    Parameters
    ----------
    out : Path
        The output folder.
    marker : str
        The file a previous output of the command holds (e.g. ``fit.json``).
    """
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {out}: exists and is not a folder")
    if out.is_dir() and any(out.iterdir()) and not (out / marker).exists():
        raise InputError(f"--out {out}: folder holds other files and no {marker}; choose a new or empty folder")
    ancestor = out.parent.resolve()
    while not ancestor.exists():
        ancestor = ancestor.parent
    try:  # a probe folder in the nearest existing ancestor, removed at once
        os.rmdir(tempfile.mkdtemp(prefix=".buccalmass-probe.", dir=ancestor))
    except OSError as exc:
        raise InputError(f"--out {out}: cannot write in {ancestor} ({exc.strerror or exc})") from None


def read_csv_text(path: str | Path, what: str, **options):
    """Read a CSV file as text columns (``pandas.DataFrame`` of ``str``, ``#`` comments skipped,
    column names stripped), with the package's one-line errors for a folder, a missing or empty
    file and a file that is not CSV; ``what`` names the file's kind in them ("stimulus file").
    ``options`` go to :func:`pandas.read_csv` (e.g. its missing-value rules).

    Parameters
    ----------
    path : str or Path
        The CSV file.
    what : str
        The file's kind, for messages.
    **options
        Further options of :func:`pandas.read_csv`.

    Returns
    -------
    pandas.DataFrame
        The columns, as text.
    """
    import pandas as pd

    path = Path(path)
    where = str(path)
    if path.is_dir():
        raise InputError(f"{where}: is a folder, not a {what}")
    if not path.is_file():
        raise InputError(f"{where}: no such file")
    try:
        frame = pd.read_csv(path, dtype=str, skipinitialspace=True, comment="#", **options)
    except pd.errors.EmptyDataError:
        raise InputError(f"{where}: file is empty") from None
    except (pd.errors.ParserError, UnicodeDecodeError) as exc:
        raise InputError(f"{where}: not a CSV file ({str(exc).splitlines()[0]})") from None
    frame.columns = [str(c).strip() for c in frame.columns]
    return frame


def header_is_data(names) -> bool:
    """True if every column name of a CSV reads as a number: its first line is data, not a header.

    Parameters
    ----------
    names : sequence
        The column names pandas read.

    Returns
    -------
    bool
        Whether the first line is data.

    Examples
    --------
    >>> header_is_data(["0", "20", "0.1"]), header_is_data(["time_s", "i2_hz"])
    (True, False)
    """
    try:
        # pandas renames a repeated name "0.5" to "0.5.1": the part before the second dot is the number
        [float(str(n).rsplit(".", 1)[0] if str(n).count(".") > 1 else n) for n in names]
    except ValueError:
        return False
    return len(names) > 0


def write_json_and_figures(out: str | Path, documents: dict, figures: dict, *, dpi: int = 110) -> None:
    """Write JSON documents and PNG figures into the folder ``out``, all or none (:func:`atomic_directory`).

    Parameters
    ----------
    out : str or Path
        The output folder.
    documents : dict
        {file name: JSON-ready object}; values JSON cannot encode are written as text.
    figures : dict
        {file name: matplotlib Figure}, written as PNG.
    dpi : int
        Resolution of the figures [dots per inch].
    """
    import json

    with atomic_directory(out) as folder:
        for name, doc in documents.items():
            with atomic_path(folder / name) as tmp:
                tmp.write_text(json.dumps(doc, indent=1, default=str))
        for name, fig in figures.items():
            with atomic_path(folder / name) as tmp:
                write_png(fig, tmp, dpi)


def write_png(figure, target, dpi: float) -> None:
    """Write ``figure`` as PNG at ``dpi``, drawn once: the same file as ``figure.savefig(target,
    format="png", dpi=dpi)``.

    ``savefig`` of a figure with a layout engine (constrained layout) draws it twice: once with
    rendering disabled to run the layout, then again to render.  Drawing on an Agg canvas at
    the output's dpi runs the layout inside the one draw that renders; the file (pixels and
    metadata) is byte for byte the one ``savefig`` writes.  The figure keeps ``dpi`` and the
    Agg canvas afterwards.

    Parameters
    ----------
    figure : matplotlib.figure.Figure
        The figure.
    target : str, pathlib.Path or binary file
        Where to write.
    dpi : float
        Resolution [dots per inch].
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    figure.set_dpi(dpi)
    FigureCanvasAgg(figure).print_png(target)


def atomic_write_text(path: str | Path, text: str) -> None:
    """Write ``text`` to ``path`` atomically (UTF-8).

    Parameters
    ----------
    path : str or Path
        The output file.
    text : str
        Its content.
    """
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")


def jsonable(value):
    """``value`` with NumPy scalars made Python numbers, for :func:`json.dumps` (strict JSON).

    Parameters
    ----------
    value : object
        A result: dicts (keys made str), lists and tuples (made lists), numbers, anything else as is.

    Returns
    -------
    object
        The same structure; a non-finite float (NaN, inf) becomes None (JSON has no such number).
    """
    import math

    import numpy as np

    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if isinstance(value, (np.floating, float)):
        return float(value) if math.isfinite(value) else None
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.bool_):
        return bool(value)
    return value


def sidecar_path(path: str | Path) -> Path:
    """Where the provenance of a file without a place for metadata goes.

    Parameters
    ----------
    path : str or Path
        The output file.

    Returns
    -------
    Path
        ``<path>.provenance.json`` beside it.
    """
    path = Path(path)
    return path.with_name(path.name + ".provenance.json")


def write_sidecar(path: str | Path, record: dict) -> Path:
    """Write ``record`` as JSON beside ``path`` (:func:`sidecar_path`), atomically.

    Parameters
    ----------
    path : str or Path
        The output file the record describes.
    record : dict
        The provenance record (:func:`buccalmass.provenance.provenance`).

    Returns
    -------
    Path
        The sidecar written.
    """
    side = sidecar_path(path)
    atomic_write_text(side, json.dumps(record, indent=2) + "\n")
    return side


@contextlib.contextmanager
def atomic_path_with_sidecar(path: str | Path, record: dict | None) -> Iterator[Path]:
    """:func:`atomic_path` for ``path`` plus its provenance sidecar: both or neither.

    The sidecar (:func:`sidecar_path`) is written from ``record`` and both are renamed into
    place when the block ends without an exception.

    Parameters
    ----------
    path : str or Path
        The output file.
    record : dict or None
        The provenance record (:func:`buccalmass.provenance.provenance`); ``None`` writes
        ``path`` alone.

    Yields
    ------
    Path
        The temporary path to write ``path`` to.
    """
    if record is None:
        with atomic_path(path) as tmp:
            yield tmp
        return
    with atomic_path(sidecar_path(path)) as side_tmp, atomic_path(path) as tmp:
        side_tmp.write_text(json.dumps(record, indent=2) + "\n", encoding="utf-8")
        yield tmp


def _csv_columns() -> tuple[str, ...]:
    from .schema import LOOP_COURSES, TIME_COURSES

    return ("time_s",) + tuple(v.name for v in TIME_COURSES + LOOP_COURSES)


def _csv_text(columns: dict) -> str:
    """CSV text of equal-length float columns ``{name: array}`` at full double precision."""
    # repr() is the shortest text that reads back to the same double (full precision),
    # and joining it is several times faster than DataFrame.to_csv with a float format
    import numpy as np

    table = np.column_stack([np.asarray(v, dtype=float) for v in columns.values()])
    rows = (",".join(map(repr, row)) for row in table.tolist())
    return ",".join(columns) + "\n" + "\n".join(rows) + "\n"


def arrays_to_columns(arrays: dict) -> dict:
    """The CSV columns of a single run given as :func:`buccalmass.solve.simulate`'s
    ``output="arrays"`` (member first, one member): ``time_s`` and the schema's time courses in
    its order (no xarray, no pandas).

    Parameters
    ----------
    arrays : dict
        The run's arrays (member first, one member) [SI units].

    Returns
    -------
    dict
        ``{column: array}``, ``time_s`` first [s, SI units].
    """
    columns = {"time_s": arrays["time"]}
    n_t = len(arrays["time"])
    for name in _csv_columns()[1:]:
        if name in arrays:
            value = arrays[name]
            if value.ndim != 2 or value.shape != (1, n_t):
                raise ValueError(f"write_run: {name} is not one member's time course (shape {value.shape})")
            columns[name] = value[0]
    return columns


def run_to_frame(ds):
    """A single run (:func:`buccalmass.solve.simulate` output) as a DataFrame, time as
    ``time_s``: the time courses of the schema (:mod:`buccalmass.schema`) in its order,
    then any other variable over ``time``; the column names carry the units.

    Parameters
    ----------
    ds : xarray.Dataset
        A single run.

    Returns
    -------
    pandas.DataFrame
        The columns, ``time_s`` first [s, SI units].
    """
    import pandas as pd

    columns = {"time_s": ds["time"].values}
    for name in _csv_columns()[1:]:
        if name in ds:
            columns[name] = ds[name].values
    for name, var in ds.data_vars.items():
        if name not in columns and var.dims == ("time",):
            columns[name] = var.values
    return pd.DataFrame(columns)


def write_run(ds, path: str | Path, provenance: dict | None = None) -> None:
    """Write a run as CSV (``.csv``: plain CSV at full double precision, units in
    the column names' suffixes) or NetCDF (``.nc``, units in attributes).  Atomic.

    ``ds`` is a single run's Dataset, or for CSV also its arrays (``simulate(...,
    output="arrays")``: a CSV is then written without importing xarray or pandas).
    ``provenance`` (:func:`buccalmass.provenance.provenance`) goes into the NetCDF
    attributes, or beside a CSV as ``<file>.provenance.json``; both files or neither.

    Parameters
    ----------
    ds : xarray.Dataset or dict
        The run (or, for CSV, its arrays).
    path : str or Path
        Output file, ``.csv`` or ``.nc``.
    provenance : dict or None
        The provenance record; ``None``: none written.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix == ".csv":
        if isinstance(ds, dict):
            text = _csv_text(arrays_to_columns(ds))
        else:
            frame = run_to_frame(ds)
            text = _csv_text({name: frame[name].to_numpy() for name in frame.columns})
        with atomic_path_with_sidecar(path, provenance) as tmp:  # both written before either is renamed
            tmp.write_text(text, encoding="utf-8")
    elif suffix in (".nc", ".netcdf"):
        if isinstance(ds, dict):
            raise InputError(f"{path}: a NetCDF file is written from the run's Dataset (simulate(..., output='dataset'))")
        out = ds.copy()
        out.attrs = {k: (v if isinstance(v, (str, int, float)) else str(v)) for k, v in ds.attrs.items()}
        for name, var in out.variables.items():  # text as NumPy strings: an older xarray cannot
            if var.dtype == object:              # infer an object array of empty texts (no events)
                out[name] = var.astype(str)
        if provenance is not None:
            from .provenance import provenance_attrs

            out.attrs.update(provenance_attrs(provenance))
        with atomic_path(path) as tmp:
            out.to_netcdf(tmp, engine="h5netcdf")
    else:
        raise InputError(f"{path}: unknown output format {path.suffix!r} (use .csv or .nc)")
