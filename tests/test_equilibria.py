"""Equilibria at constant activation (paper Fig 7 caption and Discussion)."""

import json
import math

import numpy as np
import pytest

from buccalmass.analysis import equilibria as E
from buccalmass.analysis import equilibria_report as R
from buccalmass.analysis import settling as S
from buccalmass.analysis import equilibrium_figures as F
from buccalmass.commands.equilibria import format_equilibria_report
from buccalmass.errors import InputError
from buccalmass.params import Parameters

PARAMS = Parameters.default()
P = PARAMS.record
A2_MAX, A13_MAX = E.maximal_activations(P)


def test_maximal_activation_is_8s_at_20hz():
    # paper Results (Fig 4c): "after 8 s of maximal activation (i.e., an input frequency of 20 Hz)"
    assert A2_MAX == pytest.approx(0.76, abs=0.01)
    assert A13_MAX == pytest.approx(0.80, abs=0.01)


def _bml(x):
    return (x - P.rest_position) / P.buccal_mass_length


def test_fig7a_rest_is_a_zone_of_neutral_stability():
    # paper Fig 7a / Discussion: "the passive forces ... create a zone of neutral stability"
    eq = E.find_equilibria(0.0, 0.0, P)
    assert len(eq) == 1
    zone = eq[0]
    assert zone.kind == "zone" and zone.stability == "neutral"
    assert _bml(zone.lo_m) <= 1e-9 <= _bml(zone.hi_m)  # rest lies in it
    assert _bml(zone.hi_m) - _bml(zone.lo_m) > 0.05


@pytest.mark.parametrize("act", [A2_MAX, 1.0])
def test_fig7b_i2_maximal_one_stable_equilibrium_at_most_045(act):
    # paper Fig 7b / Discussion: one stable equilibrium, "to a maximum of 0.45 BML from rest"
    eq = E.find_equilibria(act, 0.0, P)
    assert len(eq) == 1 and eq[0].attracting
    reached = S.settle(0.0, act, 0.0, P)  # from rest, the sphere protracts onto the set's posterior edge
    assert reached == pytest.approx(_bml(eq[0].lo_m), abs=1e-3)
    if act == A2_MAX:
        assert _bml(eq[0].lo_m) == pytest.approx(0.45, abs=0.01)


@pytest.mark.parametrize("act", [A13_MAX, 1.0])
def test_fig7c_i1i3_maximal_unstable_between_two_stable(act):
    # paper Fig 7c: "an unstable equilibrium point and two stable equilibrium points"
    eq = E.find_equilibria(0.0, act, P)
    assert [e.stability for e in eq] == ["stable", "unstable", "stable"]
    assert all(e.kind == "point" for e in eq)
    lo, mid, hi = (_bml(e.position_m) for e in eq)
    assert lo < 0.0 < mid < hi
    assert hi > 0.54  # the protracted state is bite-sized (0.56 +- 0.02, paper Results)


@pytest.mark.parametrize("acts", [(0.0, 0.0), (A2_MAX, 0.0), (0.0, A13_MAX), (0.5, 0.5), (0.3, 0.8)])
def test_stable_equilibria_are_long_time_limits_and_unstable_ones_separate(acts):
    eq = E.find_equilibria(*acts, P)
    assert any(e.attracting for e in eq)  # the loop below has something to check
    for k, e in enumerate(eq):
        lo, hi = _bml(e.lo_m), _bml(e.hi_m)
        if e.attracting:
            for x0 in (lo - 0.02, hi + 0.02):
                assert lo - 1e-3 <= S.settle(x0, *acts, P) <= hi + 1e-3
        elif e.stability == "unstable":
            below = S.settle(lo - 0.005, *acts, P)
            above = S.settle(hi + 0.005, *acts, P)
            prev, nxt = eq[k - 1], eq[k + 1]
            assert _bml(prev.lo_m) - 1e-3 <= below <= _bml(prev.hi_m) + 1e-3
            assert _bml(nxt.lo_m) - 1e-3 <= above <= _bml(nxt.hi_m) + 1e-3


def test_linearisation_signs():
    # at the I1/I3 unstable point both edges are saddles, at the stable ones all eigenvalues < 0
    eq = E.find_equilibria(0.0, A13_MAX, P)
    for e in eq:
        for g in e.edges:
            re = np.real(g.eigenvalues)
            if e.stability == "stable":
                assert np.all(re < 0) and g.force_slope_n_m < 0
            else:
                assert np.max(re) > 0 and g.force_slope_n_m > 0
            assert g.velocity_slope_n_s_m < 0  # dissipation


def test_linearise_compiled_terms_are_the_finite_differences_of_net_force():
    """The compiled edge terms (one call from Python) are the finite differences of
    dynamics.net_force that define them (docs/equilibria.md), bit for bit: h = 1e-7 m and
    1e-7 m/s, central and one-sided, on both branches."""
    from buccalmass.dynamics import net_force

    p = Parameters.default().record
    for k, (a2, a13) in enumerate(((0.4, 0.6), (0.9, 0.0), (0.0, 1.0))):
        x = p.rest_position + 0.002 * k
        for branch, w, sgn in (("protraction", 1.0, 1.0), ("retraction", 0.0, -1.0)):
            f = lambda x_, v_: net_force(x_, v_, a2, a13, 0.0, w, p)  # noqa: E731
            f0 = f(x, 0.0)
            for outward in (None, 1.0, -1.0):
                lin = E.linearise(x, a2, a13, branch, outward=outward)
                fx = (f(x + 1e-7, 0.0) - f(x - 1e-7, 0.0)) / 2e-7 if outward is None else (f(x + outward * 1e-7, 0.0) - f0) / (outward * 1e-7)
                assert lin.force_slope_n_m == fx
                assert lin.velocity_slope_n_s_m == (f(x, sgn * 1e-7) - f0) / (sgn * 1e-7)


def test_basin_boundary_against_simulation():
    xb = S.basin_boundary(A13_MAX, P)
    unstable = [e for e in E.find_equilibria(0.0, A13_MAX, P) if e.stability == "unstable"][0]
    assert _bml(unstable.lo_m) <= xb <= _bml(unstable.hi_m) + 1e-12
    assert S.settle(xb + 0.002, 0.0, A13_MAX, P) > 0.5
    assert S.settle(_bml(unstable.lo_m) - 0.002, 0.0, A13_MAX, P) < 0.0


def test_report_is_json_and_summary_entries():
    rep = R.equilibria_report(0.0, A13_MAX, P)
    json.dumps(rep)
    assert len(rep["equilibria"]) == 3
    text = format_equilibria_report(rep)
    assert "unstable" in text and "BML" in text
    s = F.fig7_summary(P)
    json.dumps(s)
    assert isinstance(s["eq_rest_zone_bml"][0]["position_bml"], list)
    assert s["eq_rest_zone_bml"][0]["stability"] == "neutral"
    assert [e["stability"] for e in s["eq_i1i3_max_bml"]] == ["stable", "unstable", "stable"]


def test_bifurcation_has_folds():
    ds = F.bifurcation(P, sweep="i2", levels=(0.5,), n=41, resolution=401)
    assert ds.sizes["fold"] >= 1
    assert set(np.unique(ds["stability"].values)) <= set(E.STABILITIES)


@pytest.mark.parametrize("bad", [-0.1, 1.5, math.nan, "0.5", None, True])
def test_bad_activation(bad):
    with pytest.raises(InputError, match="activation"):
        E.find_equilibria(bad, 0.0)
    with pytest.raises(InputError, match="activation"):
        R.equilibria_report(0.0, bad)


def test_plots_return_figures():
    from matplotlib.figure import Figure

    from buccalmass.plotting.bifurcation import plot_bifurcation
    from buccalmass.plotting.fig7 import plot_fig7

    data = F.fig7(P, starts_bml=(-0.1, 0.3), duration=2.0, curve_points=51)
    assert isinstance(plot_fig7(data), Figure)
    ds = F.bifurcation(P, sweep="i1i3", levels=(0.0,), n=5, resolution=201)
    assert isinstance(plot_bifurcation(ds), Figure)


def test_fig7b_reached_from_rest_first_then_the_zone():
    from buccalmass.analysis.equilibria import maximal_activations
    from buccalmass.analysis.equilibria_report import equilibria_report
    from buccalmass.commands.equilibria import format_equilibria_report

    a2, _ = maximal_activations()
    report = equilibria_report(a2, 0.0)
    assert report["reached_from_rest_bml"] == pytest.approx(0.45, abs=0.005)  # paper Fig 7b / 4c: 0.45 BML
    zone = report["equilibria"][0]
    assert zone["kind"] == "zone" and zone["lo_bml"] == pytest.approx(report["reached_from_rest_bml"], abs=1e-3)
    lines = format_equilibria_report(report).splitlines()
    reached = next(k for k, line in enumerate(lines) if "reached from rest" in line)
    zone_line = next(k for k, line in enumerate(lines) if line.strip().startswith("1. zone"))
    edge = next(k for k, line in enumerate(lines) if "stops at its posterior edge" in line)
    assert reached < zone_line < edge  # the point reached from rest first, then the zone and where the run stops in it


def _scipy_held_run(x0_bml, act_i2, act_i1i3, maxwell_force, duration):
    """Independent path: SciPy's RK45 on the model's quasi-static right-hand side with the holding
    inputs of eq 6b (da/dt = 0 at the held activation), not the compiled solver."""
    from scipy.integrate import solve_ivp

    from buccalmass.dynamics import held_state, holding_inputs, rhs_quasi_static_at

    y0 = held_state(P.rest_position + x0_bml * P.buccal_mass_length, act_i2, act_i1i3, maxwell_force, P)
    u2, u13 = holding_inputs(act_i2, act_i1i3, P)
    row = np.array([P]).view(np.ndarray)  # one-element parameter array, as rhs_quasi_static_at takes it
    sol = solve_ivp(lambda t, y: rhs_quasi_static_at(y, u2, u13, row), (0.0, duration), y0, method="RK45", rtol=1e-8,
                    atol=[1e-10, 1.0, 1e-12, 1e-12, 1e-8], max_step=0.05)
    assert sol.status == 0
    return _bml(sol.y[0, -1])


def test_settle_many_agrees_with_an_independent_integrator():
    # held_runs (compiled Dormand-Prince, eq 6b frozen by an infinite time constant) against SciPy's RK45
    # with the holding inputs; both at rtol 1e-8, so they agree to ~1e-6 BML
    a2, a13 = E.maximal_activations()
    cases = [(0.0, a2, 0.0, 0.0), (0.2, 0.0, a13, 0.0), (0.3, 0.3, 0.2, 0.05)]
    batch = S.settle_many(*zip(*cases))
    for (x0, u, w, fm), b in zip(cases, batch):
        assert b == pytest.approx(_scipy_held_run(x0, u, w, fm, 200.0), abs=1e-6)
    assert batch[0] == pytest.approx(0.45, abs=0.005)  # paper Fig 7b: 0.45 BML from rest
    # invariant: the output grid does not change the steps (dense output), so a trajectory's end is the settled position
    run = S.constant_activation_run(0.3, 0.3, 0.2, maxwell_force=0.05, duration=200.0, n_out=20)
    assert run["x_bml"][-1] == pytest.approx(batch[2], abs=1e-9)
