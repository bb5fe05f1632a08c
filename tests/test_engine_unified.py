"""One engine for the open and the closed loop: one schema, one derived-output function, one
status enumeration, provenance on every output, and the compiled right-hand side's geometry
computed once with the same numbers bit for bit."""

import json
from pathlib import Path

import numpy as np
import pytest
from numba import njit

from buccalmass import status as outcome
from buccalmass.cli import main
from buccalmass.control import load_controller, replay_stimulus, simulate_closed_loop
from buccalmass.dopri import N_WORK, Q, Q_ACTIVE, T_ACTIVE, _rates
from buccalmass.dynamics import N_STATE, S_A_I1I3, S_A_I2, S_X, rhs_quasi_static
from buccalmass.errors import InputError, SolverError
from buccalmass.forces import i1i3_active_axial_force, muscle_axial_forces, muscle_state
from buccalmass.muscle import active_fraction
from buccalmass.params import Parameters
from buccalmass.schema import LOOP_COURSES, SUMMARY, TIME_COURSES
from buccalmass.solve import SaveAt, simulate
from buccalmass.solvers import DormandPrince, Tolerances

DURATION = 10.0
TOL = Tolerances(1e-10)


def _closed_and_replayed(rtol):
    """A closed-loop bite (reduced-bite, no load: the replayed stimulus is the whole input) and
    the open-loop run of the stimulus its own event log defines, both at rtol = atol_scale = ``rtol``."""
    ctl = load_controller("reduced-bite")
    tol = Tolerances(rtol)
    closed = simulate(ctl, form="quasi-static", duration=DURATION, tolerances=tol, save=SaveAt(dt=1e-3))
    opened = simulate(replay_stimulus(closed, ctl), form="quasi-static", duration=DURATION, tolerances=tol, save=SaveAt(dt=1e-3))
    return closed, opened


@pytest.fixture(scope="module")
def closed_and_replayed():
    return _closed_and_replayed(1e-10)


def _largest_difference(closed, opened, name):
    """Largest difference of a variable between the two runs over its largest magnitude [-]."""
    a, b = closed[name].values, opened[name].values
    assert a.shape == b.shape, name
    return float(np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-12))


def test_every_column_equals_the_open_loop_replay(closed_and_replayed):
    closed, opened = closed_and_replayed
    assert closed.status.item() == "ok" and int(closed.n_events) >= 4  # three protract/retract switches (measured: 6 changes)
    # both runs integrate the same equations with the same inputs from the same breakpoints (the
    # events, located to 1e-10 s), but with different step sequences (the closed loop's grasp state
    # and the open loop's quadratures are in their error norms): the columns agree to the global
    # error of the tolerance.  Measured at 1e-10: at most 1.2e-6 of a column's magnitude (v_m_s after
    # the third switch, where the motion is most sensitive); at 1e-8 at most 1.8e-4.
    for var in TIME_COURSES:
        assert _largest_difference(closed, opened, var.name) <= 1e-5, var.name
    for name in ("peak_protraction_bml", "peak_time_s", "i1i3_protraction_impulse_ns", "i1i3_active_impulse_ns",
                 "i1i3_active_time_s", "final_x_bml", "final_act_i2", "final_act_i1i3", "final_maxwell_force_n"):
        a, b = float(closed[name]), float(opened[name])
        assert abs(a - b) <= 1e-5 * max(abs(b), 1e-3), (name, a, b)


def test_the_difference_is_integration_error(closed_and_replayed):
    """The closed loop and its replay part by the integrators' error alone: 100x tighter
    tolerances shrink the difference of every state-derived column by far more than 10x
    (a different model, e.g. a wrong column, would not converge; measured: 130x-300x)."""
    loose = _closed_and_replayed(1e-8)
    for name in ("x_bml", "y_m", "v_m_s", "f_i2_n", "f_i1i3_n", "f_hinge_n", "maxwell_force_n", "a_i2"):
        assert _largest_difference(*closed_and_replayed, name) * 10 < _largest_difference(*loose, name), name


def test_closed_loop_has_the_whole_schema(closed_and_replayed):
    closed, _ = closed_and_replayed
    for var in TIME_COURSES + LOOP_COURSES + SUMMARY:
        assert var.name in closed, var.name
        if var.unit:
            assert closed[var.name].attrs["units"] == var.unit
    # y_m is the ring's major radius, millimetres (the open loop's 3.3-6.0 mm for a bite), not dY/dX
    assert 2e-3 < float(closed.y_m.min()) < float(closed.y_m.max()) < 8e-3


def test_step_limit_advice_works_for_the_closed_loop():
    ctl = load_controller("reduced-bite")
    with pytest.raises(SolverError, match="raise max_steps") as info:
        simulate(ctl, form="quasi-static", duration=DURATION, solver=DormandPrince(max_steps=50))
    assert "limit of 50 steps" in str(info.value)
    # the advice: a larger limit runs to the end
    ds = simulate(ctl, form="quasi-static", duration=DURATION, solver=DormandPrince(max_steps=100_000), save=SaveAt(summary_only=True))
    assert ds.status.item() == "ok" and ds.attrs["max_steps"] == 100_000


def test_a_course_subset_with_a_controller_is_refused_and_the_advice_works():
    """The closed loop builds every time course (its summary needs the derived ones): a subset is
    refused in one line rather than silently ignored, and the advice (all courses, then select)
    gives the variables asked for."""
    ctl = load_controller("reduced-bite")
    with pytest.raises(InputError, match="courses=None") as info:
        simulate(ctl, form="quasi-static", duration=2.0, save=SaveAt(courses=("x_m",)))
    assert "\n" not in str(info.value)
    ds = simulate(ctl, form="quasi-static", duration=2.0, save=SaveAt(courses=None))
    assert ds[["x_m"]].x_m.dims == ("time",) and np.isfinite(ds.x_m.values).all()


def test_atol_scale_reaches_the_closed_loop():
    ctl = load_controller("reduced-bite")
    loose = simulate(ctl, form="quasi-static", duration=4.0, tolerances=Tolerances(1e-6, 1e-3), save=SaveAt(summary_only=True))
    tight = simulate(ctl, form="quasi-static", duration=4.0, tolerances=Tolerances(1e-6, 1e-9), save=SaveAt(summary_only=True))
    assert loose.attrs["atol_scale"] == 1e-3 and tight.attrs["atol_scale"] == 1e-9
    assert int(tight.steps) > int(loose.steps)  # a tighter absolute tolerance takes more steps


def test_one_status_enumeration():
    assert outcome.NAMES[outcome.OK] == "ok" and len(set(outcome.NAMES)) == len(outcome.NAMES)
    for code in range(len(outcome.NAMES)):
        assert outcome.message(code, t=1.0, max_steps=10, gap=2.0, detail="x")  # every outcome has its message
    ds = simulate_closed_loop("reduced-swallow", duration=20.0, max_events=3)
    assert ds.status.item() == outcome.name(outcome.MAX_EVENTS)


@pytest.mark.parametrize("suffix", [".csv", ".nc"])
def test_closed_loop_outputs_carry_provenance(tmp_path, suffix):
    out = tmp_path / f"cl{suffix}"
    argv = ["simulate", "--controller", "reduced-bite", "--duration", "2", "--set", "i2_max_force=0.7", "--out", str(out)]
    assert main(argv) in (0, None)
    if suffix == ".csv":
        for path in (out, tmp_path / "cl.events.csv"):
            record = json.loads(path.with_name(path.name + ".provenance.json").read_text())
            assert "--controller reduced-bite" in record["command"] and record["parameters_changed"]["i2_max_force"]["value"] == 0.7
    else:
        import xarray as xr

        with xr.open_dataset(out, engine="h5netcdf") as ds:
            assert "--controller reduced-bite" in ds.attrs["command"] and ds.attrs["parameter_i2_max_force"] == 0.7
            assert 2e-3 < float(ds.y_m.min()) < 8e-3


@njit(cache=True)
def _rates_two_geometries(y, u_i2, u_i1i3, p, out):
    """The compiled integrator's rates as the public right-hand side followed by the quadratures'
    integrands, each with its own geometry (two ring solves): the reference of the merged one."""
    d = rhs_quasi_static(y[:N_STATE], u_i2, u_i1i3, p)
    for i in range(N_STATE):
        out[i] = d[i]
    a0 = p.activation_offset
    act = active_fraction(y[S_A_I1I3], a0)
    state = muscle_state(y[S_X], active_fraction(y[S_A_I2], a0), act, p)
    out[Q] = muscle_axial_forces(state, d[S_X], p)[1]
    out[Q_ACTIVE] = i1i3_active_axial_force(state, d[S_X], p) if act > 0.0 else 0.0
    out[T_ACTIVE] = 0.0


@njit(cache=True)
def _rates_once(y, u_i2, u_i1i3, p, out):
    _rates(0.0, y, (u_i2, u_i1i3, p), out)


def test_geometry_once_gives_the_same_rates_bit_for_bit():
    p = Parameters.default().record
    rng = np.random.default_rng(7)
    a = np.empty(N_WORK)
    b = np.empty(N_WORK)
    for _ in range(2000):
        y = np.zeros(N_WORK)
        y[S_X] = p.rest_position + rng.uniform(-2e-3, 9e-3)  # retracted to fully protracted
        y[S_A_I2] = rng.uniform(-0.1, 1.1)
        y[S_A_I1I3] = rng.uniform(-0.1, 1.1)
        y[4] = rng.uniform(-0.05, 0.05)
        u = rng.uniform(0.0, 1.0, 2)
        _rates_once(y, u[0], u[1], p, a)
        _rates_two_geometries(y, u[0], u[1], p, b)
        assert np.array_equal(a, b, equal_nan=True)


def test_only_the_time_courses_asked_for_are_built():
    from buccalmass.errors import InputError
    from buccalmass.stimulus import parse_pulses

    bite = parse_pulses("i2=20@0-5;i1i3=20@3-8.5")
    full = simulate(bite, form="quasi-static", output="arrays")
    some = simulate(bite, form="quasi-static", save=SaveAt(courses=("x_m",)), output="arrays")
    assert set(some) - {v.name for v in SUMMARY} == {"time", "x_m"}
    assert np.array_equal(some["x_m"], full["x_m"])  # the same integration: the states themselves
    # the summary then comes from the solver's quadratures along its steps, as in a summary-only
    # run (the same steps: the quadratures are error-controlled), not from the samples
    alone = simulate(bite, form="quasi-static", save=SaveAt(summary_only=True), output="arrays")
    for var in SUMMARY:
        assert np.array_equal(some[var.name], alone[var.name], equal_nan=var.name not in ("status", "message", "i1i3_protracts")), var.name
    with pytest.raises(InputError, match="not time courses of the schema"):
        SaveAt(courses=("x_mm",))


def test_a_csv_is_written_without_xarray_or_pandas(tmp_path):
    import subprocess
    import sys

    import buccalmass

    out = tmp_path / "x.csv"
    code = (
        "import sys; from buccalmass.cli import main; "
        f"main(['simulate', '--quasi-static', '--pulses', 'i2=20@0-2', '--out', {str(out)!r}]); "
        "print(sorted(m for m in ('xarray', 'pandas', 'dask', 'dask.array') if m in sys.modules))"
    )
    env = dict(__import__("os").environ, PYTHONPATH=str(Path(buccalmass.__file__).parents[1]))  # this tree's package
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, env=env)
    assert done.stdout.strip().splitlines()[-1] == "[]", done.stdout
    header = out.read_text().splitlines()[0].split(",")
    assert header == ["time_s"] + [v.name for v in TIME_COURSES]
    assert (tmp_path / "x.csv.provenance.json").exists()
