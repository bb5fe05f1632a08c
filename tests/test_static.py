"""Static analysis (Figs 4-5) against the paper's numbers."""

import numpy as np
import pytest

from buccalmass.analysis.static import (
    crossing,
    fast_activation_parameters,
    hinge_ramp_force,
    i2_static_limit,
    static_curves,
)


@pytest.fixture(scope="module")
def curves(params):
    return static_curves(params, np.linspace(-0.05, 0.7, 751))


def test_i2_static_limit(params):
    assert 0.40 <= i2_static_limit(params) <= 0.50  # paper Fig 4c: ~0.45 BML (a calibration condition)


def test_i2_loses_length_tension_and_mechanical_advantage(curves):
    lt = curves.i2_length_tension.sel(x_bml=slice(0, 0.45)).values
    assert np.all(np.diff(lt) < 0)  # Fig 4a
    ma = curves.i2_mechanical_advantage
    assert float(ma.sel(x_bml=0.3, method="nearest")) < float(ma.sel(x_bml=0.0, method="nearest"))  # Fig 4b
    assert float(ma.sel(x_bml=0.6, method="nearest")) > float(ma.sel(x_bml=0.3, method="nearest"))  # rise: "Prot."


def test_i1i3_mechanical_advantage_changes_sign_at_the_ring_plane(params, curves):
    x = curves.x_bml.values
    ma = curves.i1i3_mechanical_advantage.values
    where = crossing(x, -ma, np.zeros_like(ma))
    assert where == pytest.approx(-params["rest_position"] / params["buccal_mass_length"], abs=1e-3)


def test_hinge_resistance_grows_with_speed(curves):
    h = curves.hinge_force_n.values
    assert np.all(h[:, 1] >= h[:, 0]) and np.all(h[:, 2] >= h[:, 1])


def test_neuromodulation_static(params):
    assert i2_static_limit(params, force_scale=3.0) >= 0.54  # Fig 5 A reaches biting (0.56 - 0.02)
    assert i2_static_limit(fast_activation_parameters(params)) < 0.50  # Fig 5 B does not


@pytest.mark.parametrize("speed", [4.0e-3, 1.1e-2])  # paper Fig 4c caption
def test_ramp_hinge_force_against_an_independent_integration(params, speed):
    # independent integration: solve_ivp of the Maxwell ODE in time, x = X_rest + v t,
    # dF_M/dt = S1 v - (S1/c) F_M on the protraction branch, F_M(0) = 0
    from scipy.integrate import solve_ivp

    from buccalmass.hinge import hinge_elastic_force, maxwell_damping, maxwell_stiffness

    p = params.record
    rest, x0, bml = params["rest_position"], params["hinge_zero_position"], params["buccal_mass_length"]
    x = rest + np.linspace(0.0, 0.6, 61) * bml

    def rate(t, f):
        xh = rest + speed * t - x0
        s1, c = maxwell_stiffness(xh, 1.0, p), maxwell_damping(xh, 1.0, p)
        return [s1 * speed - s1 / c * f[0]]

    sol = solve_ivp(rate, (0.0, (x[-1] - rest) / speed), [0.0], method="LSODA", t_eval=(x - rest) / speed,
                    rtol=1e-10, atol=1e-14)
    expected = np.array([hinge_elastic_force(xi - x0, 1.0, p) for xi in x]) + params["hinge_e1"] * speed + sol.y[0]
    np.testing.assert_allclose(hinge_ramp_force(x, speed, params), expected, rtol=1e-5, atol=1e-7)


def test_ramp_lies_between_elastic_and_steady_state(curves):
    ramp = curves.hinge_ramp_force_n.sel(x_bml=slice(0.0, None)).values
    steady = curves.hinge_force_n.sel(x_bml=slice(0.0, None)).values
    np.testing.assert_allclose(ramp[:, 0], steady[:, 0])  # at 0 m/s both are the elastic force
    assert np.all(ramp[:, 1:] <= steady[:, 1:] + 1e-12)  # F_M builds from 0 towards c v
    assert np.all(ramp[:, 1:] >= steady[:, :1] - 1e-12)
    assert np.all(np.isnan(curves.hinge_ramp_force_n.sel(x_bml=slice(None, -0.001)).values))  # never reached


def test_fig4c_crossing_at_4_mm_s_with_the_ramp(params, curves):
    x = curves.x_bml.values
    at_4 = crossing(x, curves.i2_max_force_n.values, curves.hinge_ramp_force_n.sel(hinge_speed_m_s=4e-3).values)
    limit = i2_static_limit(params)
    # measured from this code (issue 8): 0.390 BML; it must lie below the steady limit (0.45, Fig 4c)
    # and above the crossing with the Maxwell element at its steady state (0.200)
    steady = crossing(x, curves.i2_max_force_n.values, curves.hinge_force_n.sel(hinge_speed_m_s=4e-3).values)
    assert steady < at_4 < limit
    assert at_4 == pytest.approx(0.390, abs=0.005)


def test_activation_curve_is_activation_after_at_each_time(params):
    """The timing map's vectorised activation (its parameters read once) gives activation_after's
    numbers bit for bit, both muscles, from rest and from a given state, including times where
    I1/I3 is still below its threshold (Act = 0) and past saturation."""
    from buccalmass.analysis.static import activation_after, activation_curve

    p = params.record
    ts = np.array([0.0, 1e-3, 0.05, 0.4, 0.7, 1.0, 3.0, 8.0, 60.0])
    for muscle in ("i2", "i1i3"):
        for freq in (0.0, 4.0, 12.0, 20.0):
            for start in (None, 0.3):
                expected = [activation_after(freq, t, p, muscle, start) for t in ts]
                assert activation_curve(freq, ts, p, muscle, start).tolist() == expected
