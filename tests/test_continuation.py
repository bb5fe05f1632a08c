"""Pseudo-arclength continuation of the equilibria (buccalmass.analysis.continuation).

Expected numbers are measured from this code (the fold values) or follow from the definitions
(a fold separates activations with different numbers of equilibrium sets; the grid of
find_equilibria is an independent method: sign scans of the branch forces refined by Brent).
"""

import json
import math

import numpy as np
import pytest

from buccalmass.analysis.continuation import ContinuationProblem, continue_equilibria, continue_fold, edge_eigenvalues
from buccalmass.analysis.equilibria import find_equilibria
from buccalmass.analysis.equilibrium_figures import bifurcation
from buccalmass.errors import InputError
from buccalmass.params import Parameters

from cli_helpers import run_cli

P = Parameters.default()
BML, REST = P["buccal_mass_length"], P["rest_position"]


@pytest.fixture(scope="module")
def i1i3_sweep():
    """Continuation in Act_I1I3 over [0, 1] with I2 silent (the bifurcation command's i1i3 sweep at level 0)."""
    prob = ContinuationProblem("act_i1i3", act_i2=0.0, act_i1i3=0.0)
    return prob, continue_equilibria(prob, (0.0, 1.0))


def _folds(branches):
    return sorted((f for b in branches for f in b.folds), key=lambda f: f.value)


def _n_sets(a13, a2=0.0, resolution=1001):
    return len(find_equilibria(a2, a13, P, resolution=resolution))


def test_folds_satisfy_the_fold_conditions(i1i3_sweep):
    _, branches = i1i3_sweep
    folds = _folds(branches)
    assert len(folds) == 4  # measured: 0.0584 (f-), 0.0714 (f-), 0.0743 (f-), 0.1151 (f+)
    for f in folds:
        assert f.kind == "smooth" and f.edge
        assert f.residual_n < 1e-12  # F_b = 0 [N]
        assert abs(f.slope_n_per_bml) < 1e-6  # dF_b/dX = 0 [N/BML] (forces ~1 N over 0.1 BML)
        assert f.parameter_derivative != 0 and f.second_derivative != 0  # a regular (quadratic) fold


@pytest.mark.parametrize("step", [1e-2, 1e-3, 1e-4])
def test_grid_converges_onto_the_continuation_fold(i1i3_sweep, step):
    """The number of equilibrium sets on a grid of Act_I1I3 with spacing ``step`` changes exactly
    in the grid cell that holds the continuation's fold, for every spacing: the grid's fold
    (known to one step) converges onto it.  The protraction-branch fold where I1/I3 creates
    the protracted state and the unstable point (Act_I1I3 ~ 0.115)."""
    _, branches = i1i3_sweep
    fold = [f for f in _folds(branches) if f.branch == "protraction"][0]
    k = math.floor(fold.value / step)
    grid = (k + np.arange(-1, 3)) * step  # two cells below, the fold's cell, one above
    counts = [_n_sets(a) for a in grid]
    assert counts[0] == counts[1]  # no change below the fold's cell
    assert counts[2] == counts[1] + 1  # the change is in [k step, (k+1) step], which holds the fold
    assert counts[3] == counts[2]
    assert grid[1] <= fold.value <= grid[2]
    # the new edges appear near the fold's X, closer as the step shrinks (~sqrt(step) for a quadratic fold)
    new = find_equilibria(0.0, grid[2], P)
    d = min(abs((g.x_m - REST) / BML - fold.x_bml) for e in new for g in e.edges if g.branch == fold.branch)
    assert d < 3.0 * math.sqrt(step * abs(2 * fold.parameter_derivative / fold.second_derivative))


def test_a_fold_pair_the_default_bifurcation_grid_misses(i1i3_sweep):
    """Two folds of the retraction branch at Act_I1I3 = 0.0714 and 0.0743 (measured) lie inside one
    step (0.01) of `bifurcation`'s default grid: a stick zone splits in two and joins again, so the
    set count is the same at 0.07 and 0.08 and the grid reports neither fold."""
    _, branches = i1i3_sweep
    pair = [f for f in _folds(branches) if 0.07 < f.value < 0.08]
    assert len(pair) == 2
    lo, hi = pair[0].value, pair[1].value
    assert hi - lo < 0.01
    ds = bifurcation(sweep="i1i3", levels=(0.0,))  # the default grid: 101 values over [0, 1]
    grid_folds = ds["fold_activation"].values
    assert not np.any((grid_folds > 0.065) & (grid_folds < 0.085))
    # the fold pair is real: between the folds there is one equilibrium set more
    mid = 0.5 * (lo + hi)
    assert _n_sets(0.07) == _n_sets(0.08) == _n_sets(mid) - 1
    assert _n_sets(lo - 2e-4) == _n_sets(lo + 2e-4) - 1
    assert _n_sets(hi + 2e-4) == _n_sets(hi - 2e-4) - 1


def test_edges_and_stability_along_the_branch_match_find_equilibria(i1i3_sweep):
    prob, branches = i1i3_sweep
    checked = 0
    for b in branches:
        for i in np.linspace(5, b.x_bml.size - 5, 4).astype(int):
            if not b.edge[i] or abs(b.slope[i]) < 1e-3:  # a root inside an exactly-zero plateau (Act = 0) is no edge
                continue
            a13 = float(b.value[i])
            eq = find_equilibria(0.0, a13, P)
            x_m = REST + b.x_bml[i] * BML
            matches = [g for e in eq for g in e.edges if g.branch == b.branch and abs(g.x_m - x_m) < 1e-9]
            assert matches, (b.branch, a13, b.x_bml[i])
            assert matches[0].attracting == bool(b.attracting[i])
            assert matches[0].side == b.side[i]
            ev = edge_eigenvalues(prob, b, i)
            assert ev["attracting"] == bool(b.attracting[i])
            checked += 1
    assert checked >= 6


def test_continuation_in_a_parameter_by_name():
    """A fold in I1/I3's maximal force at fixed Act_I1I3 = 0.3: the set count differs either side of it."""
    prob = ContinuationProblem("i1i3_max_force", act_i2=0.0, act_i1i3=0.3)
    f0 = P["i1i3_max_force"]
    branches = continue_equilibria(prob, (0.1 * f0, 2.0 * f0), seeds=3)
    folds = _folds(branches)
    assert folds
    f = folds[-1]
    below = len(find_equilibria(0.0, 0.3, P.replace(i1i3_max_force=f.value * (1 - 1e-3))))
    above = len(find_equilibria(0.0, 0.3, P.replace(i1i3_max_force=f.value * (1 + 1e-3))))
    assert below != above


def test_fold_curve_points_are_folds_of_the_one_parameter_problem(i1i3_sweep):
    """Two-parameter continuation of the I1/I3 fold in Act_I2: at a point of the fold curve the
    one-parameter continuation in Act_I1I3 (with I2 at that value) has a fold there."""
    prob, branches = i1i3_sweep
    fold = [f for f in _folds(branches) if f.branch == "protraction"][0]
    curve = continue_fold(prob, fold, "act_i2", (0.0, 0.1))
    assert curve.second_value.max() > 0.05
    k = int(np.argmin(abs(curve.second_value - 0.05)))
    a2 = float(curve.second_value[k])
    other = ContinuationProblem("act_i1i3", act_i2=a2, act_i1i3=0.0)
    folds = _folds(continue_equilibria(other, (max(curve.value[k] - 0.05, 0.0), min(curve.value[k] + 0.05, 1.0)), seeds=3))
    near = [f for f in folds if f.branch == "protraction"]
    assert near and min(abs(f.value - curve.value[k]) for f in near) < 1e-6


def test_bad_input():
    with pytest.raises(InputError, match="did you mean"):
        ContinuationProblem("i1i3_max_forc")
    with pytest.raises(InputError, match="increasing"):
        continue_equilibria(ContinuationProblem("act_i2"), (0.5, 0.2))
    with pytest.raises(InputError, match="I2 activation"):
        ContinuationProblem("act_i1i3", act_i2=1.5)


def test_cli_continue_writes_json_and_figure(tmp_path, capsys):
    out = tmp_path / "cont"
    code, stdout, err = run_cli(["continue", "--parameter", "act_i2", "--range", "0,1", "--i1i3", "0.25", "--out", str(out)], capsys)
    assert code == 0, err
    rep = json.loads((out / "continuation.json").read_text())
    assert (out / "continuation.png").stat().st_size > 0
    # measured: I2 at Act_I1I3 = 0.25 removes the retracted point and the unstable point (folds at 0.4275 and 0.4588)
    values = sorted(f["value"] for f in rep["folds"])
    assert len(values) == 2 and values[0] == pytest.approx(0.42752, abs=1e-4) and values[1] == pytest.approx(0.45877, abs=1e-4)
    assert "folds in act_i2" in stdout


def test_cli_continue_bad_parameter_is_one_line_and_writes_nothing(tmp_path, capsys):
    out = tmp_path / "cont"
    code, _, err = run_cli(["continue", "--parameter", "hinge_A1", "--range", "0,1", "--out", str(out)], capsys)
    assert code == 2
    assert len(err.strip().splitlines()) == 1 and "hinge_A1" in err
    assert not out.exists()


def test_the_compiled_residual_is_net_force_of_the_evaluated_parameters():
    """The continuation's residual (the parameters handed over as an array) equals
    dynamics.net_force with :meth:`ContinuationProblem.evaluate`'s record, bit for bit, with a
    continued parameter and a second one changed; a changed value does not leak into the base."""
    from buccalmass.analysis import continuation as C
    from buccalmass.dynamics import net_force

    prob = C.ContinuationProblem("hinge_e1", act_i2=0.5, act_i1i3=0.3)
    cases = [(3.0, ("i2_max_force", 0.45)), (7.5, None), (2.0, ("act_i1i3", 0.8))]
    for lam, other in cases + cases[:1]:
        rec, a2, a13 = prob.evaluate(lam, other)
        for branch, w in (("protraction", 1.0), ("retraction", 0.0)):
            for x_bml in (-0.05, 0.2, 0.45):
                x = rec.rest_position + x_bml * rec.buccal_mass_length
                assert C._force(prob, branch, x_bml, lam, other) == net_force(x, 0.0, a2, a13, 0.0, w, rec)
    assert prob._row["i2_max_force"][0] == prob.base.i2_max_force == Parameters.default().record.i2_max_force
