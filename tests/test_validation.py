"""buccalmass.validation: metrics on constructed cycles, the TOST against worked examples, the
animals' data, --data round trips, and `buccalmass validate`'s outputs and errors."""

import json
import math

import numpy as np
import pytest

from buccalmass.validation import metrics as m
from buccalmass.validation.equivalence import equivalence_d, tost

from cli_helpers import run_cli


# ------------------------------------------------------------------ metrics, closed forms
# Two cycles of period T: the drive on for the first D seconds of each cycle, x = A sin(2 pi t / T).
# Over the second cycle: range 2A, peak A at a quarter of the cycle, protraction fraction D / T.
T, D, A = 4.0, 1.5, 3.0
_t = np.linspace(0.0, 2 * T, 8001)  # 1 ms samples; T and D fall on samples
_drive = np.where((_t % T) < D, 20.0, 0.0)
_x = A * np.sin(2 * np.pi * _t / T)


def test_cycle_onsets_and_period():
    onsets = m.cycle_onsets(_t, _drive)
    assert onsets == pytest.approx([0.0, T, 2 * T])  # on from the start, then once a period (the last sample starts a third)
    assert m.cycle_period(onsets) == pytest.approx(T)
    assert math.isnan(m.cycle_period(onsets[:1]))


def test_cycle_metrics_of_a_sine():
    a, b = T, 2 * T
    assert m.protraction_fraction(_t, _drive, a, b) == pytest.approx(D / T, abs=1e-3)  # D / T = 0.375
    assert m.range_of_motion(_t, _x, a, b) == pytest.approx(2 * A, rel=1e-6)
    assert m.peak_protraction(_t, _x, a, b) == pytest.approx(A, rel=1e-6)
    assert m.peak_phase(_t, _x, a, b) == pytest.approx(0.25, abs=1e-3)  # sin peaks at a quarter period
    phase = np.array([0.0, 0.25, 0.5, 0.75])
    assert m.normalised_cycle(_t, _x, a, b, phase) == pytest.approx([0.0, A, 0.0, -A], abs=1e-5)
    assert m.loaded_lengthening(6.0, 4.0) == pytest.approx(0.5)  # 6 s against 4 s: 50 % longer


# ------------------------------------------------------------------ TOST
def test_equivalence_bounds_are_bennington_2025s():
    # Bennington et al. 2025 (Statistical_Comparison.m, shared/CLOSED-LOOP-NOTES.md §2): Cohen's d
    # margins 1.27 (bites, N = 7), 0.92 (unloaded swallows, N = 12), 1.65 (loaded, N = 5) for power 0.8
    for n, d in ((7, 1.27), (12, 0.92), (5, 1.65)):
        assert equivalence_d(n) == pytest.approx(d, abs=0.015)


def test_tost_worked_example_student_t_with_3_df():
    # mean 0, SD 1, N = 4 against the model's 0 with bound 1: se = 0.5, t = +-2 with 3 df.
    # Student's t with 3 df has the closed form P(T > t) = 1/2 - (atan(u) + u / (1 + u^2)) / pi, u = t / sqrt 3
    u = 2.0 / math.sqrt(3.0)
    p = 0.5 - (math.atan(u) + u / (1 + u * u)) / math.pi  # 0.0697
    r = tost(0.0, 1.0, 4, 0.0, bound=1.0)
    assert (r.t_lower, r.t_upper) == pytest.approx((2.0, -2.0))
    assert r.p == pytest.approx(p, rel=1e-9) and not r.equivalent  # 0.0697 > 0.05
    assert tost(0.0, 1.0, 4, 0.0, bound=1.5).equivalent  # t = +-3: p = 0.029


def test_tost_size_and_power_by_simulation():
    """The test's size at the bound is at most alpha, and its power at zero difference is the 0.8
    the bound was set for (Monte Carlo, 20,000 samples of N = 7 normal animals)."""
    rng = np.random.default_rng(7)
    n, sd = 7, 1.0
    bound = equivalence_d(n) * sd
    samples = rng.normal(0.0, sd, size=(20000, n))
    means, sds = samples.mean(axis=1), samples.std(axis=1, ddof=1)
    power = np.mean([tost(mu, s, n, 0.0, bound).equivalent for mu, s in zip(means[:4000], sds[:4000])])
    size = np.mean([tost(mu + bound, s, n, 0.0, bound).equivalent for mu, s in zip(means[:4000], sds[:4000])])
    assert power == pytest.approx(0.8, abs=0.03)  # binomial SD at 4,000 samples: 0.006
    assert size <= 0.05 + 0.01


# ------------------------------------------------------------------ animals' data
def test_builtin_animal_data_is_sourced_and_si():
    from buccalmass.validation.animals import builtin_animal_data

    data = {v.key: v for v in builtin_animal_data()}
    assert data["bite_period"].mean == 4.36 and data["bite_period"].n == 7  # Cullins et al. 2015 via Bennington et al. 2025
    assert data["swallow_range"].mean == pytest.approx(8.29e-3)  # 8.29 mm (Neustadter et al. 2007), in m
    assert all(v.source for v in data.values())


@pytest.mark.parametrize("text, message", [
    ("metric,behaviour,mean\nperiod,bite,4\n", "metric 'period' is not one of"),
    ("metric,behaviour,mean,sd,n,unit\ncycle_period,bite,4,0.5,1,s\n", "n '1' must be a whole number of animals >= 2"),
    ("metric,behaviour,mean,unit\ncycle_period,bite,4,furlong\n", "unit 'furlong' does not fit cycle_period"),
    ("phase,mean_mm,sd_mm,behaviour\n0,0,1,bite\n0.5,1,1,swallow\n", "must name one behaviour"),
    ("phase,mean_mm,sd_mm,behaviour\n0.5,0,1,bite\n0.2,1,1,bite\n", "phase must increase"),
    ("a,b\n1,2\n", "a table needs metric, behaviour, mean"),
])
def test_bad_data_file_is_one_line_exit_2(tmp_path, capsys, text, message):
    bad = tmp_path / "mine.csv"
    bad.write_text(text)
    out = tmp_path / "v"
    code, _, err = run_cli(["validate", "--out", str(out), "--data", str(bad)], capsys)
    assert code == 2 and err.count("\n") == 1 and message in err and f"--data {bad}" in err
    assert not out.exists()


# ------------------------------------------------------------------ validate, once per module
@pytest.fixture(scope="module")
def validation(tmp_path_factory):
    """`run_validation` with a user curve (the boolean-bite's own normalised cycle) and a user table
    (the boolean-swallow's own period), computed from one model_values run reused by the command."""
    from buccalmass.validation import model, report

    values = model.model_values()
    d = tmp_path_factory.mktemp("validate")
    curve = values["curves"]["bite"]["boolean-bite"]
    rows = "\n".join(f"{p:.4f},{1e3 * y + 2.0:.6f},0.1,bite" for p, y in zip(model.PHASE, curve))
    (d / "my_bite.csv").write_text("# translation over the cycle, shifted by 2 mm\nphase,mean_mm,sd_mm,behaviour\n" + rows + "\n")
    period = next(v["value"] for v in values["values"] if v["source"] == "closed loop: boolean-swallow" and v["metric"] == "cycle_period")
    (d / "my_table.csv").write_text(f"metric,behaviour,mean,sd,n,unit,source\ncycle_period,swallow,{1e3 * period:.3f},100,10,ms,lab book\n")
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(model, "model_values", lambda params=None: values)
        out = d / "out"
        result = report.run_validation(out, data_files=[d / "my_bite.csv", d / "my_table.csv"])
    return out, result


def test_validate_writes_its_outputs(validation):
    out, result = validation
    assert json.loads((out / "validation.json").read_text()) == result
    for name in ["validation.md", "cycle_period.png", "range_of_motion.png", "why_bite_period.png", "why_swallow_range.png",
                 "curve_my_bite.png"]:
        assert (out / name).stat().st_size > 0, name
    md = (out / "validation.md").read_text()
    assert "| metric | behaviour | animals (mean ± SD, N) | model | model value | bound ± | p | verdict | whose limit a miss is |" in md


def test_bite_period_is_not_equivalent_and_says_whose_limit(validation):
    _, result = validation
    bites = [r for r in result["rows"] if r["metric"] == "cycle_period" and r["behaviour"] == "bite" and r["animal_key"] == "bite_period"]
    assert len(bites) == 2  # reduced-bite, boolean-bite against Cullins et al. 2015's 4.36 ± 0.77 s, N = 7
    assert all(r["verdict"] == "not equivalent" and r["model"] > 7.0 for r in bites)  # measured 9.7-9.9 s
    assert all(r["whose_limit"] == "the paper's model" for r in bites)
    sweep = result["why"]["bite_period_vs_tau"]
    for preset in ("reduced-bite", "boolean-bite"):
        assert np.all(np.diff(sweep[preset]) > 0)  # a slower activation, a longer bite
    sr = result["why"]["swallow_range"]
    swallow = [r for r in result["rows"] if r["metric"] == "range_of_motion" and r["behaviour"] == "swallow"]
    assert all(r["model"] <= sr["largest_swallow_range_m"] for r in swallow)  # a swallow stays within what I1/I3 allows


def test_whose_limit_texts_quote_this_runs_numbers(validation):
    # The reasons are filled from the run (report.facts), never written into the table: no brace
    # left, and the swallow's equilibria and the fastest tau's bite periods appear as measured.
    _, result = validation
    misses = [r for r in result["rows"] if r.get("why")]
    assert misses and not any("{" in r["why"] for r in misses)
    sr = result["why"]["swallow_range"]
    (swallow,) = {r["why"] for r in misses if r["metric"] == "range_of_motion" and r["behaviour"] == "swallow"}
    assert f"({sr['unstable_equilibrium_bml']:.2f} BML)" in swallow
    assert f"{1e3 * sr['largest_swallow_range_m']:.1f} mm" in swallow
    sweep = result["why"]["bite_period_vs_tau"]
    (bite,) = {r["why"] for r in misses if r["metric"] == "cycle_period" and r["behaviour"] == "bite"}
    assert f"tau = {min(sweep['taus_s']):g} s" in bite
    assert f"{min(sweep['reduced-bite'][0], sweep['boolean-bite'][0]):.1f}" in bite


def test_user_curve_and_table_round_trip(validation):
    _, result = validation
    (curve,) = [r for r in result["curves"] if r["model_source"] == "closed loop: boolean-bite"]
    # the model's own curve shifted by 2 mm: 0 at phase 0 again; left is the file's rounding (1e-6 mm, 1e-4 in phase)
    assert curve["rms_m"] < 1e-6 and curve["fraction_within_sd"] == 1.0
    (mine,) = [r for r in result["rows"] if r["animal_source"] == "user: my_table.csv (lab book)" and r["model_source"] == "closed loop: boolean-swallow"]
    assert mine["animal_n"] == 10 and mine["animal_sd"] == pytest.approx(0.1)  # 100 ms, in s
    assert mine["verdict"] == "equivalent"  # the model's own value, SD 0.1 s, N = 10


def test_the_tau_sweep_runs_the_parameters_own_tau(monkeypatch):
    # the presets' runs are replaced by a record of what was asked: only which taus are run is tested here
    from buccalmass.params import Parameters
    from buccalmass.validation import model

    asked = {}
    monkeypatch.setattr(model, "cycle_metrics", lambda ds, params: {"cycle_period": 1.0})

    class Members:  # what the sweep reads of a batch's Dataset: one member at a time
        def isel(self, member):
            return member

    monkeypatch.setattr(model, "closed_loop_run", lambda preset, batch: (asked.setdefault(preset, batch), Members())[1])
    out = model.tau_sweep(Parameters.default().replace(activation_time_constant=3.0))
    assert out["taus_s"] == [*model.TAU_SWEEP_S, 3.0]  # the given parameters' tau, not a written-in 2.45 s
    for preset in model.PRESETS["bite"]:
        assert [p["activation_time_constant"] for p in asked[preset]] == out["taus_s"]
    default = model.tau_sweep()["taus_s"]
    assert Parameters.default()["activation_time_constant"] in default and default == sorted(default)


def test_the_bite_period_figure_marks_the_parameter_tables_tau():
    from buccalmass.params import SPECS
    from buccalmass.plotting.validation import plot_why_bite_period

    fig = plot_why_bite_period({"taus_s": [0.5, 1.0], "reduced-bite": [5.0, 6.0]}, [])
    (ax,) = fig.get_axes()
    marks = [line for line in ax.get_lines() if line.get_linestyle() == ":"]
    assert len(marks) == 1 and marks[0].get_xdata()[0] == SPECS["activation_time_constant"].value
    assert SPECS["activation_time_constant"].source in marks[0].get_label()


def test_the_t_distribution_is_scipy_stats_t():
    """equivalence evaluates Student's t through scipy.special (a lighter import); the numbers are
    scipy.stats.t's, bit for bit, over the animals' sample sizes of data/animal_data.toml's range."""
    from scipy import stats

    from buccalmass.validation import equivalence as E

    for n in (2, 3, 5, 8, 12, 30):
        df = n - 1
        d = E.equivalence_d(n)
        assert d == float((stats.t.ppf(1.0 - E.ALPHA, df) + stats.t.ppf(0.5 * (1.0 + E.POWER), df)) / np.sqrt(n))
        for model in (-3.0, -0.4, 0.0, 0.7, 2.5, 9.0):
            r = E.tost(1.0, 0.8, n, model)
            assert r.p == max(float(stats.t.sf(r.t_lower, df)), float(stats.t.cdf(r.t_upper, df)))
