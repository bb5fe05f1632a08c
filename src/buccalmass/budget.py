"""Checks of a requested run's size, made by the command line before any work starts.

Two rules, each raising :class:`~buccalmass.errors.InputError` with the option to change:

* **memory**: the output a command would hold in memory, estimated from its number of
  samples and its file format (:data:`BYTES_PER_SAMPLE`), must fit the budget
  ``--max-memory`` (default :data:`DEFAULT_MAX_MEMORY_BYTES`).  Without it a fine ``--dt``
  on a long run fills the machine's memory for minutes before failing.
* **summary grid**: the summary ``simulate`` prints (peak protraction, its time, the I1/I3
  impulses, :mod:`buccalmass.summary`) is read from the output samples.  A grid of fewer than
  :data:`MIN_SUMMARY_SAMPLES` samples reports as the peak a sample that the displacement's
  rise and fall (time scale: the activation time constant, 2.45 s, Table 1) passes between
  samples; 100 samples over a run put the sample spacing well below that scale for the
  runs of a few seconds the paper studies.  (The integration itself steps through every
  stimulus breakpoint whatever the output spacing.)

The estimates are pure arithmetic: nothing here imports the engine.

Examples
--------
>>> parse_memory("2GB"), parse_memory("500 MB"), parse_memory("1.5e9")
(2000000000, 500000000, 1500000000)
>>> output_memory_bytes(8501, ".nc")
2125250
"""

from __future__ import annotations

import math
import re

from .errors import InputError

__all__ = [
    "BYTES_PER_SAMPLE",
    "DEFAULT_MAX_MEMORY_BYTES",
    "MIN_SUMMARY_SAMPLES",
    "parse_memory",
    "output_memory_bytes",
    "sample_count",
    "check_output_memory",
    "check_summary_grid",
]

#: Default memory budget of a command's output [B]: 1 GB.
DEFAULT_MAX_MEMORY_BYTES = 1_000_000_000

#: Peak memory per output sample [B] by output format, measured with ``/usr/bin/time -f %M`` on
#: ``simulate --pulses "i2=20@0-5;i1i3=20@3-8.5"`` at --dt 1e-4 and 1e-5 (85,001 and 850,001
#: samples, both forms): the slope was 140-170 B per sample for NetCDF (18 time courses of 8 B
#: plus the time) and about 1,500 B per sample for CSV (pandas formats every value as text in
#: memory before writing).  Rounded up, so the estimate errs on the large side.
BYTES_PER_SAMPLE = {".nc": 250, ".csv": 1600}

#: Fewest output samples from which ``simulate`` reports a summary [-].
MIN_SUMMARY_SAMPLES = 100

_UNITS = {"": 1, "b": 1, "k": 10**3, "kb": 10**3, "m": 10**6, "mb": 10**6, "g": 10**9, "gb": 10**9, "t": 10**12, "tb": 10**12}
_MEMORY = re.compile(r"^\s*(?P<n>[0-9.]+(?:e[+-]?[0-9]+)?)\s*(?P<u>[a-z]*)\s*$", re.IGNORECASE)


def parse_memory(text: str, option: str = "--max-memory") -> int:
    """A memory size from text such as ``"2GB"``, ``"500MB"`` or ``"1e9"`` → bytes [B].

    Parameters
    ----------
    text : str
        A positive number with an optional unit B, kB, MB, GB or TB (powers of 1000).
    option : str
        The option's name, for the error message.

    Returns
    -------
    int
        The size [B].
    """
    m = _MEMORY.match(str(text))
    try:
        value = float(m["n"]) * _UNITS[m["u"].lower()]
    except (TypeError, KeyError, ValueError):  # no match, an unknown unit, a number such as "1.2.3"
        raise InputError(f"{option} {text!r}: expected a size such as 2GB, 500MB or 1e9 (bytes)") from None
    if not (math.isfinite(value) and value >= 1):
        raise InputError(f"{option} {text!r}: must be a positive size")
    return int(value)


def output_memory_bytes(samples: int, suffix: str, members: int = 1) -> int:
    """Estimated peak memory of an output of ``samples`` time samples per member [B].

    Parameters
    ----------
    samples : int
        Output samples per member [-].
    suffix : str
        The output's file suffix (``".nc"`` or ``".csv"``; any other counts as NetCDF).
    members : int
        Members held at once [-].

    Returns
    -------
    int
        The estimate [B].
    """
    return int(samples) * int(members) * BYTES_PER_SAMPLE.get(suffix.lower(), BYTES_PER_SAMPLE[".nc"])


def sample_count(duration_s: float, dt_s: float) -> int:
    """Samples of the output grid (:func:`buccalmass.timegrid.output_grid`): every ``dt_s`` from 0
    and the end ``duration_s``.

    Parameters
    ----------
    duration_s : float
        Length of the run [s].
    dt_s : float
        Output sample spacing [s].

    Returns
    -------
    int
        Samples [-].

    Examples
    --------
    >>> sample_count(8.5, 1e-3), sample_count(5.0, 100.0)
    (8501, 2)
    """
    return math.ceil(duration_s / dt_s - 1e-9) + 1


def _size_text(n_bytes: float) -> str:
    return f"{n_bytes / 1e9:.3g} GB" if n_bytes >= 1e8 else f"{n_bytes / 1e6:.3g} MB"


def check_output_memory(duration_s: float, dt_s: float, suffix: str, budget_bytes: int, *, what: str = "the output") -> None:
    """Refuse a run whose output would need more memory than ``budget_bytes`` [B].

    Parameters
    ----------
    duration_s : float
        Length of the run [s].
    dt_s : float
        Output sample spacing [s].
    suffix : str
        The output's file suffix (see :data:`BYTES_PER_SAMPLE`).
    budget_bytes : int
        The budget [B] (``--max-memory``).
    what : str
        What the output is, for the message.
    """
    from .timegrid import MAX_OUTPUT_SAMPLES

    samples = sample_count(duration_s, dt_s)
    need = output_memory_bytes(samples, suffix)
    run = f"--dt {dt_s:g} s over {duration_s:g} s is"
    if samples > MAX_OUTPUT_SAMPLES:  # beyond any budget: the engine's limit (raising --max-memory would not help)
        raise InputError(f"{run} {samples:.3g} output samples (limit {MAX_OUTPUT_SAMPLES:,}); raise --dt or shorten the run")
    if need > budget_bytes:
        raise InputError(
            f"{run} {samples:,} samples, about {_size_text(need)} of memory for {what} (--max-memory {_size_text(budget_bytes)}); "
            f"raise --dt, shorten the run, or raise --max-memory (e.g. --max-memory {math.ceil(need / 1e9)}GB)"
        )


def check_summary_grid(duration_s: float, dt_s: float) -> None:
    """Refuse an output grid too coarse for the summary read from its samples.

    Parameters
    ----------
    duration_s : float
        Length of the run [s].
    dt_s : float
        Output sample spacing [s].

    Examples
    --------
    >>> check_summary_grid(5.0, 100.0)
    Traceback (most recent call last):
    ...
    buccalmass.errors.InputError: --dt 100 s gives 2 samples over 5 s: the peak protraction and its time are read from the samples, so at least 100 are needed; use --dt 0.05 or finer
    """
    samples = sample_count(duration_s, dt_s)
    if samples < MIN_SUMMARY_SAMPLES:
        finest = duration_s / (MIN_SUMMARY_SAMPLES - 1)
        raise InputError(
            f"--dt {dt_s:g} s gives {samples} samples over {duration_s:g} s: the peak protraction and its time are read "
            f"from the samples, so at least {MIN_SUMMARY_SAMPLES} are needed; use --dt {_floor_round(finest):g} or finer"
        )


def _floor_round(value: float) -> float:
    """``value`` rounded down to one significant digit (a spacing that surely satisfies the rule)."""
    exponent = math.floor(math.log10(value))
    return math.floor(value / 10**exponent) * 10**exponent
