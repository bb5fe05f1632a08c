"""The closed-loop branch of ``buccalmass simulate --controller`` (parse, load, call, write)."""

from __future__ import annotations

import math
from pathlib import Path

from ..errors import InputError
from .io import check_outputs, write_closed_loop
from .run import simulate_closed_loop
from .spec import load_controller, load_load


def simulate_controller(controller: str, load: str | None, duration, params, out: Path, rtol: float, output_interval: float) -> str:
    """Run one closed-loop simulation and write it; returns the line to print.

    Parameters
    ----------
    controller : str
        A built-in controller's name or a controller file (TOML).
    load : str or None
        A built-in load's name or a load file; no load when None.
    duration : float or None
        Run length [s]; required.
    params : Parameters
        The parameters.
    out : pathlib.Path
        The output file (``.csv`` also writes ``RUN.events.csv``).
    rtol : float
        Relative tolerance of the integrator [-].
    output_interval : float
        Interval of the output samples [s].

    Returns
    -------
    str
        One line: the files, the number of samples and events, the status and the peak
        protraction [BML].

    Raises
    ------
    InputError
        For a missing or non-positive duration, an unknown controller or load, or an output that
        cannot be written.
    """
    ctl = load_controller(controller)
    ld = load_load(load) if load is not None else None
    if duration is None:
        raise InputError("--controller needs --duration SECONDS")
    if not (math.isfinite(duration) and duration > 0):
        raise InputError(f"--duration must be a positive number of seconds, got {duration:g}")
    check_outputs(out)
    ds = simulate_closed_loop(ctl, params, duration, load=ld, rtol=rtol, output_interval=output_interval, on_failure="raise")
    from ..provenance import provenance

    files = write_closed_loop(ds, out, provenance(params))
    return (
        f"{', '.join(map(str, files))}: {ds.sizes['time']} samples, controller {ctl.name}"
        f"{'' if ld is None else f', load {ld.name}'}, {int(ds['n_events'])} events, status {ds['status'].item()}, "
        f"peak protraction {float(ds['peak_protraction_bml']):.4f} BML"
    )
