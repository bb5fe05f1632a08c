"""Inference of the motor pattern (buccalmass.inference, ``buccalmass infer``): recovery of a known
burst pattern, coverage of the intervals, bites against swallows from their kinematics alone,
the piecewise pattern, bad input and interrupts."""

import json
import re
import signal

import numpy as np
import pytest

from buccalmass import fitting as F
from buccalmass import inference as I
from buccalmass.errors import InputError
from buccalmass.params import Parameters
from buccalmass.solve import SaveAt, Tolerances, simulate
from buccalmass.stimulus import read_stimulus_csv, square_pulses
from cli_helpers import run_cli as run

NOISE_M = 1e-4  # 0.1 mm, the measurement noise
# the known pattern (chosen for the test): I2 20 Hz 0.5-4.0 s, I1/I3 12 Hz 3.0-6.5 s, in an 8.5-s trace
TRUE_BURSTS = {"i2": [(20.0, 0.5, 4.0)], "i1i3": [(12.0, 3.0, 6.5)]}
TRUE_FEATURES = {"i2_onset_s": 0.5, "i2_duration_s": 3.5, "i2_frequency_hz": 20.0, "i1i3_lag_s": 2.5, "i1i3_duration_s": 3.5,
                 "i1i3_frequency_hz": 12.0}


def clean_trace(bursts=TRUE_BURSTS, duration=8.5, dt=1e-2):
    """(time [s], x [m]) of the pattern, engine at rtol 1e-10 (tighter than inference's 1e-8)."""
    ds = simulate(square_pulses(**bursts), form="quasi-static", tolerances=Tolerances(rtol=1e-10), save=SaveAt(dt=dt), duration=duration)
    return ds["time"].values, ds["x_m"].values


def write_trace(path, t, x):
    path.write_text("time_s,x_m\n" + "\n".join(f"{float(a)!r},{float(b)!r}" for a, b in zip(t, x)) + "\n")
    return path


# --------------------------------------------------------------------------- the pattern's model


def test_features_build_the_stimulus_they_describe():
    """The stimulus of the true features is the square pulses that made the trace, and it lasts
    to the trace's end; the problem's model is that stimulus run by the engine."""
    t, x = clean_trace(duration=8.5, dt=0.05)
    problem = I.InferProblem([F.make_trace(t, x, "t")], I.BurstPattern())
    theta = np.array([TRUE_FEATURES[n] for n in problem.names])
    stim = problem.stimulus(theta)
    expected = square_pulses(**TRUE_BURSTS)
    grid = np.linspace(0.0, 8.5, 1701)
    for got, want in zip(stim.frequencies_at(grid), expected.frequencies_at(grid)):
        assert np.array_equal(got, want)
    assert stim.end_s == 8.5  # a zero row at the trace's end (expected ends at 6.5 s)
    model, ok = F.model_positions(problem, theta[None, :])
    # the inference model (rtol 1e-8, 5-ms grid interpolated) against the rtol-1e-10 trace: the
    # numerical floor's size, below 1e-6 m (docs/fitting.md: 3.4e-7 m on the bite)
    assert ok.all() and np.abs(model[0] - x).max() < 1e-6


def test_an_i1i3_burst_moved_before_zero_is_cut_at_zero():
    stim = I.BurstPattern().stimulus({"i2_onset_s": 0.5, "i2_duration_s": 1.0, "i2_frequency_hz": 20.0, "i1i3_lag_s": -1.0,
                                      "i1i3_duration_s": 2.0, "i1i3_frequency_hz": 10.0}, 3.0)
    assert stim.frequencies_at(np.array([0.0, 1.2, 1.6]))[1].tolist() == [10.0, 10.0, 0.0]  # I1/I3 from 0 (not -0.5) to 1.5 s


def test_default_bounds_are_physiological():
    t, x = clean_trace(duration=4.0, dt=0.05)
    problem = I.InferProblem([F.make_trace(t, x, "t")], I.BurstPattern(n_i2=2, n_i1i3=1))
    freqs = [f for f in problem.free if f.unit == "Hz"]
    assert len(freqs) == 3 and all((f.low, f.high) == (0.0, 30.0) for f in freqs)  # 0-30 Hz: the physiological bounds
    assert "i2_b2_gap_s" in problem.names and "i1i3_lag_s" in problem.names


# --------------------------------------------------------------------------- bad input


@pytest.fixture(scope="module")
def trace_file(tmp_path_factory):
    t, x = clean_trace(duration=3.0, dt=0.02)
    return write_trace(tmp_path_factory.mktemp("infer") / "trace.csv", t, x + np.random.default_rng(5).normal(0, NOISE_M, x.size))


@pytest.mark.parametrize(
    "text, extra, message",
    [
        ("time_s,x_m\n0,0.001\n0.1,nan\n0.2,0.002\n", [], "row 2, column x_m: nan is not a finite number"),
        ("time_s,x_m\n0,0.001\n0.1,0.002\n", [], "2 samples; a trace needs at least 3"),
        ("time_s,x_m\n0,0\n0.1,0\n0.2,0\n0.3,0\n", [], "4 samples in all for 6 unknowns"),
        (None, ["--bound", "i2_onset_s=4:5"], "every allowed onset is after the trace ends \\(3 s\\)"),
        (None, ["--bound", "i1i3_lag_s=3:4"], "every allowed I1/I3 onset is after the trace ends"),
        (None, ["--bound", "i2_frequency_hz=0:40"], "within 0-30 Hz"),
        (None, ["--bound", "i2_frequency_hz=20:10"], "lower bound must be below the upper bound"),
        (None, ["--bound", "i2_onset=0:1"], "--bound i2_onset: not a feature of this pattern"),
        (None, ["--pattern", "spline"], "--pattern 'spline': use bursts or piecewise"),
        (None, ["--bursts", "i2=0,i1i3=0"], "at least one burst"),
        (None, ["--free", "nope"], "--free unknown parameter 'nope'"),
        (None, ["--pattern", "piecewise", "--interval", "0"], "--interval 0"),
    ],
)
def test_bad_input_is_one_line_exit_2_and_writes_nothing(tmp_path, capsys, trace_file, text, extra, message):
    data = None
    if text is not None:
        data = tmp_path / "bad.csv"
        data.write_text(text)
    out = tmp_path / "new" / "infer"
    code, _, err = run(["infer", "--data", str(data or trace_file), "--out", str(out), *extra], capsys)
    assert code == 2, (code, _, err)
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert re.search(message, err), err
    assert not (tmp_path / "new").exists()


def test_problem_errors_name_what_is_wrong():
    t, x = clean_trace(duration=3.0, dt=0.05)
    trace = F.make_trace(t, x, "t")
    with pytest.raises(InputError, match="is a feature of the pattern"):
        I.InferProblem([trace], I.BurstPattern(), [F.FreeParameter("i2_onset_s", 0, 1)])
    with pytest.raises(InputError, match="at least one trace"):
        I.InferProblem([], I.BurstPattern())
    with pytest.raises(InputError, match="a burst lasts at least"):
        I.InferProblem([trace], I.BurstPattern(), bounds={"i2_duration_s": (0.0, 1.0)})


@pytest.mark.slow
def test_ctrl_c_leaves_nothing_half_written(tmp_path):
    from test_cli_interrupts import _interrupt, _start

    t, x = clean_trace(duration=8.5, dt=0.01)
    write_trace(tmp_path / "trace.csv", t, x + np.random.default_rng(1).normal(0, NOISE_M, x.size))
    rc, _, err = _interrupt(_start(["infer", "--data", "trace.csv", "--out", "out"], tmp_path), signal.SIGINT, settle_s=3.0)
    assert rc == 130 and err.strip().splitlines()[-1] == "buccalmass: interrupted; nothing written"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["trace.csv"]  # no folder, no temporary folder


# --------------------------------------------------------------------------- what inference must show


@pytest.mark.slow
def test_a_burst_pattern_with_noise_is_recovered(tmp_path, capsys):
    """The issue's known answer: the pattern simulated, 0.1 mm noise (seed 2), 10-ms samples.  Every
    feature's 95 % interval holds the truth; identified onsets within 50 ms, identified
    frequencies within 10 % (the issue's tolerances).  Through the command line: the outputs,
    and the stimulus.csv that `simulate --stimulus` reads."""
    t, x = clean_trace()
    data = write_trace(tmp_path / "trace.csv", t, x + np.random.default_rng(2).normal(0.0, NOISE_M, x.size))
    out = tmp_path / "out"
    code, text, err = run(["infer", "--data", str(data), "--out", str(out)], capsys)
    assert code == 0, err
    assert sorted(p.name for p in out.iterdir()) == ["infer.json", "infer.png", "stimulus.csv"]
    report = json.loads((out / "infer.json").read_text())
    assert report["provenance"]["command"].startswith("buccalmass infer ") and report["provenance"]["parameters"] == "default"
    features = report["features"]
    for name, truth in TRUE_FEATURES.items():
        entry = features[name]
        lo, hi = entry["ci95"]
        assert lo <= truth <= hi, (name, entry)
        if entry["identified"] == "identified":
            if name.endswith("onset_s") or name == "i1i3_lag_s":
                assert abs(entry["estimate"] - truth) < 0.05, (name, entry)
            if name.endswith("frequency_hz"):
                assert abs(entry["estimate"] - truth) < 0.1 * truth, (name, entry)
    # I2's onset and the I1/I3 onset relative to it are what kinematics fix best
    assert features["i2_onset_s"]["identified"] == features["i1i3_lag_s"]["identified"] == "identified"
    bursts = report["muscles"]
    assert [len(bursts["i2"]), len(bursts["i1i3"])] == [1, 1]
    i1i3 = bursts["i1i3"][0]
    assert set(i1i3) >= {"onset_s", "offset_s", "frequency_hz"} and set(i1i3["onset_s"]) >= {"estimate", "ci95"}
    assert i1i3["onset_s"]["ci95"][0] <= 3.0 <= i1i3["onset_s"]["ci95"][1]  # the absolute onset (derived) too
    stim = read_stimulus_csv(out / "stimulus.csv")
    assert stim.end_s >= 8.5 and stim.i2_hz.max() == pytest.approx(features["i2_frequency_hz"]["estimate"])
    assert run(["simulate", "--stimulus", str(out / "stimulus.csv"), "--quasi-static", "--out", str(tmp_path / "re.csv")], capsys)[0] == 0


@pytest.mark.slow
def test_the_intervals_cover_the_truth_90_to_99_percent_of_the_time():
    """60 noise draws (seed 31) of the known pattern, each fitted from the truth (a local fit, as
    fit's coverage test: the coverage of the intervals, not the search, is tested), linearised
    intervals (t(0.975, n - q) stderr; the numerical floor, ~1e-2 stderr at this noise, left out).  For each feature the fraction covered lies in 90-99 %
    (the issue's band; with 60 draws and a true 95 %, P(outside [54, 59] of 60) = 0.10 per
    feature, binomial): the check is of the band the issue states, not a sharper one."""
    t, clean = clean_trace(dt=2e-2)
    problem = I.InferProblem([F.make_trace(t, clean, "known")], I.BurstPattern())
    theta = np.array([TRUE_FEATURES[n] for n in problem.names])
    draws = clean[None, :] + np.random.default_rng(31).normal(0.0, NOISE_M, (60, clean.size))
    est, se, tq = F.fit_replicates(problem, draws, theta)
    covered = (np.abs(est - theta) <= tq[:, None] * se).mean(axis=0)
    assert np.all((0.9 <= covered) & (covered <= 0.99)), dict(zip(problem.names, covered))


@pytest.mark.slow
def test_bites_put_i1i3_earlier_relative_to_i2_than_swallows():
    """The synthetic recordings (recordings/synth.py: bites start I1/I3 at 0.5-0.9 of the I2
    burst, swallows 0-0.5 s after it ends) converted (recordings/convert.py) and simulated; infer
    sees only the kinematics.  I1/I3's inferred onset as a fraction of I2's inferred burst
    (lag / I2 duration) is smaller in bites than in swallows: the median of four bites below the
    median of four swallows.  Not in every pair: the third swallow of seed 0 is reproduced to
    4.7e-8 m rms by an I1/I3 onset at 0.75 of I2's burst (measured from this code; the I2/I1-I3
    trade-off of docs/inference.md)."""
    from buccalmass.recordings import default_behaviour_set
    from buccalmass.recordings.convert import recording_to_stimulus
    from buccalmass.recordings.synth import EMG_CHANNEL, ENG_CHANNEL

    behaviours = default_behaviour_set(seed=0)
    chosen = [b for b in behaviours if b.truth.behaviour == "bite"][:4] + [b for b in behaviours if b.truth.behaviour == "swallow"][:4]
    fractions = {"bite": [], "swallow": []}
    for b in chosen:
        stim = recording_to_stimulus(b.recording, EMG_CHANNEL, ENG_CHANNEL)[0]
        ds = simulate(stim, form="quasi-static", save=SaveAt(dt=1e-2))
        result = I.infer(I.InferProblem([F.make_trace(ds["time"].values, ds["x_m"].values, b.truth.behaviour)], I.BurstPattern()), profiles=False)
        f = result.features
        fractions[b.truth.behaviour].append(f["i1i3_lag_s"]["estimate"] / f["i2_duration_s"]["estimate"])
    assert np.median(fractions["bite"]) < np.median(fractions["swallow"]), fractions
    assert np.median(fractions["bite"]) < 1.0 < np.median(fractions["swallow"]), fractions  # during the burst / after it, as made


@pytest.mark.slow
def test_piecewise_pattern_follows_the_bursts():
    """A 4-s trace of I2 20 Hz 0.5-2.5 s (no I1/I3), 0.1 mm noise, 0.5-s intervals: GCV picks a
    lambda; I2's inferred frequency is higher inside the burst than after it, and every band
    lies within the physiological bounds."""
    t, x = clean_trace({"i2": [(20.0, 0.5, 2.5)], "i1i3": []}, duration=4.0, dt=2e-2)
    trace = F.make_trace(t, x + np.random.default_rng(4).normal(0.0, NOISE_M, x.size), "i2")
    result = I.infer(I.InferProblem([trace], I.PiecewisePattern(0.5)), n_starts=8)
    i2 = result.piecewise["i2"]
    f = np.array(i2["frequency_hz"])
    assert len(f) == 8 and result.penalty["lambda"] in I.GCV_LAMBDAS
    assert f[1:5].mean() > f[5:].mean() + 5.0  # the burst (0.5-2.5 s) against after it (2.5-4 s)
    assert np.all(np.array(i2["band_low_hz"]) >= 0.0) and np.all(np.array(i2["band_high_hz"]) <= 30.0)
    json.dumps(result.to_json())


# --------------------------------------------------------------------------- several traces, --free


def noisy_trace(seed, bursts=TRUE_BURSTS, duration=8.5, dt=1e-2, params=None, name=None):
    """A trace of the pattern (engine at rtol 1e-10) with 0.1 mm of noise from ``seed``."""
    if params is None:
        t, x = clean_trace(bursts, duration=duration, dt=dt)
    else:
        ds = simulate(square_pulses(**bursts), params, form="quasi-static", tolerances=Tolerances(rtol=1e-10), save=SaveAt(dt=dt),
                      duration=duration)
        t, x = ds["time"].values, ds["x_m"].values
    return t, x + np.random.default_rng(seed).normal(0.0, NOISE_M, x.size)


@pytest.mark.slow
def test_two_traces_of_one_pattern_recover_it_with_narrower_intervals():
    """Two repeats of the known pattern (noise seeds 2 and 3): with both, every feature's 95 %
    interval holds the truth, and every interval is narrower than with the first trace alone.
    Independent noise on twice the samples scales a linearised interval by 1/sqrt(2) = 0.71
    (the profile intervals measured from this code: 0.63-0.71); the bound 0.85 leaves room for
    the profile's and the noise draw's own variation."""
    one = [F.make_trace(*noisy_trace(2), "a")]
    two = one + [F.make_trace(*noisy_trace(3), "b")]
    r1 = I.infer(I.InferProblem(one, I.BurstPattern()))
    r2 = I.infer(I.InferProblem(two, I.BurstPattern()))
    assert r2.problem.n_data == 2 * r1.problem.n_data and r2.converged
    for name, truth in TRUE_FEATURES.items():
        lo, hi = r2.features[name]["ci95"]
        assert lo <= truth <= hi, (name, r2.features[name])
        lo1, hi1 = r1.features[name]["ci95"]
        assert hi - lo < 0.85 * (hi1 - lo1), (name, r1.features[name]["ci95"], r2.features[name]["ci95"])


def test_the_command_reads_several_traces(tmp_path, capsys):
    """``--data a.csv --data b.csv``: both traces are fitted by one pattern (I2 20 Hz 0.5-2.5 s,
    I1/I3 12 Hz 1.5-3.0 s, 3-s traces, noise seeds 6 and 7; linearised intervals for speed), and
    infer.json lists both; the three outputs are written."""
    bursts = {"i2": [(20.0, 0.5, 2.5)], "i1i3": [(12.0, 1.5, 3.0)]}
    a = write_trace(tmp_path / "a.csv", *noisy_trace(6, bursts, duration=3.0, dt=2e-2))
    b = write_trace(tmp_path / "b.csv", *noisy_trace(7, bursts, duration=3.0, dt=2e-2))
    out = tmp_path / "out"
    code, _, err = run(["infer", "--data", str(a), "--data", str(b), "--out", str(out), "--no-profiles", "--starts", "16"], capsys)
    assert code == 0, err
    assert sorted(p.name for p in out.iterdir()) == ["infer.json", "infer.png", "stimulus.csv"]
    report = json.loads((out / "infer.json").read_text())
    assert [t["samples"] for t in report["traces"]] == [151, 151] and report["n_data"] == 302
    lo, hi = report["features"]["i2_onset_s"]["ci95"]
    assert lo <= 0.5 <= hi, report["features"]["i2_onset_s"]
    assert read_stimulus_csv(out / "stimulus.csv").end_s >= 3.0


class _FromTruth(I.InferProblem):
    """The problem with its first start at given values (the test of the intervals, not of the search)."""

    def __init__(self, *args, start, **kwargs):
        super().__init__(*args, **kwargs)
        self._start = np.asarray(start, dtype=float)

    def start_values(self):
        return self._start


FREE_TRUTH_N = 0.35  # i2_max_force of the trace (chosen for the test; default 0.24 N, bounds 0.2-0.5 N)


@pytest.mark.slow
def test_a_free_model_parameter_and_the_pattern_are_recovered_together():
    """The known pattern made with i2_max_force 0.35 N, noise seed 2; the pattern and
    ``--free i2_max_force=0.2:0.5`` fitted together, first start at the truth (a local fit, as
    the coverage test: the intervals and verdicts with a free parameter are tested, the global
    search is the next test).  The truth of the parameter and of every feature lies in its
    95 % interval, and the parameter's entry in infer.json carries it.  The price of the free
    force is identification: I2's tension is i2_max_force times its activation (eqs 5, 6a), so
    a stronger I2 at a lower frequency moves the odontophore alike, and I2's frequency is no
    longer identified alone (measured from this code: in combination, 95 % interval
    12.0-30.0 Hz, against 1.7 Hz wide and identified with the force fixed; docs/inference.md)."""
    t, x = noisy_trace(2, params=Parameters.default().replace(i2_max_force=FREE_TRUTH_N))
    free = [F.parse_free("i2_max_force=0.2:0.5")]
    truth = np.array([*TRUE_FEATURES.values(), FREE_TRUTH_N])
    problem = _FromTruth([F.make_trace(t, x, "f")], I.BurstPattern(), free, start=truth)
    assert problem.names == (*TRUE_FEATURES, "i2_max_force")
    result = I.infer(problem)
    for name, value in zip(problem.names[:-1], truth):
        lo, hi = result.features[name]["ci95"]
        assert lo <= value <= hi, (name, result.features[name])
    entry = result.to_json()["model_parameters"]["i2_max_force"]
    assert entry["ci95"][0] <= FREE_TRUTH_N <= entry["ci95"][1], entry
    assert result.features["i2_frequency_hz"]["identified"] == "in_combination", result.features["i2_frequency_hz"]


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="with --free i2_max_force the default multistart ends in a local minimum "
                                       "(RSS 1.02e-5 m^2 against 8.55e-6 m^2 at the truth; docs/inference.md)")
def test_the_default_search_with_a_free_parameter_finds_the_truths_basin():
    """The same trace and free parameter from the default starts (32 Sobol, 3 refined): the
    search should end at an RSS no larger than the truth's."""
    t, x = noisy_trace(2, params=Parameters.default().replace(i2_max_force=FREE_TRUTH_N))
    problem = I.InferProblem([F.make_trace(t, x, "f")], I.BurstPattern(), [F.parse_free("i2_max_force=0.2:0.5")])
    result = I.infer(problem, profiles=False)
    truth = np.array([*TRUE_FEATURES.values(), FREE_TRUTH_N])
    model, ok = F.model_positions(problem, truth[None, :])
    assert ok.all() and result.rss_m2 <= float(((model[0] - problem.data) ** 2).sum()) * 1.001
