"""Writing closed-loop runs: NetCDF with the event log inside, or CSV with ``RUN.events.csv`` beside it.

Both carry the provenance of every output (:mod:`buccalmass.provenance`): the NetCDF file in its
attributes, the CSV file and the event file each in a sidecar ``<file>.provenance.json``.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING

from ..errors import InputError
from ..io import atomic_path, check_writable, write_run

if TYPE_CHECKING:
    import xarray as xr

__all__ = ["events_path", "check_outputs", "write_closed_loop"]


def events_path(out: Path) -> Path:
    """``RUN.events.csv`` beside a CSV output ``RUN.csv``.

    Parameters
    ----------
    out : pathlib.Path
        The run's CSV file.

    Returns
    -------
    pathlib.Path
        ``RUN.events.csv`` in the same folder.
    """
    return out.with_name(out.stem + ".events.csv")


def check_outputs(out: Path) -> None:
    """Fail before any work if the output (and, for CSV, the event file) cannot be written.

    Parameters
    ----------
    out : pathlib.Path
        The ``--out`` file.

    Raises
    ------
    InputError
        When the event file of a CSV output cannot be written.
    """
    if out.suffix.lower() == ".csv":
        try:
            check_writable(events_path(out))
        except InputError as exc:
            raise InputError(f"--out {exc}") from None


def write_closed_loop(ds: xr.Dataset, out: Path, provenance: dict | None = None) -> list[Path]:
    """Write a single closed-loop run (all or nothing) with its ``provenance``
    (:func:`buccalmass.provenance.provenance`); returns the files written.

    Parameters
    ----------
    ds : xarray.Dataset
        One closed-loop run (:func:`buccalmass.control.simulate_closed_loop`).
    out : pathlib.Path
        The output file: ``.csv`` (time courses, and the event log in ``RUN.events.csv``) or a
        format :func:`buccalmass.io.write_run` writes whole.
    provenance : dict, optional
        Provenance record for the sidecars; none when None.

    Returns
    -------
    list of pathlib.Path
        The files written (not counting sidecars).
    """
    from ..io import sidecar_path
    from .run import event_table

    out = Path(out)
    body = ds.drop_dims("event") if out.suffix.lower() == ".csv" else ds
    if out.suffix.lower() == ".csv":
        body = body.drop_vars([v for v in body.data_vars if body[v].dims != ("time",)])
        body.attrs = dict(ds.attrs)
        events = event_table(ds)
        lines = ["time_s,neuron,value"] + [f"{t!r},{n},{v}" for t, n, v in zip(events.time_s.tolist(), events.neuron, events.value)]
        ev = events_path(out)
        # the event file and its sidecar are renamed into place only once the run's CSV and its sidecar are
        with atomic_path(ev) as ev_tmp, atomic_path(sidecar_path(ev)) if provenance is not None else _nothing() as ev_side:
            ev_tmp.write_text("\n".join(lines) + "\n", encoding="utf-8")
            if provenance is not None:
                ev_side.write_text(json.dumps(provenance, indent=2) + "\n", encoding="utf-8")
            write_run(body, out, provenance)
        return [out, ev]
    write_run(body, out, provenance)
    return [out]


class _nothing:
    def __enter__(self):
        return None

    def __exit__(self, *exc):
        return False
