"""The paper's dynamic claims (Figs 4-5), simulated, and I1/I3's activation properties."""

import numpy as np
import pytest

from buccalmass.analysis.protocols import i1i3_activation_properties
from buccalmass.analysis.static import i2_static_limit

# one worker computes the session's reproduction (and its dynamic runs) for all of these (pytest-xdist)
pytestmark = pytest.mark.xdist_group("reproduction")


def test_i2_alone_peak(params, dynamic_runs):
    peak = float(dynamic_runs.i2_only.peak_protraction_bml)
    assert 0.35 <= peak <= 0.455  # paper Results: beyond maximal swallowing (0.28 + 0.07), at most about 0.45
    assert peak <= i2_static_limit(params) + 1e-9  # a run cannot pass the static limit


def test_co_contraction_reaches_biting(dynamic_runs):
    assert float(dynamic_runs.i2_i1i3.peak_protraction_bml) >= 0.54  # paper Fig 4f, bite 0.56 - 0.02


def test_neuromodulation(dynamic_runs):
    assert float(dynamic_runs.fo_x3.peak_protraction_bml) >= 0.54  # paper Fig 5 A, biting: 0.56 - 0.02
    assert float(dynamic_runs.fast_activation.peak_protraction_bml) < 0.54  # paper Fig 5 B, not biting


def test_full_and_quasi_static_forms_agree_on_the_protocols(dynamic_runs):
    # issue 2: on these protocols (away from the unstable equilibrium) the forms agree within 0.005 BML
    for run in (dynamic_runs.i2_only, dynamic_runs.i2_i1i3, dynamic_runs.fo_x3, dynamic_runs.fast_activation):
        assert float(run.form_difference_bml) < 0.005
        assert float(run.integration_error_bml) < 1e-4


@pytest.fixture(scope="module")
def props(params):
    return i1i3_activation_properties(params)  # bisections of eq 6b: once for the module


def test_i1i3_activation_properties(props):
    assert props["threshold_hz"] == pytest.approx(5.0, abs=0.01)  # paper §2.6
    assert props["relaxation_time_s"] == pytest.approx(2.45, rel=0.1)  # paper §2.6: tau = 2.45 s
    # paper §2.6: "to allow I3 to relax as quickly as an unstimulated I2" (10 %: our tolerance)
    assert props["relaxation_time_s"] == pytest.approx(props["i2_relaxation_time_s"], rel=0.1)
    assert 0.4 <= props["latency_s"] <= 0.6  # paper §2.6: 0.5 s (issue 8's acceptance 0.4-0.6 s)
    assert props["latency_from_eq6b_bound_s"] > 0.6  # the rest state a = -a_0 of eq 6b misses it (docs/model.md)


def _closed_form_latency(a_rest):
    # independent derivation (eq 6a, 6b with Table 1 and C = -0.198/Hz, docs/model.md): at constant u
    # a(t) = a_ss + (a_rest - a_ss) exp(-k t), k = (beta + (1 - beta) u)/tau; Act > 0 once a > a_0
    u = 1.03 - 1.0 * np.exp(-0.198 * 20.0)
    k = (0.496 + 0.504 * u) / 2.45
    a_ss = u / (0.496 + 0.504 * u)
    return np.log((a_ss - a_rest) / (a_ss - 0.165)) / k


def test_latency_closed_form(props):
    assert props["latency_s"] == pytest.approx(_closed_form_latency(0.0), rel=1e-6)  # rest state a = 0
    assert props["latency_from_eq6b_bound_s"] == pytest.approx(_closed_form_latency(-0.165), rel=1e-6)
    assert _closed_form_latency(0.0) == pytest.approx(0.437, abs=1e-3)


def test_latency_in_a_simulation_from_rest(params):
    # I1/I3 at 20 Hz from t = 1 s after a rest: Act first > 0 one latency later (output every 1 ms)
    from buccalmass.solve import simulate
    from buccalmass.stimulus import square_pulses

    run = simulate(square_pulses(i1i3=[(20.0, 1.0, 2.0)]), params, form="quasi-static", duration=2.0)
    assert np.all(run["a_i1i3"].values[run["time"].values < 1.0] == params["i1i3_activation_floor"])  # rests at its floor
    first = float(run["time"].values[np.flatnonzero(run["act_i1i3"].values > 0)[0]])
    assert first - 1.0 == pytest.approx(_closed_form_latency(0.0), abs=2e-3)


def test_relaxation_is_that_of_eq6b(params):
    # the rest state changes only the bound of a (at 0 < a_0), not the relaxation of Act (paper §2.6):
    # from the same activation both floors give the same decay, until Act = 0
    from buccalmass.analysis.static import activation_after

    bound = params.replace(i1i3_activation_floor=-params["activation_offset"])
    for t in (0.5, 1.0, 2.45, 5.0, 20.0):
        assert activation_after(0.0, t, params.record, "i1i3", start_state=0.9) == pytest.approx(
            activation_after(0.0, t, bound.record, "i1i3", start_state=0.9), abs=1e-15)
    assert activation_after(0.0, 20.0, params.record, "i1i3", start_state=0.9) == 0.0  # relaxed fully


def test_first_true_finds_where_a_monotone_predicate_turns_true():
    # _first_true replaces a scan of every grid point (np.argmax of the booleans): it must give the
    # scan's answer for every switch position, including "never" (argmax of all-False: 0)
    from buccalmass.analysis.protocols import _first_true

    for n in (1, 2, 3, 10, 20001):
        for k in sorted({0, 1, n // 3, n - 2, n - 1, n} - {-1}):
            flags = np.arange(n) >= k
            assert _first_true(lambda i: bool(flags[i]), n) == int(np.argmax(flags)), (n, k)
