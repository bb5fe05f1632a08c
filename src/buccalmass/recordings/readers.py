"""Reading electrophysiology recordings (CSV, or any format Neo reads).

A :class:`Recording` holds uniformly sampled channels in SI units: voltage
channels are converted to volts when read, whatever unit the file uses.

Formats
-------
* **CSV** (``.csv``): a ``time_s`` column [s] and one column per channel.  A
  column name may end in a unit in brackets, ``BN2_ENG [uV]``; without one the
  unit is volts.  The sampling rate is ``1 / median(diff(time_s))``; the time
  steps must agree with it to 1 %.
* **Anything Neo reads** (AxoGraph ``.axgx``/``.axg``, Axon ``.abf``, Spike2
  ``.smr``, Neo MATLAB ``.mat``, NIX ``.nix``, …; needs ``pip install
  buccalmass[neo]``): the file's IO class is chosen by ``neo.io.get_io``; the
  first segment's analog signals are read, each column a channel named by its
  ``channel_names`` array annotation or the signal's name.  Sampling rate and
  units are taken from the file.

Validation (one-line :class:`~buccalmass.errors.InputError` naming the file):
unreadable file or wrong format, missing channel (the available ones are
listed), non-finite samples (channel, sample, time), flat trace, clipped
trace (:data:`CLIP_FRACTION` of the samples at the trace's min or max),
sampling rate outside [:data:`MIN_SAMPLING_RATE_HZ`, :data:`MAX_SAMPLING_RATE_HZ`].
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping

import numpy as np

from ..errors import InputError

__all__ = [
    "Recording",
    "read_recording",
    "read_csv_recording",
    "read_neo_recording",
    "read_amplitude_windows",
    "check_channel",
    "MIN_SAMPLING_RATE_HZ",
    "MAX_SAMPLING_RATE_HZ",
]

MIN_SAMPLING_RATE_HZ = 100.0  # [Hz] below this extracellular spikes (~1 ms) cannot be resolved
MAX_SAMPLING_RATE_HZ = 1e6  # [Hz] above any electrophysiology amplifier's rate: surely a unit error
CLIP_FRACTION = 1e-3  # [-] fraction of samples pinned at the min or max rail that counts as clipped
CLIP_MIN_SAMPLES = 10  # [-] ... and at least this many
UNIFORM_TOLERANCE = 0.01  # [-] relative tolerance on CSV time steps

_VOLT_FACTORS = {"V": 1.0, "mV": 1e-3, "uV": 1e-6, "µV": 1e-6, "μV": 1e-6, "nV": 1e-9, "kV": 1e3}
_UNIT_IN_NAME = re.compile(r"^(?P<name>.*?)\s*\[(?P<unit>[^\]]*)\]\s*$")


@dataclass(frozen=True)
class Recording:
    """Uniformly sampled channels of one recording, first sample at time 0.

    Parameters
    ----------
    channels : dict of str to array of float
        Samples per channel, all of the same length [V for voltage channels].
    sampling_rate_hz : float
        Sampling rate [Hz].
    units : dict of str to str
        Unit of each channel (``"V"`` for voltages, as converted).
    source : str
        Where the recording came from (a path, or a description).
    """

    channels: Mapping[str, np.ndarray]
    sampling_rate_hz: float
    units: Mapping[str, str] = field(default_factory=dict)
    source: str = "<memory>"

    def __post_init__(self) -> None:
        chans = {}
        n = None
        for name, samples in self.channels.items():
            arr = np.asarray(samples, dtype=float).copy()
            if arr.ndim != 1:
                raise InputError(f"{self.source}: channel {name!r} is not one-dimensional")
            if n is not None and arr.size != n:
                raise InputError(f"{self.source}: channel {name!r} has {arr.size} samples, expected {n}")
            n = arr.size
            arr.setflags(write=False)
            chans[str(name)] = arr
        if not chans:
            raise InputError(f"{self.source}: recording has no channels")
        object.__setattr__(self, "channels", chans)
        object.__setattr__(self, "units", {c: str(self.units.get(c, "V")) for c in chans})
        object.__setattr__(self, "sampling_rate_hz", float(self.sampling_rate_hz))

    @property
    def names(self) -> list[str]:
        """Channel names in file order."""
        return list(self.channels)

    @property
    def n_samples(self) -> int:
        """Samples per channel [-]."""
        return next(iter(self.channels.values())).size

    @property
    def duration_s(self) -> float:
        """``n_samples / sampling_rate_hz`` [s]."""
        return self.n_samples / self.sampling_rate_hz

    @property
    def time_s(self) -> np.ndarray:
        """Sample times, starting at 0 [s]."""
        return np.arange(self.n_samples) / self.sampling_rate_hz

    def channel_name(self, key: str | int) -> str:
        """Name of channel ``key`` (a name, or a 0-based index, also as a string like ``"1"``).

        Parameters
        ----------
        key : str or int
            A channel name, or a 0-based index (an int or a string of digits).

        Returns
        -------
        str
            The channel's name.

        Raises
        ------
        InputError
            When there is no such channel (the message lists the available ones).
        """
        if isinstance(key, str) and key in self.channels:
            return key
        if isinstance(key, (int, np.integer)) or (isinstance(key, str) and key.strip().lstrip("-").isdigit()):
            k = int(key)
            if 0 <= k < len(self.names):
                return self.names[k]
        avail = ", ".join(f"{i}:{n}" for i, n in enumerate(self.names))
        raise InputError(f"{self.source}: no channel {key!r} (available: {avail})")

    def __getitem__(self, key: str | int) -> np.ndarray:
        return self.channels[self.channel_name(key)]


def _volt_factor(unit: str) -> float | None:
    return _VOLT_FACTORS.get(unit.strip().replace("micro", "u"))


def check_channel(recording: Recording, key: str | int, *, role: str = "") -> str:
    """Validate one channel for conversion; return its name.

    Raises :class:`InputError` (naming the file and channel) for non-finite
    samples, a flat trace or a clipped trace.

    Parameters
    ----------
    recording : Recording
        The recording.
    key : str or int
        The channel (name or 0-based index).
    role : str
        What the channel is for (e.g. ``"EMG"``), named in the error message.

    Returns
    -------
    str
        The channel's name.

    Examples
    --------
    >>> rec = Recording({"a": np.sin(np.arange(200.0))}, 1000.0, source="x.csv")
    >>> check_channel(rec, 0)
    'a'
    >>> check_channel(Recording({"a": [2.0] * 50}, 1000.0, source="x.csv"), "a")
    Traceback (most recent call last):
    ...
    buccalmass.errors.InputError: x.csv: channel 'a' is flat (all samples equal 2)
    """
    name = recording.channel_name(key)
    x = recording.channels[name]
    what = f"{recording.source}: {role + ' ' if role else ''}channel {name!r}"
    bad = np.flatnonzero(~np.isfinite(x))
    if bad.size:
        k = int(bad[0])
        raise InputError(
            f"{what} has {bad.size} non-finite samples, the first at sample {k} "
            f"(t = {k / recording.sampling_rate_hz:.6g} s)"
        )
    if x.size < 2:
        raise InputError(f"{what} has {x.size} samples; need at least 2")
    lo, hi = float(x.min()), float(x.max())
    if hi - lo <= 1e-15 * max(1.0, abs(hi)):
        raise InputError(f"{what} is flat (all samples equal {lo:g})")
    limit = max(CLIP_MIN_SAMPLES, CLIP_FRACTION * x.size)
    for rail, value in (("maximum", hi), ("minimum", lo)):
        count = int(np.sum(x == value))
        if count >= limit:
            raise InputError(
                f"{what} is clipped: {count} samples ({100 * count / x.size:.2g} %) sit at the {rail} "
                f"{value:g}; record with a lower gain"
            )
    return name


def _check_rate(where: str, rate: float) -> float:
    if not np.isfinite(rate) or rate <= 0:
        raise InputError(f"{where}: missing or invalid sampling rate ({rate!r})")
    if not MIN_SAMPLING_RATE_HZ <= rate <= MAX_SAMPLING_RATE_HZ:
        raise InputError(
            f"{where}: sampling rate {rate:g} Hz is outside {MIN_SAMPLING_RATE_HZ:g}-{MAX_SAMPLING_RATE_HZ:g} Hz"
        )
    return float(rate)


def read_csv_recording(path: str | Path) -> Recording:
    """Read a CSV recording (``time_s`` plus channel columns, optional ``[unit]``).

    Parameters
    ----------
    path : str or pathlib.Path
        The CSV file: a header line, ``time_s`` [s] uniformly sampled, and one column per
        channel (``NAME [UNIT]``, converted to volts; volts when no unit is given).

    Returns
    -------
    Recording
        The channels, first sample at time 0.

    Raises
    ------
    InputError
        For an empty or malformed file, no ``time_s`` column, fewer than 2 rows, a value that is
        not a number, or times that do not increase uniformly.
    """
    import pandas as pd

    from ..io import header_is_data

    path = Path(path)
    where = str(path)
    try:
        # only an empty field is missing (a short row); "nan" written out is a sample, checked later
        frame = pd.read_csv(path, comment="#", skipinitialspace=True, keep_default_na=False, na_values=[""])
    except pd.errors.EmptyDataError:
        raise InputError(f"{where}: file is empty") from None
    except (pd.errors.ParserError, UnicodeDecodeError) as exc:
        raise InputError(f"{where}: not a CSV recording ({str(exc).splitlines()[0]})") from None
    frame.columns = [str(c).strip() for c in frame.columns]
    if "time_s" not in frame.columns and header_is_data(frame.columns):
        raise InputError(f"{where}: has no header line; the first line must name the columns (time_s, then the channels)")
    if "time_s" not in frame.columns:
        raise InputError(
            f"{where}: not a CSV recording: no 'time_s' column (found {', '.join(frame.columns) or 'none'})"
        )
    if len(frame) < 2:
        raise InputError(f"{where}: needs at least 2 samples, has {len(frame)}")
    numeric = {}
    for col in frame.columns:
        values = pd.to_numeric(frame[col], errors="coerce")
        short = np.flatnonzero(frame[col].isna().to_numpy())
        if short.size:
            raise InputError(f"{where}: row {short[0] + 1} is short: no value in column {col!r}")
        written_nan = frame[col].astype(str).str.strip().str.lower().isin(("nan", "-nan", "+nan"))
        bad = np.flatnonzero(values.isna().to_numpy() & frame[col].notna().to_numpy() & ~written_nan.to_numpy())
        if bad.size:
            raise InputError(f"{where}: row {bad[0] + 1}, column {col!r}: {frame[col].iloc[bad[0]]!r} is not a number")
        numeric[col] = values.to_numpy(dtype=float)
    t = numeric.pop("time_s")
    if not np.all(np.isfinite(t)):
        k = int(np.flatnonzero(~np.isfinite(t))[0])
        raise InputError(f"{where}: time_s is missing in row {k + 1}")
    dt = np.diff(t)
    step = float(np.median(dt))
    if not step > 0:
        raise InputError(f"{where}: time_s does not increase")
    off = np.flatnonzero(np.abs(dt - step) > UNIFORM_TOLERANCE * step)
    if off.size:
        k = int(off[0])
        raise InputError(
            f"{where}: time_s is not uniformly sampled: step {dt[k]:g} s after row {k + 1}, typical {step:g} s"
        )
    rate = _check_rate(where, 1.0 / step)
    channels, units = {}, {}
    for col, values in numeric.items():
        m = _UNIT_IN_NAME.match(col)
        name, unit = (m["name"], m["unit"].strip()) if m else (col, "V")
        factor = _volt_factor(unit)
        channels[name] = values * factor if factor is not None else values
        units[name] = "V" if factor is not None else unit
    if not channels:
        raise InputError(f"{where}: no channel columns besides time_s")
    return Recording(channels, rate, units, where)


def read_neo_recording(path: str | Path) -> Recording:
    """Read the first segment's analog signals of any file Neo can read.

    Parameters
    ----------
    path : str or pathlib.Path
        Any file a Neo IO reads.

    Returns
    -------
    Recording
        The first segment's channels (rescaled to volts where their unit allows).

    Raises
    ------
    InputError
        When Neo is not installed, no Neo IO reads the file, or it has no analog signals.
    """
    path = Path(path)
    where = str(path)
    try:
        import neo  # noqa: F401  (optional extra)
        import neo.io
        import quantities as pq
    except ImportError:
        raise InputError(f"{where}: reading this format needs Neo: pip install 'buccalmass[neo]'") from None
    try:
        io = neo.io.get_io(str(path))
    except (ValueError, IOError, OSError, KeyError, IndexError) as exc:
        raise InputError(f"{where}: not a recording in a format Neo reads ({str(exc).splitlines()[0]})") from None
    except Exception as exc:  # noqa: BLE001  Neo's IO constructors raise anything on foreign files
        raise InputError(f"{where}: not a readable recording ({type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''})") from None
    kind = type(io).__name__
    try:
        block = io.read_block(lazy=False)
    except Exception as exc:  # noqa: BLE001  same: a damaged file can fail anywhere inside Neo
        first = str(exc).splitlines()[0] if str(exc) else ""
        raise InputError(f"{where}: cannot be read as {kind} ({type(exc).__name__}: {first})") from None
    signals = [s for seg in block.segments[:1] for s in seg.analogsignals]
    if not signals:
        raise InputError(f"{where}: {kind} found no analog signals in the first segment")
    channels, units, rates = {}, {}, {}
    for k, sig in enumerate(signals):
        names = sig.array_annotations.get("channel_names") if sig.array_annotations else None
        ncol = sig.shape[1] if sig.ndim == 2 else 1
        try:
            rate = float(sig.sampling_rate.rescale(pq.Hz).magnitude)
        except Exception:  # noqa: BLE001
            rate = float("nan")
        unit = sig.units.dimensionality.string
        try:
            values = np.asarray(sig.rescale(pq.V).magnitude, dtype=float)
            unit = "V"
        except ValueError:
            values = np.asarray(sig.magnitude, dtype=float)
        values = values.reshape(values.shape[0], -1)
        for j in range(ncol):
            if names is not None and len(names) == ncol and str(names[j]):
                name = str(names[j])
            elif ncol == 1 and sig.name:
                name = str(sig.name)
            else:
                name = f"{sig.name or f'signal{k}'}_{j}"
            base, n = name, 1
            while name in channels:
                n += 1
                name = f"{base}#{n}"
            channels[name] = values[:, j]
            units[name] = unit
            rates[name] = rate
    return _common_rate(where, channels, units, rates)


def _common_rate(where, channels, units, rates) -> Recording:
    """All channels at one rate (the first's); others are dropped if their rate differs."""
    first = next(iter(channels))
    rate = _check_rate(where, rates[first])
    keep = [c for c in channels if np.isclose(rates[c], rate, rtol=1e-9)]
    n = min(channels[c].size for c in keep)
    return Recording({c: channels[c][:n] for c in keep}, rate, {c: units[c] for c in keep}, where)


def read_recording(path: str | Path, emg: str | int | None = None, eng: str | int | None = None) -> Recording:
    """Read a recording and validate the channels named by ``emg`` and ``eng``.

    Parameters
    ----------
    path : str or Path
        ``.csv`` (see module docstring) or any file Neo reads.
    emg, eng : str or int, optional
        The I2 EMG and BN2 ENG channels, by name or 0-based index; each given
        one must exist and pass :func:`check_channel`.

    Returns
    -------
    Recording
        All channels at the file's (first signal's) sampling rate, voltages in [V].
    """
    path = Path(path)
    if path.is_dir():
        raise InputError(f"{path}: is a folder, not a recording")
    if not path.is_file():
        raise InputError(f"{path}: no such file")
    if path.stat().st_size == 0:
        raise InputError(f"{path}: file is empty")
    rec = read_csv_recording(path) if path.suffix.lower() == ".csv" else read_neo_recording(path)
    for role, key in (("EMG", emg), ("ENG", eng)):
        if key is not None:
            check_channel(rec, key, role=role)
    return rec


def read_amplitude_windows(
    yaml_path: str | Path, *, dataset: str | None = None, channel: str | None = None
) -> dict[str, tuple[float, float]]:
    """Amplitude windows from the ``amplitude_discriminators`` of a neurotic metadata YAML.

    neurotic's format (https://neurotic.readthedocs.io, "Amplitude
    Discriminators"): a list of entries ``{name, channel, units, amplitude:
    [low, high]}`` (``units`` defaults to ``uV`` as in neurotic), either at the
    top level or inside one dataset entry of the top-level mapping.

    Parameters
    ----------
    yaml_path : str or Path
        The metadata file.
    dataset : str, optional
        Which top-level dataset to use; required if several have discriminators.
    channel : str, optional
        Keep only the discriminators of this channel.

    Returns
    -------
    dict of str to (float, float)
        Window per unit name, converted to [V].
    """
    import yaml

    path = Path(yaml_path)
    where = str(path)
    if not path.is_file():
        raise InputError(f"{where}: no such file")
    try:
        doc = yaml.safe_load(path.read_text(encoding="utf-8"))
    except (yaml.YAMLError, UnicodeDecodeError) as exc:
        raise InputError(f"{where}: not a YAML file ({str(exc).splitlines()[0]})") from None
    if not isinstance(doc, dict):
        raise InputError(f"{where}: not a neurotic metadata file (top level is not a mapping)")
    if "amplitude_discriminators" in doc:
        entries, found_in = doc["amplitude_discriminators"], "top level"
    else:
        holders = {k: v for k, v in doc.items() if isinstance(v, dict) and "amplitude_discriminators" in v}
        if dataset is not None:
            if dataset not in holders:
                raise InputError(
                    f"{where}: dataset {dataset!r} has no amplitude_discriminators "
                    f"(datasets with them: {', '.join(map(str, holders)) or 'none'})"
                )
            key = dataset
        elif len(holders) == 1:
            key = next(iter(holders))
        elif not holders:
            raise InputError(f"{where}: no amplitude_discriminators section")
        else:
            raise InputError(f"{where}: several datasets have amplitude_discriminators ({', '.join(map(str, holders))}); choose one")
        entries, found_in = holders[key]["amplitude_discriminators"], f"dataset {key!r}"
    if not isinstance(entries, list):
        raise InputError(f"{where}: amplitude_discriminators of {found_in} is not a list")
    windows = {}
    for i, entry in enumerate(entries, 1):
        if not isinstance(entry, dict) or "amplitude" not in entry or "name" not in entry:
            raise InputError(f"{where}: amplitude discriminator {i} needs 'name' and 'amplitude: [low, high]'")
        if channel is not None and str(entry.get("channel")) != str(channel):
            continue
        amp = entry["amplitude"]
        unit = str(entry.get("units", "uV"))
        factor = _volt_factor(unit)
        if factor is None:
            raise InputError(f"{where}: amplitude discriminator {entry['name']!r} has units {unit!r}; need V, mV or uV")
        try:
            low, high = (float(a) for a in amp)
        except (TypeError, ValueError):
            raise InputError(f"{where}: amplitude discriminator {entry['name']!r}: amplitude must be [low, high], got {amp!r}") from None
        if not low < high:
            raise InputError(f"{where}: amplitude discriminator {entry['name']!r}: need low < high, got {amp!r}")
        windows[str(entry["name"])] = (low * factor, high * factor)
    if not windows:
        raise InputError(f"{where}: no amplitude discriminators{f' for channel {channel!r}' if channel else ''}")
    return windows
