"""The members of a sweep as the engine's inputs: one Stimulus and one Parameters each.

Why not ``parse_pulses`` and ``Parameters.replace`` per member: those check every object
they make (0.1–0.2 ms each on the 2-core test machine, as much as integrating the
member), and a sweep makes 10^4–10^6 of them from one template.  Here the checks the
constructors would make run once, vectorised over the whole design
(:func:`check_design`, before any work), and the per-member objects are then built
without repeating them (:func:`_trusted`).  The objects are the same classes with the
same (read-only) arrays; only the redundant per-object checks are skipped.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping

import numpy as np

from ..errors import InputError
from ..params import PARAMETER_NAMES, SPECS, Parameters
from ..stimulus import MAX_FREQUENCY_HZ, Stimulus, pulse_fields

__all__ = ["PulseTemplate", "check_design", "build_parameters"]


def _trusted(cls, **fields):
    """An instance of the frozen dataclass ``cls`` with ``fields``, without ``__post_init__``
    (the caller has established what it would check)."""
    obj = object.__new__(cls)
    for name, value in fields.items():
        if isinstance(value, np.ndarray):
            value.setflags(write=False)
        object.__setattr__(obj, name, value)
    return obj


@dataclass(frozen=True)
class PulseTemplate:
    """An inline-pulse stimulus whose fields may be ``{placeholders}``: (muscle, Hz, start, end) per pulse."""

    pulses: tuple[tuple[str, object, object, object], ...]

    @classmethod
    def parse(cls, template: str, what: str = "stimulus") -> "PulseTemplate":
        """The template of an inline pulse string whose fields may be ``{name}`` placeholders.

        Parameters
        ----------
        template : str
            Pulses as for ``--pulses`` (``muscle=Hz@start-end`` separated by ``;``), any number
            replaced by ``{placeholder}``: the grammar of :func:`buccalmass.stimulus.pulse_fields`.
        what : str
            Start of an error message (the spec file and its key).

        Returns
        -------
        PulseTemplate
            One (muscle, frequency [Hz], start [s], end [s]) per pulse, each a number or a
            placeholder name.

        Raises
        ------
        InputError
            When the template is not in the grammar (an empty pulse, a field neither a number
            nor a placeholder).
        """
        return cls(tuple(pulse_fields(template, placeholders=True, what=what)))

    def fields(self, values: Mapping[str, np.ndarray], n: int) -> list[tuple[str, np.ndarray, np.ndarray, np.ndarray]]:
        """Each pulse's (muscle, frequency [Hz], start [s], end [s]) for ``n`` members.

        Parameters
        ----------
        values : mapping of str to numpy.ndarray
            Each placeholder's value per member, shape (n,), in its field's unit.
        n : int
            Number of members.

        Returns
        -------
        list of tuple
            Per pulse: muscle name, then frequency [Hz], start [s] and end [s] as arrays of shape (n,).
        """
        def arr(x):
            return np.asarray(values[x], dtype=float) if isinstance(x, str) else np.full(n, float(x))

        return [(m, arr(f), arr(a), arr(b)) for m, f, a, b in self.pulses]

    def check(self, values: Mapping[str, np.ndarray], n: int, where: str) -> None:
        """Raise InputError naming the first member whose pulses are invalid (the checks of
        :func:`buccalmass.stimulus.square_pulses`, vectorised).

        Parameters
        ----------
        values : mapping of str to numpy.ndarray
            Each placeholder's value per member, shape (n,).
        n : int
            Number of members.
        where : str
            Start of the error message (the spec's file).

        Raises
        ------
        InputError
            For the first member with a frequency outside [0, MAX_FREQUENCY_HZ], a start below 0 or
            an end not after its start, or two overlapping pulses of one muscle.
        """
        fields = self.fields(values, n)

        def fail(mask, what):
            k = int(np.flatnonzero(mask)[0])
            shown = ", ".join(f"{name}={float(v[k]):g}" for name, v in values.items())
            raise InputError(f"{where}: member {k} ({shown}): {what}")

        for muscle, f, a, b in fields:
            bad = ~((f >= 0) & (f <= MAX_FREQUENCY_HZ))
            if bad.any():
                fail(bad, f"pulse {muscle}: frequency must be between 0 and {MAX_FREQUENCY_HZ:g} Hz")
            bad = ~((a >= 0) & (b > a))
            if bad.any():
                fail(bad, f"pulse {muscle}: need 0 <= start < end")
        for i, (m1, _, a1, b1) in enumerate(fields):
            for m2, _, a2, b2 in fields[i + 1:]:
                if m1 == m2:
                    bad = ~((b1 <= a2) | (b2 <= a1))
                    if bad.any():
                        fail(bad, f"pulse {m1}: pulses overlap")

    def build(self, values: Mapping[str, np.ndarray], n: int) -> list[Stimulus]:
        """One Stimulus per member (checked beforehand by :meth:`check`) [Hz, s].

        Parameters
        ----------
        values : mapping of str to numpy.ndarray
            Each placeholder's value per member, shape (n,).
        n : int
            Number of members.

        Returns
        -------
        list of Stimulus
            n stimuli, as :func:`buccalmass.stimulus.square_pulses` builds them.
        """
        fields = self.fields(values, n)
        times, counts = _breakpoints([a for _, _, a, _ in fields] + [b for _, _, _, b in fields], n)
        levels = {"i2": np.zeros(times.shape), "i1i3": np.zeros(times.shape)}
        for m, f, a, b in fields:  # as square_pulses: the level from each pulse's start to its end
            on = (times >= a[:, None]) & (times < b[:, None])
            levels[m] = np.where(on, f[:, None], levels[m])
        return [_trusted(Stimulus, time_s=times[k, :c], i2_hz=levels["i2"][k, :c], i1i3_hz=levels["i1i3"][k, :c])
                for k, c in enumerate(counts.tolist())]


def _breakpoints(ends: list[np.ndarray], n: int) -> tuple[np.ndarray, np.ndarray]:
    """Each member's breakpoints: 0 and the pulses' starts and ends, sorted and distinct [s].

    Parameters
    ----------
    ends : list of numpy.ndarray
        The pulses' starts and ends, each shape (n,) [s].
    n : int
        Number of members.

    Returns
    -------
    times : numpy.ndarray
        Shape (n, k): member k's breakpoints first, in increasing order, then +inf [s].
    counts : numpy.ndarray
        Breakpoints per member, shape (n,) [-].
    """
    t = np.sort(np.column_stack([np.zeros(n), *ends]), axis=1)
    repeat = np.zeros(t.shape, dtype=bool)
    repeat[:, 1:] = t[:, 1:] == t[:, :-1]
    t[repeat] = np.inf
    return np.sort(t, axis=1), t.shape[1] - np.count_nonzero(repeat, axis=1)


def check_design(spec, table: Mapping[str, np.ndarray]) -> None:
    """Check every member of the design before any work: stimulus pulses valid, every
    parameter within its allowed range (``parameters.toml``).  Raises InputError.

    Parameters
    ----------
    spec : SweepSpec
        The sweep's specification.
    table : mapping of str to numpy.ndarray
        Each factor's value per member, shape (n_members,), in its unit.

    Raises
    ------
    InputError
        Naming the first member whose pulses or parameter values are out of range.
    """
    n = spec.n_members
    if spec.stimulus_template is not None:
        PulseTemplate.parse(spec.stimulus_template, f"{spec.where}: stimulus").check({p: table[p] for p in spec.placeholders}, n, spec.where)
    for f in spec.factors:
        if f.kind == "parameter":
            s = SPECS[f.name]
            v = table[f.name]
            ok = np.isfinite(v)
            if s.min is not None:
                ok &= (v > s.min) if s.min_exclusive else (v >= s.min)
            if s.max is not None:
                ok &= (v < s.max) if s.max_exclusive else (v <= s.max)
            if not ok.all():
                k = int(np.flatnonzero(~ok)[0])
                s.check(v[k], where=f"{spec.where}: member {k}: ")


def build_parameters(base_values: np.ndarray, factors: Mapping[str, np.ndarray], n: int) -> list[Parameters]:
    """One Parameters per member: ``base_values`` with the parameter factors set (checked by :func:`check_design`).

    Parameters
    ----------
    base_values : numpy.ndarray
        The base parameter values in table order, SI units, shape (len(PARAMETER_NAMES),).
    factors : mapping of str to numpy.ndarray
        Parameter name -> its value per member [SI], shape (n,).
    n : int
        Number of members.

    Returns
    -------
    list of Parameters
        n sets, labelled ``"sweep member"``.
    """
    import dataclasses

    values = np.tile(np.asarray(base_values, dtype=float), (n, 1))
    for name, column in factors.items():
        values[:, PARAMETER_NAMES.index(name)] = column
    fields = {f.name for f in dataclasses.fields(Parameters)}
    records = None
    if "record" in fields:  # parameters also carried as a NumPy record (fields by name)
        from ..params import PARAMETER_DTYPE

        records = np.empty(n, dtype=PARAMETER_DTYPE)
        records.view(np.float64).reshape(n, len(PARAMETER_NAMES))[:] = values
        records = records.view(np.recarray)
    out = []
    for k in range(n):
        extra = {"record": records[k]} if records is not None else {}
        out.append(_trusted(Parameters, values=values[k].copy(), label="sweep member", **extra))
    return out
