"""The shipped calibration equals what its three conditions give."""

import pytest

from buccalmass.calibration import TARGET_I2_LIMIT_BML, TARGET_TRANSITION_BML, calibrate, rest_net_force


@pytest.fixture(scope="module")
def calibration(params):
    return calibrate(params)  # a few seconds: once for the module


def test_shipped_values_are_the_calibration(params, calibration):
    c = calibration
    assert params["buccal_mass_length"] == pytest.approx(c.buccal_mass_length, rel=1e-8)
    assert params["hinge_zero_position"] == pytest.approx(c.hinge_zero_position, rel=1e-8)
    assert params["rest_position"] == pytest.approx(c.rest_position, rel=1e-8)


def test_conditions_hold(params, calibration):
    c = calibration
    assert abs(rest_net_force(params)) < 1e-9  # condition 1 [N]
    assert c.transition_bml == pytest.approx(TARGET_TRANSITION_BML)  # condition 2
    assert c.i2_limit_bml == pytest.approx(TARGET_I2_LIMIT_BML, abs=1e-6)  # condition 3
    # rest sits at the posterior edge of a zone of neutral stability: pushed forward behind it,
    # held (the retraction branch does not pull back) just in front of it
    assert rest_net_force(params, params["rest_position"] - 1e-4) > 0
    assert rest_net_force(params, params["rest_position"] + 1e-4) < 0
    assert rest_net_force(params, params["rest_position"] + 1e-4, branch_weight=0.0) >= 0


def test_buccal_mass_length_in_the_feasible_band(params):
    assert 0.017 <= params["buccal_mass_length"] <= 0.019  # MODEL-NOTES: 17-19 mm reproduces every claim
