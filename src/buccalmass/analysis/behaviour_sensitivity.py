"""How the Fig 6 counts depend on the synthetic recordings: the I2 drive of each behaviour and the
swallows' I2 burst duration, each table one batch of the engine, with its report lines
(docs/recordings.md)."""

from __future__ import annotations

from typing import Sequence

import numpy as np

from ..params import Parameters
from ..recordings import default_behaviour_set, recording_to_stimulus
from ..recordings.synth import EMG_CHANNEL, ENG_CHANNEL, SyntheticBehaviour
from ..reference import IN_VIVO_PEAK_BML
from ..solve import SaveAt, simulate
from ..summary import active_summary
from .behaviours import PAPER_COUNTS, _cut_rule, _cut_series, i1i3_force_verdict

__all__ = [
    "I2_DRIVE_LEVELS_HZ",
    "DEFAULT_I2_DRIVE_HZ",
    "SWALLOW_DURATION_FACTORS",
    "i2_drive_sensitivity",
    "swallow_duration_sensitivity",
    "sensitivity_lines",
    "duration_sensitivity_lines",
]


#: Synthetic I2 drive levels of :func:`i2_drive_sensitivity` [Hz]: the mean frequency the
#: I2 EMG burst converts to, each ±25 % between animals (the default set: 20 Hz, i.e.
#: 15–25 Hz, Hurwitz et al. 1996).
I2_DRIVE_LEVELS_HZ = (10.0, 15.0, 20.0, 25.0, 30.0)

#: Level of the default set [Hz] (:class:`~buccalmass.recordings.synth.SynthParams`).
DEFAULT_I2_DRIVE_HZ = 20.0


#: The time courses :func:`_batch_verdicts` reads (the solve layer builds only these).
_COURSES = ("x_bml", "a_i1i3", "f_i1i3_active_n")


def _batch_verdicts(behaviours: Sequence[SyntheticBehaviour], params: Parameters) -> tuple[list[float], list[str]]:
    """(peaks [BML], verdicts of the paper's criterion) of behaviours, in one batch.

    The numbers of :func:`buccalmass.analysis.behaviours._simulate_members` (the same batch, each member cut at its own
    duration by ``_cut_rule``, the active quadrature of :func:`active_summary` on the cut
    samples) from the solve layer's plain arrays (``output="arrays"``): a sensitivity table has
    ~100 members and needs two numbers of each, not a Dataset each."""
    params = params or Parameters.default()
    durations = [float(b.recording.duration_s) for b in behaviours]
    stimuli = [recording_to_stimulus(b.recording, EMG_CHANNEL, ENG_CHANNEL)[0] for b in behaviours]
    out = simulate(stimuli, params, form="quasi-static", duration=max(durations), output="arrays",
                   save=SaveAt(courses=_COURSES))
    t, a0 = out["time"], params["activation_offset"]
    peaks, verdicts = [], []
    for b, d in enumerate(durations):
        j, w = _cut_rule(t, d)
        t_cut = np.array(t[:j]) if w is None else np.append(t[:j], d)  # writable, contiguous: one compiled signature
        x, a, f = (np.ascontiguousarray(_cut_series(out[name][b], j, w)) for name in _COURSES)
        active, active_t = active_summary(t_cut, a - a0, f)
        peaks.append(float(np.nanmax(x)))
        verdicts.append(i1i3_force_verdict(float(active), float(active_t)))
    return peaks, verdicts


def i2_drive_sensitivity(seed: int = 0, params: Parameters | None = None, levels_hz: Sequence[float] = I2_DRIVE_LEVELS_HZ) -> dict:
    """The Fig 6 counts and mean peaks as the synthetic I2 drive of one behaviour changes.

    The synthetic set's most consequential input is how strongly I2 is driven
    (docs/recordings.md): it decides how far I2 alone has carried the sphere, relative
    to I1/I3's unstable equilibrium, when I1/I3's force starts.  For each level f and
    each behaviour kind separately, the same default set (same seed, timing and ENG) is
    generated with that kind's I2 EMG burst converting to U(0.75 f, 1.25 f) Hz (the
    other kind at its default), converted, and simulated with the batch engine; the
    counts use the paper's criterion (:func:`i1i3_force_verdict`).

    Parameters
    ----------
    seed : int
        Seed of the synthetic set.
    params : Parameters or None
        Model parameters; ``None``: the defaults.
    levels_hz : sequence of float
        The I2 drive levels [Hz].

    Returns
    -------
    dict
        ``{"bite": rows, "swallow": rows}``; per row: ``i2_hz`` [Hz], ``n``,
        ``i1i3_protracts``, ``i1i3_retracts`` (counts of that kind), ``mean_peak_bml``
        [BML].
    """
    from ..recordings.synth import SynthParams

    params = params or Parameters.default()
    groups = []  # (kind, level, behaviours of that kind)
    for kind in ("bite", "swallow"):
        for level in levels_hz:
            drive = {f"{kind}_i2_hz": (0.75 * level, 1.25 * level)}
            groups.append((kind, level, default_behaviour_set(seed, SynthParams(**drive), only=kind)))
    peaks, verdicts = _batch_verdicts([b for _, _, bs in groups for b in bs], params)  # the whole table: one batch
    out = {"bite": [], "swallow": []}
    k = 0
    for kind, level, behaviours in groups:
        p_, v_ = peaks[k:k + len(behaviours)], verdicts[k:k + len(behaviours)]
        k += len(behaviours)
        out[kind].append(
            {
                "i2_hz": float(level),
                "n": len(behaviours),
                "i1i3_protracts": v_.count("protracts"),
                "i1i3_retracts": v_.count("retracts"),
                "mean_peak_bml": float(np.mean(p_)),
            }
        )
    return out


#: Factors on the swallows' I2 burst duration of :func:`swallow_duration_sensitivity` [-].
SWALLOW_DURATION_FACTORS = (1.0, 1.25, 1.5, 2.0)


def swallow_duration_sensitivity(seed: int = 0, params: Parameters | None = None,
                                 factors: Sequence[float] = SWALLOW_DURATION_FACTORS) -> list[dict]:
    """The swallow counts as the swallows' I2 burst (protraction phase) is made longer.

    The swallow's I2 burst is the shortest protraction the in vivo kinematics allow
    (:mod:`buccalmass.recordings.synth`: peak 0.28 ± 0.07 BML at half the largest speed,
    4.0 mm/s).  A factor f stands for a mean speed 1/f of that (``swallow_mean_over_peak_speed``
    / f); the rate, the ENG and the bites are unchanged.

    Parameters
    ----------
    seed : int
        Seed of the synthetic set.
    params : Parameters or None
        Model parameters; ``None``: the defaults.
    factors : sequence of float
        Factors on the swallows' I2 burst duration [-].

    Returns
    -------
    list of dict
        Per factor: ``factor`` [-], ``i2_burst_s`` (range over the swallows) [s],
        ``mean_peak_bml`` [BML], ``i1i3_retracts``, ``n``.
    """
    from ..recordings.synth import SynthParams

    params = params or Parameters.default()
    base = SynthParams().swallow_mean_over_peak_speed
    rows = []
    groups = [(f, default_behaviour_set(seed, SynthParams(swallow_mean_over_peak_speed=base / f), only="swallow")) for f in factors]
    peaks, verdicts = _batch_verdicts([b for _, bs in groups for b in bs], params)  # the whole table: one batch
    k = 0
    for f, behaviours in groups:
        p_, v_ = peaks[k:k + len(behaviours)], verdicts[k:k + len(behaviours)]
        k += len(behaviours)
        bursts = [b.truth.i2_off_s - b.truth.i2_on_s for b in behaviours]
        rows.append({"factor": float(f), "i2_burst_s": [float(min(bursts)), float(max(bursts))],
                     "mean_peak_bml": float(np.mean(p_)), "i1i3_retracts": v_.count("retracts"), "n": len(behaviours)})
    return rows


def duration_sensitivity_lines(rows: list[dict]) -> list[str]:
    """Markdown table of :func:`swallow_duration_sensitivity`.

    Parameters
    ----------
    rows : list of dict
        :func:`swallow_duration_sensitivity`'s result.

    Returns
    -------
    list of str
        Markdown lines.
    """
    mean, sd = IN_VIVO_PEAK_BML["swallow"]
    count, of = PAPER_COUNTS["swallows_i1i3_retracts"]
    lines = [
        "Sensitivity of the swallows to the duration of their I2 burst (rate and everything else at the default; "
        "factor 1 = the shortest protraction the in vivo kinematics allow):",
        "",
        "| swallow I2 burst × | I2 burst [s] | mean swallow peak [BML] | I1/I3 retracts |",
        "| --- | --- | --- | --- |",
    ]
    for r in rows:
        lines.append(f"| {r['factor']:g}{' (default)' if r['factor'] == 1.0 else ''} | {r['i2_burst_s'][0]:.2f}–{r['i2_burst_s'][1]:.2f} "
                     f"| {r['mean_peak_bml']:.3f} | {r['i1i3_retracts']} of {r['n']} |")
    lines += [f"| paper (in vivo recordings) | — | {mean:.2f} ± {sd:.2f} | {count} of {of} |", ""]
    near = min(rows, key=lambda r: abs(r["mean_peak_bml"] - mean))
    lines += [
        f"Closest to the in vivo mean swallow peak: factor {near['factor']:g} (mean {near['mean_peak_bml']:.3f} BML), "
        f"where {near['i1i3_retracts']} of {near['n']} swallows retract. In the model a swallow that protracts to the in vivo "
        "mean lies past I1/I3's unstable equilibrium (0.258 BML with I1/I3 maximal, Fig 7c) and holds its peak for about "
        "a second after the I2 burst (the hinge's stick zone, I2's slow relaxation), so I1/I3 arriving 0.4–0.9 s after the "
        "burst pushes it forward: the paper's 5 of 6 and its 0.28 BML mean are in tension in this model "
        "(docs/recordings.md).",
        "",
    ]
    return lines


def sensitivity_lines(table: dict) -> list[str]:
    """Markdown tables of :func:`i2_drive_sensitivity`, with where the paper's counts fall.

    Parameters
    ----------
    table : dict
        :func:`i2_drive_sensitivity`'s result.

    Returns
    -------
    list of str
        Markdown lines.
    """
    paper = {"bite": ("protracts", PAPER_COUNTS["bites_i1i3_protracts"], IN_VIVO_PEAK_BML["bite"]),
             "swallow": ("retracts", PAPER_COUNTS["swallows_i1i3_retracts"], IN_VIVO_PEAK_BML["swallow"])}
    lines = []
    for kind, label in (("bite", "bites"), ("swallow", "swallows")):
        key, (count, of), (mean, sd) = paper[kind]
        rows = table[kind]
        lines += [
            f"Sensitivity of the {label} to their synthetic I2 drive (the other kind at its default; "
            "same recordings otherwise; batch engine; the paper's criterion):",
            "",
            f"| {kind} I2 burst [Hz, ±25 %] | mean {kind} peak [BML] | I1/I3 protracts | I1/I3 retracts |",
            "| --- | --- | --- | --- |",
        ]
        for r in rows:
            mark = " (default)" if r["i2_hz"] == DEFAULT_I2_DRIVE_HZ else ""
            lines.append(f"| {r['i2_hz']:g}{mark} | {r['mean_peak_bml']:.3f} | {r['i1i3_protracts']} of {r['n']} | {r['i1i3_retracts']} of {r['n']} |")
        lines.append(f"| paper (in vivo recordings) | {mean:.2f} ± {sd:.2f} | "
                     + (f"{count} of {of} |  |" if kind == "bite" else f" | {count} of {of} |"))
        hits = [r["i2_hz"] for r in rows if r[f"i1i3_{key}"] * of >= count * r["n"]]
        within = [r["i2_hz"] for r in rows if abs(r["mean_peak_bml"] - mean) <= sd]
        lines += [
            "",
            f"The paper's {label} count ({count} of {of} {key}, or more) is met at I2 levels "
            f"{', '.join(f'{h:g}' for h in hits) + ' Hz' if hits else 'none of those tried'}; "
            f"its mean peak (within one in vivo SD) at "
            f"{', '.join(f'{h:g}' for h in within) + ' Hz' if within else 'none of those tried'}.",
            "",
        ]
    return lines
