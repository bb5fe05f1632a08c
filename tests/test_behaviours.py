"""Fig 6 path: synthetic bites and swallows → stimulus → model (buccalmass.analysis.behaviours).

The recordings are synthetic (buccalmass.recordings.synth), not the paper's
Hurwitz et al. (1996) data.  The tests of the paper's claims state the paper's
numbers; nothing was tuned to make them pass.  The mechanism (I1/I3 switched on
behind / past the unstable equilibrium) and the criterion (active force only) are
tested on constructed stimuli.

Accepted mean peaks (PEAK_ACCEPTED_BML): bites 0.50-0.62 BML (0.56 ± 3 in vivo SDs,
paper Results: 0.56 ± 0.02, Sutton et al. 2004; still excludes the I2-only limit 0.45
BML, paper Fig 4c); swallows 0.18-0.38 BML (issue 8's acceptance, 0.28 ± 1.4 in vivo
SDs; paper Results: 0.28 ± 0.07, Neustadter et al. 2002).
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from buccalmass.analysis.behaviour_report import fig6_checks, report_lines
from buccalmass.analysis.behaviours import (
    PEAK_ACCEPTED_BML,
    behaviour_set_summary,
    i1i3_active_axial_force,
    i1i3_active_impulse,
    i1i3_attractor,
    i1i3_force_verdict,
    run_behaviour,
)
from buccalmass.recordings import default_behaviour_set
from buccalmass.solve import simulate
from buccalmass.stimulus import square_pulses

# one worker computes the session's reproduction (and its dynamic runs) for all of these (pytest-xdist)
pytestmark = pytest.mark.xdist_group("reproduction")


def _run(stimulus, duration):
    return simulate(stimulus, form="quasi-static", duration=duration)


@pytest.fixture(scope="module")
def behaviours():
    return default_behaviour_set(seed=0)


@pytest.fixture(scope="module")
def summary(reproduction):
    # the default set's summary, as `reproduce` computed it (session fixture, conftest)
    return reproduction[1]["behaviours"]


@pytest.fixture(scope="module")
def runs(behaviours):
    # one bite and one swallow of the default set (indices 0-8 bites, 9-14 swallows)
    return run_behaviour(behaviours[3]), run_behaviour(behaviours[11])


def test_accepted_peak_ranges_exclude_the_i2_only_limit():
    assert PEAK_ACCEPTED_BML["bite"][0] > 0.45  # paper Fig 4c: I2 alone reaches 0.45 BML, not a bite
    assert PEAK_ACCEPTED_BML["bite"][0] <= 0.56 <= PEAK_ACCEPTED_BML["bite"][1]  # paper Results
    assert PEAK_ACCEPTED_BML["swallow"][0] <= 0.28 <= PEAK_ACCEPTED_BML["swallow"][1]  # paper Results


def test_set_composition_and_progress(summary, behaviours):
    kinds = [r["kind"] for r in summary["behaviours"]]
    assert kinds == ["bite"] * 9 + ["swallow"] * 6  # paper Results: nine bites, six swallows
    calls = []
    two = behaviour_set_summary(seed=0, behaviours=behaviours[8:10], progress=lambda i, n, k: calls.append((i, n, k)))
    assert calls == [(1, 2, "bite"), (2, 2, "swallow")]
    # the same runs as in the whole set: a member's result does not depend on the batch it ran in (the
    # batch runs to its longest recording and cuts each member at its own end; only the last step differs)
    for mine, whole in zip(two["behaviours"], summary["behaviours"][8:10], strict=True):
        assert mine.keys() == whole.keys()
        for key, value in mine.items():
            if isinstance(value, float):
                assert value == pytest.approx(whole[key], rel=1e-6, abs=1e-9), key
            else:
                assert value == whole[key], key


def test_summary_is_json_serialisable(summary):
    s = {k: v for k, v in summary.items() if not k.startswith("_")}
    text = json.dumps(s, allow_nan=False)
    assert json.loads(text)["counts"]["bites"] == 9


def test_counts_follow_the_criterion(summary):
    rows = summary["behaviours"]
    c = summary["counts"]
    assert c["bites_i1i3_protracts"] == sum(r["i1i3_force"] == "protracts" for r in rows if r["kind"] == "bite")
    assert c["swallows_i1i3_retracts"] == sum(r["i1i3_force"] == "retracts" for r in rows if r["kind"] == "swallow")
    for r in rows:
        assert r["i1i3_force"] == i1i3_force_verdict(r["i1i3_active_impulse_ns"], r["i1i3_active_time_s"])
        assert r["i1i3_protracts"] == (r["i1i3_protraction_impulse_ns"] > 1e-12)  # the older criterion
    assert (c["paper_bites_i1i3_protracts"], c["paper_swallows_i1i3_retracts"]) == (7, 5)  # paper Results


def test_peak_statistics_are_consistent(summary):
    for kind, q in summary["peaks"].items():
        values = [r["peak_protraction_bml"] for r in summary["behaviours"] if r["kind"] == kind]
        assert q["mean_bml"] == pytest.approx(np.mean(values))
        assert q["sd_bml"] == pytest.approx(np.std(values, ddof=1))
        assert q["mean_within_tolerance"] == (abs(q["mean_bml"] - q["in_vivo_mean_bml"]) <= q["tolerance_bml"])


def test_bites_peak_in_the_biting_range_on_average(summary):
    q = summary["peaks"]["bite"]
    assert 0.50 <= q["mean_bml"] <= 0.62  # paper Results 0.56 ± 0.02 BML, 3 SD (issue 8)


def test_swallows_peak_in_the_swallowing_range_on_average(summary):
    q = summary["peaks"]["swallow"]
    assert 0.18 <= q["mean_bml"] <= 0.38  # paper Results 0.28 ± 0.07 BML (issue 8's acceptance)
    assert q["mean_bml"] < summary["peaks"]["bite"]["mean_bml"]  # paper Introduction: less protraction


def test_most_bites_use_i1i3_as_protractor(summary):
    c = summary["counts"]
    assert c["bites_i1i3_protracts"] >= 5  # paper Results: 7 of 9 (issue 8: at least 5)
    assert c["bites_attractor_protracted"] >= 5  # paper Discussion: bites end "stably protracted"


def test_most_swallows_use_i1i3_as_retractor(summary):
    c = summary["counts"]
    assert c["swallows_i1i3_retracts"] >= 4  # paper Results: 5 of 6 (issue 8: at least 4)
    assert c["swallows_attractor_retracted"] >= 4  # paper Discussion: swallows end "stably retracted"


def test_fig6_checks_count_every_claim(summary):
    from buccalmass.reproduce import Check

    rows = fig6_checks(summary, Check)
    assert len(rows) == 7  # 2 mean peaks, 2 force counts, 2 attractor counts, the onset timing
    assert all(r.grade in ("met", "met within our tolerance", "not met") for r in rows)  # every row counted
    assert {r.paper for r in rows} >= {"7 of 9", "5 of 6"}


# ------------------------------------------------------------------ mechanism, constructed stimuli
# Fig 7c (measured from this code, `buccalmass equilibria --i2 0 --i1i3 0.80`): with I1/I3 maximal the
# unstable equilibrium is at 0.258 BML.  I2 alone at 20 Hz for 2 s carries the sphere to 0.216 BML,
# for 3.5 s to 0.33 BML (measured, engine runs of issue 8); I1/I3 at 20 Hz follows 0.3 s later.


@pytest.fixture(scope="module")
def behind_and_past():
    behind = _run(square_pulses(i2=[(20.0, 0.0, 2.0)], i1i3=[(20.0, 2.3, 8.0)]), 8.0)
    past = _run(square_pulses(i2=[(20.0, 0.0, 3.5)], i1i3=[(20.0, 3.8, 8.0)]), 8.0)
    return behind, past


def _x_when_i1i3_acts(run):
    on = np.flatnonzero(run["act_i1i3"].values > 0)[0]
    return float(run["x_bml"].values[on])


def test_i1i3_switched_on_behind_the_unstable_point_retracts(behind_and_past):
    run = behind_and_past[0]
    assert _x_when_i1i3_acts(run) < 0.258  # behind the unstable equilibrium (Fig 7c)
    impulse, time_on = i1i3_active_impulse(run)
    assert time_on > 5.0 - 0.5  # acts from 2.3 s + latency (0.44 s) to the end
    assert i1i3_force_verdict(impulse, time_on) == "retracts"  # paper Discussion: swallows
    assert i1i3_attractor(run)["attractor"] == "retracted"


def test_i1i3_switched_on_past_the_unstable_point_protracts(behind_and_past):
    run = behind_and_past[1]
    assert _x_when_i1i3_acts(run) > 0.258
    impulse, time_on = i1i3_active_impulse(run)
    assert i1i3_force_verdict(impulse, time_on) == "protracts"  # paper Discussion: bites
    att = i1i3_attractor(run)
    assert att["attractor"] == "protracted" and att["settled_bml"] > 0.45  # beyond I2's reach (Fig 4c)


def test_passive_i1i3_force_counts_as_neither():
    # I2 alone, then I1/I3 below its 5 Hz threshold (paper §2.6): I1/I3 never activates, but its
    # passive tension (eq 9) pushes on the sphere, so the old total impulse is not zero
    run = _run(square_pulses(i2=[(20.0, 0.0, 3.0)], i1i3=[(4.0, 3.0, 5.0)]), 5.0)
    assert float(np.max(np.abs(run["f_i1i3_n"].values))) > 1e-3  # passive force present [N]
    assert float(run["act_i1i3"].max()) == 0.0
    impulse, time_on = i1i3_active_impulse(run)
    assert impulse == 0.0 and time_on == 0.0
    assert i1i3_force_verdict(impulse, time_on) == "neither"
    assert i1i3_force_verdict(-1e-12, 1.0) == "neither"  # below ACTIVE_IMPULSE_TOLERANCE_NS
    assert i1i3_force_verdict(float("nan"), 1.0) == "neither"


def test_active_plus_passive_is_the_total_force(params, behind_and_past):
    # independent path: the passive part from the run's own outputs, 2 pi F_o P(l) X/Y (eqs 9, 11b)
    from buccalmass.muscle import passive_tension

    run = behind_and_past[1]
    j = [params[f"passive_j{i}"] for i in range(1, 5)]
    passive = np.array([passive_tension(l, *j) for l in run["i1i3_length_ratio"].values])
    passive *= 2 * np.pi * params["i1i3_max_force"] * run["x_m"].values / run["y_m"].values
    active = i1i3_active_axial_force(run, params)
    np.testing.assert_allclose(active + passive, run["f_i1i3_n"].values, rtol=1e-9, atol=1e-12)
    assert np.all(active[run["act_i1i3"].values == 0] == 0)


def test_sampled_and_solver_quadratures_agree(behind_and_past):
    # one integrand (forces.i1i3_active_axial_force), two quadratures: the report's trapezoid on the
    # 1 ms samples (summary.active_summary) and the compiled solver's along its steps
    for run in behind_and_past:
        impulse, time_on = i1i3_active_impulse(run)
        solver = float(run["i1i3_active_impulse_ns"])
        # independent bound: trapezoid error <= dt^2/12 * T * max|f''|; with f changing by at most
        # max|df| per 1 ms sample the error is below T * max|df| / 2 (measured ~1e-6 relative)
        df = np.max(np.abs(np.diff(run["f_i1i3_active_n"].values)))
        assert impulse == pytest.approx(solver, abs=time_on * df / 2 + 1e-9)
        assert impulse == pytest.approx(solver, rel=1e-3)
        assert time_on == pytest.approx(float(run["i1i3_active_time_s"]), abs=1e-3)  # one sample


def test_batch_members_cut_at_their_own_duration(behaviours):
    # a batch runs to the longest recording; each member is cut at its own duration and must equal
    # a run of that duration alone (causality; the last sample interpolated at 1 ms)
    from buccalmass.analysis.behaviours import run_behaviours

    pair = [behaviours[2], behaviours[11]]  # 7.99 s bite and 5.31 s swallow (seed 0)
    together = run_behaviours(pair)
    for b, run in zip(pair, together):
        alone = run_behaviour(b)
        assert float(run["time"][-1]) == pytest.approx(b.recording.duration_s, abs=1e-12)
        assert float(run["peak_protraction_bml"]) == pytest.approx(float(alone["peak_protraction_bml"]), abs=1e-5)
        assert float(run["i1i3_active_impulse_ns"]) == pytest.approx(float(alone["i1i3_active_impulse_ns"]), rel=1e-4, abs=1e-9)
        assert float(run["x_bml"][-1]) == pytest.approx(float(alone["x_bml"][-1]), abs=1e-5)


def test_sensitivity_numbers_from_arrays_equal_the_cut_datasets(params, behaviours):
    # the sensitivity tables take peaks and verdicts from the solve layer's arrays; they must be the
    # numbers of the Datasets cut per member (_simulate_members), exactly: one cut rule, one quadrature
    from buccalmass.analysis.behaviour_sensitivity import _batch_verdicts
    from buccalmass.analysis.behaviours import _simulate_members, i1i3_force_verdict
    from buccalmass.recordings import recording_to_stimulus
    from buccalmass.recordings.synth import EMG_CHANNEL, ENG_CHANNEL

    pair = [behaviours[2], behaviours[11]]  # 7.99 s bite and 5.31 s swallow (seed 0): one cut at its own end
    peaks, verdicts = _batch_verdicts(pair, params)
    runs = _simulate_members([recording_to_stimulus(b.recording, EMG_CHANNEL, ENG_CHANNEL)[0] for b in pair], params,
                             "quasi-static", [b.recording.duration_s for b in pair])
    assert peaks == [float(r["x_bml"].max()) for r in runs]
    assert verdicts == [i1i3_force_verdict(float(r["i1i3_active_impulse_ns"]), float(r["i1i3_active_time_s"])) for r in runs]
    assert verdicts == ["protracts", "retracts"]  # measured from this code (the default set's bite and swallow)


def test_large_unit_onset_earlier_in_every_bite(summary):
    # paper Fig 6 caption: earlier relative to I2 in all 9 bites than in all 6 swallows;
    # relative = phase of the I2 burst (module docstring).  Holds by construction of the
    # generator (bites 0.5-0.9 of the burst, swallows after it); the latency in seconds
    # does not separate them (reported beside it).
    t = summary["timing"]
    assert t["large_onset_earlier_in_every_bite"]
    assert t["bite_max_phase"] < 1.0 < t["swallow_min_phase"]


def test_measured_onsets_match_the_ground_truth(summary):
    # a missed or misclassified first spike (a collision) delays the onset by one interval:
    # large units fire at 12 Hz ± 20 % (synth), so allow two intervals, 0.2 s
    error = np.array([r["large_onset_s"] - r["truth_large_onset_s"] for r in summary["behaviours"]])
    assert np.all(np.abs(error) < 0.2)
    assert np.sum(np.abs(error) < 2e-3) >= 13  # seed 0: 14 of 15 exact to the sample


def test_report_lines(summary):
    lines = report_lines(summary)
    text = "\n".join(lines)
    assert "synthetic" in text and "buccalmass.recordings.synth" in text and "not public" in text
    assert "*active* axial force" in text
    assert sum(line.startswith("| ") and ("| bite |" in line or "| swallow |" in line) for line in lines) == 15


def test_run_keeps_stimulus_and_truth(runs):
    bite, swallow = runs
    assert bite.attrs["behaviour"] == "bite" and swallow.attrs["behaviour"] == "swallow"
    for run in runs:
        assert run["stimulus_i2_hz"].dims == ("stimulus_time",)
        assert json.loads(run.attrs["truth_json"])["behaviour"] == run.attrs["behaviour"]
        assert np.all(np.isfinite(run["x_bml"].values))
        assert run["time"].values[-1] <= run["stimulus_time"].values[-1] + 1e-9


def test_fig6(runs):
    from matplotlib.figure import Figure

    from buccalmass.plotting.fig6 import plot_fig6

    fig = plot_fig6(*runs, transition_bml=0.25)
    assert isinstance(fig, Figure)
    axes = fig.get_axes()
    assert len(axes) == 8
    titles = [ax.get_title() for ax in axes]
    for letter in "ab":
        for row in "1234":
            assert any(t.startswith(f"{letter}{row}") for t in titles)
    ylabels = {ax.get_ylabel() for ax in axes}
    assert {"frequency [Hz]", "Act [-]", "displacement [BML]", "force [N]"} <= ylabels
    assert all(ax.get_legend() is not None for ax in axes[1::2])


def test_i2_drive_sensitivity(reproduction, summary):
    from buccalmass.analysis.behaviour_sensitivity import I2_DRIVE_LEVELS_HZ, sensitivity_lines

    # the table `reproduce` computed (i2_drive_sensitivity at I2_DRIVE_LEVELS_HZ, 10-30 Hz; session fixture)
    table = reproduction[1]["fig6_i2_drive_sensitivity"]
    assert [r["i2_hz"] for r in table["bite"]] == [r["i2_hz"] for r in table["swallow"]] == list(I2_DRIVE_LEVELS_HZ)
    default = I2_DRIVE_LEVELS_HZ.index(20.0)  # the default set's level (synth.SynthParams: 15-25 Hz)
    bite_means = [r["mean_peak_bml"] for r in table["bite"]]
    assert bite_means == sorted(bite_means)  # a stronger I2 protracts further
    swallow_means = [r["mean_peak_bml"] for r in table["swallow"]]
    assert swallow_means == sorted(swallow_means)
    retracts = [r["i1i3_retracts"] for r in table["swallow"]]
    assert retracts == sorted(retracts, reverse=True)  # ... and carries swallows past the unstable point
    # the default level (20 Hz) through the batch engine gives the reference path's counts
    assert table["bite"][default]["i1i3_protracts"] == summary["counts"]["bites_i1i3_protracts"]
    assert table["swallow"][default]["i1i3_retracts"] == summary["counts"]["swallows_i1i3_retracts"]
    assert table["bite"][default]["mean_peak_bml"] == pytest.approx(summary["peaks"]["bite"]["mean_bml"], rel=1e-3)
    text = "\n".join(sensitivity_lines(table))
    assert "20 (default)" in text and "is met at I2 levels" in text


def test_swallow_duration_sensitivity(reproduction):
    from buccalmass.analysis.behaviour_sensitivity import SWALLOW_DURATION_FACTORS, duration_sensitivity_lines

    # the table `reproduce` computed (swallow_duration_sensitivity at SWALLOW_DURATION_FACTORS; session fixture)
    rows = reproduction[1]["fig6_swallow_duration_sensitivity"]
    assert [r["factor"] for r in rows] == list(SWALLOW_DURATION_FACTORS)
    one, two = rows[SWALLOW_DURATION_FACTORS.index(1.0)], rows[SWALLOW_DURATION_FACTORS.index(2.0)]
    # a longer I2 burst at the same rate protracts further and meets I1/I3 further forward
    assert two["mean_peak_bml"] > one["mean_peak_bml"]
    assert two["i1i3_retracts"] <= one["i1i3_retracts"]
    assert two["i2_burst_s"][0] == pytest.approx(2 * one["i2_burst_s"][0], rel=1e-9)  # same draws, scaled
    assert "Closest to the in vivo mean swallow peak" in "\n".join(duration_sensitivity_lines(rows))
