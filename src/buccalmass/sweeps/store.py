"""The sweep store: an xarray Dataset in Zarr (format 3) over the dimension ``member``.

Layout (``docs/sweeps.md``): one variable per factor (the inputs, written with the
skeleton), one per summary output (written by the workers, chunk by chunk), optional
time courses over (``member``, ``time``), and ``chunk_done`` over ``chunk``: ``True``
once a chunk's outputs are all written.  The zarr chunks along ``member`` are the
sweep's tasks, so each task owns its files and no two tasks write the same one.

How it stays correct:

* the skeleton (metadata, every array, the factors) is built in a temporary folder
  beside the target and renamed into place, so a store either exists whole or not at all;
* zarr's local store writes every chunk file atomically (temporary file, then rename); a
  task marks its chunk done only after all its data is written, so a chunk not marked is
  simply computed again, overwriting with the same bytes;
* nothing run-specific is stored (no time stamps, host names or worker counts), so a
  store finished after an interruption is byte for byte the one an uninterrupted run makes.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import tempfile
import uuid
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from ..errors import InputError

__all__ = ["OUTPUTS", "CLOSED_LOOP_OUTPUTS", "END_EQUILIBRIUM", "TIME_COURSES", "create_store", "open_existing", "done_chunks", "remove_partial_files", "remove_skeleton_leftovers", "MAKER_KEYS"]

def _outputs() -> dict[str, tuple[str, Any, str, str]]:
    """The summary variables of the one output schema (:mod:`buccalmass.schema`), with the
    dtype and fill value they have in the store: name -> (dtype, fill, units, long name)."""
    from ..schema import SUMMARY

    kinds = {"status": ("str", ""), "message": ("str", ""), "i1i3_protracts": ("bool", False),
             "steps": ("int64", -1), "rhs_evaluations": ("int64", -1)}
    out = {}
    for var in SUMMARY:
        dtype, fill = kinds.get(var.name, ("float64", np.nan))
        note = "; -1 where not run" if dtype == "int64" else ""
        out[var.name] = (dtype, fill, var.unit or "1", var.description + note)
    return out


#: The equilibrium each open-loop member's run ends in, classified per chunk on the worker
#: (:func:`buccalmass.analysis.settling.end_attractors`, the Fig 6 report's definition):
#: name -> (dtype, fill value, units, long name).
END_EQUILIBRIUM: dict[str, tuple[str, Any, str, str]] = {
    "end_equilibrium_bml": ("float64", np.nan, "BML", "where the run's final state settles with its final activations held "
                            "(200 s at constant activation: the equilibrium the run ends in); NaN for a failed member"),
    "end_attractor": ("str", "", "1", "side of that equilibrium: 'protracted' (anterior of the I1/I3 ring plane, X > 0) "
                      "or 'retracted'; '' for a failed member"),
}

#: Summary outputs per member of an open-loop sweep: name -> (dtype, fill value, units, long name).
OUTPUTS: dict[str, tuple[str, Any, str, str]] = {**_outputs(), **END_EQUILIBRIUM}

#: Summary outputs per member of a closed-loop sweep (a controller, :mod:`buccalmass.control`):
#: name -> (dtype, fill value, units, long name).
CLOSED_LOOP_OUTPUTS: dict[str, tuple[str, Any, str, str]] = {
    "status": ("str", "", "1", "outcome of the closed-loop run: ok, stalled, chattering or a solver failure"),
    "message": ("str", "", "1", "readable reason of the outcome"),
    "peak_protraction_bml": ("float64", np.nan, "BML", "largest displacement from rest over the output samples"),
    "n_events": ("int64", -1, "1", "neuron changes in the event log; -1 where not run"),
    "n_cycles": ("int64", -1, "1", "complete cycles (one onset of the controller's I2 drive to the next, control/cycles.py); -1 where not run"),
    "cycle_period_s": ("float64", np.nan, "s", "period of the last complete cycle (NaN: fewer than one complete cycle)"),
    "mean_cycle_period_s": ("float64", np.nan, "s", "mean period of the complete cycles (NaN: none)"),
    "n_bite_cycles": ("int64", -1, "1", "complete cycles that were bites (I1/I3's active impulse up to the peak > 0, the paper's "
                      "criterion; control/cycles.py cycle_table); -1 where not run"),
    "n_swallow_cycles": ("int64", -1, "1", "complete cycles that were swallows (that impulse < 0); -1 where not run"),
    "n_rejection_cycles": ("int64", -1, "1", "complete cycles that were rejections (the grasper closed early in protraction, "
                           "control/cycles.py); -1 where not run"),
    "steps": ("int64", -1, "1", "integration steps (accepted and rejected); -1 where not run"),
    "rhs_evaluations": ("int64", -1, "1", "right-hand-side evaluations; -1 where not run"),
}


def _time_courses() -> dict[str, tuple[str, str]]:
    from ..schema import VARIABLES

    names = ("x_bml", "act_i2", "act_i1i3", "f_i2_n", "f_i1i3_n", "f_i1i3_active_n", "f_hinge_n")
    return {name: (VARIABLES[name].unit, VARIABLES[name].description) for name in names}


#: Time courses saved with ``[save] time_courses = true``: name -> (units, long name).
TIME_COURSES: dict[str, tuple[str, str]] = _time_courses()
#: Attributes that say how a store was made; a rerun must match every one to resume.
MAKER_KEYS = ("spec", "buccalmass_version", "parameters", "chunk_size", "layout_version")
LAYOUT_VERSION = 4  # 3: end_equilibrium_bml, end_attractor, final_* (and closed-loop stores); 4: n_*_cycles in closed-loop stores


def _open_group(path: Path, mode: str = "r"):
    import zarr

    return zarr.open_group(str(path), mode=mode, zarr_format=3)


def create_store(
    path: Path,
    factors: Mapping[str, np.ndarray],
    factor_attrs: Mapping[str, Mapping[str, str]],
    attrs: Mapping[str, Any],
    chunk_size: int,
    times: np.ndarray | None = None,
    outputs: Mapping[str, tuple[str, Any, str, str]] | None = None,
) -> None:
    """Write the skeleton of a store at ``path`` atomically (a temporary folder renamed into place).

    ``factors``: the members' inputs ``{name: (n,)}``; ``attrs``: the store's attributes
    (must include :data:`MAKER_KEYS`); ``times``: the time-course samples [s] or None;
    ``outputs``: the summary outputs (default :data:`OUTPUTS`; :data:`CLOSED_LOOP_OUTPUTS`).
    An existing store at ``path`` is replaced only after the new skeleton is complete.

    Written with Zarr itself, in xarray's layout (``dimension_names`` for the dimensions,
    ``units``/``long_name`` attributes, consolidated metadata), so ``xarray.open_zarr`` reads
    it as the Dataset of docs/sweeps.md: only the factors and the coordinates are written,
    every output array is its metadata alone (read as its fill value until a task writes
    it).  Not through ``xarray.Dataset.to_zarr``: a sweep's worker never imports xarray,
    which with pandas and the dask.array its Dataset loads is about 1.2 s of CPU per process
    on the 2-core machine (CHANGELOG.md, "Start-up, sixth pass").  A test checks the
    layout against the store xarray writes from the same Dataset.

    Parameters
    ----------
    path : pathlib.Path
        The store (``*.zarr``).
    factors : mapping of str to numpy.ndarray
        Each factor's value per member, shape (n,), in its unit.
    factor_attrs : mapping of str to mapping
        Each factor's attributes (``units``, ``long_name``).
    attrs : mapping
        The store's attributes.
    chunk_size : int
        Members per chunk.
    times : numpy.ndarray, optional
        Time-course samples [s], shape (n_times,); no time courses when None.
    outputs : mapping, optional
        Name -> (dtype, fill value, units, long name) of each summary output.
    """
    import warnings

    import zarr

    n = len(next(iter(factors.values())))
    n_chunks = -(-n // chunk_size)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)  # made now, after every input was checked
    tmp = Path(tempfile.mkdtemp(prefix=f".{path.name}.", suffix=".partial", dir=path.parent))
    try:
        with warnings.catch_warnings():
            # zarr: consolidated metadata is not yet in the Zarr 3 spec (it lets xarray open the store
            # quickly); zarr: variable-length strings are not yet in the spec either
            warnings.simplefilter("ignore")
            root = zarr.open_group(str(tmp), mode="w", zarr_format=3, attributes=dict(attrs))

            def array(name, dims, shape, chunks, dtype, fill, var_attrs, data=None):
                arr = root.create_array(name, shape=shape, chunks=chunks, dtype=dtype, fill_value=fill,
                                        dimension_names=dims, attributes=dict(var_attrs))
                if data is not None:
                    arr[...] = data

            array("member", ("member",), (n,), (chunk_size,), "int64", 0, {"long_name": "sweep member"}, np.arange(n, dtype=np.int64))
            for name, values in factors.items():
                array(name, ("member",), (n,), (chunk_size,), "float64", np.nan, factor_attrs[name], np.asarray(values, dtype=float))
            for name, (dtype, fill, units, long_name) in (OUTPUTS if outputs is None else outputs).items():
                array(name, ("member",), (n,), (chunk_size,), str if dtype == "str" else dtype, fill, {"units": units, "long_name": long_name})
            if times is not None:
                array("time", ("time",), (times.size,), (times.size,), "float64", np.nan, {"units": "s", "long_name": "time"}, times)
                for name, (units, long_name) in TIME_COURSES.items():
                    array(name, ("member", "time"), (n, times.size), (chunk_size, times.size), "float64", np.nan,
                          {"units": units, "long_name": long_name})
            array("chunk_done", ("chunk",), (n_chunks,), (1,), "bool", False,
                  {"long_name": "all outputs of this chunk of members are written", "units": "1"})
            zarr.consolidate_metadata(str(tmp), zarr_format=3)
        old = None
        if path.exists():
            old = path.with_name(f".{path.name}.old-{uuid.uuid4().hex}")
            os.replace(path, old)
        os.replace(tmp, path)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def open_existing(path: Path) -> dict[str, Any] | None:
    """The attributes of the store at ``path``, or None if there is none.

    Raises :class:`InputError` if ``path`` exists but is not a sweep store.

    Parameters
    ----------
    path : pathlib.Path
        Where the store would be.

    Returns
    -------
    dict or None
        The store's attributes; None when nothing is at ``path``.
    """
    path = Path(path)
    if not path.exists():
        return None
    try:
        group = _open_group(path)
        attrs = dict(group.attrs)
    except Exception:
        raise InputError(f"{path}: exists and is not a sweep store; choose another --out (or remove it)") from None
    if "spec" not in attrs or "chunk_size" not in attrs:
        raise InputError(f"{path}: exists and is not a sweep store; choose another --out (or remove it)")
    return attrs


def done_chunks(path: Path) -> np.ndarray:
    """Boolean mask of the chunks whose outputs are all written.

    Parameters
    ----------
    path : pathlib.Path
        The store.

    Returns
    -------
    numpy.ndarray
        Shape (n_chunks,), dtype bool.
    """
    group = _open_group(path)
    arr = group["chunk_done"]
    try:
        return np.asarray(arr[:], dtype=bool)
    except Exception:  # an unreadable marker (should not happen: writes are atomic) counts as not done
        out = np.zeros(arr.shape[0], dtype=bool)
        for i in range(out.size):
            with contextlib.suppress(Exception):
                out[i] = bool(arr[i])
        return out


def remove_partial_files(path: Path) -> int:
    """Delete the temporary files (``*.partial``) a killed writer left inside the store.

    Parameters
    ----------
    path : pathlib.Path
        The store.

    Returns
    -------
    int
        Number of files deleted.
    """
    count = 0
    for tmp in Path(path).rglob("*.partial"):
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
            count += 1
    return count


def remove_skeleton_leftovers(path: Path) -> int:
    """Delete the temporary folders (``.NAME.*.partial`` beside the store) of skeletons whose
    writer was cut short (:func:`create_store` renames a finished one into place).

    Parameters
    ----------
    path : pathlib.Path
        The store.

    Returns
    -------
    int
        Number of folders deleted.
    """
    path = Path(path)
    count = 0
    for tmp in path.parent.glob(f".{path.name}.*.partial"):
        shutil.rmtree(tmp, ignore_errors=True)
        count += 1
    return count


_GROUPS: dict[tuple[str, str], Any] = {}


def _cached_group(path: Path, key: str):
    """The store opened for writing, once per worker process and store (``key``: the store's
    spec digest, so a store replaced with --overwrite is opened afresh).  Only chunk files change
    during a sweep, never the metadata, so the opened group stays valid."""
    return _per_store(_GROUPS, path, key, lambda: _open_group(path, mode="r+"))


def _per_store(cache: dict, path: Path, key: str, make):
    """``cache``'s entry for the store at ``path`` with spec digest ``key``, made by ``make()`` the
    first time; a worker keeps at most 9 stores' entries (then forgets them all)."""
    k = (str(path), key)
    if k not in cache:
        if len(cache) > 8:
            cache.clear()
        cache[k] = make()
    return cache[k]


_ASYNC_ARRAYS: dict[tuple[str, str], dict[str, Any]] = {}


async def _write_all(path: Path, key: str, lo: int, hi: int, outputs: Mapping[str, np.ndarray]) -> None:
    import asyncio

    import zarr.api.asynchronous as zarr_async

    arrays = _per_store(_ASYNC_ARRAYS, path, key, dict)
    missing = [name for name in outputs if name not in arrays]
    if missing:
        group = await zarr_async.open_group(store=str(path), mode="r+", zarr_format=3)
        arrays.update(zip(missing, await asyncio.gather(*(group.getitem(name) for name in missing))))
    await asyncio.gather(*(arrays[name].setitem(slice(lo, hi), values) for name, values in outputs.items()))


def write_chunk(path: Path, lo: int, hi: int, chunk: int, outputs: Mapping[str, np.ndarray], key: str = "") -> None:
    """Write one chunk's outputs (``{name: values}`` for members ``lo:hi``), then mark it done.

    The outputs' arrays are written concurrently, in one pass of Zarr's asynchronous API
    (measured: ~15 ms instead of ~45 ms for a sweep's 19 arrays, one after the other); the
    chunk is marked done only once they are all written.

    Parameters
    ----------
    path : pathlib.Path
        The store.
    lo, hi : int
        Half-open range of the chunk's members.
    chunk : int
        Chunk index.
    outputs : mapping of str to numpy.ndarray
        Each output's values for the members, shape (hi - lo,) or (hi - lo, n_times).
    key : str
        The store's spec digest (which opened store to reuse).
    """
    import asyncio

    try:
        asyncio.get_running_loop()
    except RuntimeError:  # no event loop in this thread (a Dask worker's task thread)
        asyncio.run(_write_all(Path(path), key, lo, hi, outputs))
    else:  # called from a running event loop (a notebook): one array after the other
        group = _cached_group(path, key)
        for name, values in outputs.items():
            group[name][lo:hi] = values
    _cached_group(path, key)["chunk_done"][chunk] = True


def read_factors(path: Path, names, lo: int, hi: int, key: str = "") -> dict[str, np.ndarray]:
    """The factor values of members ``lo:hi`` as stored.

    Parameters
    ----------
    path : pathlib.Path
        The store.
    names : sequence of str
        Factor names.
    lo, hi : int
        Half-open range of members.
    key : str
        The store's spec digest (which opened store to reuse).

    Returns
    -------
    dict of str to numpy.ndarray
        Each factor's values, shape (hi - lo,), float.
    """
    group = _cached_group(path, key)
    return {name: np.asarray(group[name][lo:hi], dtype=float) for name in names}


def attrs_json(value: Any) -> str:
    """A value as compact JSON with sorted keys (the store's attributes compare as text).

    Parameters
    ----------
    value : object
        Anything :func:`json.dumps` writes.

    Returns
    -------
    str
        The JSON text.
    """
    return json.dumps(value, sort_keys=True, separators=(",", ":"))
