"""``buccalmass reproduce``: every analysis of the paper in one run.

Writes into the output folder ``fig4.png`` … ``fig7.png``, ``bite.gif``, ``swallow.gif``, ``report.md`` (each
quantity of the paper beside the model's value and whether it lies within the
paper's range) and ``summary.json``.  Each part is a :class:`Step`; a failing
step stops the run with its reason and leaves no partial files.
"""

from __future__ import annotations

import json
import math
import re
import sys
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Callable

import numpy as np

from .io import atomic_directory, atomic_path, atomic_write_text, jsonable
from .params import Parameters

__all__ = ["run_reproduction", "Check", "build_report", "headline", "stated_band", "grade_counts", "GRADES"]


#: The three grades of a counted claim (:attr:`Check.grade`), and the two kinds of uncounted rows.
MET, MET_TOLERANCE, NOT_MET = "met", "met within our tolerance", "not met"
INPUT, SHOWN = "input", "shown"
GRADES = (MET, MET_TOLERANCE, NOT_MET)

_MEAN_SD = re.compile(r"^\s*(-?\d+(?:\.\d+)?)\s*±\s*(\d+(?:\.\d+)?)")
_COUNT = re.compile(r"^\s*(\d+) of (\d+)\b")
_NUMBER = re.compile(r"^\s*(≈|≤)?\s*(-?\d+(?:\.(\d+))?)\s*$")


def stated_band(text: str, count: bool = False) -> tuple[float | None, float | None] | None:
    """The range a value printed in the paper stands for, at the precision it is printed with.

    * "m ± s" (a mean and its SD): [m − s, m + s];
    * "k of n" (a count): exactly k;
    * "v", "≈ v" (a number to the digit given): v ± half a unit of its last digit
      ("0.5" → [0.45, 0.55], "≈ 0.45" → [0.445, 0.455], "2.45" → [2.445, 2.455]);
      "≤ v": at most v + half a unit of its last digit; a count (``count``): exactly v.

    None if ``text`` is not one of these (a qualitative claim: its row states its band).

    Parameters
    ----------
    text : str
        The value as printed in the paper.
    count : bool
        The value is a count (exact).

    Returns
    -------
    tuple or None
        (low, high) [the value's unit; None for an open side], or None for a qualitative claim.
    """
    m = _MEAN_SD.match(text)
    if m:
        mean, sd = float(m.group(1)), float(m.group(2))
        return mean - sd, mean + sd
    m = _COUNT.match(text)
    if m:
        return float(m.group(1)), float(m.group(1))
    m = _NUMBER.match(text.split("(")[0] if count else text)
    if m:
        value = float(m.group(2))
        half = 0.0 if count else 0.5 * 10.0 ** -len(m.group(3) or "")
        return (None, value + half) if m.group(1) == "≤" else (value - half, value + half)
    return None


def _within(value, low, high) -> bool:
    values = value if isinstance(value, tuple) else (value,)
    if not all(isinstance(v, (int, float)) and math.isfinite(v) for v in values):
        return False
    return all((low is None or v >= low) and (high is None or v <= high) for v in values)


@dataclass(frozen=True)
class Check:
    """One row of the report: a claim of the paper against the model's value.

    ``paper`` is the paper's value as printed; the band it stands for at the paper's own
    precision is ``paper_low``/``paper_high`` when given, else :func:`stated_band` of
    ``paper``.  ``low``/``high`` bound a wider band **we** set, with ``tolerance_reason``
    (or ``note``) saying why.  ``expected`` is a value to be matched exactly (a qualitative
    result).  ``calibrated`` marks a quantity the calibration fixed (docs/calibration.md):
    shown, not counted.  ``count`` shows the model value as an integer.  ``model`` may be a
    (smallest, largest) pair: the claim holds when both lie in the band.

    :attr:`grade`: ``met`` (within the paper's band), ``met within our tolerance`` (outside
    it, within ours), ``not met``; ``input`` and ``shown`` rows are not counted.
    """

    quantity: str
    paper: str
    model: float | str | tuple
    low: float | None = None
    high: float | None = None
    note: str = ""
    expected: str | None = None
    calibrated: bool = False
    count: bool = False
    paper_low: float | None = None
    paper_high: float | None = None
    tolerance_reason: str = ""

    @property
    def paper_band(self) -> tuple[float | None, float | None] | None:
        """The range the paper's printed value stands for (:func:`stated_band`), or the row's own."""
        if self.paper_low is not None or self.paper_high is not None:
            return self.paper_low, self.paper_high
        return stated_band(self.paper, self.count)

    @property
    def our_band(self) -> tuple[float | None, float | None] | None:
        """The range this row accepts (our tolerance), or None."""
        return (self.low, self.high) if self.low is not None or self.high is not None else None

    @property
    def grade(self) -> str:
        """"met", "met within our tolerance" or "not met" (:data:`GRADES`), or an uncounted kind ("input", "shown")."""
        if self.calibrated:
            return INPUT
        if self.expected is not None:
            return MET if self.model == self.expected else NOT_MET
        paper, ours = self.paper_band, self.our_band
        if paper is None and ours is None:
            return SHOWN
        if paper is not None and _within(self.model, *paper):
            return MET
        if ours is not None and _within(self.model, *ours):
            return MET_TOLERANCE
        return NOT_MET

    @property
    def verdict(self) -> str:
        """The grade (kept under the name the report's callers know)."""
        return self.grade

    def _model_text(self) -> str:
        def one(v):
            if isinstance(v, float) and self.count:
                return f"{v:.0f}"
            return f"{v:.3f}" if isinstance(v, float) else str(v)

        return "–".join(one(v) for v in self.model) if isinstance(self.model, tuple) else one(self.model)

    def as_dict(self) -> dict:
        """The row for summary.json: every field, both bands and the grade.

        Returns
        -------
        dict
            The row's fields (SI or the unit in its quantity).
        """
        band = self.paper_band
        return {"quantity": self.quantity, "paper": self.paper,
                "model": list(self.model) if isinstance(self.model, tuple) else self.model,
                "paper_band": None if band is None else list(band), "expected": self.expected,
                "our_band": None if self.our_band is None else list(self.our_band),
                "tolerance_reason": self.tolerance_reason, "note": self.note, "grade": self.grade}

    def row(self) -> str:
        """The row of the report's table.

        Returns
        -------
        str
            The row of the report's Markdown table.
        """
        band = self.expected if self.expected is not None else _band_text(self.paper_band)
        ours = _band_text(self.our_band)
        if ours and self.tolerance_reason:
            ours += f" ({self.tolerance_reason})"
        grade = self.grade if self.grade != NOT_MET else f"**{NOT_MET}**"
        return f"| {self.quantity} | {self.paper} | {self._model_text()} | {band} | {ours} | {grade} | {self.note} |"


def _band_text(band) -> str:
    if band is None:
        return ""
    lo, hi = ("" if b is None else f"{b:g}" for b in band)
    if lo and hi:
        return lo if lo == hi else f"[{lo}, {hi}]"
    return f"≥ {lo}" if lo else f"≤ {hi}"


#: Resolution of the report's figures [dots per inch]: 1430 px across a 13-in figure.
FIGURE_DPI = 110


def _save(fig, path: Path) -> None:
    """Write a figure (PNG, :data:`FIGURE_DPI`) or a movie (its own ``savefig``) atomically."""
    from matplotlib.figure import Figure

    from .io import write_png

    with atomic_path(path) as tmp:
        if isinstance(fig, Figure):
            write_png(fig, tmp, FIGURE_DPI)
        else:
            fig.savefig(tmp)


def _figs_4_5(params: Parameters, results: dict, figures: dict, checks: list, notes: list) -> None:
    from .analysis.protocols import dynamic_checks, i1i3_activation_properties, transition_bml
    from .analysis.static import crossing, fast_activation_parameters, i2_static_limit, static_curves
    from .plotting.fig45 import plot_fig4, plot_fig5

    curves = static_curves(params, np.linspace(-0.05, 0.7, 751))
    x = curves.x_bml.values
    limit = i2_static_limit(params)
    limit_a = i2_static_limit(params, force_scale=3.0)
    limit_b = i2_static_limit(fast_activation_parameters(params))
    # Fig 4c at the in vivo speeds: the hinge along a constant-velocity ramp from rest (Maxwell
    # element integrated); the steady state F_M = c v is kept as a bound
    ramp, steady = curves.hinge_ramp_force_n, curves.hinge_force_n
    limits_by_speed = {
        f"{float(s):.1e}": crossing(x, curves.i2_max_force_n.values, ramp.sel(hinge_speed_m_s=s).values)
        for s in ramp.hinge_speed_m_s.values
    }
    limits_by_speed_steady = {
        f"{float(s):.1e}": crossing(x, curves.i2_max_force_n.values, steady.sel(hinge_speed_m_s=s).values)
        for s in steady.hinge_speed_m_s.values
    }
    ma = curves.i1i3_mechanical_advantage.values
    sign_change = crossing(x, -ma, np.zeros_like(ma))  # -MA falls below 0 where MA turns positive
    trans = transition_bml(params)
    runs = dynamic_checks(params)
    props = i1i3_activation_properties(params)
    rest_ratio = float(runs.i2_only.i2_length_ratio.values[0])
    onset_bml = trans
    results.update(
        bml_m=params["buccal_mass_length"],
        hinge_zero_position_m=params["hinge_zero_position"],
        rest_position_m=params["rest_position"],
        rest_i2_length_ratio=rest_ratio,
        i2_only_static_limit_bml=limit,
        i2_only_limit_by_hinge_speed_bml=limits_by_speed,
        i2_only_limit_by_hinge_speed_steady_state_bml=limits_by_speed_steady,
        i2_only_peak_bml=float(runs.i2_only.peak_protraction_bml),
        i2_i1i3_peak_bml=float(runs.i2_i1i3.peak_protraction_bml),
        i2_i1i3_onset_s=runs.i1i3_onset_s,
        i1i3_transition_bml=float(sign_change),
        neuromod_fo_x3_peak_bml=float(runs.fo_x3.peak_protraction_bml),
        neuromod_fo_x3_static_limit_bml=limit_a,
        neuromod_fast_activation_peak_bml=float(runs.fast_activation.peak_protraction_bml),
        neuromod_fast_activation_static_limit_bml=limit_b,
        act_i2_after_8s_20hz=float(curves.attrs["act_i2"]),
        i1i3_latency_s=props["latency_s"],
        i1i3_latency_from_zero_s=props["latency_from_zero_s"],
        i1i3_latency_from_eq6b_bound_s=props["latency_from_eq6b_bound_s"],
        i1i3_threshold_hz=props["threshold_hz"],
        i1i3_relaxation_time_s=props["relaxation_time_s"],
        full_vs_quasi_static_max_difference_bml=max(
            float(r.form_difference_bml) for r in (runs.i2_only, runs.i2_i1i3, runs.fo_x3, runs.fast_activation)
        ),
    )
    figures["fig4.png"] = plot_fig4(curves, limit, float(sign_change), onset_bml)
    figures["fig5.png"] = plot_fig5(
        curves,
        {"I2": limit, "A": limit_a, "B": limit_b},
        {"I2 alone": runs.i2_only, "I2 + I1/I3": runs.i2_i1i3, "A: F_oI2 × 3": runs.fo_x3, "B: τ / 3": runs.fast_activation},
    )
    checks += _fig45_checks(params, results, runs, props, limit, float(sign_change), trans, limits_by_speed, limits_by_speed_steady)
    checks += _fig4_shape_checks(params, results)


def _fig45_checks(params: Parameters, results: dict, runs, props: dict, limit: float, sign_change: float, trans: float,
                  limits_by_speed: dict, limits_by_speed_steady: dict) -> list:
    """The report's rows of Figs 4 and 5: rest, the static limits, the peaks with and without
    I1/I3 and under neuromodulation, I1/I3's sign change, latency, threshold and relaxation."""
    calib = "fixed by the calibration (docs/calibration.md), not a prediction"
    biting = "a biting displacement: at least the in vivo mean − 1 SD (0.56 − 0.02)"
    return [
        Check("rest: I2 length / optimal", "0.95", results["rest_i2_length_ratio"], 0.90, 1.00,
              "paper Discussion: the model's 95 %", tolerance_reason="within half its gap to the in vivo 85 % (Yu et al. 1999): "
              "the rest position is a calibration choice the paper's conditions do not fix exactly (docs/calibration.md)"),
        Check("I2 alone, static limit [BML] (Fig 4c)", "≈ 0.45", limit, 0.40, 0.50, calib, calibrated=True),
        Check("I2 alone, 8 s at 20 Hz, dynamic peak [BML]", "≥ 0.35, ≤ ≈ 0.45", results["i2_only_peak_bml"],
              note="paper Results: I2 reaches 'maximal swallowing displacements' (0.28 + 0.07) but no more than 'about 0.45'; "
                   f"the run's true maximum (at {float(runs.i2_only.peak_time_s):.2f} s, after the 8 s of stimulation)",
              paper_low=0.35, paper_high=0.455),
        Check("I2 + I1/I3, I1/I3 from the transition, peak [BML]", "biting, 0.56 ± 0.02", results["i2_i1i3_peak_bml"],
              note=biting, paper_low=0.54),
        Check("A: F_oI2 × 3, peak [BML] (Fig 5)", "biting", results["neuromod_fo_x3_peak_bml"], note=biting, paper_low=0.54),
        Check("B: faster activation only, peak [BML] (Fig 5)", "not biting", results["neuromod_fast_activation_peak_bml"],
              note="short of a biting displacement (in vivo mean − 1 SD)", paper_high=0.54),
        Check(
            "I1/I3 mechanical advantage changes sign [BML] (Fig 4e)",
            "0.25",
            float(sign_change),
            trans - 0.002,
            trans + 0.002,
            f"where the sphere's centre crosses the ring plane; the 0.25 is {calib}",
            calibrated=True,
        ),
        Check("I1/I3 latency at 20 Hz from rest [s] (§2.6)", "0.5", props["latency_s"], 0.4, 0.6,
              "time from the onset of 20 Hz stimulation, I1/I3 at rest, until Act > 0; rest state a = "
              f"{params['i1i3_activation_floor']:g} (docs/model.md); from eq 6b's bound -a_0: {props['latency_from_eq6b_bound_s']:.2f} s",
              tolerance_reason="the latency follows from Table 1's A, B, tau and the rest state of a, which the paper does not give"),
        Check("I1/I3 threshold [Hz]", "5", props["threshold_hz"], 4.9, 5.1,
              "the parameter i1i3_threshold_frequency (u = u_min below it), not a prediction", calibrated=True),
        Check("I1/I3 relaxation time constant [s]", "2.45", props["relaxation_time_s"], 2.0, 2.9,
              "time for Act to fall to 1/e after 8 s at 20 Hz",
              tolerance_reason="eq 6b with u = u_min is not a pure exponential decay, so the paper's 2.45 s (its tau) "
                               "is read as 'between 2 and 3 s'"),
        Check("I1/I3 relaxes as quickly as an unstimulated I2 (§2.6): ratio of the 1/e times", "1 ('as quickly as')",
              props["relaxation_time_s"] / props["i2_relaxation_time_s"], None, None,
              f"I1/I3 {props['relaxation_time_s']:.2f} s, I2 {props['i2_relaxation_time_s']:.2f} s; both with u = u_min and τ; "
              "the paper gives no tolerance, so shown only"),
        *[
            Check(f"I2 force meets the hinge at {speed} m/s [BML] (Fig 4c)", "—", value, None, None,
                  "hinge along a constant-velocity ramp from rest (Maxwell element integrated); with the Maxwell element "
                  f"at its steady state F_M = c v (a bound, reached only after c/S1 ≈ 6–10 s): {limits_by_speed_steady[speed]:.3f}")
            for speed, value in limits_by_speed.items() if float(speed) > 0
        ],
    ]


def _spans(intervals) -> str:
    return ", ".join(f"{a:.3f}–{b:.3f}" for a, b in intervals) or "none"


def _fig4_shape_checks(params: Parameters, results: dict) -> list:
    """Rows for the Results' statements on the shapes of Figs 4a-c (:func:`~buccalmass.analysis.claims.fig4_shapes`)."""
    from .analysis.claims import fig4_shapes

    sh = fig4_shapes(params)
    results["fig4_shapes"] = sh
    span = f"rest to {sh['upto_bml']:g} BML"
    lt = "decreasing" if not sh["i2_length_tension_rises"] else "rises at " + _spans(sh["i2_length_tension_rises"])
    ma = "falls, then rises" if sh["ma_falls_before"] and sh["ma_rises_after"] else "other"
    early = [r for r in sh["i2_force_rises"] if r[0] < sh["i2_limit_bml"]]
    force = "decreasing" if not early else "rises at " + _spans(early)
    hinge = "increasing" if not sh["hinge_falls"] else "falls at " + _spans(sh["hinge_falls"])
    return [
        Check("Fig 4a: I2's length–tension factor as the sphere protracts", "descends", lt,
              note=span, expected="decreasing"),
        Check("Fig 4b: I2's mechanical advantage as the sphere protracts", "less net force, then jaw closure increases it", ma,
              note=f"{span}; least at {sh['ma_min_bml']:.3f} BML", expected="falls, then rises"),
        Check("Fig 4b: I2's mechanical advantage starts to rise (jaw closing) [BML]", "once I3 is on the posterior half (0.25)",
              sh["ma_min_bml"], paper_low=0.25,
              note="the jaw-closing push starts where the ring passes the sphere's centre (Fig 4e's 0.25); the net advantage "
                   "keeps falling a little past it while the direct pull cos φ falls faster than the push grows"),
        Check("Fig 4c: I2's maximal resultant force as the sphere protracts, rest to its static limit", "decreases", force,
              note=f"rest to {sh['i2_limit_bml']:.2f} BML; beyond, where I2 cannot go alone, it rises over "
                   f"{_spans(sh['i2_force_rises'])} BML by {100 * sh['i2_force_rise_fraction']:.1f} % (jaw closing)",
              expected="decreasing"),
        Check("Fig 4c: the steady hinge force resisting protraction", "increases", hinge, note=span, expected="increasing"),
    ]


def _fig6(params: Parameters, results: dict, figures: dict, checks: list, notes: list) -> None:
    from .analysis.behaviour_report import fig6_checks, report_lines
    from .analysis.behaviour_sensitivity import (
        duration_sensitivity_lines,
        i2_drive_sensitivity,
        sensitivity_lines,
        swallow_duration_sensitivity,
    )
    from .analysis.behaviours import behaviour_set_summary, run_behaviour
    from .plotting.fig6 import plot_fig6
    from .recordings.synth import default_behaviour_set

    behaviours = default_behaviour_set()  # synthesized once: the set's summary and its two examples
    summary = behaviour_set_summary(params=params, behaviours=behaviours)
    results["behaviours"] = summary
    counts = summary["counts"]
    # the paper's criterion: sign of I1/I3's active force while it acts (analysis/behaviours.py)
    results["bites_i1i3_protracts"] = counts["bites_i1i3_protracts"]
    results["swallows_i1i3_retracts"] = counts["swallows_i1i3_retracts"]
    results["bites_attractor_protracted"] = counts["bites_attractor_protracted"]
    results["swallows_attractor_retracted"] = counts["swallows_attractor_retracted"]
    results["bite_mean_peak_bml"] = summary["peaks"]["bite"]["mean_bml"]
    results["swallow_mean_peak_bml"] = summary["peaks"]["swallow"]["mean_bml"]
    # the example of each kind: the median peak among the behaviours with the kind's majority verdict
    rows = summary["behaviours"]
    examples = {}
    for kind, expected in (("bite", "protracts"), ("swallow", "retracts")):
        mine = [i for i, r in enumerate(rows) if r["kind"] == kind]
        majority = expected if sum(rows[i]["i1i3_force"] == expected for i in mine) * 2 > len(mine) else None
        chosen = sorted((i for i in mine if (rows[i]["i1i3_force"] == expected) == (majority is not None)),
                        key=lambda i: rows[i]["peak_protraction_bml"])
        examples[kind] = chosen[len(chosen) // 2]
    bite, swallow = (run_behaviour(behaviours[examples[k]], params) for k in ("bite", "swallow"))
    results["fig6_examples"] = {k: int(v) for k, v in examples.items()}
    figures["fig6.png"] = plot_fig6(bite, swallow, summary["i1i3_transition_bml"])
    results["_fig6_runs"] = {"bite": bite, "swallow": swallow}  # for _movies, which removes it
    checks.extend(fig6_checks(summary, _fig6_check))
    sensitivity = i2_drive_sensitivity(summary["seed"], params)
    results["fig6_i2_drive_sensitivity"] = sensitivity
    durations = swallow_duration_sensitivity(summary["seed"], params)
    results["fig6_swallow_duration_sensitivity"] = durations
    notes += ["## Fig 6: driven by (synthetic) recordings", "", *report_lines(summary), "", *sensitivity_lines(sensitivity),
              *duration_sensitivity_lines(durations)]


def _fig6_check(*args, **kwargs) -> Check:
    """A Fig 6 row of :func:`~buccalmass.analysis.behaviour_report.fig6_checks`: its range is our
    tolerance; the paper's band is the one its printed value stands for (:func:`stated_band`)."""
    row = Check(*args, **kwargs)
    reasons = {"mean peak": "our range for synthetic recordings; the paper says only 'consistent with' the in vivo means",
               "force is": "a majority of each kind, as the paper's own 7 of 9 and 5 of 6 are",
               "stable state": "a majority of each kind (the paper gives no count)"}
    reason = next((r for key, r in reasons.items() if key in row.quantity), "")
    return replace(row, tolerance_reason=reason) if row.our_band is not None else row


def _discussion(params: Parameters, results: dict, figures: dict, checks: list, notes: list) -> None:
    """The Discussion's quantitative claims and Fig 4f's static limit, and the closed-loop bites'
    duration against "a biting behavior in under 7 s"."""
    from .analysis.claims import activation_overestimate, i2_activation_sensitivity, i2_i1i3_static_limit, jaw_closing_ratio
    from .validation.model import DURATION_S, closed_loop_periods

    over = activation_overestimate(params)
    sens = i2_activation_sensitivity(params)
    jaw = jaw_closing_ratio(params)
    limit_4f = i2_i1i3_static_limit(params)
    periods = {name: closed_loop_periods(name, params)["period_s"] for name in ("reduced-bite", "boolean-bite")}
    masses = results.get("full_vs_quasi_static_max_difference_bml", math.nan)
    results.update(
        activation_overestimate_8s_vs_6s=over[0], activation_overestimate_8s_vs_5s=over[1],
        i2_ma_without_jaw_closing_ratio_of_means=jaw["ratio_of_means"],
        i2_ma_without_jaw_closing_ratio_range=[jaw["min"], jaw["max"]],
        i2_i1i3_static_limit_bml=limit_4f,
        closed_loop_bite_period_s=periods,
        i2_equilibrium_sensitivity_at_rest_bml_per_act=sens["at_rest_bml_per_act"],
        i2_equilibrium_sensitivity_protracted_bml_per_act=sens["protracted_bml_per_act"],
        i2_equilibrium_sensitivity_ratio=sens["ratio"],
        i2_equilibrium_increases_with_activation=sens["increasing"],
    )
    bites = tuple(sorted(periods.values()))
    checks += [
        Check("Fig 4f: I2 + I1/I3 (from the transition), static limit [BML]", "biting", limit_4f,
              note="both after 8 s at 20 Hz against the steady hinge force; a biting displacement: at least 0.56 − 0.02",
              paper_low=0.54),
        Check("Discussion: 8 s at 20 Hz overestimates I2's activation against 5–6 s by", "20–30 %", over,
              note="Act_I2(8 s) / Act_I2(6 s) − 1 and / Act_I2(5 s) − 1 (eq 6, Table 1); the paper cites Yu et al. 1999",
              paper_low=0.20, paper_high=0.30),
        Check("Discussion: without jaw closing, I2's mechanical advantage over the model's", "about half",
              jaw["ratio_of_means"],
              note=f"cos φ over cos φ + sin φ X/Y (eqs 11a, 11b), means over rest to {jaw['upto_bml']:.2f} BML; pointwise "
                   f"{jaw['min']:.2f} to {jaw['max']:.2f} (below 0.5 only beyond 0.38 BML)",
              paper_low=0.45, paper_high=0.55),
        Check("Discussion: a bite completes in under 7 s; closed-loop bites, period [s]", "< 7", bites,
              note=f"reduced-bite and boolean-bite, their last cycle of a {DURATION_S:g}-s run (docs/control.md); the synthetic bites of Fig 6 "
                   "last 5–7 s by construction (an input of the generator, not counted)",
              paper_high=7.0),
        Check("§2.5: insensitive to the masses; full vs massless (quasi-static) form, largest difference [BML]", "insensitive",
              masses, None, 0.005, f"the four protocol runs, whole trajectories: {masses:.1e} BML",
              tolerance_reason="the paper gives no number: below half the last digit of every displacement it prints (0.01 BML)"),
        Check("Discussion: protracted, insensitive to increased I2 stimulation; dx_eq/dAct protracted over at rest",
              "insensitive", sens["ratio"], None, 0.1,
              f"I2's static equilibrium against the steady hinge force (Figs 4c, 7b) moves {sens['at_rest_bml_per_act']:.2f} BML "
              f"per unit Act at rest and {sens['protracted_bml_per_act']:.2f} at the maximal activation "
              f"({sens['protracted_bml']:.2f} BML)",
              tolerance_reason="the paper gives no number: 'insensitive' read as an order of magnitude less than at rest"),
        Check("Discussion (Fig 7b): larger I2 activations move its stable equilibrium farther from rest", "farther",
              "increasing" if sens["increasing"] else "not increasing",
              note=f"x_eq over {len(sens['levels'])} activations from the first that moves the sphere to Act_max "
                   f"({sens['onset_fraction']:.3f} to 1 of Act_max)",
              expected="increasing"),
    ]


def _fig7(params: Parameters, results: dict, figures: dict, checks: list, notes: list) -> None:
    from .analysis import equilibrium_figures
    from .plotting.fig7 import plot_fig7

    data = equilibrium_figures.fig7_data(params)
    results.update(equilibrium_figures.fig7_summary(params, data))
    figures["fig7.png"] = plot_fig7(data)
    checks.extend(_fig7_checks(results))


def _fig7_checks(results: dict) -> list:
    """Rows of the reproduction report for Fig 7 (paper Discussion, Fig 7 caption);
    ``results`` holds the :func:`buccalmass.analysis.equilibrium_figures.fig7_summary` entries."""
    rest = results["eq_rest_zone_bml"]
    i2 = results["eq_i2_max_bml"]
    i13 = results["eq_i1i3_max_bml"]
    rest_zone = [e for e in rest if e["kind"] == "zone" and e["stability"] == "neutral"]
    i2_attr = [e for e in i2 if e["stability"] in ("stable", "neutral")]
    i2_pos = (i2_attr[0]["position_bml"][0] if isinstance(i2_attr[0]["position_bml"], list)
              else i2_attr[0]["position_bml"]) if len(i2_attr) == 1 else math.nan
    reached_i2 = results.get("eq_i2_max_reached_from_rest_bml", i2_pos)
    pattern = "-".join(e["stability"] for e in i13)
    unstable = [e["position_bml"] for e in i13 if e["stability"] == "unstable"]
    return [
        Check("Fig 7a: no muscle active, zones of neutral stability", "1 (at rest)", float(len(rest_zone)), None, None,
              "zone " + ", ".join(f"[{e['position_bml'][0]:.3f}, {e['position_bml'][1]:.3f}]" for e in rest_zone), count=True),
        Check("Fig 7b: I2 maximal, attracting equilibria", "1", float(len(i2_attr)), count=True),
        Check("Fig 7b: I2 maximal, equilibrium reached from rest [BML]", "≤ 0.45", float(reached_i2), None, 0.455,
              "where a run from rest settles; it is the posterior edge of the hinge's stick zone "
              + (f"[{i2_attr[0]['position_bml'][0]:.3f}, {i2_attr[0]['position_bml'][1]:.3f}] BML "
                 if len(i2_attr) == 1 and isinstance(i2_attr[0]["position_bml"], list) else "")
              + "(the rest of the zone is reached only from anterior starts); the I2-only static limit, fixed by the calibration",
              calibrated=True),
        Check("Fig 7c: I1/I3 maximal, equilibria from posterior to anterior", "stable, unstable, stable", pattern,
              note=f"unstable at {unstable[0]:.3f} BML" if unstable else "", expected="stable-unstable-stable"),
    ]


class _Movie:
    """A GIF of one Fig 6 example, written like a figure (``savefig``) when the report is written."""

    FPS, DPI = 8.0, 40  # small and fast: 560 x 240 px, about 60 frames per behaviour

    def __init__(self, run, params: Parameters) -> None:
        self.run, self.params = run, params

    def savefig(self, path, **_) -> None:
        from .movie import write_movie

        write_movie(self.run, self.params, path, fps=self.FPS, dpi=self.DPI, format="gif",
                    title=f"Fig 6 example: {self.run.attrs.get('behaviour', '')} (synthetic recording)")


def _movies(params: Parameters, results: dict, figures: dict, checks: list, notes: list) -> None:
    """bite.gif, swallow.gif: the cut-through movies of the Fig 6 examples (``buccalmass animate``)."""
    from .analysis.behaviours import run_behaviour
    from .recordings.synth import default_behaviour_set

    runs = results.pop("_fig6_runs", None)
    if runs is None:  # Fig 6 ran elsewhere: rebuild its examples
        examples = results.get("fig6_examples")
        if not examples:
            return
        behaviours = default_behaviour_set(seed=results["behaviours"]["seed"])
        runs = {kind: run_behaviour(behaviours[examples[kind]], params) for kind in ("bite", "swallow")}
    for kind in ("bite", "swallow"):
        figures[f"{kind}.gif"] = _Movie(runs[kind], params)


def grade_counts(checks: list[Check]) -> dict:
    """How many rows have each grade (``met``, ``met_within_tolerance``, ``not_met``) and how many
    are uncounted (``inputs``, ``shown``).

    Parameters
    ----------
    checks : list of Check
        The report's rows.

    Returns
    -------
    dict
        ``{grade or uncounted kind: count}``.
    """
    grades = [c.grade for c in checks]
    return {"met": grades.count(MET), "met_within_tolerance": grades.count(MET_TOLERANCE), "not_met": grades.count(NOT_MET),
            "inputs": grades.count(INPUT), "shown": grades.count(SHOWN)}


def headline(checks: list[Check]) -> str:
    """The report's count: claims met at the paper's own precision, met within a tolerance we
    set, not met; inputs (calibrated) and rows shown without a paper value are not counted.

    Parameters
    ----------
    checks : list of Check
        The report's rows.

    Returns
    -------
    str
        The sentence.
    """
    c = grade_counts(checks)
    total = c["met"] + c["met_within_tolerance"] + c["not_met"]
    text = (f"**{c['met']} met, {c['met_within_tolerance']} met within our tolerance, {c['not_met']} not met, "
            f"of {total} claims of the paper**; {c['inputs']} inputs (fixed by the calibration, not counted); "
            f"{c['shown']} shown without a paper value.")
    failed = [x.quantity for x in checks if x.grade == NOT_MET]
    return text + (f" Not met: {'; '.join(failed)}." if failed else "")


def build_report(params: Parameters, results: dict, checks: list[Check], notes: list[str], provenance: dict | None = None) -> str:
    """The markdown report.

    Parameters
    ----------
    params : Parameters
        The parameters the reproduction ran with [SI units].
    results : dict
        The reproduction's numbers (summary.json).
    checks : list of Check
        The counted and shown rows.
    notes : list of str
        Notes for the end of the report.
    provenance : dict or None
        The provenance record.

    Returns
    -------
    str
        ``report.md``.
    """
    lines = [
        "# buccalmass: reproduction of Sutton et al. (2004)",
        "",
        "Model values computed by `buccalmass reproduce`; paper values from the paper's text and figures.",
        f"Calibration (docs/calibration.md): BML = {params['buccal_mass_length'] * 1e3:.3f} mm, "
        f"hinge zero at X = {params['hinge_zero_position'] * 1e3:.3f} mm, rest at X = {params['rest_position'] * 1e3:.3f} mm "
        "(X: sphere centre relative to the I1/I3 ring plane, anterior positive).",
        "",
        "| quantity | paper | model | paper's value at its precision | our tolerance (why) | grade | note |",
        "| --- | --- | --- | --- | --- | --- | --- |",
        *[c.row() for c in checks],
        "",
    ]
    lines[5:5] = [headline(checks), ""]
    lines += ["Grades: *met* when the model lies within the paper's value at the precision the paper states (a mean ± SD, "
              "a number to the digit given, a count as printed); *met within our tolerance* when it lies outside that but "
              "inside a wider band we set, whose reason is in the row; otherwise *not met*. No band comes from the model's "
              "output; 'input' rows were fixed by the calibration and 'shown' rows have no value in the paper: neither is counted.",
              ""]
    lines += ["", *notes, ""]
    if provenance is not None:
        from .provenance import provenance_markdown

        lines += [provenance_markdown(provenance)]
    return "\n".join(lines)


def _available_steps() -> list[tuple[str, Callable]]:
    return [
        ("Figs 4-5: static forces and dynamic checks", _figs_4_5),
        ("Fig 6: synthetic bites and swallows", _fig6),
        ("Fig 7: equilibria and phase portraits", _fig7),
        ("Discussion: activation, jaw closing, Fig 4f, closed-loop bites", _discussion),
        ("Fig 6 examples as movies: bite.gif, swallow.gif", _movies),
    ]


def run_reproduction(
    out_dir: str | Path, params: Parameters | None = None, progress: bool = True, provenance: dict | None = None
) -> dict:
    """Run every analysis, write the figures, ``report.md`` and ``summary.json``; return the summary.

    The files are written into a temporary folder beside ``out_dir`` and moved into
    place at the end (:func:`buccalmass.io.atomic_directory`): an interrupted or
    failed run leaves ``out_dir`` as it was.  ``provenance``
    (:func:`buccalmass.provenance.provenance`, default: built from ``params``) goes
    into ``summary.json`` and ``report.md``.

    Parameters
    ----------
    out_dir : str or Path
        Output folder.
    params : Parameters or None
        The parameters [SI units]; ``None``: the defaults.
    progress : bool
        Show a progress bar (on standard error, and only when it is a terminal).
    provenance : dict or None
        The provenance record; ``None``: built from ``params``.

    Returns
    -------
    dict
        The summary (the content of ``summary.json``).
    """
    from rich.console import Console
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    from .progress import is_terminal
    from .provenance import provenance as make_provenance

    params = params or Parameters.default()
    out_dir = Path(out_dir)
    results: dict[str, Any] = {}
    figures: dict[str, Any] = {}
    checks: list[Check] = []
    notes: list[str] = []
    steps = _available_steps()
    started = time.perf_counter()
    # on standard error and only on a terminal, as every command's bar (buccalmass.progress)
    shown = progress and is_terminal(sys.stderr)
    with Progress(TextColumn("{task.description}"), BarColumn(), TimeElapsedColumn(), console=Console(file=sys.stderr),
                  disable=not shown, transient=True) as bar:
        task = bar.add_task("reproduce", total=len(steps) + 1)
        for label, step in steps:
            bar.update(task, description=label)
            step(params, results, figures, checks, notes)
            bar.advance(task)
        bar.update(task, description="writing figures and report")
        record = provenance if provenance is not None else make_provenance(params)
        with atomic_directory(out_dir) as folder:
            for name, fig in figures.items():
                _save(fig, folder / name)
            results["figures"] = sorted(figures)
            results["report_counts"] = grade_counts(checks)
            results["claims"] = [c.as_dict() for c in checks]
            results["elapsed_s"] = time.perf_counter() - started
            results["parameters"] = record["parameters"]
            results["provenance"] = record
            summary = jsonable(results)
            atomic_write_text(folder / "summary.json", json.dumps(summary, indent=2) + "\n")
            atomic_write_text(folder / "report.md", build_report(params, results, checks, notes, record))
        bar.advance(task)
    return summary
