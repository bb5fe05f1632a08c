"""What the explorer computes, without Panel: settings → stimulus → run → the numbers shown.

Every run is the quasi-static form integrated by the compiled solver (``solve.simulate``), with the tolerance
and sampling of ``buccalmass simulate --quasi-static`` (rtol 1e-7, 1 ms), so the page
shows the numbers that the command line it offers prints.  All calls to the solver are in
:func:`_simulate` (one place to switch to ``buccalmass.solve.simulate``).
"""

from __future__ import annotations

import json
import math
import shlex
from dataclasses import dataclass, replace
from functools import lru_cache

import numpy as np
import xarray as xr

from ..errors import InputError
from ..params import PARAMETER_NAMES, SPECS, Parameters
from ..stimulus import Stimulus, square_pulses

__all__ = [
    "Settings",
    "PRESETS",
    "preset_settings",
    "stimulus_of",
    "parameters_of",
    "simulate_settings",
    "run_summary",
    "phase_portrait",
    "timing_grid",
    "pulses_text",
    "command_line",
    "parameters_file_text",
    "parameter_help",
    "SIMULATE_RTOL",
    "summary_value",
]

#: ``buccalmass simulate``'s default ``--rtol`` [-] and output spacing [s].
SIMULATE_RTOL = 1e-7
OUTPUT_INTERVAL_S = 1e-3
#: A run has settled when |v| at its end is below this [m/s] (0.1 mm/s: a tenth of a BML in 3 min).
SETTLED_SPEED_M_S = 1e-4
#: Seed of the synthetic recordings offered as presets.
RECORDING_SEED = 0


@dataclass(frozen=True)
class Settings:
    """Everything that defines one run of the explorer.

    Square pulses (frequency [Hz], on and off times [s]) of I2 and I1/I3, the run's length
    [s], parameter changes from the base set ``{name: value}`` (SI units), or, instead of
    the pulses, a synthetic recording (``"bite"`` or ``"swallow"``, seed 0).
    """

    i2_hz: float = 20.0
    i2_on_s: float = 0.0
    i2_off_s: float = 8.0
    i1i3_hz: float = 0.0
    i1i3_on_s: float = 3.0
    i1i3_off_s: float = 8.0
    duration_s: float = 8.0
    overrides: tuple[tuple[str, float], ...] = ()
    recording: str | None = None
    label: str = "I2 alone (Fig 4c)"

    def with_override(self, name: str, value: float) -> "Settings":
        """A copy with parameter ``name`` set to ``value`` (validated against its range).

        Parameters
        ----------
        name : str
            A parameter's name.
        value : float
            Its new value, in its SI unit.

        Returns
        -------
        Settings
            The copy; an earlier change of ``name`` is replaced.

        Raises
        ------
        InputError
            For an unknown name or a value out of range.
        """
        if name not in SPECS:
            raise InputError(f"unknown parameter {name!r}")
        value = SPECS[name].check(value)
        rest = tuple((n, v) for n, v in self.overrides if n != name)
        return replace(self, overrides=rest + ((name, value),))


def _pulse_list(hz: float, on: float, off: float):
    return [(float(hz), float(on), float(off))] if hz > 0 and off > on else []


def stimulus_of(settings: Settings) -> Stimulus:
    """The stimulus of ``settings``: the synthetic recording's, or the square pulses.

    Parameters
    ----------
    settings : Settings
        The explorer's settings (pulses [Hz, s], duration [s], parameter changes [SI]).

    Returns
    -------
    Stimulus
        The stimulus [Hz over s].

    Raises
    ------
    InputError
        For a duration <= 0 or a pulse that ends before it starts.
    """
    if settings.recording:
        return _recording_stimulus(settings.recording)
    if settings.duration_s <= 0:
        raise InputError("duration must be positive")
    for name in ("i2", "i1i3"):
        on, off = getattr(settings, f"{name}_on_s"), getattr(settings, f"{name}_off_s")
        if off < on:
            raise InputError(f"{name}: off time {off:g} s is before the on time {on:g} s")
    return square_pulses(i2=_pulse_list(settings.i2_hz, settings.i2_on_s, settings.i2_off_s),
                         i1i3=_pulse_list(settings.i1i3_hz, settings.i1i3_on_s, settings.i1i3_off_s))


@lru_cache(maxsize=4)
def _recording(kind: str):
    from ..recordings.synth import synthesize_behaviour

    return synthesize_behaviour(kind, RECORDING_SEED)


@lru_cache(maxsize=4)
def _recording_stimulus(kind: str) -> Stimulus:
    from ..recordings import recording_to_stimulus
    from ..recordings.synth import EMG_CHANNEL, ENG_CHANNEL

    stim, _ = recording_to_stimulus(_recording(kind).recording, EMG_CHANNEL, ENG_CHANNEL)
    return stim


def run_duration_of(settings: Settings) -> float:
    """Length of the run [s]: the recording's, or the settings' duration.

    Parameters
    ----------
    settings : Settings
        The explorer's settings (pulses [Hz, s], duration [s], parameter changes [SI]).

    Returns
    -------
    float
        The duration [s].
    """
    if settings.recording:
        return float(_recording(settings.recording).recording.duration_s)
    return float(settings.duration_s)


def parameters_of(settings: Settings, base: Parameters) -> Parameters:
    """``base`` with the settings' parameter changes.

    Parameters
    ----------
    settings : Settings
        The explorer's settings (pulses [Hz, s], duration [s], parameter changes [SI]).
    base : Parameters
        The set the changes apply to.

    Returns
    -------
    Parameters
        The run's parameters.
    """
    return base.replace(**dict(settings.overrides)) if settings.overrides else base


def _simulate(stimulus, params: Parameters, duration: float, summary_only: bool = False):
    """The one call to the solver: a run (Dataset over time) or, for a list, a summary batch."""
    from ..solve import SaveAt, Tolerances, simulate

    if isinstance(stimulus, Stimulus):
        return simulate(stimulus, params, form="quasi-static", tolerances=Tolerances(SIMULATE_RTOL),
                        save=SaveAt(dt=OUTPUT_INTERVAL_S), duration=duration)
    # a batch (the timing map): the compiled solver's default tolerance, failed members kept as NaN
    return simulate(list(stimulus), params, form="quasi-static", save=SaveAt(summary_only=summary_only),
                    duration=duration, on_failure="status")


def simulate_settings(settings: Settings, base: Parameters) -> xr.Dataset:
    """The run of ``settings`` (what ``command_line`` gives on the command line).

    Parameters
    ----------
    settings : Settings
        The explorer's settings (pulses [Hz, s], duration [s], parameter changes [SI]).
    base : Parameters
        The set the changes apply to.

    Returns
    -------
    xarray.Dataset
        The quasi-static run's time courses over ``time`` [s] and its summary.
    """
    return _simulate(stimulus_of(settings), parameters_of(settings, base), run_duration_of(settings))


# ------------------------------------------------------------------------------ presets


def _bite_onset(base: Parameters) -> float:
    """When the I2-only run (20 Hz, 8 s) reaches I1/I3's transition [s] (analysis.protocols)."""
    from ..analysis.protocols import onset_time, transition_bml

    i2_only = _simulate(square_pulses(i2=[(20.0, 0.0, 8.0)]), base, 8.0)
    onset = onset_time(i2_only, transition_bml(base))
    return round(onset, 2) if math.isfinite(onset) else 8.0


#: Preset names, in the order the page offers them.
PRESETS = (
    "bite (paper, Fig 4f)",
    "swallow (I1/I3 early)",
    "I2 alone (Fig 4c)",
    "Fig 5 A: F_oI2 x 3",
    "Fig 5 B: tau / 3",
    "synthetic bite recording",
    "synthetic swallow recording",
)


def preset_settings(name: str, base: Parameters) -> Settings:
    """The settings of a preset.

    * bite: I2 20 Hz for 8 s, I1/I3 20 Hz from when the I2-only run reaches the
      transition (the model's own, as ``reproduce``; paper Fig 4f) to 8 s;
    * swallow: the timing map's protocol (I2 20 Hz, 0-4 s) with I1/I3 at 20 Hz
      for 4 s from 1 s, before the sphere reaches the transition (paper Discussion);
    * I2 alone: 20 Hz for 8 s (Fig 4c); Fig 5 A: with F_oI2 x 3; Fig 5 B: tau / 3
      (:mod:`buccalmass.analysis.static`);
    * the synthetic recordings of :mod:`buccalmass.recordings.synth` (seed 0).

    Parameters
    ----------
    name : str
        One of :data:`PRESETS`.
    base : Parameters
        The parameters (the bite's onset and Fig 5's changes are computed from them).

    Returns
    -------
    Settings
        The preset's settings.

    Raises
    ------
    InputError
        For an unknown preset.
    """
    from ..analysis.static import fast_activation_parameters, fo_x3_parameters

    i2_alone = Settings(i2_hz=20.0, i2_on_s=0.0, i2_off_s=8.0, i1i3_hz=0.0, i1i3_on_s=3.0, i1i3_off_s=8.0, duration_s=8.0)
    if name == PRESETS[0]:
        onset = _bite_onset(base)
        return replace(i2_alone, i1i3_hz=20.0, i1i3_on_s=onset, i1i3_off_s=8.0, label=name)
    if name == PRESETS[1]:
        return Settings(i2_hz=20.0, i2_on_s=0.0, i2_off_s=4.0, i1i3_hz=20.0, i1i3_on_s=1.0, i1i3_off_s=5.0,
                        duration_s=12.0, label=name)
    if name == PRESETS[2]:
        return replace(i2_alone, label=name)
    if name == PRESETS[3]:
        return replace(i2_alone, overrides=(("i2_max_force", fo_x3_parameters(base)["i2_max_force"]),), label=name)
    if name == PRESETS[4]:
        tau = fast_activation_parameters(base)["activation_time_constant"]
        return replace(i2_alone, overrides=(("activation_time_constant", tau),), label=name)
    if name in PRESETS[5:]:
        kind = "bite" if "bite" in name else "swallow"
        return replace(i2_alone, recording=kind, duration_s=float(_recording(kind).recording.duration_s), label=name)
    raise InputError(f"unknown preset {name!r}; choose one of {', '.join(PRESETS)}")


# ------------------------------------------------------------------------------ numbers and files


def summary_value(run: xr.Dataset, name: str) -> float:
    """A run's summary number (``peak_protraction_bml`` [BML], ``peak_time_s`` [s], ...), whether
    the solver returns it as a variable or as an attribute.

    Parameters
    ----------
    run : xarray.Dataset
        A run of :func:`simulate_settings`.
    name : str
        The summary's name.

    Returns
    -------
    float
        Its value, in its unit.
    """
    return float(run[name].values) if name in run.data_vars and run[name].ndim == 0 else float(run.attrs[name])


def run_summary(run: xr.Dataset, params: Parameters) -> dict:
    """The numbers a user quotes: peak protraction [BML], its time [s], whether I1/I3
    protracted (impulse up to the peak > 0), and the equilibrium at the end of the run.

    ``equilibrium``: the equilibria at the activations at the end; the one nearest the
    final position, and whether the run reached it (|v| < 0.1 mm/s and within it, or
    within 0.01 BML of a point).

    Parameters
    ----------
    run : xarray.Dataset
        A run of :func:`simulate_settings`.
    params : Parameters
        The run's parameters.

    Returns
    -------
    dict
        ``peak_protraction_bml`` [BML], ``peak_time_s`` [s], ``i1i3_protracts``, ``end`` (the
        last sample's ``x_bml`` [BML], ``v_m_s`` [m/s], ``act_i2`` [-], ``act_i1i3`` [-]),
        ``nearest_equilibrium`` (an entry of the equilibria report, or None) and
        ``equilibrium_reached``.
    """
    from ..analysis.equilibria_report import equilibria_report

    end = {k: float(run[k].values[-1]) for k in ("x_bml", "v_m_s", "act_i2", "act_i1i3")}
    report = equilibria_report(min(max(end["act_i2"], 0.0), 1.0), min(max(end["act_i1i3"], 0.0), 1.0), params)
    nearest, distance = None, math.inf
    for e in report["equilibria"]:
        d = max(e["lo_bml"] - end["x_bml"], end["x_bml"] - e["hi_bml"], 0.0) if e["kind"] == "zone" else abs(e["position_bml"] - end["x_bml"])
        if d < distance:
            nearest, distance = e, d
    reached = nearest is not None and abs(end["v_m_s"]) < SETTLED_SPEED_M_S and distance < 0.01
    return {
        "peak_protraction_bml": summary_value(run, "peak_protraction_bml"),
        "peak_time_s": summary_value(run, "peak_time_s"),
        "i1i3_protracts": bool(summary_value(run, "i1i3_protracts")),
        "end": end,
        "nearest_equilibrium": nearest,
        "equilibrium_reached": bool(reached),
    }


def phase_portrait(act_i2: float, act_i1i3: float, params: Parameters, n: int = 221) -> dict:
    """Fig 7 at constant activations: the relaxed phase curve v(X) at F_M = 0 over
    displacements [BML] and the equilibria (:func:`buccalmass.analysis.equilibria_report.equilibria_report`).

    Parameters
    ----------
    act_i2, act_i1i3 : float
        Constant activations Act [-], clipped to [0, 1].
    params : Parameters
        The parameters.
    n : int
        Number of displacements from -0.2 to 0.9 BML.

    Returns
    -------
    dict
        ``x_bml`` [BML] and ``v_m_s`` [m/s], each shape (n,), and ``report`` (the equilibria).
    """
    from ..analysis.equilibria_report import equilibria_report
    from ..dynamics import quasi_static_velocity

    a2, a13 = min(max(act_i2, 0.0), 1.0), min(max(act_i1i3, 0.0), 1.0)
    p = params.record
    xb = np.linspace(-0.2, 0.9, n)
    x = params["rest_position"] + xb * params["buccal_mass_length"]
    v = np.array([quasi_static_velocity(float(xi), a2, a13, 0.0, p) for xi in x])
    return {"x_bml": xb, "v_m_s": v, "report": equilibria_report(a2, a13, params)}


def timing_grid(params: Parameters, n_delays: int = 17, n_freqs: int = 16) -> xr.Dataset:
    """Peak protraction over I1/I3 onset delay x frequency with the timing map's protocol
    (:class:`buccalmass.analysis.timing.TimingProtocol`), as one batch of the compiled solver (summary only).

    Parameters
    ----------
    params : Parameters
        The parameters.
    n_delays : int
        Number of I1/I3 onset delays over the protocol's range [s].
    n_freqs : int
        Number of I1/I3 frequencies over the protocol's range [Hz].

    Returns
    -------
    xarray.Dataset
        ``peak_protraction_bml`` [BML] over (``i1i3_hz`` [Hz], ``delay_s`` [s]), with the
        protocol in its attributes.
    """
    from ..analysis.timing import BITE_SWALLOW_THRESHOLD_BML, TimingProtocol, timing_stimulus

    protocol = TimingProtocol()
    delays = np.linspace(*protocol.delay_range_s, n_delays)
    freqs = np.linspace(*protocol.frequency_range_hz, n_freqs)
    stimuli = [timing_stimulus(d, f, protocol) for f in freqs for d in delays]
    out = _simulate(stimuli, params, protocol.duration_s, summary_only=True)
    peak = out["peak_protraction_bml"].values.reshape(n_freqs, n_delays)
    return xr.Dataset(
        {"peak_protraction_bml": (("i1i3_hz", "delay_s"), peak, {"units": "BML"})},
        coords={"i1i3_hz": ("i1i3_hz", freqs, {"units": "Hz"}), "delay_s": ("delay_s", delays, {"units": "s"})},
        attrs={"protocol": protocol.describe(), "bite_swallow_threshold_bml": BITE_SWALLOW_THRESHOLD_BML,
               "i2_hz": protocol.i2_hz, "i2_duration_s": protocol.i2_duration_s, "i1i3_burst_s": protocol.i1i3_burst_s,
               "duration_s": protocol.duration_s},
    )


def timing_cell_settings(delay_s: float, i1i3_hz: float, current: Settings) -> Settings:
    """The settings of one timing-map cell (its protocol; the current parameter changes kept).

    Parameters
    ----------
    delay_s : float
        I1/I3 onset delay [s].
    i1i3_hz : float
        I1/I3 frequency [Hz].
    current : Settings
        The settings whose parameter changes are kept.

    Returns
    -------
    Settings
        The cell's settings (times rounded to 0.01 s, the frequency to 0.01 Hz).
    """
    from ..analysis.timing import TimingProtocol

    p = TimingProtocol()
    return Settings(i2_hz=p.i2_hz, i2_on_s=0.0, i2_off_s=p.i2_duration_s, i1i3_hz=round(float(i1i3_hz), 2),
                    i1i3_on_s=round(float(delay_s), 2), i1i3_off_s=round(float(delay_s) + p.i1i3_burst_s, 2),
                    duration_s=p.duration_s, overrides=current.overrides,
                    label=f"timing map: onset {delay_s:.2f} s, {i1i3_hz:.1f} Hz")


def _num(x: float) -> str:
    """Shortest text that reads back to the same double ("8", "2.61", "0.8166666666666667")."""
    text = repr(float(x))
    return text[:-2] if text.endswith(".0") else text


def pulses_text(settings: Settings) -> str:
    """The ``--pulses`` form of the settings' square pulses (empty if none).

    Parameters
    ----------
    settings : Settings
        The explorer's settings (pulses [Hz, s], duration [s], parameter changes [SI]).

    Returns
    -------
    str
        E.g. ``"i2=20@0-8;i1i3=20@3-8"``.
    """
    parts = []
    for name in ("i2", "i1i3"):
        hz, on, off = (getattr(settings, f"{name}_{k}") for k in ("hz", "on_s", "off_s"))
        if _pulse_list(hz, on, off):
            parts.append(f"{name}={_num(hz)}@{_num(on)}-{_num(off)}")
    return ";".join(parts)


def command_line(settings: Settings, params_file: str | None = None, out: str = "run.csv") -> str:
    """The ``buccalmass simulate`` command that computes the same run.

    Parameters
    ----------
    settings : Settings
        The explorer's settings (pulses [Hz, s], duration [s], parameter changes [SI]).
    params_file : str, optional
        A ``--params`` file to name.
    out : str
        The ``--out`` file to name.

    Returns
    -------
    str
        The shell command (for a synthetic recording, its ``synth`` command first).
    """
    sets = [f"--set {n}={_num(v)}" for n, v in settings.overrides]
    base = [f"--params {shlex.quote(params_file)}"] if params_file else []
    if settings.recording:
        rec = f"{settings.recording}.csv"
        return (f"buccalmass synth --behavior {settings.recording} --seed {RECORDING_SEED} --out {rec} && "
                + " ".join(["buccalmass simulate --quasi-static", f"--recording {rec} --emg I2_EMG --eng BN2_ENG",
                            *base, *sets, f"--out {out}"]))
    pulses = pulses_text(settings)
    stim = [f"--pulses {shlex.quote(pulses)}"] if pulses else ["--pulses 'i2=0@0-1'"]
    return " ".join(["buccalmass simulate --quasi-static", *stim, f"--duration {_num(settings.duration_s)}", *base, *sets,
                     f"--out {out}"])


def parameters_file_text(settings: Settings, base: Parameters) -> str:
    """A JSON parameters file (``--params``) of every value that differs from the defaults.

    Parameters
    ----------
    settings : Settings
        The explorer's settings (pulses [Hz, s], duration [s], parameter changes [SI]).
    base : Parameters
        The set the changes apply to.

    Returns
    -------
    str
        JSON ``{name: value}`` in SI units, with a final newline.
    """
    params = parameters_of(settings, base)
    default = Parameters.default()
    changed = {n: float(params[n]) for n in PARAMETER_NAMES if params[n] != default[n]}
    return json.dumps(changed, indent=2) + "\n"


def parameter_help(name: str, value: float) -> str:
    """Unit, allowed range and source of parameter ``name`` (one line).

    Parameters
    ----------
    name : str
        A parameter's name.
    value : float
        Its current value, in its SI unit.

    Returns
    -------
    str
        E.g. ``"F_oI2 [N], allowed [0, inf), default 0.24, now 0.48; Table 1 (eq 5); ..."``.
    """
    s = SPECS[name]
    lo = "-inf" if s.min is None else f"{s.min:g}"
    hi = "inf" if s.max is None else f"{s.max:g}"
    lb = "(" if s.min_exclusive or s.min is None else "["
    rb = ")" if s.max_exclusive or s.max is None else "]"
    unit = "-" if s.unit == "1" else s.unit
    return f"{s.symbol} [{unit}], allowed {lb}{lo}, {hi}{rb}, default {s.value:g}, now {value:g}; {s.source}"
