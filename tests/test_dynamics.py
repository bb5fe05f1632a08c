"""Equation of motion and the SciPy solvers: invariants, convergence, the two forms."""

import math

import numpy as np
import pytest

from buccalmass.dynamics import initial_state, quasi_static_velocity
from buccalmass.errors import InputError
from buccalmass.solve import SaveAt, Tolerances, simulate
from buccalmass.solvers import DOP853, Radau
from buccalmass.stimulus import parse_pulses

BITE = "i2=20@0-5;i1i3=20@3-8.5"  # the bite of issue 5
QS = dict(form="quasi-static", solver=DOP853())


@pytest.fixture(scope="module")
def bite_full(params):
    return simulate(parse_pulses(BITE), params)


@pytest.fixture(scope="module")
def bite_qs(params):
    return simulate(parse_pulses(BITE), params, **QS)


def test_constraints_at_every_sample(bite_full, params):
    R, V = params["sphere_radius"], params["ring_volume"]
    x, y, r = bite_full.x_m.values, bite_full.y_m.values, bite_full.r_m.values
    np.testing.assert_allclose(x**2 + y**2, (R + r) ** 2, rtol=1e-12)  # eq 1
    np.testing.assert_allclose(2 * math.pi**2 * r**2 * y, V, rtol=1e-12)  # eq 2


def test_all_finite(bite_full, bite_qs):
    for ds in (bite_full, bite_qs):
        for name in ds.data_vars:
            if ds[name].dims == ("time",):
                assert np.all(np.isfinite(ds[name].values)), name
    # NaN where a check was not run (the quasi-static form) or the forms never part by 0.005 BML
    assert np.isnan(float(bite_full.form_difference_time_s)) and np.isnan(float(bite_qs.integration_error_bml))


def test_full_and_quasi_static_agree_along_the_trajectory(bite_full, bite_qs):
    diff = np.max(np.abs(bite_full.x_bml.values - bite_qs.x_bml.values))
    assert diff < 0.005  # issue 2
    # the full form's reported difference is against a tighter quasi-static run: same to the tolerances
    assert float(bite_full.form_difference_bml) == pytest.approx(diff, abs=1e-5)


def test_peak_converges_under_tighter_tolerance(params, bite_full, bite_qs):
    for ds, kw in ((bite_full, dict(solver=Radau())), (bite_qs, QS)):
        tight = simulate(parse_pulses(BITE), params, **kw, tolerances=Tolerances(1e-10))
        assert float(ds.peak_protraction_bml) == pytest.approx(float(tight.peak_protraction_bml), rel=1e-3)
        assert np.max(np.abs(ds.x_bml.values - tight.x_bml.values)) < 1e-4


def test_full_form_self_check_measures_the_integration_error(params, bite_full):
    # the reported error is the difference from a 10x tighter Radau run; the run at rtol 1e-7
    # is within 1e-4 BML of a 1e-10 run (test above), so its own estimate must be small too
    err = float(bite_full.integration_error_bml)
    assert 0.0 < err < 1e-4
    loose = simulate(parse_pulses(BITE), params, tolerances=Tolerances(1e-4), on_failure="status")
    assert float(loose.integration_error_bml) > 10 * err  # looser tolerance, larger measured error


@pytest.mark.parametrize("factor", [10.0, 0.1])
def test_insensitive_to_masses(params, bite_full, factor):
    # paper §2.5: "insensitive to changes in radula/odontophore or I1/I3 mass"
    heavy = params.replace(sphere_mass=params["sphere_mass"] * factor, ring_mass=params["ring_mass"] * factor)
    run = simulate(parse_pulses(BITE), heavy)
    assert float(run.peak_protraction_bml) == pytest.approx(float(bite_full.peak_protraction_bml), rel=0.01)


def test_rest_is_an_equilibrium(params):
    p = params.record
    y = initial_state(p)
    assert abs(quasi_static_velocity(y[0], 0.0, 0.0, 0.0, p)) < 1e-15
    run = simulate(parse_pulses("i2=0@0-5"), params, **QS)
    assert np.max(np.abs(run.x_bml.values)) < 1e-12


@pytest.mark.parametrize("rtol", [1e-6, 1e-8])
def test_long_time_limit_is_the_static_equilibrium(params, rtol):
    """Held stimulation settles where the axial forces balance at v = 0 with the Maxwell element
    relaxed (equilibrium = long-time limit); its time constant c/S1 is ~13 s, so after 300 s the
    Maxwell force is below 1e-9 of its peak.

    The sphere creeps up to x_eq on the protraction branch and sticks (f+ <= 0 <= f-) wherever
    the step that reaches x_eq leaves it: the end's offset from x_eq is the integration's global
    error in X, not the model's.  Its local tolerance per step is rtol (|X| + 1 cm)
    (solvers.Tolerances); the bound is 10 of them.  Measured (x_end - x_eq over that tolerance):
    2.4 at rtol 1e-6 and 2.5 at 1e-8 here; six variants of the ring's and the velocity's
    root-finds that differ in their last bits gave 0.5-9.4 at 1e-6, 2.3-2.4 at 1e-7, 0.3-2.5 at
    1e-8 and 0.1-1.2 at 1e-10 (docs/performance.md), so a bound tighter than the tolerance tests
    those bits, not the equilibrium."""
    from scipy.optimize import brentq

    from buccalmass.analysis.static import activation_after
    from buccalmass.dynamics import net_force
    from buccalmass.solvers import STATE_SCALE

    p = params.record
    act = activation_after(20.0, 1e4, p, "i2")  # steady-state Act at 20 Hz
    x_eq = brentq(lambda x: net_force(x, 0.0, act, 0.0, 0.0, 1.0, p), -2e-3, 6e-3, xtol=1e-14)
    # the compiled solver (the quasi-static form's default; 300 s with SciPy's DOP853 take ~1.5 s)
    run = simulate(parse_pulses("i2=20@0-300"), params, form="quasi-static", save=SaveAt(dt=0.1), tolerances=Tolerances(rtol))
    local_tolerance = rtol * (abs(x_eq) + STATE_SCALE[0])  # [m]
    assert abs(float(run.x_m[-1]) - x_eq) <= 10 * local_tolerance
    assert abs(float(run.v_m_s[-1])) < 1e-9


def test_forces_balance_in_the_quasi_static_form(bite_qs):
    net = bite_qs.f_i2_n + bite_qs.f_i1i3_n + bite_qs.f_hinge_n
    assert float(np.max(np.abs(net))) < 1e-9


def test_output_units(bite_full):
    assert bite_full.x_m.attrs["units"] == "m" and bite_full.f_hinge_n.attrs["units"] == "N"
    assert bite_full.time.attrs["units"] == "s" and bite_full.peak_protraction_bml.attrs["units"] == "BML"


def test_bad_duration_and_options(params):
    with pytest.raises(InputError, match="duration"):
        simulate(parse_pulses(BITE), params, duration=-1.0)
    with pytest.raises(InputError, match="form"):
        simulate(parse_pulses(BITE), params, form="euler")
    with pytest.raises(InputError, match="rtol"):
        Tolerances(0.0)
    with pytest.raises(InputError, match="max_step"):
        Radau(max_step=0.0)


from buccalmass.dynamics import net_force
from buccalmass.forces import axial_forces, muscle_axial_forces, muscle_state


def _states(st):
    return dict(
        x=st.floats(-6e-3, 6e-3),
        act_i2=st.floats(0.0, 1.0),
        act_i1i3=st.floats(0.0, 1.0),
        maxwell=st.floats(-0.3, 0.3),
    )


# hypothesis is imported inside the two property tests: importing it (1.3 s, its modules
# assertion-rewritten by pytest) at the top made every xdist worker pay for it while
# collecting; now only the worker that runs them does (CHANGELOG.md, "Third pass")


def test_quasi_static_velocity_is_the_filippov_force_balance(params):
    from hypothesis import given, settings
    from hypothesis import strategies as st

    p = params.record

    @settings(max_examples=300, deadline=None)
    @given(**_states(st))
    def check(x, act_i2, act_i1i3, maxwell):
        v = quasi_static_velocity(x, act_i2, act_i1i3, maxwell, p)
        f_plus = net_force(x, 0.0, act_i2, act_i1i3, maxwell, 1.0, p)
        f_minus = net_force(x, 0.0, act_i2, act_i1i3, maxwell, 0.0, p)
        # the force balance's tolerance [N], also for the signs at rest: a force at rest of the size of
        # rounding (hypothesis found f- = -5e-324 N at Act_I2 = F_M = 5e-324) moves the sphere by a
        # velocity that rounds to 0
        tol = 1e-9 * (abs(f_plus) + abs(f_minus) + 1e-6)
        if v == 0.0:
            assert f_plus <= tol and -tol <= f_minus  # stuck: the branches bracket the muscles' force
        else:
            w = 1.0 if v > 0 else 0.0
            assert np.sign(f_plus if v > 0 else f_minus) == np.sign(v)  # it moves the way the force at rest points
            assert abs(net_force(x, v, act_i2, act_i1i3, maxwell, w, p)) <= tol

    check()


def test_factored_muscle_forces_equal_the_tension_form(params):
    # forces.muscle_state (used by the velocity solve) and eq 5 x mechanical advantage agree
    from hypothesis import given, settings
    from hypothesis import strategies as st

    p = params.record

    @settings(max_examples=200, deadline=None)
    @given(**_states(st), v=st.floats(-0.05, 0.05))
    def check(x, act_i2, act_i1i3, maxwell, v):
        f_i2, f_i1i3, _, _, _, _ = axial_forces(x, v, act_i2, act_i1i3, maxwell, 1.0, p)
        g_i2, g_i1i3 = muscle_axial_forces(muscle_state(x, act_i2, act_i1i3, p), v, p)
        assert g_i2 == pytest.approx(f_i2, rel=1e-12, abs=1e-15)
        assert g_i1i3 == pytest.approx(f_i1i3, rel=1e-12, abs=1e-15)

    check()


# ---------------------------------------------------------------- the velocity root-find
U = 2.0**-53  # unit roundoff of float64


def _velocity_cases(params):
    """States across the model's range (X -6..7 mm, activations 0..1, F_M -0.3..0.3 N, F_oI2 x
    0.5..3, external loads 0..0.05 N), the velocity solve's answer and its branch's g(v) [N]."""
    from buccalmass.dynamics import quasi_static_velocity_solve
    from buccalmass.hinge import hinge_elastic_force
    from buccalmass.muscle import force_velocity

    rng = np.random.default_rng(23)
    records = [params.replace(i2_max_force=params["i2_max_force"] * f).record for f in (0.5, 1.0, 3.0)]
    acts = np.r_[0.0, 0.0, 0.02, 1.0, rng.uniform(0, 1, 4)]
    for i in range(1500):
        p = records[i % 3]
        x, fm = rng.uniform(-6e-3, 7e-3), rng.uniform(-0.3, 0.3)
        a2, a13 = rng.choice(acts), rng.choice(acts)
        lp, lr = (0.0, 0.0) if i % 4 else (rng.uniform(0, 0.05), rng.uniform(0, 0.05))
        lh = lr + (0.0 if i % 8 else 0.02)
        st = muscle_state(x, a2, a13, p)
        v, evaluations = quasi_static_velocity_solve(st, x, fm, lp, lr, lh, p)
        if v == 0.0 or not math.isfinite(v):
            continue
        elastic = hinge_elastic_force(x - p.hinge_zero_position, 1.0, p) - lp if v > 0 else hinge_elastic_force(x - p.hinge_zero_position, 0.0, p) - lr

        def g(u, st=st, p=p, elastic=elastic, fm=fm):
            f_i2, f_i1i3 = muscle_axial_forces(st, u, p)
            return f_i2 + f_i1i3 - elastic - p.hinge_e1 * u - fm

        h = (p.force_velocity_h1, p.force_velocity_h2, p.force_velocity_h3)
        size = (abs(st.c_active_i2 * force_velocity(st.k_i2 * v, p.i2_optimal_length, *h)) + abs(st.c_passive_i2)
                + abs(st.c_active_i1i3 * force_velocity(st.k_i1i3 * v, p.i1i3_optimal_length, *h)) + abs(st.c_passive_i1i3)
                + abs(elastic) + abs(p.hinge_e1 * v) + abs(fm))
        yield v, evaluations, g, size


def test_velocity_residual_is_at_float64_rounding(params):
    """|g(v)| <= 12 u T at the returned v, T the sum of the magnitudes of g's terms [N]: g's own
    evaluation errs by 11 u T (force-velocity's five roundings and the terms' products, 7 u of the
    muscle terms; the sums 4 u T), v's rounding adds |g'| u |v| < u T; the Newton step the solve
    ends on (<= 1e-13 |v|) leaves an error quadratic in it, far below both.  Measured: 1.9 u T
    (a Newton solve that bisected a root its step had rounded onto: 571 u T)."""
    worst = 0.0
    for v, _, g, size in _velocity_cases(params):
        worst = max(worst, abs(g(v)) / (U * size))
    assert worst <= 12.0


def test_velocity_equals_an_independent_solve(params):
    """Brent's method (SciPy) on the same g to its tightest tolerance (4 eps): within 1e-13 |v|,
    or g's rounding over its slope (12 u T / |g'|) where that is larger (slow roots: |v| small)."""
    from scipy.optimize import brentq

    n = 0
    for v, _, g, size in _velocity_cases(params):
        end = 2.0 * v
        while g(end) * math.copysign(1.0, v) > 0.0:
            end *= 2.0
        ref = brentq(g, 0.0, end, xtol=1e-300, rtol=8.9e-16, maxiter=400)
        slope = abs(g(v + 1e-9 * abs(v)) - g(v - 1e-9 * abs(v))) / (2e-9 * abs(v))
        assert abs(v - ref) <= max(1e-13 * abs(ref), 12 * U * size / slope), (v, ref)
        n += 1
    assert n > 1000  # most states move (the rest: stuck, v = 0)


def test_velocity_solve_takes_few_evaluations(params):
    """Measured from this code on these states: 5.9 force evaluations on average after g(0), at most
    10 (with the first Newton step capped at 1e-6 m/s and widened 4x per step: 12.0, at most 53)."""
    counts = np.array([evaluations for _, evaluations, _, _ in _velocity_cases(params)])
    assert counts.max() <= 10
    assert counts.mean() <= 6.2
