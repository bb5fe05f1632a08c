"""``buccalmass sensitivity`` on a case with a known answer, through the whole pipeline.

With I1/I3 never stimulated (0 Hz is below its 5-Hz threshold), eq 6a holds u_I1I3 at
u_min whatever B_I1I3 is (muscle.activation_input), so no output can depend on
``i1i3_activation_b``: its total index must be 0 within its interval, while I2's strength
(which sets the protraction, paper Fig 4) must come out clearly influential.
"""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from buccalmass.cli import main

SRC = str(Path(__file__).resolve().parents[1] / "src")
SPEC = """
stimulus = "i2=20@0-8"
[design]
seed = 3
[factors]
i2_max_force = [0.18, 0.30]
activation_time_constant = [2.0, 3.0]
i1i3_activation_b = [0.5, 1.5]
"""


def run_sensitivity(tmp_path, method, n):
    spec = tmp_path / "sa.toml"
    spec.write_text(SPEC)
    out = tmp_path / method
    env = dict(os.environ, PYTHONPATH=SRC + os.pathsep + os.environ.get("PYTHONPATH", ""))
    r = subprocess.run([sys.executable, "-m", "buccalmass", "sensitivity", str(spec), "--method", method, "--n", str(n), "--out", str(out)],
                       env=env, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    return out, r.stdout


@pytest.mark.slow
def test_sobol_finds_the_factor_that_cannot_matter(tmp_path):
    out, stdout = run_sensitivity(tmp_path, "sobol", 32)  # 32 x (3 + 2) = 160 runs
    indices = json.loads((out / "indices.json").read_text())
    # the I1/I3 active outputs are 0 for every run (skipped: constant); the end equilibrium varies with I2
    assert set(indices) == {"peak_protraction_bml", "peak_time_s", "i1i3_protraction_impulse_ns", "end_equilibrium_bml"}
    for output, table in indices.items():
        null = table["i1i3_activation_b"]
        assert set(null) == {"S1", "S1_conf", "ST", "ST_conf"}
        assert abs(null["ST"]) <= null["ST_conf"] + 1e-12, output  # known answer: 0 (module docstring)
        assert abs(null["S1"]) <= null["S1_conf"] + 1e-12, output
    peak = indices["peak_protraction_bml"]["i2_max_force"]
    assert peak["ST"] - peak["ST_conf"] > 0.5  # I2's strength dominates the peak (paper Fig 4: protraction is I2's)
    csv = (out / "indices.csv").read_text().splitlines()
    assert csv[0].startswith("output,factor,n,S1,S1_conf,ST,ST_conf,") and "ST_half" in csv[0]
    assert len(csv) == 1 + 4 * 3
    assert (out / "sensitivity.png").stat().st_size > 10_000
    assert "convergence:" in stdout and "N/2=16" in stdout
    # same command again: the samples are done, the indices the same
    again, stdout2 = run_sensitivity(tmp_path, "sobol", 32)
    assert "nothing to do" in stdout2
    assert json.loads((again / "indices.json").read_text()) == indices


@pytest.mark.slow
def test_morris_gives_no_effect_to_the_factor_that_cannot_matter(tmp_path):
    out, _ = run_sensitivity(tmp_path, "morris", 8)  # 8 x (3 + 1) = 32 runs
    indices = json.loads((out / "indices.json").read_text())
    for output, table in indices.items():
        assert table["i1i3_activation_b"]["mu_star"] == 0.0  # every elementary effect is exactly 0
        assert set(table["i2_max_force"]) == {"mu_star", "mu_star_conf", "sigma"}
    assert indices["peak_protraction_bml"]["i2_max_force"]["mu_star"] > 0
    record = json.loads((out / "convergence.json").read_text())["provenance"]
    assert "sensitivity" in record["command"] and record["parameters"] == "default"  # the spec fixes none


@pytest.mark.parametrize(
    "args,message",
    [
        (["--n", "48"], "power of 2"),
        (["--method", "fast"], "--method must be one of"),
        (["--method", "morris", "--n", "2"], "at least 4 trajectories"),
    ],
)
def test_bad_sensitivity_input_exits_2_and_writes_nothing(tmp_path, capsys, args, message):
    spec = tmp_path / "sa.toml"
    spec.write_text(SPEC)
    with pytest.raises(SystemExit) as info:
        main(["sensitivity", str(spec), "--out", str(tmp_path / "out"), *args])
    assert info.value.code == 2
    err = capsys.readouterr().err.strip()
    assert message in err and err.count("\n") == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["sa.toml"]


def test_a_list_factor_is_refused(tmp_path, capsys):
    spec = tmp_path / "sa.toml"
    spec.write_text(SPEC.replace("[0.5, 1.5]", "{ values = [0.5, 1.5] }"))
    with pytest.raises(SystemExit):
        main(["sensitivity", str(spec), "--out", str(tmp_path / "out")])
    assert "needs a range" in capsys.readouterr().err


@pytest.mark.parametrize("method", ["sobol", "morris"])
def test_indices_of_an_additive_function_are_its_variance_shares(method):
    """Fast, no model run: the sampling and the analysis of buccalmass.sweeps.sensitivity on
    y = 4 u1 + 2 u2 + 0 u3, each u uniform on [0, 1] (the factors' ranges mapped to [0, 1]).

    Independent derivation: Var(a u) = a^2 / 12, so the first-order and total Sobol' indices are
    a_i^2 / sum(a^2) = 16/20, 4/20, 0 (an additive function: S1 = ST); Morris's elementary
    effects of a linear function are its slopes over the range, |a_i|, exactly."""
    import numpy as np
    import xarray as xr

    from buccalmass.sweeps.sensitivity import OUTPUTS, analyze, check_for_sensitivity, sample
    from buccalmass.sweeps.spec import parse_spec

    spec = parse_spec(SPEC, design_required=False)  # as `sensitivity` reads it
    spec = check_for_sensitivity(spec, method, 1024 if method == "sobol" else 16)
    x = sample(spec)
    u = np.column_stack([(x[:, i] - f.low) / (f.high - f.low) for i, f in enumerate(spec.factors)])
    y = 4 * u[:, 0] + 2 * u[:, 1] + 0 * u[:, 2]
    data = {f.name: ("member", x[:, i]) for i, f in enumerate(spec.factors)}
    data.update({name: ("member", np.zeros(len(y))) for name in OUTPUTS})
    data["peak_protraction_bml"] = ("member", y)
    result = analyze(spec, xr.Dataset(data))
    assert set(result["indices"]) == {"peak_protraction_bml"}  # the other outputs are constant: skipped
    table = result["indices"]["peak_protraction_bml"]
    names = spec.factor_names  # i2_max_force, activation_time_constant, i1i3_activation_b
    if method == "sobol":
        for name, share in zip(names, (0.8, 0.2, 0.0)):
            for key in ("S1", "ST"):
                assert abs(table[name][key] - share) <= max(table[name][f"{key}_conf"], 0.02), (name, key, table[name])
    else:
        for name, slope in zip(names, (4.0, 2.0, 0.0)):
            assert table[name]["mu_star"] == pytest.approx(slope, abs=1e-9), (name, table[name])
            assert table[name]["sigma"] == pytest.approx(0.0, abs=1e-9)  # linear: every effect the same


def test_the_plot_is_a_figure_of_its_own_with_one_bar_pair_per_factor():
    from matplotlib.figure import Figure

    from buccalmass.plotting.sensitivity import plot_sensitivity

    row = {"S1": 0.5, "S1_conf": 0.1, "ST": 0.6, "ST_conf": 0.1}
    indices = {"peak_bml": {"a": row, "b": row, "c": row}, "period_s": {"a": row, "b": row, "c": row}}
    fig = plot_sensitivity(indices, "sobol", 64)
    assert isinstance(fig, Figure) and fig.canvas.manager is None  # not registered with pyplot
    axes = fig.get_axes()
    assert [ax.get_title() for ax in axes] == ["peak_bml", "period_s"]
    assert all(len(ax.patches) == 2 * 3 for ax in axes)  # S1 and ST for each of the three factors
