"""The equilibrium a sweep member's run ends in (issue 10): the final state threaded through the
one pipeline, and its continuation at the final activations (the Fig 6 report's definition)."""

import numpy as np
import xarray as xr

from buccalmass.analysis.behaviours import end_attractors
from buccalmass.analysis.equilibria import find_equilibria
from buccalmass.analysis.settling import settle_many
from buccalmass.params import Parameters
from buccalmass.solve import SaveAt, simulate
from buccalmass.stimulus import parse_pulses
from buccalmass.sweeps import store as st
from buccalmass.sweeps.run import _factor_attrs, _outputs, compute_chunk, plan_sweep, solve_members
from buccalmass.sweeps.spec import parse_spec

BITE = parse_pulses("i2=20@0-5;i1i3=20@3-8.5")
EARLY = parse_pulses("i2=20@0-5;i1i3=20@1-8.5")  # I1/I3 before the sphere passes the unstable equilibrium
OFF = parse_pulses("i2=0@0-2")


def test_the_final_state_of_a_summary_only_run_is_the_last_sample():
    full = simulate([BITE, EARLY, OFF], form="quasi-static")
    summary = simulate([BITE, EARLY, OFF], form="quasi-static", save=SaveAt(summary_only=True), duration=8.5)
    full8 = simulate([BITE, EARLY, OFF], form="quasi-static", duration=8.5)
    for name, course in (("final_x_bml", "x_bml"), ("final_act_i2", "act_i2"), ("final_act_i1i3", "act_i1i3"), ("final_maxwell_force_n", "maxwell_force_n")):
        np.testing.assert_array_equal(summary[name].values, full8[course].values[:, -1])  # the same steps: bitwise
        assert summary[name].attrs["units"] == {"final_maxwell_force_n": "N", "final_x_bml": "BML"}.get(name, "1")
    assert full.final_x_bml.values[2] == 0.0  # nothing stimulated: the run stays at rest


def test_a_member_with_both_muscles_off_ends_at_rest():
    # independent: rest is an equilibrium by the calibration (docs/calibration.md), X_rest < 0;
    # i1i3_activation_b acts only through a stimulated I1/I3 (the Sobol known answer of test_sensitivity.py)
    out = solve_members([OFF, OFF], [Parameters.default(), Parameters.default().replace(i1i3_activation_b=0.5)], 2.0, 1e-3, "quasi-static", False)
    np.testing.assert_allclose(out["end_equilibrium_bml"], 0.0, atol=1e-9)
    assert list(out["end_attractor"]) == ["retracted", "retracted"]


def test_the_end_equilibrium_is_an_attracting_equilibrium_and_the_long_time_limit():
    out = solve_members([BITE, EARLY], [Parameters.default()] * 2, 8.5, 1e-3, "quasi-static", False)
    p = Parameters.default().record
    for k in range(2):
        # independent: the attracting sets found by root finding of the static forces at the final activations
        sets = [e for e in find_equilibria(out["final_act_i2"][k], out["final_act_i1i3"][k], p) if e.attracting]
        bml = lambda x: (x - p.rest_position) / p.buccal_mass_length
        assert any(bml(e.lo_m) - 1e-4 <= out["end_equilibrium_bml"][k] <= bml(e.hi_m) + 1e-4 for e in sets), (k, sets)
    # the bite ends protracted, the early onset retracted: I1/I3's two stable equilibria, -0.074 and
    # 0.577 BML at I1/I3 maximal (buccalmass equilibria --i1i3 0.8; measured from this code, 03:10 UTC:
    # -0.0736 and 0.5745 here, at the runs' final activations)
    assert list(out["end_attractor"]) == ["protracted", "retracted"]
    # equilibrium = long-time limit: twice as long a continuation at the Fig 6 report's tolerance (1e-8)
    # ends within 1e-4 BML (measured from this code over 2,048 members at END_EQUILIBRIUM_RTOL = 1e-5:
    # at most 5.0e-5 BML, sweeps/run.py)
    longer = settle_many(out["final_x_bml"], out["final_act_i2"], out["final_act_i1i3"], out["final_maxwell_force_n"], duration=400.0)
    np.testing.assert_allclose(out["end_equilibrium_bml"], longer, atol=1e-4)


def test_a_failed_member_has_no_end_equilibrium():
    settled, labels = end_attractors([np.nan, 0.0], [0.0, 0.0], [0.0, 0.0], [0.0, 0.0], on_failure="status")
    assert np.isnan(settled[0]) and labels[0] == "" and labels[1] == "retracted"


def test_the_store_holds_the_end_equilibrium(tmp_path):
    spec = parse_spec('stimulus = "i2=20@0-5;i1i3=20@{onset_s}-8.5"\n[design]\nkind="grid"\nn=3\n[factors]\nonset_s=[1.0, 3.0]\n')
    plan = plan_sweep(spec, tmp_path / "e.zarr", chunk_size=2)
    st.create_store(plan.out, plan.table, _factor_attrs(spec), plan.attrs, plan.job.chunk_size, plan.times, _outputs(spec))
    for chunk in range(plan.n_chunks):
        compute_chunk(plan.job, chunk)
    ds = xr.open_zarr(plan.out).load()
    assert ds.end_equilibrium_bml.attrs["units"] == "BML" and ds.final_x_bml.attrs["units"] == "BML"
    # I1/I3 from 1 s: retracted before I2 carries the sphere past I1/I3's unstable equilibrium; from 2 and 3 s: protracted
    assert list(ds.end_attractor.values) == ["retracted", "protracted", "protracted"]
    ref = solve_members([parse_pulses(f"i2=20@0-5;i1i3=20@{o!r}-8.5") for o in ds.onset_s.values.tolist()], [Parameters.default()] * 3, 8.5, 1e-3, "quasi-static", False)
    np.testing.assert_array_equal(ds.end_equilibrium_bml.values, ref["end_equilibrium_bml"])
