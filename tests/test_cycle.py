"""The closed-loop cycle as a hybrid system (buccalmass.control.floquet).

Independent references: the package's compiled closed-loop engine
(buccalmass.control.simulate_closed_loop, its own integrator and event locator) for periods and
the response to a load; finite differences of this module's own nonlinear runs (no variational
equations, no saltation matrices) for the monodromy and the phase response.  Tolerances are the
issue's targets (period 1e-6 relative, trivial multiplier 1e-6, dT/dload slope 2 %).
"""

import json
import math

import numpy as np
import pytest

from buccalmass.control import simulate_closed_loop
from buccalmass.control.cycles import periods_from_events
from buccalmass.control.floquet import HybridLoop, cycle_report, period_sensitivity, periodic_orbit, phase_response
from buccalmass.control.spec import Load, compile_controller, load_controller
from buccalmass.errors import InputError

from cli_helpers import run_cli


def engine_period(controller, *, load=None, duration=200.0, rtol=1e-11):
    """The period [s] of a long run of the compiled engine (onset to onset of I2's drive): the mean
    of the last 4 complete cycles.  200 s: the slowest transient decays by the second multiplier
    (~0.5) per cycle, so after ~40 cycles the periods agree to the engine's event-time error."""
    ds = simulate_closed_loop(controller, duration=duration, rtol=rtol, summary_only=True, load=load, on_failure="raise")
    cc = compile_controller(load_controller(controller), load)
    periods = periods_from_events(cc, ds["event_time_s"].values, ds["event_neuron"].values, ds["event_value"].values,
                                  ds["n_events"].values, duration)[0]
    last = periods[-4:]
    assert np.ptp(last) < 1e-6 * last.mean()  # settled
    return float(last.mean())


def static_load(force_n):
    """A static force F x g [N] (the Chiel lab's kinetic-model load with its ramp complete)."""
    return Load("static", "ramp", force_n=force_n, ramp_start_s=0.0, ramp_end_s=1e-9)


@pytest.fixture(scope="module")
def swallow():
    return periodic_orbit(HybridLoop("reduced-swallow"))


@pytest.fixture(scope="module")
def boolean_swallow():
    return periodic_orbit(HybridLoop("boolean-swallow"), transient_cycles=4)


def test_period_equals_a_long_engine_run(swallow):
    assert swallow.period_s == pytest.approx(engine_period("reduced-swallow"), rel=1e-6)


def test_period_with_a_timer_and_the_grasp_equals_a_long_engine_run(boolean_swallow):
    """The Boolean circuit: a clock state (B40/B30's 3-s window) and comparators on the grasp state."""
    assert boolean_swallow.loop.n_clk == 1
    assert boolean_swallow.period_s == pytest.approx(engine_period("boolean-swallow"), rel=1e-6)


@pytest.mark.parametrize("controller, load", [("boolean-swallow", None), ("reduced-swallow", "seaweed")])
def test_engine_transient_starts_the_shooting_in_the_state_and_mode_of_this_integrator(controller, load):
    """The start rebuilt from the compiled engine's state and event log (the controller's mode:
    neurons, clocks, comparators with hysteresis, the hinge's mode, the seaweed held) is one from
    which shooting converges onto the cycle found with the whole transient in floquet's own
    integrator: the same section, controller state and multipliers, the period to 1e-9 (both
    Newton-converged to 1e-10 in the scaled state; measured 2e-10 for boolean-swallow)."""
    from buccalmass.control.floquet import engine_transient

    loop = HybridLoop(controller, load=load)
    start = engine_transient(loop, loop.magnitude0, 4, 120.0)
    assert start is not None  # the mode was determined (else periodic_orbit falls back to its own transient)
    fast = periodic_orbit(loop, transient_cycles=4)
    own = periodic_orbit(HybridLoop(controller, load=load), transient_cycles=4, engine=False)
    assert fast.extras["t_start"] > 60.0  # started from the engine's state late in its run, not from rest
    assert fast.section["event"] == own.section["event"] and fast.mode0.key() == own.mode0.key()
    assert fast.period_s == pytest.approx(own.period_s, rel=1e-9)
    np.testing.assert_allclose(np.abs(fast.multipliers[:3]), np.abs(own.multipliers[:3]), rtol=1e-5, atol=1e-7)


@pytest.mark.parametrize("which", ["swallow", "boolean_swallow"])
def test_one_multiplier_is_one_the_others_inside_the_unit_circle(which, request):
    cyc = request.getfixturevalue(which)
    mu = cyc.multipliers
    assert np.min(np.abs(mu - 1.0)) < 1e-6
    rest = np.sort(np.abs(mu))[:-1]
    assert np.all(rest < 1.0)
    assert rest.max() > 0.1  # a nontrivial, slow transient (measured 0.46 and 0.49): not a degenerate matrix


def test_monodromy_eigenvector_of_one_is_the_flow(swallow):
    loop = swallow.loop
    m = loop.n_phys
    f = loop.field(swallow.u0, swallow.mode0)[:m]
    assert np.allclose(swallow.monodromy @ f, f, rtol=0, atol=1e-6 * np.linalg.norm(f))


def test_return_map_jacobian_matches_finite_differences_of_runs(swallow):
    """DP (variational equations + saltation matrices at the 8 events of the cycle) against
    finite differences of the nonlinear return map, each column from two runs."""
    loop = swallow.loop
    m = loop.n_phys
    t0 = swallow.extras["t_start"]
    key, kind = swallow.extras["key0"], swallow.section["event"]

    def P(u):
        def ret(ev):
            return ev.kind == kind and ev.mode_before.key() == key and ev.drive_after[0] > 0
        mode = swallow.mode0.copy()
        mode.mech = loop.mech_mode(u, mode)
        out = loop.run(t0, u, mode, swallow.last_change0 + t0, t_max=t0 + 30, stop=ret)
        assert out["stopped"]
        return out["u"][:m]

    DP = swallow.return_jacobian[:m, :m]
    for j in range(m):
        h = 1e-5 * loop.scale[j]
        e = np.zeros(loop.n)
        e[j] = h
        if j == 0:  # X: the start sits just past the section; a step back across it would be a new event
            col = (P(swallow.u0) - P(swallow.u0 - e)) / h
        else:
            col = (P(swallow.u0 + e) - P(swallow.u0 - e)) / (2 * h)
        scale = loop.scale[:m] / loop.scale[j]
        assert np.max(np.abs((col - DP[:, j]) / scale)) < 2e-3 * max(1.0, np.max(np.abs(DP[:, j] / scale))), j
    # and the nontrivial multipliers are DP's eigenvalues (DP has 0 where the monodromy has 1)
    ev = np.sort(np.abs(np.linalg.eigvals(DP)))[::-1]
    assert np.allclose(ev[: m - 1], np.sort(np.abs(swallow.multipliers))[::-1][1:m], atol=1e-6)


def test_dperiod_dload_matches_brute_force_as_the_load_goes_to_zero(swallow):
    """dT/dF of a static load F x g: the engine's periods at F = 4, 2, 1 mN give slopes whose
    Richardson extrapolation to F -> 0 lies within 2 % of the prediction, and the raw slopes
    approach it as F shrinks."""
    pred = period_sensitivity(swallow)["dperiod_deps"]
    T0 = engine_period("reduced-swallow")
    forces = [4e-3, 2e-3, 1e-3]
    slopes = [(engine_period("reduced-swallow", load=static_load(F)) - T0) / F for F in forces]
    errors = [abs(s - pred) for s in slopes]
    assert errors[2] < errors[1] < errors[0]
    richardson = 2 * slopes[2] - slopes[1]
    assert richardson == pytest.approx(pred, rel=0.02)


def test_loaded_cycle_equals_the_engine_with_the_same_load():
    """The full (nonlinear) response: the cycle shot with a 50 mN static load and with the
    built-in tethered seaweed equals the engine's loaded period."""
    cyc = periodic_orbit(HybridLoop("reduced-swallow", load_n=0.05))
    assert cyc.period_s == pytest.approx(engine_period("reduced-swallow", load=static_load(0.05)), rel=1e-6)
    from buccalmass.control.spec import load_load

    cyc = periodic_orbit(HybridLoop("reduced-swallow", load="seaweed"))
    assert cyc.period_s == pytest.approx(engine_period("reduced-swallow", load=load_load("seaweed")), rel=1e-6)


def test_adjoint_returns_to_its_start_after_one_period(swallow):
    """The backward adjoint over a whole period (8 jumps S^T) maps z(0) onto itself: the PRC is
    periodic, and z . f = 1 all along (phase advances one second per second)."""
    prc = phase_response(swallow, 40)
    assert np.allclose(prc["z"][0], prc["z0"], rtol=1e-5, atol=1e-6 * np.max(np.abs(prc["z0"])))
    loop = swallow.loop
    t0 = swallow.extras["t_start"]
    for i in range(0, 40, 7):
        t = prc["t_s"][i] + t0
        seg = next(s for s in swallow.segments if s[0] <= t < s[1])
        u = seg[2](t)[: loop.n]
        assert float(prc["z"][i] @ loop.field(u, seg[3])[: loop.n_phys]) == pytest.approx(1.0, abs=1e-5)


@pytest.mark.slow
def test_prc_matches_brief_perturbations_at_20_phases(swallow):
    """A kick of X by +-1 um at 20 phases; the asymptotic phase shift after 10 cycles (central
    difference of the two kicks) against z_X(t) x 1 um."""
    loop = swallow.loop
    t0 = swallow.extras["t_start"]
    T = swallow.period_s
    prc = phase_response(swallow, 20)
    key, kind = swallow.extras["key0"], swallow.section["event"]
    ncyc = 10

    def section_time_after(t, u, mode, lc):
        count = [0]

        def ret(ev):
            if ev.kind == kind and ev.mode_before.key() == key and ev.drive_after[0] > 0:
                count[0] += 1
            return count[0] >= ncyc
        out = loop.run(t, u, mode, lc, t_max=t + (ncyc + 2) * T, stop=ret)
        assert out["stopped"]
        return out["t"]

    worst = 0.0
    for i, t_rel in enumerate(prc["t_s"]):
        t = t0 + t_rel
        k = next(j for j, s in enumerate(swallow.segments) if s[0] <= t < s[1])
        ta, tb, sol, mode = swallow.segments[k]
        u = sol(t)[: loop.n].copy()
        lc = swallow.last_change0 + t0
        shifts = []
        for sgn in (1.0, -1.0):
            v = u.copy()
            v[0] += sgn * 1e-6
            md = mode.copy()
            md.mech = loop.mech_mode(v, md)
            shifts.append(t0 + ncyc * T - section_time_after(t, v, md, lc))  # advance [s]
        measured = 0.5 * (shifts[0] - shifts[1])
        predicted = prc["z"][i, 0] * 1e-6
        worst = max(worst, abs(measured - predicted) / max(abs(predicted), 1e-6))
        assert measured == pytest.approx(predicted, rel=0.05, abs=2e-6), (i, t_rel)


def test_report_has_the_issue_outputs(swallow):
    rep = cycle_report(swallow, n_samples=20)
    json.dumps(rep)
    assert rep["period_s"] == swallow.period_s
    assert all(len(z) == 2 for z in rep["multipliers"])
    assert math.isfinite(rep["dperiod_dload_s_per_n"])
    assert rep["section"]["event"] == "comparator:x_rest"
    assert rep["behaviour"] == "swallow"
    # the durations add up: I2's burst and I1/I3's partition the reduced controller's cycle (no quiet phase in a swallow)
    d = rep["durations_s"]
    assert d["i2_burst_s"] + d["i1i3_burst_s"] == pytest.approx(d["period_s"], rel=1e-12)


def test_bad_input():
    with pytest.raises(InputError, match="breaks"):
        HybridLoop("reduced-swallow", load="seaweed-breakable")
    with pytest.raises(InputError, match="no comparator"):
        HybridLoop("reduced-swallow", thresholds={"x_onn": 0.2})
    with pytest.raises(InputError, match="load magnitude"):
        HybridLoop("reduced-swallow", load_n=-1.0)


def test_cli_cycle_writes_json_and_figure(tmp_path, capsys):
    out = tmp_path / "cyc"
    code, stdout, err = run_cli(["cycle", "--controller", "reduced-swallow", "--out", str(out), "--prc-samples", "20"], capsys)
    assert code == 0, err
    rep = json.loads((out / "cycle.json").read_text())
    assert {"period_s", "multipliers", "dperiod_dload_s_per_n", "section"} <= set(rep)
    assert (out / "cycle.png").stat().st_size > 0
    assert "period" in stdout


def test_cli_cycle_continued_in_the_load_writes_the_branch(tmp_path, capsys):
    """--continue load: branch.json's rows start at the first value and stay in the range, every
    point a stable swallow (the reduced swallow's dT/dload is smooth over 0-20 mN: measured), and
    branch.png is written beside cycle.json, cycle.png (one atomic folder)."""
    out = tmp_path / "br"
    code, stdout, err = run_cli(["cycle", "--controller", "reduced-swallow", "--out", str(out), "--prc-samples", "10",
                                 "--continue", "load", "--values", "0:0.02:3"], capsys)
    assert code == 0, err
    branch = json.loads((out / "branch.json").read_text())
    rows = branch["rows"]
    assert branch["parameter"] == "load" and rows[0]["value"] == 0.0
    assert all(r["status"] == "ok" and r["stable"] and r["behaviour"] == "swallow" for r in rows)
    assert all(0.0 <= r["value"] <= 0.02 + 0.011 for r in rows)  # the last point may step past HI by at most one step
    assert sorted(p.name for p in out.iterdir()) == ["branch.json", "branch.png", "cycle.json", "cycle.png"]


def test_cli_cycle_bad_controller_is_one_line_and_writes_nothing(tmp_path, capsys):
    out = tmp_path / "cyc"
    code, _, err = run_cli(["cycle", "--controller", "reduced-swalow", "--out", str(out)], capsys)
    assert code == 2 and len(err.strip().splitlines()) == 1 and "reduced-swalow" in err
    assert not out.exists()


@pytest.mark.slow
@pytest.mark.parametrize("controller", ["reduced-bite", "boolean-bite", "boolean-reject"])
def test_the_other_built_in_controllers(controller):
    """Period against a long engine run (1e-6 relative), one multiplier 1 (1e-6), the rest inside the unit circle."""
    cyc = periodic_orbit(HybridLoop(controller), transient_cycles=4)
    assert cyc.period_s == pytest.approx(engine_period(controller, duration=300.0), rel=1e-6)
    assert np.min(np.abs(cyc.multipliers - 1.0)) < 1e-6
    assert np.all(np.sort(np.abs(cyc.multipliers))[:-1] < 1.0)


@pytest.mark.slow
def test_arclength_continuation_turns_around_a_fold_of_cycles():
    """The reduced swallow continued in x_on from 0.15645 BML up: the stable swallow's second
    multiplier rises to 1 where x_on reaches its largest value on the branch, a fold of cycles
    (measured at 0.156469 BML; the bite/swallow edge of docs/control.md's batch, whose members at
    x_on 0.1559 and 0.1562 are the sensitive ones), and the branch turns back onto an unstable
    cycle (a multiplier outside the unit circle) whose period keeps growing.  Natural-parameter
    shooting just past the fold finds no cycle: there is none with this section sequence there."""
    from buccalmass.control.floquet import continue_cycle
    from buccalmass.control.orbit import nontrivial_multipliers
    from buccalmass.errors import SolverError

    rows = continue_cycle("reduced-swallow", np.linspace(0.15645, 0.1566, 5), parameter="x_on", max_points=14)
    ok = [r for r in rows if r["status"] == "ok"]
    values = np.array([r["value"] for r in ok])
    periods = np.array([r["period_s"] for r in ok])
    folds = [i for i, r in enumerate(ok) if "fold" in r.get("change", "")]
    assert len(folds) == 1
    k = folds[0]
    fold = ok[k]["fold_value"]
    assert values.max() == pytest.approx(fold, abs=2e-6)  # the parabola's top: within the points' spacing near the fold
    assert 0.15646 < fold < 0.15648  # measured 0.156469 (this code)
    assert values.max() - values[-1] > 1e-7  # turned around (the corrected points' lam is fixed to ~1e-9)
    assert np.all(np.diff(periods) > 0)  # the period grows monotonically through the fold (a smooth branch in arclength)
    second = [float(np.max(np.abs(nontrivial_multipliers([complex(*z) for z in r["multipliers"]])))) for r in ok]
    assert second[0] < 1.0 and second[-1] > 1.0  # stable before, unstable after
    assert ok[0]["stable"] and not ok[-1]["stable"]
    assert any("stability lost" in r.get("change", "") for r in ok)
    assert all(r["behaviour"] == "swallow" for r in ok)
    with pytest.raises(SolverError):
        periodic_orbit(HybridLoop("reduced-swallow", thresholds={"x_on": 0.1565}), max_newton=6)


def test_arclength_points_are_cycles():
    """Each point of a pseudo-arclength branch in the load's magnitude is the cycle that shooting
    finds at that magnitude (period to 1e-8 relative, both Newton-converged at rtol 1e-10), and
    the branch's parameter moves monotonically where there is no fold."""
    from buccalmass.control.floquet import continue_cycle

    rows = continue_cycle("reduced-swallow", [0.0, 0.02, 0.04], parameter="load", max_points=3)
    assert [r["status"] for r in rows] == ["ok"] * 3
    values = [r["value"] for r in rows]
    assert values[0] == 0.0 and np.all(np.diff(values) > 0)
    for r in rows[1:]:
        cyc = periodic_orbit(HybridLoop("reduced-swallow", load_n=r["value"]))
        assert r["period_s"] == pytest.approx(cyc.period_s, rel=1e-8)


def test_rejection_is_told_from_a_bite():
    """boolean-reject's cycle is a rejection (the grasper closes at the start of protraction:
    control.cycles.classify_cycle, the package's one classification, whose threshold was fixed on
    60-s engine runs of the built-ins), boolean-bite's a bite."""
    from buccalmass.control.floquet import behaviour

    assert behaviour(periodic_orbit(HybridLoop("boolean-reject"), transient_cycles=4))["behaviour"] == "rejection"
    assert behaviour(periodic_orbit(HybridLoop("boolean-bite"), transient_cycles=4))["behaviour"] == "bite"


def test_isrc_matches_the_shape_change_of_a_slightly_loaded_cycle(swallow):
    """The iSRC (uniform rescaling) against (X_eps(theta T_eps) - X_0(theta T_0)) / eps of a cycle
    shot with a 0.1 mN static load, at phases more than 2 % of the period from any event (the
    uniform rescaling is exact only between events whose times shift with the period)."""
    from buccalmass.control.floquet import orbit_samples

    rep = cycle_report(swallow, n_samples=20)
    eps = 1e-4
    loaded = periodic_orbit(HybridLoop("reduced-swallow", load_n=eps))
    x0 = orbit_samples(swallow, 400)["u"][:, 0]
    x1 = orbit_samples(loaded, 400)["u"][:, 0]
    brute = (x1 - x0) / eps
    pred = np.asarray(rep["isrc"]["dx_deps_m_per_n"])
    theta = np.arange(400) / 400
    t0, T = swallow.extras["t_start"], swallow.period_s
    events = np.array([(e.time_s - t0) / T for e in swallow.events] + [0.0])
    away = np.min(np.abs(theta[:, None] - events[None, :]), axis=1) > 0.02
    assert away.sum() > 200
    scale = np.max(np.abs(pred[away]))
    assert np.max(np.abs(brute[away] - pred[away])) < 0.03 * scale
