"""Fitting (buccalmass.fitting, ``buccalmass fit``): input checks, recovery of known parameters,
coverage of the intervals, identifiability verdicts, the landmark offset."""

import json
import math

import numpy as np
import pytest

from buccalmass import fitting as F
from buccalmass.solve import SaveAt, Tolerances, simulate
from buccalmass.errors import InputError
from buccalmass.params import Parameters
from buccalmass.stimulus import parse_pulses
from cli_helpers import run_cli as run

BITE = "i2=20@0-5;i1i3=20@3-8.5"  # the paper's bite protocol (Fig 4), 8.5 s
I2_ONLY = "i2=20@0-6"
NOISE_M = 1e-4  # 0.1 mm, the measurement noise


def synthetic(pulses, params=None, dt=1e-2, seed=0, noise=NOISE_M, shift=0.0, duration=None):
    """Data made by the model: the engine at a tighter tolerance (1e-10) than the fit's (1e-8),
    on its own grid, plus Gaussian noise [m]."""
    stim = parse_pulses(pulses)
    ds = simulate(stim, params or Parameters.default(), form="quasi-static", tolerances=Tolerances(rtol=1e-10), save=SaveAt(dt=dt), duration=duration)
    rng = np.random.default_rng(seed)
    x = ds["x_m"].values
    return stim, ds["time"].values, x + shift + rng.normal(0.0, noise, x.size)




# --------------------------------------------------------------------------- inputs


def test_simulate_csv_is_read_as_it_is(tmp_path):
    from buccalmass.io import write_run

    run_ = simulate(parse_pulses("i2=20@0-1"), form="quasi-static")
    write_run(run_, tmp_path / "run.csv")
    trace = F.read_trace(tmp_path / "run.csv")
    assert np.array_equal(trace.x_m, run_["x_m"].values)  # full precision through the CSV
    (tmp_path / "mm.csv").write_text("# measured from the ring\ntime_s,x_mm\n0,1.5\n0.5,2\n1,2.5\n")
    assert np.allclose(F.read_trace(tmp_path / "mm.csv").x_m, [1.5e-3, 2e-3, 2.5e-3])  # mm -> m


BAD_TRACES = {
    "nan": ("time_s,x_m\n0,0.001\n1,nan\n2,0.002\n", "row 2, column x_m"),
    "empty cell": ("time_s,x_m\n0,0.001\n1,\n2,0.002\n", "row 2, column x_m"),
    "not monotone": ("time_s,x_m\n0,0\n2,0\n1,0\n", "row 3, time_s: 1 s is not after row 2"),
    "repeated time": ("time_s,x_m\n0,0\n1,0\n1,0\n", "row 3, time_s"),
    "too few": ("time_s,x_m\n0,0\n1,0\n", "2 samples; a trace needs at least 3"),
    "one": ("time_s,x_m\n0,0\n", "1 sample; a trace needs at least 3"),  # singular
    "negative time": ("time_s,x_m\n-1,0\n0,0\n1,0\n", "before the stimulus starts"),
    "no position": ("time_s,y_m\n0,0\n1,0\n2,0\n", "missing column 'x_m' or 'x_mm'"),
    "both units": ("time_s,x_m,x_mm\n0,0,0\n1,0,0\n2,0,0\n", "both x_m and x_mm"),
}


@pytest.mark.parametrize("case", BAD_TRACES)
def test_bad_trace(tmp_path, case):
    text, message = BAD_TRACES[case]
    path = tmp_path / "t.csv"
    path.write_text(text)
    with pytest.raises(InputError, match=message):
        F.read_trace(path)


@pytest.mark.parametrize(
    "text, message",
    [
        ("i2_max_forse", "unknown parameter 'i2_max_forse' \\(did you mean i2_max_force\\?\\)"),
        ("i2_max_force=0.5:0.1", "lower bound must be below the upper bound"),
        ("i2_max_force=-1:0.5", "bound outside the allowed range"),
        ("activation_beta=0.2:1.5", "bound outside the allowed range"),
        ("hinge_a2", "no usable lower end; give bounds: --free hinge_a2=LOW:HIGH"),
        ("i2_max_force=a:1", "a bound is not a number"),
        ("i2_max_force=0.1", "expected NAME=LOW:HIGH"),
    ],
)
def test_bad_free(text, message):
    with pytest.raises(InputError, match=message):
        F.parse_free(text)


def test_default_bounds_are_the_allowed_range():
    free = F.parse_free("i2_max_force")
    assert (free.low, free.high) == (0.0, 100.0)  # parameters.toml: i2_max_force min 0, max 100


def test_trace_longer_than_its_stimulus_and_repeated_names():
    trace = F.make_trace([0, 1, 2, 9], [0, 0, 0, 0], "long.csv")
    with pytest.raises(InputError, match="long.csv: ends at 9 s, after its stimulus ends \\(8.5 s\\)"):
        F.FitProblem([trace], [parse_pulses(BITE)], [F.parse_free("i2_max_force")])
    short = F.make_trace([0, 1, 2], [0, 0, 0], "short.csv")
    with pytest.raises(InputError, match="given twice"):
        F.FitProblem([short], [parse_pulses(BITE)], [F.parse_free("i2_max_force")] * 2)
    with pytest.raises(InputError, match="2 traces .* but 1 stimuli"):
        F.FitProblem([short, short], [parse_pulses(BITE)], [F.parse_free("i2_max_force")])


@pytest.fixture(scope="module")
def trace_file(tmp_path_factory):
    """A 3-s I2-only trace (10-ms samples) with noise, measured 1.5 mm in front of the ring (x_mm)."""
    stim, t, x = synthetic("i2=20@0-3", shift=1.5e-3, seed=3)
    path = tmp_path_factory.mktemp("fit") / "measured.csv"
    path.write_text("time_s,x_mm\n" + "\n".join(f"{float(a)!r},{float(b) * 1e3!r}" for a, b in zip(t, x)) + "\n")
    return path


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--free", "nope"], "--free unknown parameter 'nope'"),
        (["--free", "i2_max_force=2:1"], "lower bound must be below"),
        (["--free", "i2_max_force", "--pulses", "i2=20@0-2"], "after its stimulus ends \\(2 s\\)"),
        (["--free", "i2_max_force", "--pulses", "i2=20@0-3", "--stimulus", "s.csv"], "either --stimulus or --pulses"),
        (["--free", "i2_max_force", "--set", "i2_max_force=-1"], "--set parameter i2_max_force must be >= 0"),
        (["--free", "i2_max_force", "--starts", "0"], "--starts 0"),
    ],
)
def test_cli_bad_input_is_one_line_exit_2_and_writes_nothing(tmp_path, capsys, trace_file, extra, message):
    out = tmp_path / "new" / "fit"
    argv = ["fit", "--data", str(trace_file), "--out", str(out)] + extra
    if "--pulses" not in extra and "--stimulus" not in extra:
        argv += ["--pulses", "i2=20@0-3"]
    code, _, err = run(argv, capsys)
    assert code == 2
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert __import__("re").search(message, err), err
    assert not (tmp_path / "new").exists()


# --------------------------------------------------------------------------- the command


@pytest.mark.slow
def test_cli_fit_with_offset_writes_a_params_file_every_command_reads(tmp_path, capsys, trace_file):
    out = tmp_path / "fit"
    code, text, err = run(
        ["fit", "--data", str(trace_file), "--pulses", "i2=20@0-3", "--free", "i2_max_force=0.1:0.5", "--offset", "--out", str(out)],
        capsys,
    )
    assert code == 0, err
    assert sorted(p.name for p in out.iterdir()) == ["fit.json", "fit.png", "params.json"]
    report = json.loads((out / "fit.json").read_text())
    assert report["provenance"]["command"].startswith("buccalmass fit ") and report["provenance"]["version"]
    entry = report["parameters"]["i2_max_force"]
    assert set(entry) >= {"estimate", "stderr", "ci95", "profile_ci95", "identified", "unit"}
    assert report["status"] == "converged" and entry["identified"] == "identified"
    # the trace was shifted by +1.5 mm (trace_file): the issue asks for it within 0.2 mm
    assert abs(report["offset_mm"] - 1.5) < 0.2
    assert entry["ci95"][0] < 0.24 < entry["ci95"][1]  # Table 1: F_o,I2 = 0.24 N made the data
    fitted = Parameters.from_file(out / "params.json")
    assert fitted["i2_max_force"] == entry["estimate"]
    sim = tmp_path / "refit.csv"
    assert run(["simulate", "--pulses", "i2=20@0-3", "--params", str(out / "params.json"), "--quasi-static", "--out", str(sim)], capsys)[0] == 0


@pytest.mark.slow
def test_a_fit_that_does_not_converge_says_so_and_exits_3(tmp_path, capsys, trace_file, monkeypatch):
    from buccalmass.fitting import search

    monkeypatch.setattr(search, "MAX_NFEV_POLISH", 1)
    monkeypatch.setattr(search, "MAX_NFEV_LOCAL", 1)
    out = tmp_path / "fit"
    code, text, _ = run(
        ["fit", "--data", str(trace_file), "--pulses", "i2=20@0-3", "--free", "i2_max_force=0.1:0.5", "--offset", "--out", str(out)],
        capsys,
    )
    assert code == F.EXIT_NOT_CONVERGED == 3
    report = json.loads((out / "fit.json").read_text())
    assert report["status"].startswith("not converged") and "not converged" in text


# --------------------------------------------------------------------------- what a fit must show


@pytest.mark.slow
def test_recovery_of_three_parameters_from_the_bite():
    truth = Parameters.default()  # Table 1 values made the data: F_o,I2 0.24 N, F_o,I1I3 0.72 N, hinge E1 4 N s/m
    # the data from `simulate`'s default, the FULL inertial form (SciPy Radau), not the fitted
    # quasi-static one: they differ by 2e-6 m at most on this bite (measured from this code,
    # merge of issue 9), which moves the estimates by < 0.03 stderr; 8.5 s at 1 ms, 0.1 mm noise
    stim = parse_pulses(BITE)
    run_ = simulate(stim, truth, form="full", save=SaveAt(dt=1e-3))
    t, x = run_["time"].values, run_["x_m"].values + np.random.default_rng(1).normal(0.0, NOISE_M, run_.sizes["time"])
    free = [F.free_parameter("i2_max_force", 0.1, 0.5), F.free_parameter("i1i3_max_force", 0.3, 1.2), F.free_parameter("hinge_e1", 1.0, 10.0)]
    result = F.fit(F.FitProblem([F.make_trace(t, x, "bite")], [stim], free))
    assert result.converged, result.status
    # one draw (seed 1): each 95 % interval would miss 5 % of draws; the rate is the coverage test's
    for est in result.parameters:
        assert est.identified == "identified", est
        assert est.ci95[0] < truth[est.name] < est.ci95[1], est
        assert est.profile_ci95[0] < truth[est.name] < est.profile_ci95[1], est
        # the profile and linearised intervals agree when the model is nearly linear over them
        assert est.profile_ci95[1] - est.profile_ci95[0] == pytest.approx(est.ci95[1] - est.ci95[0], rel=0.1)
    # the residuals are the noise: s within 3 % of 0.1 mm (SD of s is 0.1 mm / sqrt(2 n) = 0.8 %)
    assert result.sigma_m == pytest.approx(NOISE_M, rel=0.03)


@pytest.mark.slow
def test_linearised_intervals_cover_the_truth_95_percent_of_the_time():
    """40 noise draws, two free parameters, each fitted from the truth (a local fit: the coverage
    of the interval, not the search, is tested).  If the intervals are right, the number covered
    is Binomial(40, 0.95): P(<= 33) = 0.0034, so >= 34 is asked per parameter; and
    z = (estimate - truth) / stderr has SD 1: with 40 draws, sqrt(chi2(39)/39) lies in
    [0.646, 1.384] with probability 0.999 (scipy.stats.chi2.ppf(0.0005 and 0.9995, 39))."""
    truth = Parameters.default()
    stim, t, clean = synthetic(BITE, truth, dt=2e-2, noise=0.0)
    rng = np.random.default_rng(11)
    draws = clean[None, :] + rng.normal(0.0, NOISE_M, (40, clean.size))
    free = [F.free_parameter("i2_max_force", 0.1, 0.5), F.free_parameter("i1i3_max_force", 0.3, 1.2)]
    problem = F.FitProblem([F.make_trace(t, clean, "bite")], [stim], free)
    theta_true = np.array([truth[f.name] for f in free])
    est, se, tq = F.fit_replicates(problem, draws, theta_true)
    z = (est - theta_true) / se
    covered = (np.abs(z) <= tq[:, None]).sum(axis=0)
    assert np.all(covered >= 34), covered
    sd = np.sqrt(np.mean(z**2, axis=0))
    assert np.all((0.646 < sd) & (sd < 1.384)), sd


@pytest.mark.slow
def test_a_pair_only_the_data_cannot_separate_is_reported_as_a_combination():
    """With I2 alone at one frequency, A and B_I2 enter only through u = A - B_I2 exp(C f)
    (eq 6a; at 0 Hz u is clipped to u_min for every A, B in these bounds), so the data fix
    u and not A or B: along the ridge dA/dB = exp(C * 20 Hz) = exp(-3.96) = 0.01906
    (independent derivation from eq 6a with C = -0.198 /Hz)."""
    stim, t, x = synthetic(I2_ONLY, dt=1e-2, seed=2)
    free = [F.free_parameter("i2_max_force", 0.1, 0.5), F.free_parameter("activation_max_input", 1.0, 1.06), F.free_parameter("i2_activation_b", 2.5, 6.0)]
    result = F.fit(F.FitProblem([F.make_trace(t, x, "i2 only")], [stim], free))
    force, a, b = result.parameters
    assert force.identified == "identified"
    assert (a.identified, a.partner) == ("in_combination", "i2_activation_b")
    assert (b.identified, b.partner) == ("in_combination", "activation_max_input")
    ridge = math.exp(20.0 * Parameters.default()["activation_rate_constant"])
    assert b.slope == pytest.approx(ridge, rel=0.02)
    assert a.slope == pytest.approx(1.0 / ridge, rel=0.02)
    assert abs(result.correlations[1, 2]) > 0.95


@pytest.mark.slow
def test_a_parameter_the_stimulus_never_exercises_is_not_identified():
    """I1/I3 is never stimulated, so its 5-Hz threshold (paper §2.6) changes nothing; with an
    offset fitted too, the offset is not taken for its partner."""
    stim, t, x = synthetic("i2=20@0-3", dt=1e-2, seed=4, shift=-0.8e-3)
    free = [F.free_parameter("i2_max_force", 0.1, 0.5), F.free_parameter("i1i3_threshold_frequency", 1.0, 10.0)]
    result = F.fit(F.FitProblem([F.make_trace(t, x, "i2 only")], [stim], free, fit_offset=True), n_starts=4)
    force, threshold = result.parameters
    assert force.identified == "identified"
    assert threshold.identified == "not_identified" and threshold.profile_ci95 == (None, None)
    assert threshold.partner is None
    assert abs(result.offset_m + 0.8e-3) < 0.2e-3  # the shift given to the data


@pytest.mark.slow
def test_two_traces_share_the_parameters(tmp_path, capsys):
    """An I2-only trace says nothing about F_o,I1I3 (I1/I3 only passive); a second trace with
    I1/I3 active fixes it.  Fitted together through the command line, both are identified."""
    files = []
    for k, pulses in enumerate(("i2=20@0-3", "i2=20@0-3;i1i3=20@1-4")):
        stim, t, x = synthetic(pulses, dt=1e-2, seed=20 + k)
        path = tmp_path / f"trace{k}.csv"
        path.write_text("time_s,x_m\n" + "\n".join(f"{float(a)!r},{float(b)!r}" for a, b in zip(t, x)) + "\n")
        files += ["--data", str(path), "--pulses", pulses]
    out = tmp_path / "fit"
    argv = ["fit", *files, "--free", "i2_max_force=0.1:0.5", "--free", "i1i3_max_force=0.3:1.2", "--starts", "4", "--out", str(out)]
    code, _, err = run(argv, capsys)
    assert code == 0, err
    report = json.loads((out / "fit.json").read_text())
    assert [t["samples"] for t in report["traces"]] == [301, 401]  # 3 s and 4 s at 10 ms
    for name, truth in (("i2_max_force", 0.24), ("i1i3_max_force", 0.72)):  # Table 1 made the data
        entry = report["parameters"][name]
        assert entry["identified"] == "identified"
        # within 4 stderr (P(miss) = 6e-5 a parameter): this test is about sharing, the
        # 95 % rate is the coverage test's
        assert abs(entry["estimate"] - truth) < 4 * entry["stderr"]


def test_cli_unwritable_out_fails_before_the_fit(tmp_path, capsys, trace_file):
    (tmp_path / "afile").write_text("x")
    code, _, err = run(["fit", "--data", str(trace_file), "--pulses", "i2=20@0-3", "--free", "i2_max_force", "--out", str(tmp_path / "afile" / "fit")], capsys)
    assert code == 2 and "cannot write in" in err and len(err.strip().splitlines()) == 1
    code, _, err = run(["fit", "--data", str(trace_file), "--pulses", "i2=20@0-3", "--free", "i2_max_force", "--out", str(trace_file.parent)], capsys)
    assert code == 2 and "holds other files and no fit.json" in err


def test_model_positions_are_the_engine_runs_at_the_data_times():
    """Two traces x two parameter sets in one batch: each row/segment is the run it claims to be,
    interpolated from the 5-ms grid to within 1e-6 m (measured on the bite: 2.5e-7 m,
    benchmarks/fit.py --check-interpolation)."""
    stims = [parse_pulses("i2=20@0-2"), parse_pulses("i2=20@0-3;i1i3=20@1-3")]
    times = [np.linspace(0.0, 2.0, 2001), np.linspace(0.0, 3.0, 3001)[::7]]
    traces = [F.make_trace(t, np.zeros_like(t), f"t{k}") for k, t in enumerate(times)]
    problem = F.FitProblem(traces, stims, [F.free_parameter("i2_max_force", 0.1, 0.5)])
    x, ok = F.model_positions(problem, [[0.2], [0.3]])
    assert ok.all() and x.shape == (2, times[0].size + times[1].size)
    for row, force in enumerate((0.2, 0.3)):
        pos = 0
        for stim, t in zip(stims, times):
            ref = simulate(stim, Parameters.default().replace(i2_max_force=force), form="quasi-static", tolerances=Tolerances(rtol=F.FIT_RTOL),
                           save=SaveAt(dt=1e-3), duration=3.0)
            expected = np.interp(t, ref["time"].values, ref["x_m"].values)
            assert np.abs(x[row, pos : pos + t.size] - expected).max() < 1e-6
            pos += t.size


@pytest.mark.slow
def test_the_readme_example_intervals_hold_the_truth():
    """The README's fit: noise-free data from `simulate --quasi-static` at the command's defaults
    (rtol 1e-7, 1-ms grid) with F_o,I2 = 0.3 N.  The residuals are the solver's error, not noise;
    with the numerical floor in the residual model both intervals of every parameter hold the
    values that made the data (README; without the floor hinge_e1 was 3.99940 +- 3.0e-5 against 4.0,
    measured from this code)."""
    truth = Parameters.default().replace(i2_max_force=0.3)
    stim = parse_pulses(BITE)
    ds = simulate(stim, truth, form="quasi-static", tolerances=Tolerances(rtol=1e-7))  # the README's `simulate ... --quasi-static` (its --rtol default 1e-7)
    free = [F.free_parameter("i2_max_force", 0.1, 0.5), F.free_parameter("i1i3_max_force", 0.3, 1.2), F.free_parameter("hinge_e1", 1.0, 10.0)]
    result = F.fit(F.FitProblem([F.make_trace(ds["time"].values, ds["x_m"].values, "bite")], [stim], free, fit_offset=True))
    assert result.converged, result.status
    for est in result.parameters:
        assert est.floor > 0
        assert est.ci95[0] < truth[est.name] < est.ci95[1], est
        assert est.profile_ci95[0] < truth[est.name] < est.profile_ci95[1], est
    assert result.offset_ci95_m[0] < 0.0 < result.offset_ci95_m[1]
    # the floor is the size of the engine's error: at rtol 1e-6 (the engine's default, which the
    # floor uses) x differs from rtol 1e-11 by 1.8e-6 m at most on this bite (measured from this code, docs/fitting.md)
    assert 1e-7 < result.floor_max_m < 1e-5
