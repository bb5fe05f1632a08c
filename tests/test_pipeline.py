"""The solve pipeline's numerics: the integrator's order, events and pauses, the energy
balance along a run, the summary's plateau rule, and the default run of converted recordings."""

from __future__ import annotations

import math

import numpy as np
import pytest

from buccalmass import dopri
from buccalmass.dynamics import N_STATE, S_A_I2, S_X, activation_inputs, initial_state
from buccalmass.solve import SaveAt, Tolerances, _problem, simulate
from buccalmass.solvers import DOP853, DormandPrince
from buccalmass.stimulus import parse_pulses, square_pulses
from buccalmass.summary import PEAK_TOLERANCE_BML, active_summary, protraction_summary

QS = dict(form="quasi-static")


def test_dopri5_is_fifth_order_on_a_known_solution(params):
    # eq 6b at constant input u is linear in a, independent of the mechanics:
    #   da/dt = (u - k_u a) / tau, k_u = beta + (1 - beta) u
    # so a(t) = a_ss + (a(0) - a_ss) exp(-k_u t / tau), a_ss = u / k_u (independent derivation).
    # The step integrates it inside the model's whole work vector; with fixed steps h the global
    # error of a 5th-order method falls as h^5.  The step's Python source is called (py_func)
    # with the compiled rates: a cached compiled function called from Python with a compiled
    # function as argument gets a new on-disk cache entry in every process (numba keys it by
    # the dispatcher object), and numba fails to load its own index after eight of them.
    p = params.record
    u2, u13 = activation_inputs(20.0, 0.0, p)
    k_u = p.activation_beta + (1.0 - p.activation_beta) * u2
    a0 = initial_state(p)[S_A_I2]
    end = 2.0  # [s]
    exact = u2 / k_u + (a0 - u2 / k_u) * math.exp(-k_u * end / p.activation_time_constant)
    atol = np.ones(dopri.N_WORK)
    errors = []
    for n in (8, 16, 32, 64):
        h = end / n
        y = np.zeros(dopri.N_WORK)
        y[:N_STATE] = initial_state(p)
        k = np.empty((7, dopri.N_WORK))
        ys, yn = np.empty(dopri.N_WORK), np.empty(dopri.N_WORK)
        dopri._rates(0.0, y, (u2, u13, p), k[0])
        for i in range(n):
            dopri._step.py_func(dopri._rates, (u2, u13, p), i * h, y, h, k, ys, yn, dopri.N_WORK, dopri.N_CONTROLLED, 1e-6, atol)
            y[:] = yn
            k[0] = k[6]
        errors.append(abs(y[S_A_I2] - exact))
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all(np.abs(orders - 5.0) < 0.3), orders  # Hairer et al. II.5: DOPRI5 is of order 5


def test_pauses_do_not_change_the_steps():
    # a progress callback makes the compiled solver pause 50 times; the integrator's whole
    # state is carried, so the result is bitwise the same
    stim = parse_pulses("i2=20@0-5;i1i3=20@3-8.5")
    calls = []
    plain = simulate(stim, **QS)
    paused = simulate(stim, **QS, progress=lambda done, total: calls.append((done, total)))
    np.testing.assert_array_equal(plain.x_m.values, paused.x_m.values)
    assert int(plain.steps) == int(paused.steps) and float(plain.i1i3_active_time_s) == float(paused.i1i3_active_time_s)
    assert calls[-1] == (50, 50) and len(calls) == 50


def test_state_event_is_located_and_the_integration_restarts_there(params):
    # a controller-like input: I2 is switched off when the sphere crosses 0.3 BML forwards
    duration, level_bml = 8.0, 0.3
    level = params["rest_position"] + level_bml * params["buccal_mass_length"]  # [m]
    solver, tol = DormandPrince(), Tolerances(1e-8)
    problem = _problem([parse_pulses("i2=20@0-8")], [params], "quasi-static", solver, tol, SaveAt(), duration, None)
    seen = {}

    def i2_off(t, y, inputs):
        seen["y"] = y
        return np.array([0.0, t, duration]), np.array([20.0, 0.0]), np.array([0.0, 0.0])

    raw, times = solver.solve_with_events(problem, 0, (S_X, level, +1), i2_off)
    assert raw.status.tolist() == ["ok"] and len(times) == 1
    t_event = times[0]
    assert abs(seen["y"][S_X] - level) < 1e-11  # located to 1e-10 s at ~1 mm/s
    # the crossing time of a tight open-loop reference (linear interpolation on 0.1-ms samples)
    ref = simulate(parse_pulses("i2=20@0-8"), params, form="quasi-static", solver=DOP853(), tolerances=Tolerances(1e-11),
                   save=SaveAt(dt=1e-4), duration=duration)
    x, t = ref.x_m.values, ref.time.values
    i = int(np.flatnonzero((x[:-1] < level) & (x[1:] >= level))[0])
    assert t_event == pytest.approx(t[i] + (level - x[i]) / (x[i + 1] - x[i]) * (t[i + 1] - t[i]), abs=1e-6)
    # before the event: the very same steps as the uninterrupted run; after it: the open-loop
    # run with I2 switched off at that time (a breakpoint there), to the tolerances
    before = simulate(parse_pulses("i2=20@0-8"), params, **QS, tolerances=tol, duration=duration)
    after = simulate(square_pulses(i2=[(20.0, 0.0, t_event)]), params, **QS, tolerances=tol, duration=duration)
    x_event = raw.states[0, :, S_X]
    early = problem.time <= t_event
    np.testing.assert_array_equal(x_event[early], before.x_m.values[early])
    # (two discretisations at rtol 1e-8, each with a global error ~1e-7 m: measured from this code,
    # 1.3e-5 BML between them)
    assert np.max(np.abs(x_event - after.x_m.values)) / params["buccal_mass_length"] < 5e-5


def test_energy_balance_along_a_run(params):
    # docs/numerics.md, "Energy balance": in the quasi-static form the axial forces balance at
    # every instant, so the work of the muscles' active elements equals the change of elastic
    # energy (hinge spring, passive muscle, Maxwell spring) plus the dissipation (hinge dashpot
    # E1, Maxwell dashpot c) plus the work of the Maxwell spring's position-dependent
    # stiffness.  The elastic energies are state functions integrated over x independently
    # of the time integration, so the balance holds only if X and F_M were integrated right.
    from scipy.integrate import quad

    from buccalmass.forces import muscle_state
    from buccalmass.hinge import hinge_elastic_force, maxwell_damping, maxwell_stiffness

    p = params.record
    run = simulate(parse_pulses("i2=20@0-6"), params, **QS, tolerances=Tolerances(1e-9), save=SaveAt(dt=1e-4))
    v = run.v_m_s.values
    # the sample at the breakaway can show v ~ 1e-9 m/s and the next v = 0 (the hinge's switch):
    # start where the sphere clearly slides (the balance holds between any two times of the protraction)
    start = int(np.argmax(v > 1e-7))
    stop = start + int(np.argmax(v[start:] <= 0)) if np.any(v[start:] <= 0) else v.size
    sl = slice(start, stop)  # the protraction: hinge on its protraction branch (w = 1)
    t, x, v, fm = run.time.values[sl], run.x_m.values[sl], v[sl], run.maxwell_force_n.values[sl]
    x0 = p.hinge_zero_position

    def passive(xi, a2, a13):
        s = muscle_state(xi, a2, a13, p)
        return s.c_passive_i2 + s.c_passive_i1i3

    c_pass = np.array([passive(xi, a2, a13) for xi, a2, a13 in zip(x, run.act_i2.values[sl], run.act_i1i3.values[sl])])
    f_active = run.f_i2_n.values[sl] + run.f_i1i3_n.values[sl] - c_pass
    s1 = np.array([maxwell_stiffness(xi - x0, 1.0, p) for xi in x])
    ds1 = p.hinge_c2 + 2.0 * p.hinge_c3 * (x - x0)  # d S1/dx of the protraction branch (S1 > 0 here)
    c = np.array([maxwell_damping(xi - x0, 1.0, p) for xi in x])
    trapezoid = getattr(np, "trapezoid", None) or np.trapz  # NumPy 2 renamed trapz; 1.26 is allowed
    work = trapezoid(f_active * v, t)
    elastic_hinge = quad(lambda xi: hinge_elastic_force(xi - x0, 1.0, p), x[0], x[-1], epsabs=0, epsrel=1e-12, limit=200)[0]
    elastic_passive = -quad(lambda xi: passive(xi, 0.0, 0.0), x[0], x[-1], epsabs=0, epsrel=1e-12, limit=200)[0]
    elastic_maxwell = fm[-1] ** 2 / (2 * s1[-1]) - fm[0] ** 2 / (2 * s1[0])
    dissipation = trapezoid(p.hinge_e1 * v**2 + fm**2 / c, t)
    stiffness_work = trapezoid(fm**2 * ds1 * v / (2 * s1**2), t)
    terms = [elastic_hinge, elastic_passive, elastic_maxwell, dissipation, stiffness_work]
    assert t[-1] - t[0] > 3.0 and work > 0
    assert abs(work - sum(terms)) < 1e-6 * sum(abs(x) for x in terms), (work, terms)


def test_plateau_rule_of_the_peak_time():
    # constructed samples (independent of the model): a rise to 0.5 BML at t = 1 s, then a
    # plateau creeping up by less than PEAK_TOLERANCE_BML in all, then a real rise at t = 3 s
    t = np.linspace(0.0, 4.0, 401)
    x = np.where(t < 1.0, 0.5 * t, 0.5 + 0.5 * PEAK_TOLERANCE_BML * (t - 1.0) / 2.0)
    x = np.where(t >= 3.0, 0.5 + 3 * PEAK_TOLERANCE_BML, x)
    f = np.full_like(t, 2.0)  # [N]
    peak, peak_t, impulse = protraction_summary(t, x, f)
    assert peak == pytest.approx(0.5 + 3 * PEAK_TOLERANCE_BML)
    assert peak_t == pytest.approx(3.0)  # the creep does not move it, the rise does
    assert impulse == pytest.approx(2.0 * 3.0)  # constant force up to the peak time
    creep_only = np.minimum(x, 0.5 + 0.5 * PEAK_TOLERANCE_BML)
    peak, peak_t, _ = protraction_summary(t, creep_only, f)
    assert peak == pytest.approx(0.5 + 0.5 * PEAK_TOLERANCE_BML) and peak_t == pytest.approx(1.0)


def test_active_summary_counts_only_the_active_part():
    # constructed: a - a0 crosses 0 upwards at t = 0.25 s and downwards at 0.75 s (linear);
    # an active force of 1 N while active: impulse 0.5 N s, active time 0.5 s (independent derivation)
    t = np.linspace(0.0, 1.0, 11)
    g = 0.25 - np.abs(t - 0.5)
    f = np.where(g > 0, 1.0, 0.0)
    impulse, active = active_summary(t, g, f)
    assert active == pytest.approx(0.5, abs=1e-12)
    assert impulse == pytest.approx(0.5, abs=0.1)  # trapezoid of a step on 0.1-s samples
    assert active_summary(t, -np.ones_like(t), np.zeros_like(t)) == (0.0, 0.0)  # passive only: neither


def _converted(behaviour: str, seed: int):
    from buccalmass.recordings.convert import recording_to_stimulus
    from buccalmass.recordings.synth import EMG_CHANNEL, ENG_CHANNEL, synthesize_behaviour

    return recording_to_stimulus(synthesize_behaviour(behaviour, seed).recording, EMG_CHANNEL, ENG_CHANNEL)[0]


@pytest.mark.slow  # the full form of a converted recording (~1,300 Radau restarts, twice): 5-15 s
def test_default_run_accepts_the_converted_bite_of_issue_8(tmp_path, capsys):
    # issue 8: synth --seed 11 -> convert -> simulate (full form, defaults) failed its cross-check.
    # The default run keeps the command path (test_cli.test_recording_path_end_to_end, quasi-static)
    # and the warning's wording (test_form_difference_is_a_warning_naming_the_time)
    from test_cli import run

    rec, stim, out = tmp_path / "rec.csv", tmp_path / "STIM.csv", tmp_path / "run.csv"
    assert run(["synth", "--behavior", "bite", "--seed", "11", "--out", str(rec)], capsys)[0] == 0
    assert run(["convert", str(rec), "--emg", "I2_EMG", "--eng", "BN2_ENG", "--out", str(stim)], capsys)[0] == 0
    code, text, err = run(["simulate", "--stimulus", str(stim), "--out", str(out)], capsys)
    assert code == 0, err
    # before issue 8's new swallow/bite generator and I1/I3 rest state the forms parted here by
    # 0.0079 BML (> 0.005) from t = 5.55 s; with them this bite peaks at 0.256 BML and they part by less.
    # Either way: a warning naming the time when they part by more than 0.005 BML, never a failure
    assert "full form" in text


def test_form_difference_is_a_warning_naming_the_time():
    import xarray as xr

    from buccalmass.commands.simulate import run_line as _run_line

    def line(diff):
        ds = xr.Dataset({"x_m": ("time", np.zeros(3)), "peak_protraction_bml": 0.3, "peak_time_s": 4.0,
                         "form_difference_bml": diff, "form_difference_time_s": 5.55}, attrs={"form": "full"})
        return _run_line("run.csv", ds)

    # issue 8's case (measured from the pre-issue-8 code: 0.0079 BML from t = 5.55 s)
    assert "warning: the quasi-static form differs by up to 0.0079 BML" in line(0.0079) and "from t = 5.550 s" in line(0.0079)
    assert "warning" not in line(0.004)  # below checks.FORM_DIFFERENCE_NOTICE_BML (0.005 BML)


@pytest.mark.slow
@pytest.mark.parametrize("behaviour", ["bite", "swallow"])
@pytest.mark.parametrize("seed", range(11, 17))
def test_default_run_accepts_converted_recordings(behaviour, seed):
    run = simulate(_converted(behaviour, seed))  # full form, default options (issue 8)
    assert str(run.status.values) == "ok"
    assert float(run.integration_error_bml) < 1e-4
