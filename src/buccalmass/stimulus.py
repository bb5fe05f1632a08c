"""Muscle stimulation inputs: piecewise-constant frequencies of I2 and I1/I3.

A :class:`Stimulus` is a table of breakpoints.  Row ``k`` says that from
``time_s[k]`` until ``time_s[k + 1]`` (or the end of the run) I2 is stimulated at
``i2_hz[k]`` and I1/I3 at ``i1i3_hz[k]``.  Before the first row both frequencies
are zero.  This is the input of the paper's model (Sutton et al. 2004, §2.3:
"Frequencies of stimulation for I1/I3 and I2 were input to the model").

Two ways to build one besides the constructor:

* :func:`read_stimulus_csv` reads a file with columns ``time_s,i2_hz,i1i3_hz``;
* :func:`parse_pulses` reads the short inline form used on the command line::

      "i2=20@0-5;i1i3=20@3-8.5"

  i.e. ``MUSCLE=FREQ_HZ@START_S-END_S`` square pulses separated by ``;``
  (``MUSCLE`` is ``i2`` or ``i1i3``; several pulses per muscle are allowed and
  must not overlap).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import InputError

__all__ = ["Stimulus", "read_stimulus_csv", "parse_pulses", "pulse_fields", "square_pulses"]

STIMULUS_COLUMNS = ("time_s", "i2_hz", "i1i3_hz")

#: Highest stimulation frequency accepted [Hz]: far above any motor neuron's firing
#: (eq 6a saturates within a few tens of Hz); larger values are taken for mistakes.
MAX_FREQUENCY_HZ = 1000.0


@dataclass(frozen=True)
class Stimulus:
    """Piecewise-constant stimulation frequencies.

    Parameters
    ----------
    time_s : array of float
        Breakpoint times, strictly increasing, ``>= 0`` [s].
    i2_hz : array of float
        I2 stimulation frequency from each breakpoint on, ``>= 0`` [Hz].
    i1i3_hz : array of float
        I1/I3 stimulation frequency from each breakpoint on, ``>= 0`` [Hz].
    """

    time_s: np.ndarray
    i2_hz: np.ndarray
    i1i3_hz: np.ndarray

    def __post_init__(self) -> None:
        arrays = {}
        for name in STIMULUS_COLUMNS:
            value = np.atleast_1d(np.asarray(getattr(self, name), dtype=float)).copy()
            value.setflags(write=False)
            arrays[name] = value
            object.__setattr__(self, name, value)
        n = arrays["time_s"].size
        if n == 0:
            raise InputError("stimulus: no rows")
        for name, value in arrays.items():
            if value.ndim != 1 or value.size != n:
                raise InputError(f"stimulus: column {name} has {value.size} values, expected {n}")
            bad = np.flatnonzero(~np.isfinite(value))
            if bad.size:
                raise InputError(f"stimulus: {name} is not a finite number in row {bad[0] + 1}")
        t = arrays["time_s"]
        if t[0] < 0:
            raise InputError(f"stimulus: time_s must be >= 0, row 1 has {t[0]:g}")
        steps = np.flatnonzero(np.diff(t) <= 0)
        if steps.size:
            k = steps[0] + 1
            raise InputError(
                f"stimulus: time_s must increase, row {k + 1} ({t[k]:g} s) is not after row {k} ({t[k - 1]:g} s)"
            )
        for name in ("i2_hz", "i1i3_hz"):
            neg = np.flatnonzero(arrays[name] < 0)
            if neg.size:
                raise InputError(
                    f"stimulus: {name} must be >= 0 Hz, row {neg[0] + 1} has {arrays[name][neg[0]]:g}"
                )
            big = np.flatnonzero(arrays[name] > MAX_FREQUENCY_HZ)
            if big.size:
                raise InputError(
                    f"stimulus: {name} must be <= {MAX_FREQUENCY_HZ:g} Hz, row {big[0] + 1} has {arrays[name][big[0]]:g}"
                )

    @property
    def end_s(self) -> float:
        """Time of the last breakpoint [s]."""
        return float(self.time_s[-1])

    def frequencies_at(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Frequencies in force at times ``t`` [s] → (I2 [Hz], I1/I3 [Hz]).

        Parameters
        ----------
        t : array of float
            Times [s].

        Returns
        -------
        (numpy.ndarray, numpy.ndarray)
            I2 and I1/I3 frequencies [Hz] at ``t`` (0 before the first breakpoint).
        """
        t = np.asarray(t, dtype=float)
        k = np.searchsorted(self.time_s, t, side="right") - 1
        inside = k >= 0
        kk = np.clip(k, 0, None)
        return (np.where(inside, self.i2_hz[kk], 0.0), np.where(inside, self.i1i3_hz[kk], 0.0))

    def to_frame(self):
        """The breakpoints as a :class:`pandas.DataFrame` with the CSV column names.

        Returns
        -------
        pandas.DataFrame
            One row per breakpoint; columns ``time_s`` [s], ``i2_hz`` [Hz], ``i1i3_hz`` [Hz].
        """
        import pandas as pd

        return pd.DataFrame({name: getattr(self, name) for name in STIMULUS_COLUMNS})

    def write_csv(self, path: str | Path, provenance: dict | None = None) -> None:
        """Write ``time_s,i2_hz,i1i3_hz`` at full double precision (atomic).

        ``provenance`` (:func:`buccalmass.provenance.provenance`) is written beside it
        as ``<file>.provenance.json``.

        Parameters
        ----------
        path : str or pathlib.Path
            The CSV file to write.
        provenance : dict, optional
            The provenance record for the sidecar; no sidecar when None.
        """
        from .io import atomic_path_with_sidecar

        with atomic_path_with_sidecar(path, provenance) as tmp:
            tmp.write_text(self.to_frame().to_csv(index=False, float_format="%.17g"), encoding="utf-8")


def square_pulses(
    i2: list[tuple[float, float, float]] = (),
    i1i3: list[tuple[float, float, float]] = (),
) -> Stimulus:
    """Build a stimulus from square pulses.

    Parameters
    ----------
    i2, i1i3 : list of (freq_hz, start_s, end_s)
        Non-overlapping pulses of each muscle [Hz, s, s].

    Returns
    -------
    Stimulus
        Breakpoints at 0 and at every pulse start and end [s], each muscle's frequency [Hz]
        constant from one breakpoint to the next (0 between pulses).

    Raises
    ------
    InputError
        For a non-finite value, a frequency outside [0, MAX_FREQUENCY_HZ], an end not after
        its start or a negative start, or overlapping pulses of one muscle.

    Examples
    --------
    >>> s = square_pulses(i2=[(20.0, 0.0, 5.0)], i1i3=[(20.0, 3.0, 8.5)])
    >>> s.time_s.tolist(), s.i2_hz.tolist(), s.i1i3_hz.tolist()
    ([0.0, 3.0, 5.0, 8.5], [20.0, 20.0, 0.0, 0.0], [0.0, 20.0, 20.0, 0.0])
    """
    pulses = {"i2": list(i2), "i1i3": list(i1i3)}
    times = {0.0}
    for name, plist in pulses.items():
        for freq, start, end in plist:
            if not (math.isfinite(freq) and math.isfinite(start) and math.isfinite(end)):
                raise InputError(f"pulse {name}: values must be finite numbers")
            if not 0 <= freq <= MAX_FREQUENCY_HZ:
                raise InputError(f"pulse {name}: frequency must be between 0 and {MAX_FREQUENCY_HZ:g} Hz, got {freq:g}")
            if start < 0 or end <= start:
                raise InputError(f"pulse {name}: need 0 <= start < end, got {start:g}-{end:g} s")
            times.update((float(start), float(end)))
        plist.sort(key=lambda p: p[1])
        for (_, _, e0), (_, s1, _) in zip(plist, plist[1:]):
            if s1 < e0:
                raise InputError(f"pulse {name}: pulses overlap at {s1:g} s")
    t = np.array(sorted(times))

    def level(plist):
        out = np.zeros_like(t)
        for freq, start, end in plist:
            out[(t >= start) & (t < end)] = freq
        return out

    return Stimulus(t, level(pulses["i2"]), level(pulses["i1i3"]))


#: A number of the pulse form: digits with an optional decimal point and exponent (no sign,
#: no ``inf``/``nan``, no ``_`` separators: Python's :func:`float` accepts those, the form does not).
_NUMBER = r"(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?"
#: A ``{name}`` placeholder in a sweep's stimulus template (a Python identifier in braces).
_PLACEHOLDER = r"\{[A-Za-z_][A-Za-z0-9_]*\}"


def _pulse_pattern(field: str) -> re.Pattern:
    return re.compile(rf"^\s*(?P<m>i2|i1i3)\s*=\s*(?P<f>{field})\s*@\s*(?P<a>{field})\s*-\s*(?P<b>{field})\s*$")


_PULSE = _pulse_pattern(_NUMBER)
_TEMPLATE_PULSE = _pulse_pattern(rf"{_NUMBER}|{_PLACEHOLDER}")
_EXAMPLE = "'i2=20@0-5;i1i3=20@3-8.5'"
_TEMPLATE_EXAMPLE = "'i2=20@0-5;i1i3=20@{onset_s}-8.5'"


def pulse_fields(text: str, *, placeholders: bool = False, what: str = "pulses") -> list[tuple[str, float | str, float | str, float | str]]:
    """Read the inline pulse form into its pulses' fields, refusing what the grammar does not define.

    The grammar, and nothing else::

        pulses := pulse (";" pulse)*
        pulse  := muscle "=" field "@" field "-" field      (frequency [Hz] @ start [s] - end [s])
        muscle := "i2" | "i1i3"
        field  := number                  (with placeholders: number | "{" identifier "}")
        number := digits with an optional "." and exponent (e.g. 20, 0.5, 2.5e-1); no sign

    Spaces around the parts are allowed; an empty pulse (``;;``, a leading or trailing ``;``) is
    not.  The one reader of the form: :func:`parse_pulses` and a sweep's stimulus template
    (:mod:`buccalmass.sweeps.spec`) both use it.

    Parameters
    ----------
    text : str
        The pulses.
    placeholders : bool
        Also accept ``{name}`` placeholders for any number (a sweep's template).
    what : str
        Start of an error message (what is being read, e.g. the spec file and its key).

    Returns
    -------
    list of (str, float or str, float or str, float or str)
        Per pulse, in order: the muscle (``"i2"`` or ``"i1i3"``), frequency [Hz], start [s] and
        end [s]; each field a number or, with ``placeholders``, a placeholder's name.

    Raises
    ------
    InputError
        One line naming the pulse that the grammar does not define.

    Examples
    --------
    >>> pulse_fields("i2=20@0-{end_s}", placeholders=True)
    [('i2', 20.0, 0.0, 'end_s')]
    """
    pattern, example = (_TEMPLATE_PULSE, _TEMPLATE_EXAMPLE) if placeholders else (_PULSE, _EXAMPLE)
    numbers = "plain non-negative numbers or {name} placeholders" if placeholders else "plain non-negative numbers"
    if not text.strip():
        raise InputError(f"{what}: empty; expected e.g. {example}")
    out = []
    for k, part in enumerate(text.split(";"), 1):
        if not part.strip():
            raise InputError(f"{what}: pulse {k} is empty (';;' or a ';' at an end); separate pulses by one ';', e.g. {example}")
        m = pattern.match(part)
        if not m:
            raise InputError(
                f"{what}: cannot read {part.strip()!r}; expected MUSCLE=HZ@START-END with MUSCLE i2 or i1i3 and "
                f"{numbers}, e.g. {example}"
            )
        out.append((m["m"], *(m[g][1:-1] if m[g].startswith("{") else float(m[g]) for g in "fab")))
    return out


def parse_pulses(text: str) -> Stimulus:
    """Parse the inline pulse form ``"i2=20@0-5;i1i3=20@3-8.5"`` (grammar: :func:`pulse_fields`).

    Parameters
    ----------
    text : str
        The pulses.

    Returns
    -------
    Stimulus
        The square pulses as breakpoints [s] and frequencies [Hz].

    Examples
    --------
    >>> parse_pulses("i2=20@0-5").i2_hz.tolist()
    [20.0, 0.0]
    """
    pulses: dict[str, list] = {"i2": [], "i1i3": []}
    for muscle, *fields in pulse_fields(text):
        pulses[muscle].append(tuple(fields))
    return square_pulses(**pulses)


def read_stimulus_csv(path: str | Path) -> Stimulus:
    """Read a stimulus file with columns ``time_s,i2_hz,i1i3_hz``.

    Each row's frequencies hold until the next row's time.  Errors name the file,
    the column and the row (1-based, counting data rows).

    Parameters
    ----------
    path : str or Path
        The CSV file: ``time_s`` [s], ``i2_hz`` and ``i1i3_hz`` [Hz].

    Returns
    -------
    Stimulus
        The breakpoints, each value exactly as written (decimal text read with correct rounding).
    """
    import pandas as pd

    from .io import header_is_data, read_csv_text

    path = Path(path)
    where = str(path)
    # only an empty field is missing (a short row); "NaN" written out is a value, reported as not finite
    frame = read_csv_text(path, "stimulus file", keep_default_na=False, na_values=[""])
    missing = [c for c in STIMULUS_COLUMNS if c not in frame.columns]
    if missing and header_is_data(frame.columns):
        raise InputError(f"{where}: has no header line; the first line must be {','.join(STIMULUS_COLUMNS)}")
    if missing:
        raise InputError(
            f"{where}: missing column {missing[0]!r} (need {','.join(STIMULUS_COLUMNS)}; found {','.join(frame.columns)})"
        )
    if len(frame) == 0:
        raise InputError(f"{where}: no data rows")
    values = {}
    for name in STIMULUS_COLUMNS:
        col = frame[name]
        num = pd.to_numeric(col, errors="coerce")
        bad = np.flatnonzero(num.isna().to_numpy() | ~np.isfinite(num.to_numpy(dtype=float)))
        if bad.size:
            raw = col.iloc[bad[0]]
            if pd.isna(raw):
                raise InputError(f"{where}: row {bad[0] + 1} is short: no value in column {name}")
            raise InputError(f"{where}: row {bad[0] + 1}, column {name}: {raw!r} is not a finite number")
        # Python's float() rounds each decimal text correctly; pandas' parser (2.1) may be one unit
        # in the last place off, so a stimulus written with %.17g would not read back bit for bit
        values[name] = np.array([float(text) for text in col], dtype=float)
    try:
        return Stimulus(**values)
    except InputError as exc:
        raise InputError(f"{where}: {str(exc).removeprefix('stimulus: ')}") from None
