"""The main job: figures, report and summary, with the paper's numbers within range."""

import json

import pytest

# one worker computes the session's reproduction (and its dynamic runs) for all of these (pytest-xdist)
pytestmark = pytest.mark.xdist_group("reproduction")


REQUIRED_KEYS = [
    "bml_m",
    "rest_i2_length_ratio",
    "i2_only_static_limit_bml",
    "i2_only_peak_bml",
    "i2_i1i3_peak_bml",
    "i1i3_transition_bml",
    "neuromod_fo_x3_peak_bml",
    "neuromod_fast_activation_peak_bml",
]


def test_files_written(reproduction):
    out, summary = reproduction
    for name in ["report.md", "summary.json", "fig4.png", "fig5.png", "fig6.png", "fig7.png"]:
        assert (out / name).stat().st_size > 0
    assert json.loads((out / "summary.json").read_text()) == summary
    assert not list(out.glob(".*.part"))


def test_summary_values(reproduction):
    _, s = reproduction
    for key in REQUIRED_KEYS:
        assert isinstance(s[key], float), key
    assert 0.90 <= s["rest_i2_length_ratio"] <= 1.00  # paper Discussion: 0.95
    assert 0.40 <= s["i2_only_static_limit_bml"] <= 0.50  # paper Fig 4c
    assert 0.35 <= s["i2_only_peak_bml"] <= 0.455  # paper Results: past maximal swallowing, about 0.45 at most
    assert s["i2_i1i3_peak_bml"] >= 0.54 and s["neuromod_fo_x3_peak_bml"] >= 0.54  # Figs 4f, 5 A: 0.56 - 0.02
    assert s["neuromod_fast_activation_peak_bml"] < 0.54  # Fig 5 B
    assert s["i1i3_transition_bml"] == pytest.approx(-s["rest_position_m"] / s["bml_m"], abs=1e-3)
    assert 0.4 <= s["i1i3_latency_s"] <= 0.6  # paper §2.6: 0.5 s


def test_fig6_claims(reproduction):
    _, s = reproduction
    assert s["bites_i1i3_protracts"] >= 5  # paper Results 7 of 9 (issue 8: at least 5)
    assert s["swallows_i1i3_retracts"] >= 4  # paper Results 5 of 6 (issue 8: at least 4)
    assert 0.50 <= s["bite_mean_peak_bml"] <= 0.62  # paper 0.56 ± 0.02 (issue 8's acceptance)
    assert 0.18 <= s["swallow_mean_peak_bml"] <= 0.38  # paper 0.28 ± 0.07 (issue 8's acceptance)


def test_report_counts_every_claim(reproduction):
    out, s = reproduction
    report = (out / "report.md").read_text()
    main_table, _, fig6 = report.partition("## Fig 6")
    assert "| rest: I2 length / optimal | 0.95 |" in main_table
    c = s["report_counts"]
    total = c["met"] + c["met_within_tolerance"] + c["not_met"]
    assert (f"**{c['met']} met, {c['met_within_tolerance']} met within our tolerance, {c['not_met']} not met, "
            f"of {total} claims of the paper**") in main_table
    # the Fig 6 counts, the latency and Fig 7 are counted rows of the one table
    for row in ("| Fig 6: swallows in which I1/I3's active force is negative while it acts | 5 of 6 |",
                "| I1/I3 latency at 20 Hz from rest [s] (§2.6) | 0.5 |", "| Fig 7c: I1/I3 maximal"):
        assert row in main_table
    assert "synthetic" in fig6 and "Sensitivity of the swallows" in fig6


def test_summary_has_behaviour_and_equilibrium_entries(reproduction):
    _, s = reproduction
    assert [e["stability"] for e in s["eq_i1i3_max_bml"]] == ["stable", "unstable", "stable"]  # paper Fig 7c
    assert s["eq_rest_zone_bml"][0]["kind"] == "zone"  # paper Fig 7a
    assert s["eq_i2_max_reached_from_rest_bml"] == pytest.approx(0.45, abs=0.005)  # paper Fig 7b / 4c: 0.45


def test_fig6_examples_as_movies(reproduction):
    import imageio.v3 as iio

    from buccalmass.recordings.synth import default_behaviour_set

    out, summary = reproduction
    behaviours = default_behaviour_set(seed=summary["behaviours"]["seed"])
    for kind in ("bite", "swallow"):
        frames = iio.imread(out / f"{kind}.gif", index=None)
        recording = behaviours[summary["fig6_examples"][kind]].recording
        duration_s = len(next(iter(recording.channels.values()))) / recording.sampling_rate_hz
        # independent derivation: round(the example recording's duration x 8 fps) frames of 560 x 240 px
        assert abs(frames.shape[0] - duration_s * 8) <= 1 and frames.shape[1:3] == (240, 560)
        assert f"{kind}.gif" in summary["figures"]


def test_headline_counts():
    from buccalmass.reproduce import Check, headline

    rows = [Check("a", "1.0", 1.0), Check("b", "1.0", 1.2, 0.5, 1.5), Check("b2", "1.0", 3.0, 0.5, 1.5),
            Check("c", "x", 0.45, 0.4, 0.5, calibrated=True), Check("d", "—", 0.2)]
    assert [r.grade for r in rows] == ["met", "met within our tolerance", "not met", "input", "shown"]
    text = headline(rows)
    assert text.startswith("**1 met, 1 met within our tolerance, 1 not met, of 3 claims of the paper**; 1 inputs")
    assert "1 shown without a paper value" in text and "Not met: b2." in text


@pytest.mark.parametrize("text, count, band", [
    ("0.56 ± 0.02 (in vivo)", False, (0.54, 0.58)),  # a mean ± SD: the band it spans
    ("7 of 9", True, (7.0, 7.0)),  # a count as printed
    ("0.5", False, (0.45, 0.55)),  # to the digit given: half a unit of the last digit either side
    ("≈ 0.45", False, (0.445, 0.455)),
    ("2.45", False, (2.445, 2.455)),
    ("≤ 0.45", False, (None, 0.455)),
    ("1 (at rest)", True, (1.0, 1.0)),
    ("1 ('as quickly as')", False, None),  # a number with words: the row states its band
    ("biting", False, None),
])
def test_stated_band_is_the_paper_precision(text, count, band):
    from buccalmass.reproduce import stated_band

    got = stated_band(text, count)
    assert got == band if band is None else got == pytest.approx(band)


def test_report_grades_the_claims_strictly(reproduction):
    out, s = reproduction
    claims = {c["quantity"]: c for c in s["claims"]}
    c = s["report_counts"]
    assert sum(x["grade"] in ("met", "met within our tolerance", "not met") for x in s["claims"]) == (
        c["met"] + c["met_within_tolerance"] + c["not_met"])
    # the claims the issue lists (paper Discussion, Fig 4f), each a row
    over = claims["Discussion: 8 s at 20 Hz overestimates I2's activation against 5–6 s by"]
    jaw = claims["Discussion: without jaw closing, I2's mechanical advantage over the model's"]
    assert over["grade"] == "not met" and over["paper_band"] == [0.2, 0.3]  # paper: 20-30 %
    assert 0.05 < over["model"][0] < over["model"][1] < 0.2  # measured from this code: +8 % and +17 %
    assert jaw["grade"] == "not met" and jaw["paper_band"] == [0.45, 0.55]  # paper: "about half"
    bites = claims["Discussion: a bite completes in under 7 s; closed-loop bites, period [s]"]
    assert bites["grade"] == "not met" and min(bites["model"]) > 7.0  # paper: under 7 s; measured 9.7-9.9 s
    assert claims["Fig 4f: I2 + I1/I3 (from the transition), static limit [BML]"]["grade"] == "met"  # >= 0.54
    masses = [q for q in claims if q.startswith("§2.5: insensitive to the masses")]
    assert len(masses) == 1
    # wider bands than the paper's own precision grade as ours, not as met (issue 24's five)
    for q in ("rest: I2 length / optimal", "I1/I3 latency at 20 Hz from rest [s] (§2.6)", "I1/I3 relaxation time constant [s]",
              "Fig 6: mean peak protraction, bites [BML]"):
        assert claims[q]["grade"] == "met within our tolerance", q
        assert claims[q]["tolerance_reason"], q
    report = (out / "report.md").read_text()
    assert "| **not met** |" in report and "Not met: " in report.partition("\n\n| quantity")[0]


def test_protocol_peaks_are_true_maxima(dynamic_runs):
    from buccalmass.analysis.protocols import STIMULATION_S

    # the sphere keeps moving after the 8 s of stimulation: the peak comes later and the run goes on past it
    run = dynamic_runs.i2_only
    assert STIMULATION_S < float(run.peak_time_s) < float(run.time[-1])
    assert float(run.peak_protraction_bml) == pytest.approx(float(run.x_bml.max()), abs=1e-4)
    assert float(run.peak_protraction_bml) > float(run.x_bml.sel(time=STIMULATION_S, method="nearest"))


def test_model_md_retraction_root_matches_the_parameters(params):
    """docs/model.md's root of the retraction cubic, against the root computed from the parameters."""
    import pathlib
    import re

    import numpy as np

    text = (pathlib.Path(__file__).parents[1] / "docs" / "model.md").read_text(encoding="utf-8")
    stated = float(re.search(r"its one real root, ([\d.]+) mm", text).group(1))
    roots = np.roots([params[f"hinge_b{k}"] for k in (4, 3, 2, 1)])
    real = roots[np.abs(roots.imag) < 1e-9].real
    assert real.size == 1 and stated == pytest.approx(1e3 * real[0], abs=0.005)



def test_protracted_insensitive_to_i2_stimulation_rows(reproduction):
    _, s = reproduction
    claims = {c["quantity"]: c for c in s["claims"]}
    row = claims["Discussion: protracted, insensitive to increased I2 stimulation; dx_eq/dAct protracted over at rest"]
    # the paper gives no number ("insensitive"): no paper band, our band <= 0.1, so at best met within our tolerance
    assert row["paper_band"] is None and row["our_band"] == [None, 0.1] and row["tolerance_reason"]
    assert row["grade"] == "met within our tolerance"
    rest, protracted = s["i2_equilibrium_sensitivity_at_rest_bml_per_act"], s["i2_equilibrium_sensitivity_protracted_bml_per_act"]
    assert 0.0 < protracted < rest and row["model"] == pytest.approx(protracted / rest)
    mono = claims["Discussion (Fig 7b): larger I2 activations move its stable equilibrium farther from rest"]
    assert mono["model"] == "increasing" and mono["grade"] == "met"  # paper Discussion: "farther from rest"


def test_i2_activation_sensitivity_against_finite_differences(params):
    """The implicit-function slopes, against equilibria found directly (independent derivation:
    finite differences of s F(x) = H(x) solved by :func:`crossing` on the Fig 4c curves)."""
    import numpy as np

    from buccalmass.analysis.claims import i2_activation_sensitivity
    from buccalmass.analysis.static import crossing, static_curves

    r = i2_activation_sensitivity(params, n_levels=21)
    ds = static_curves(params, np.linspace(0.0, 1.0, 4001))
    x, f, h = ds.x_bml.values, ds.i2_max_force_n.values, ds.hinge_force_n.sel(hinge_speed_m_s=0.0).values
    s0, d = r["onset_fraction"], 1e-3
    assert crossing(x, (s0 - 1e-6) * f, h) != crossing(x, (s0 - 1e-6) * f, h)  # NaN: below the onset nothing moves
    at_rest = crossing(x, s0 * (1 + d) * f, h) / (s0 * d) / r["act_max"]  # x_eq(s0) = 0 (rest)
    protracted = (crossing(x, f, h) - crossing(x, (1 - d) * f, h)) / d / r["act_max"]
    assert r["at_rest_bml_per_act"] == pytest.approx(at_rest, rel=0.02)
    assert r["protracted_bml_per_act"] == pytest.approx(protracted, rel=0.02)
    assert r["protracted_bml"] == pytest.approx(crossing(x, f, h), abs=1e-9)  # s = 1: the I2-only static limit
    assert r["equilibrium_bml"][0] == 0.0 and r["increasing"]


def test_fig4_shape_rows(reproduction):
    _, s = reproduction
    claims = {c["quantity"]: c for c in s["claims"]}
    for q, expected in (("Fig 4a: I2's length–tension factor as the sphere protracts", "decreasing"),  # paper: "descend"
                        ("Fig 4b: I2's mechanical advantage as the sphere protracts", "falls, then rises"),
                        ("Fig 4c: I2's maximal resultant force as the sphere protracts, rest to its static limit", "decreasing"),
                        ("Fig 4c: the steady hinge force resisting protraction", "increasing")):
        assert claims[q]["expected"] == expected
        assert claims[q]["model"] == expected and claims[q]["grade"] == "met", q  # measured from this code
    start = claims["Fig 4b: I2's mechanical advantage starts to rise (jaw closing) [BML]"]
    assert start["paper_band"] == [0.25, None]  # paper: once I3 is on the posterior half (Fig 4e: 0.25 BML)
    assert start["model"] == pytest.approx(s["fig4_shapes"]["ma_min_bml"]) and start["model"] >= s["i1i3_transition_bml"]


def test_rises_finds_the_rising_intervals():
    import numpy as np

    from buccalmass.analysis.claims import _rises

    x = np.arange(8.0)
    # constructed: rises over 1-3 and 5-6, flat or falling elsewhere
    y = np.array([1.0, 0.0, 1.0, 2.0, 2.0, 1.0, 3.0, 3.0])
    assert _rises(x, y) == [(1.0, 3.0), (5.0, 6.0)]
    assert _rises(x, -x) == []
