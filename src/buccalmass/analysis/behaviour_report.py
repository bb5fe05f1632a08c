"""The reproduction report's Fig 6 section: its counted rows and its per-behaviour table, worded
from :func:`buccalmass.analysis.behaviours.behaviour_set_summary` (the numbers are computed there)."""

from __future__ import annotations

from .behaviours import PEAK_ACCEPTED_BML

__all__ = ["fig6_checks", "report_lines"]


def fig6_checks(summary: dict, check_cls) -> list:
    """Counted rows of the reproduction report for Fig 6 (paper Results, Fig 6, Discussion).

    ``check_cls`` is :class:`buccalmass.reproduce.Check` (passed in so that analysis does
    not import the reporting layer).  Accepted ranges: the peak means' from
    :data:`PEAK_ACCEPTED_BML`, the counts a majority of each kind (the paper's own
    counts, 7 of 9 and 5 of 6, are majorities; the rows accept at least 5 of 9 and 4
    of 6).

    Parameters
    ----------
    summary : dict
        :func:`~buccalmass.analysis.behaviours.behaviour_set_summary`'s result.
    check_cls : type
        The row class (:class:`buccalmass.reproduce.Check`).

    Returns
    -------
    list
        The rows.
    """
    c, p, tm = summary["counts"], summary["peaks"], summary["timing"]
    rows = []
    for kind, label in (("bite", "bites"), ("swallow", "swallows")):
        q = p[kind]
        lo, hi = PEAK_ACCEPTED_BML[kind]
        rows.append(check_cls(
            f"Fig 6: mean peak protraction, {label} [BML]",
            f"{q['in_vivo_mean_bml']:.2f} ± {q['in_vivo_sd_bml']:.2f} (in vivo)",
            q["mean_bml"], lo, hi,
            f"model {q['mean_bml']:.3f} ± {q['sd_bml']:.3f}, n = {q['n']}; the mean is "
            f"{'inside' if abs(q['mean_bml'] - q['in_vivo_mean_bml']) <= q['in_vivo_sd_bml'] else 'outside'} the in vivo "
            f"mean ± 1 SD, {q['n_within_in_vivo_sd']} of {q['n']} runs inside it; the range is ours, the paper says "
            f"only 'consistent with' the in vivo means",
        ))
    nb, ns = c["bites"], c["swallows"]
    rows += [
        check_cls("Fig 6: bites in which I1/I3's active force is positive while it acts", "7 of 9",
                  float(c["bites_i1i3_protracts"]), 5, None,
                  f"of {nb}; older criterion (total impulse to the peak > 0): {c['bites_impulse_to_peak_positive']} of {nb}", count=True),
        check_cls("Fig 6: swallows in which I1/I3's active force is negative while it acts", "5 of 6",
                  float(c["swallows_i1i3_retracts"]), 4, None,
                  f"of {ns}; older criterion (total impulse to the peak ≤ 0): {c['swallows_impulse_to_peak_not_positive']} of {ns}", count=True),
        check_cls("Discussion: bites that end in I1/I3's protracted stable state", "biting: 'stably protracted'",
                  float(c["bites_attractor_protracted"]), 5, None, f"of {nb}; the equilibria at the run's final activations", count=True),
        check_cls("Discussion: swallows that end in I1/I3's retracted stable state", "swallowing: 'stably retracted'",
                  float(c["swallows_attractor_retracted"]), 4, None, f"of {ns}; the equilibria at the run's final activations", count=True),
        check_cls("Fig 6 caption: large-unit onset earlier (relative to I2) in every bite than in every swallow", "all 9 vs all 6",
                  "yes" if tm["large_onset_earlier_in_every_bite"] else "no", expected="yes",
                  note=f"bite max phase {tm['bite_max_phase']:.2f} vs swallow min {tm['swallow_min_phase']:.2f} of the I2 burst; "
                       f"by latency {tm['bite_max_latency_s']:.2f} s vs {tm['swallow_min_latency_s']:.2f} s"),
    ]
    return rows


def report_lines(summary: dict) -> list[str]:
    """Markdown for the report's Fig 6 section: a statement that the data are synthetic and a
    per-behaviour table (the counted rows are :func:`fig6_checks`).

    Parameters
    ----------
    summary : dict
        :func:`~buccalmass.analysis.behaviours.behaviour_set_summary`'s result.

    Returns
    -------
    list of str
        Markdown lines.
    """
    c = summary["counts"]
    lines = [
        f"> {summary['note']}",
        "",
        f"I1/I3's transition (mechanical advantage changes sign): {summary['i1i3_transition_bml']:.3f} BML; "
        f"bites with large-unit onset beyond it: {c['bites_large_onset_after_transition']} of {c['bites']}.",
        "Criterion (analysis/behaviours.py): the sign of the integral of I1/I3's *active* axial force "
        "(Act·LT·FV, no passive tension) over the time Act_I1I3 > 0; the attractor is the stable state the "
        "run's final state settles in at the final activations (protracted: anterior of the ring plane).",
        "",
        "| # | kind | peak [BML] | peak time [s] | I1/I3 active impulse [N s] | I1/I3 active for [s] | I1/I3 force | "
        "attractor (settles at [BML]) | total impulse to peak [N s] | I2 mean [Hz] | large onset − I2 onset [s] | "
        "phase of I2 burst | x at large onset [BML] |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for i, r in enumerate(summary["behaviours"]):
        lines.append(
            f"| {i} | {r['kind']} | {r['peak_protraction_bml']:.3f} | {r['peak_time_s']:.2f} "
            f"| {r['i1i3_active_impulse_ns']:.3g} | {r['i1i3_active_time_s']:.2f} | {r['i1i3_force']} "
            f"| {r['attractor']} ({r['settled_bml']:.3f}) | {r['i1i3_protraction_impulse_ns']:.3g} "
            f"| {r['i2_mean_hz']:.1f} | {r['large_onset_latency_s']:.2f} | {r['large_onset_phase']:.2f} "
            f"| {r['x_at_large_onset_bml']:.3f} |"
        )
    return lines
