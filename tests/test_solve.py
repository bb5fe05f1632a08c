"""Tests of the one entry point (buccalmass.solve.simulate) and its solvers.

The reference for the compiled Dormand-Prince solver is SciPy's DOP853 on the same
right-hand side at rtol 1e-10; the requirement (issue 5) is agreement within 0.1 % of
the peak protraction.  No test measures wall time.
"""

from __future__ import annotations

import numpy as np
import pytest

from buccalmass.errors import InputError, SolverError
from buccalmass.params import HINGE_STIFFNESS_PARAMETERS, Parameters, scale_hinge_stiffness
from buccalmass.schema import SUMMARY, TIME_COURSES
from buccalmass.solve import SaveAt, Tolerances, simulate
from buccalmass.solvers import DOP853, DormandPrince
from buccalmass.stimulus import Stimulus, parse_pulses, square_pulses

BITE = "i2=20@0-5;i1i3=20@3-8.5"  # the benchmark bite
TIGHT = dict(form="quasi-static", solver=DOP853(), tolerances=Tolerances(1e-10))
QS = dict(form="quasi-static")
SUMMARY_ONLY = SaveAt(summary_only=True)


def _bite(onset: float = 3.0) -> Stimulus:
    return square_pulses(i2=[(20.0, 0.0, 5.0)], i1i3=[(20.0, onset, 8.5)])


# a small sample of the benchmark batch: (F_oI2 factor, I1/I3 onset [s], hinge stiffness factor)
SAMPLE = [(1.0, 3.0, 1.0), (2.5, 1.5, 0.8), (0.6, 4.5, 1.2), (1.5, 2.0, 1.2)]


def _sample_params(fo: float, hinge: float) -> Parameters:
    base = Parameters.default()
    return scale_hinge_stiffness(base.replace(i2_max_force=base["i2_max_force"] * fo), hinge)


def test_compiled_agrees_with_tight_reference_within_0p1_percent_of_peak():
    stimuli = [_bite(onset) for _, onset, _ in SAMPLE]
    params = [_sample_params(fo, hinge) for fo, _, hinge in SAMPLE]
    batch = simulate(stimuli, params, **QS, save=SUMMARY_ONLY)
    for k, (stim, p) in enumerate(zip(stimuli, params)):
        ref = simulate(stim, p, **TIGHT)
        peak = float(ref.peak_protraction_bml)
        assert abs(float(batch.peak_protraction_bml[k]) - peak) <= 1e-3 * peak  # issue 5 target
        fast = simulate(stim, p, **QS)
        # the whole trajectory, not only the peak
        assert np.max(np.abs(fast.x_bml.values - ref.x_bml.values)) <= 1e-3 * peak
        assert bool(fast.i1i3_protracts) == bool(ref.i1i3_protracts)
        # the kernel's active-force quadratures against the trapezoid on the reference's samples
        assert float(batch.i1i3_active_time_s[k]) == pytest.approx(float(ref.i1i3_active_time_s), abs=2e-3)
        assert float(batch.i1i3_active_impulse_ns[k]) == pytest.approx(float(ref.i1i3_active_impulse_ns), rel=2e-3, abs=1e-6)


def test_compiled_converges_to_reference_as_rtol_tightens():
    ref = float(simulate(parse_pulses(BITE), **TIGHT).peak_protraction_bml)
    errors = [abs(float(simulate(parse_pulses(BITE), **QS, tolerances=Tolerances(r)).peak_protraction_bml) - ref) for r in (1e-3, 1e-8)]
    assert errors[1] < errors[0] / 100
    assert errors[1] < 1e-6 * ref


def test_every_solver_returns_the_one_schema():
    stim = parse_pulses(BITE)
    runs = [simulate(stim, **QS), simulate(stim, form="quasi-static", solver=DOP853())]
    names = {v.name for v in TIME_COURSES} | {v.name for v in SUMMARY}
    for run in runs:
        assert set(run.data_vars) == names
        assert all(run[v.name].dims == ("time",) for v in TIME_COURSES)
        assert all(run[v.name].dims == () for v in SUMMARY)
        assert run.x_m.attrs["units"] == "m" and run.peak_time_s.attrs["units"] == "s"
    np.testing.assert_array_equal(runs[0].time.values, runs[1].time.values)


def test_plain_arrays_are_the_datasets_variables_member_first():
    # output="arrays" (a sweep worker's form, no xarray) returns what the Dataset holds, value for
    # value and dtype for dtype, with the member axis kept for a single run too
    stimuli = [parse_pulses(BITE), Stimulus([0.0], [0.0], [0.0])]
    limited = DormandPrince(max_steps=40)  # the bite fails (~56 steps): a failed member is carried alike
    for stim, save in ((stimuli, SaveAt(dt=0.01)), (stimuli, SUMMARY_ONLY), (stimuli[0], SaveAt(dt=0.01))):
        kw = dict(**QS, solver=limited, duration=8.5, save=save, on_failure="status")
        ds, arrays = simulate(stim, **kw), simulate(stim, **kw, output="arrays")
        assert set(arrays) == set(ds.data_vars) - {n for n in ds.data_vars if n.startswith("param_")} | ({"time"} if "time" in ds.dims else set())
        for name, values in arrays.items():
            expected = ds[name].values if "member" in ds.dims or name == "time" else ds[name].values[None]
            assert values.dtype == expected.dtype or values.dtype == object and expected.dtype.kind == "U", name  # a 0-d text reads as str
            np.testing.assert_array_equal(values, expected, err_msg=name)
    assert simulate(stimuli, **QS, solver=limited, duration=8.5, save=SUMMARY_ONLY, on_failure="status", output="arrays")["status"].tolist() == ["max_steps", "ok"]
    with pytest.raises(SolverError, match="member 0 of 2 failed"):
        simulate(stimuli, **QS, solver=limited, duration=8.5, output="arrays")
    with pytest.raises(InputError, match="output must be 'dataset' or 'arrays'"):
        simulate(stimuli[0], **QS, output="numpy")


def test_radau_with_direct_lapack_calls_takes_scipys_own_steps_bit_for_bit(monkeypatch):
    # solvers._direct_lapack gives SciPy's Radau its LU factorisation and solve as direct calls of
    # the LAPACK routines scipy.linalg.lu_factor/lu_solve call (getrf, getrs), with the same
    # arguments: every step, every sample and the self-check's tighter run must be the same bits
    from buccalmass import solvers

    stimulus = parse_pulses("i2=20@0-1;i1i3=20@0.5-1")
    direct = simulate(stimulus, duration=1.0)  # the full form, Radau, checked against a tighter run
    monkeypatch.setattr(solvers, "_direct_lapack", lambda solver: None)  # SciPy's own functions
    scipys = simulate(stimulus, duration=1.0)
    assert int(direct.steps) == int(scipys.steps) > 10
    for name in direct.data_vars:
        assert np.array_equal(direct[name].values, scipys[name].values, equal_nan=direct[name].dtype.kind == "f"), name


def test_direct_lapack_refuses_what_scipys_lu_refuses():
    # a non-finite matrix or right-hand side is a ValueError, as in scipy.linalg (the SciPy
    # driver turns it into the member's solver_failed status)
    from scipy.integrate import Radau
    from scipy.linalg import lu_factor

    from buccalmass import solvers

    solver = Radau(lambda t, y: -y, 0.0, np.ones(3), 1.0)
    solvers._direct_lapack(solver)
    assert "_direct_lapack" in solver.lu.__qualname__ and "_direct_lapack" in solver.solve_lu.__qualname__
    bad = np.eye(3)
    bad[1, 2] = np.nan
    for call in (lambda: solver.lu(bad.copy()), lambda: lu_factor(bad.copy()),
                 lambda: solver.solve_lu(solver.lu(np.eye(3)), np.array([1.0, np.inf, 0.0]))):
        with pytest.raises(ValueError, match="infs or NaNs"):
            call()
    x = solver.solve_lu(solver.lu(np.array([[2.0, 1.0, 0.0], [1.0, 3.0, 1.0], [0.0, 1.0, 4.0]])), np.array([3.0, 5.0, 5.0]))
    assert np.allclose(x, 1.0)  # independent: the system's solution is (1, 1, 1) by substitution


def test_output_grid_is_uniform_at_dt_whatever_the_breakpoints():
    # breakpoints off the 1-ms grid, as in a converted recording (issue 13: no sample 1e-15 s after another)
    stim = Stimulus([0.0, 0.10037, 0.2500001, 0.61], [20.0, 10.0, 0.0, 0.0], [0.0, 5.0, 20.0, 0.0])
    for kw in (QS, dict(form="quasi-static", solver=DOP853())):
        run = simulate(stim, **kw, save=SaveAt(dt=1e-3), duration=0.7)
        np.testing.assert_allclose(np.diff(run.time.values), 1e-3, rtol=1e-9)
        assert run.time.values[-1] == 0.7


def test_batch_member_equals_single_run_bitwise():
    stim = parse_pulses(BITE)
    params = [_sample_params(fo, hinge) for fo, _, hinge in SAMPLE[:3]]
    batch = simulate(stim, params, **QS)
    assert batch.sizes["member"] == 3
    for k, p in enumerate(params):
        single = simulate(stim, p, **QS)
        for name in ("x_m", "f_i1i3_n", "v_m_s", "maxwell_force_n"):
            np.testing.assert_array_equal(batch[name].values[k], single[name].values)
        for name in ("peak_protraction_bml", "i1i3_protraction_impulse_ns", "i1i3_active_impulse_ns", "steps"):
            assert float(batch[name][k]) == float(single[name]), name


def test_batch_of_different_stimuli_matches_single_runs():
    stimuli = [_bite(onset) for onset in (2.0, 3.3, 4.1)]
    batch = simulate(stimuli, **QS)
    summary = simulate(stimuli, **QS, save=SUMMARY_ONLY)
    for k, stim in enumerate(stimuli):
        single = simulate(stim, **QS)
        np.testing.assert_array_equal(batch.x_m.values[k], single.x_m.values)
        one = simulate(stim, **QS, save=SUMMARY_ONLY)
        assert float(summary.peak_protraction_bml[k]) == float(one.peak_protraction_bml)
        assert float(summary.i1i3_protraction_impulse_ns[k]) == float(one.i1i3_protraction_impulse_ns)


def test_batch_of_stimuli_with_different_breakpoints_matches_single_runs():
    # different numbers of breakpoints, one after the run's end, one at 0 and one not, one
    # on the end itself: each member's segments are its own, as in a run of it alone
    stimuli = [
        _bite(2.0),
        Stimulus([0.5, 1.0], [20.0, 0.0], [0.0, 20.0]),
        Stimulus([0.0, 1.5, 2.0, 2.5, 9.0], [10.0, 20.0, 0.0, 20.0, 5.0], [0.0, 0.0, 20.0, 0.0, 20.0]),
        Stimulus([0.0, 3.0], [20.0, 20.0], [0.0, 20.0]),
    ]
    batch = simulate(stimuli, **QS, duration=3.0, save=SaveAt(dt=1e-2))
    for k, stim in enumerate(stimuli):
        single = simulate(stim, **QS, duration=3.0, save=SaveAt(dt=1e-2))
        np.testing.assert_array_equal(batch.x_m.values[k], single.x_m.values)
        np.testing.assert_array_equal(batch.i2_hz.values[k], single.i2_hz.values)
        assert float(batch.steps[k]) == float(single.steps)


def test_summary_only_equals_full_summary():
    stimuli = [_bite(onset) for _, onset, _ in SAMPLE]
    params = [_sample_params(fo, hinge) for fo, _, hinge in SAMPLE]
    full = simulate(stimuli, params, **QS, tolerances=Tolerances(1e-5))
    summ = simulate(stimuli, params, **QS, tolerances=Tolerances(1e-5), save=SUMMARY_ONLY)
    assert "time" not in summ.dims
    # same steps, same trajectory: peak, its time and the kernel's quadratures are identical
    for name in ("peak_protraction_bml", "peak_time_s", "i1i3_protracts", "steps", "i1i3_active_impulse_ns", "i1i3_active_time_s"):
        np.testing.assert_array_equal(summ[name].values, full[name].values, err_msg=name)
    # impulse: the error-controlled quadrature vs the trapezoid on the 1-ms samples
    # (buccalmass.dopri docstring); within about 1e-3 of each other at rtol 1e-5
    np.testing.assert_allclose(summ.i1i3_protraction_impulse_ns.values, full.i1i3_protraction_impulse_ns.values, rtol=2e-3, atol=1e-9)


def test_impossible_member_gets_its_status_and_the_others_are_kept():
    # the bite needs ~56 steps: with a limit of 20 it cannot finish; the unstimulated run needs few
    stimuli = [Stimulus([0.0], [0.0], [0.0]), parse_pulses(BITE), Stimulus([0.0], [0.0], [0.0])]
    limited = DormandPrince(max_steps=20)
    for save in (SUMMARY_ONLY, SaveAt()):
        out = simulate(stimuli, **QS, solver=limited, duration=8.5, save=save, on_failure="status")
        assert out.status.values.tolist() == ["ok", "max_steps", "ok"]
        assert "limit of 20 steps" in out.message.values[1]
        assert np.isnan(out.peak_protraction_bml.values[1])
        assert np.all(np.abs(out.peak_protraction_bml.values[[0, 2]]) < 1e-9)  # stays at rest
        assert "passed the self-checks" in out.message.values[0]
        if "time" in out.dims:
            assert np.all(np.isnan(out.x_m.values[1])) and np.all(np.isfinite(out.x_m.values[[0, 2]]))
    with pytest.raises(SolverError, match=r"member 1 of 3 failed: the integrator reached its limit of 20 steps at t = "):
        simulate(stimuli, **QS, solver=limited, duration=8.5)
    with pytest.raises(SolverError, match=r"^quasi-static form: the integrator reached its limit of 10 steps"):
        simulate(parse_pulses(BITE), **QS, solver=DormandPrince(max_steps=10))


def test_broadcasting():
    base = Parameters.default()
    params = [base.replace(i2_max_force=f) for f in (0.2, 0.3, 0.4)]
    stimuli = [_bite(onset) for onset in (2.0, 3.0, 4.0)]
    assert simulate(parse_pulses(BITE), params, **QS, save=SUMMARY_ONLY).sizes["member"] == 3
    assert simulate(stimuli, base, **QS, save=SUMMARY_ONLY).sizes["member"] == 3
    pairs = simulate(stimuli, params, **QS, save=SUMMARY_ONLY)
    np.testing.assert_array_equal(pairs.param_i2_max_force.values, [0.2, 0.3, 0.4])
    one = simulate(stimuli[2], params[2], **QS, save=SUMMARY_ONLY)
    assert "member" not in one.dims
    assert float(pairs.peak_protraction_bml[2]) == float(one.peak_protraction_bml)
    assert simulate([stimuli[0]], **QS, save=SUMMARY_ONLY).sizes["member"] == 1  # a sequence keeps the dimension


def test_input_errors():
    base = Parameters.default()
    with pytest.raises(InputError, match="2 stimuli and 3 parameter sets"):
        simulate([_bite(), _bite()], [base] * 3, **QS)
    with pytest.raises(InputError, match="empty"):
        simulate([], base)
    with pytest.raises(InputError, match=r"stimulus\[1\] is a str"):
        simulate([_bite(), "i2=20@0-5"])
    with pytest.raises(InputError, match="on_failure"):
        simulate(_bite(), on_failure="ignore")
    with pytest.raises(InputError, match="form"):
        simulate(_bite(), form="euler")
    with pytest.raises(InputError, match="does not integrate the full form"):
        simulate(_bite(), form="full", solver=DormandPrince())
    with pytest.raises(InputError, match="^duration must be a positive number"):
        simulate(_bite(), duration=-1.0)
    with pytest.raises(InputError, match=r"^dt \(output sample spacing\) must be a positive"):
        SaveAt(dt=0.0)
    with pytest.raises(InputError, match="use a larger dt or a shorter duration"):
        simulate(_bite(), duration=1e5, save=SaveAt(dt=1e-5))
    with pytest.raises(InputError, match="hinge stiffness factor"):
        scale_hinge_stiffness(base, -1.0)


@pytest.mark.parametrize("bad", [0.0, 1e-20, 0.5, float("nan"), True])
def test_tolerances_bounded_to_what_the_integrators_honour(bad):
    with pytest.raises(InputError, match="between 1e-12 and 0.01"):
        Tolerances(bad)
    with pytest.raises(InputError, match="atol_scale"):
        Tolerances(1e-6, atol_scale=bad)


def test_one_tolerance_meaning():
    # atol_scale defaults to rtol; the absolute tolerance of state i is atol_scale * its scale
    assert Tolerances(1e-6).atol.tolist() == Tolerances(1e-6, 1e-6).atol.tolist()
    np.testing.assert_allclose(Tolerances(1e-6, 1e-9).atol, 1e-9 * np.array([1e-2, 1e-2, 1.0, 1.0, 1.0]))


def test_scale_hinge_stiffness_scales_elastic_coefficients_only():
    base = Parameters.default()
    scaled = scale_hinge_stiffness(base, 0.8)
    for name in HINGE_STIFFNESS_PARAMETERS:
        assert scaled[name] == pytest.approx(0.8 * base[name], rel=1e-15)
    changed = {n for n, a, b in zip(base.as_dict(), base.values, scaled.values) if a != b}
    assert changed == set(HINGE_STIFFNESS_PARAMETERS)


def test_progress_callback_reports_and_leaves_the_result_unchanged():
    params = [Parameters.default().replace(i2_max_force=f) for f in (0.2, 0.3, 0.4, 0.5, 0.6, 0.7)]
    calls = []
    a = simulate(_bite(), params, **QS, save=SUMMARY_ONLY)
    b = simulate(_bite(), params, **QS, save=SUMMARY_ONLY, solver=DormandPrince(chunk=4), progress=lambda d, t: calls.append((d, t)))
    np.testing.assert_array_equal(a.peak_protraction_bml.values, b.peak_protraction_bml.values)
    assert calls == [(4, 6), (6, 6)]
    calls.clear()
    simulate(parse_pulses("i2=20@0-1"), form="quasi-static", solver=DOP853(), progress=lambda d, t: calls.append((d, t)))
    assert calls[-1] == (1001, 1001) and len(calls) >= 2
