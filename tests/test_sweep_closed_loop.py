"""Closed-loop sweeps: factors that are thresholds of a controller (issue 14 in the sweep machinery).

The members run in this process through the task function the Dask workers run
(:func:`buccalmass.sweeps.run.compute_chunk`); ``tests/test_sweep_cli.py`` runs the
machinery itself on real clusters.
"""

import numpy as np
import pytest
import xarray as xr

from cli_helpers import run_cli
from buccalmass.control import simulate_closed_loop
from buccalmass.control.cycles import cycle_table, periods_from_events
from buccalmass.control.spec import compile_controller, load_controller
from buccalmass.errors import InputError
from buccalmass.params import Parameters
from buccalmass.sweeps import store as st
from buccalmass.sweeps.run import _factor_attrs, _outputs, compute_chunk, plan_sweep
from buccalmass.sweeps.spec import load_spec, parse_spec

X_ON = 'controller = "reduced-swallow"\nduration_s = 30.0\n[design]\nkind = "grid"\n'


def run_in_process(spec, out, chunk_size):
    plan = plan_sweep(spec, out, chunk_size=chunk_size)
    st.create_store(plan.out, plan.table, _factor_attrs(spec), plan.attrs, plan.job.chunk_size, plan.times, _outputs(spec))
    for chunk in range(plan.n_chunks):
        compute_chunk(plan.job, chunk)
    return xr.open_zarr(plan.out).load()


def test_members_agree_with_single_closed_loop_runs(tmp_path):
    spec = parse_spec(X_ON + 'n = 1\n[factors]\ncontroller.x_on = { values = [0.12, 0.2, 0.32] }\ni2_max_force = { values = [0.24, 0.27] }\n')
    ds = run_in_process(spec, tmp_path / "x.zarr", chunk_size=4)
    assert ds.sizes["member"] == 6 and bool(ds.chunk_done.all())
    assert ds["controller.x_on"].attrs["units"] == "BML" and ds["cycle_period_s"].attrs["units"] == "s"
    ctl = load_controller("reduced-swallow")
    for k in range(6):
        x_on, f_i2 = float(ds["controller.x_on"][k]), float(ds["i2_max_force"][k])
        one = simulate_closed_loop(ctl, Parameters.default().replace(i2_max_force=f_i2), 30.0, thresholds={"x_on": x_on})
        assert str(ds.status[k].values) == str(one.status.values)
        # the same compiled run, batched or alone: equal to round-off
        np.testing.assert_allclose(float(ds.peak_protraction_bml[k]), float(one.peak_protraction_bml), rtol=1e-12)
        assert int(ds.n_events[k]) == int(one.n_events)
        # the behaviour of each cycle, from the single run's own time courses
        kinds = cycle_table(one).behaviour.to_list()
        assert [int(ds[f"n_{b}_cycles"][k]) for b in ("bite", "swallow", "rejection")] == [kinds.count(b) for b in ("bite", "swallow", "rejection")]
        # every complete cycle is counted once: the counts (sampled onsets) add up to n_cycles (event log)
        assert sum(int(ds[f"n_{b}_cycles"][k]) for b in ("bite", "swallow", "rejection")) == int(ds.n_cycles[k])
    # x_on only: swallows below the boundary, bites above (issue 14's measured boundary: pure
    # swallows up to 0.17 BML, pure bites from 0.245 BML; peaks 0.21 and 0.53 BML, control/report.py)
    peak = ds.peak_protraction_bml.values
    assert np.all(peak[ds["controller.x_on"].values == 0.12] < 0.3)
    assert np.all(peak[ds["controller.x_on"].values == 0.32] > 0.5)
    assert np.all(ds.n_cycles.values >= 2) and np.all(np.isfinite(ds.cycle_period_s.values))
    # ... and by the paper's criterion per cycle (I1/I3's impulse up to the peak): all swallows, all bites
    low, high = ds["controller.x_on"].values == 0.12, ds["controller.x_on"].values == 0.32
    assert np.all(ds.n_swallow_cycles.values[low] == ds.n_cycles.values[low])
    assert np.all(ds.n_bite_cycles.values[high] == ds.n_cycles.values[high])


def test_cycle_periods_from_the_event_log_match_the_sampled_cycles():
    # independent paths: the sampled I2 drive of a full run (cycle_table) vs the event log alone
    ctl = load_controller("reduced-swallow")
    run = simulate_closed_loop(ctl, None, 40.0, thresholds={"x_on": [0.14, 0.3]})
    cc = compile_controller(ctl)
    periods = periods_from_events(cc, run.event_time_s.values, run.event_neuron.values, run.event_value.values, run.n_events.values, 40.0)
    for k in range(2):
        table = cycle_table(run.isel(member=k))
        assert len(table) == periods[k].size >= 2
        # onsets located to 1e-10 s vs on the 1-ms output grid: within one sample
        np.testing.assert_allclose(periods[k], table.period_s.to_numpy(), atol=1.01e-3)


@pytest.mark.parametrize("text, message", [
    ('stimulus = "i2=20@0-5"\n' + X_ON + 'n = 2\n[factors]\ncontroller.x_on = [0.1, 0.3]', "not both"),
    ('stimulus = "i2=20@0-5"\nduration_s = 8\n[design]\nn = 2\n[factors]\ncontroller.x_on = [0.1, 0.3]', "needs controller = NAME"),
    (X_ON + 'n = 2\n[factors]\ncontroller.x_onn = [0.1, 0.3]', "no comparator 'x_onn' (thresholds: controller.x_on, controller.x_terminate"),
    (X_ON + 'n = 2\n[factors]\nx_on = [0.1, 0.3]', "the controller's thresholds are controller.x_on"),
    ('controller = "reduced-swallow"\n[design]\nn = 2\n[factors]\ncontroller.x_on = [0.1, 0.3]', "needs duration_s"),
    ('controller = "no-such"\nduration_s = 8\n[factors]\ncontroller.x_on = [0.1, 0.3]', "controller: controller 'no-such': not a built-in"),
    ('load = "seaweed"\nstimulus = "i2=20@0-5"\n[design]\nn = 2\n[factors]\ni2_max_force = [0.2, 0.3]', "give controller = NAME"),
    ('form = "full"\n' + X_ON + 'n = 2\n[factors]\ncontroller.x_on = [0.1, 0.3]', "quasi-static form only"),
    (X_ON + 'n = 2\n[factors]\ncontroller.x_on = [0.1, 0.3]\n[save]\ntime_courses = true', "not available for a closed-loop sweep"),
])
def test_bad_closed_loop_specs_are_one_line_errors(text, message):
    with pytest.raises(InputError, match=None) as info:
        parse_spec(text, where="s.toml")
    assert message in str(info.value) and "\n" not in str(info.value)


def test_bad_threshold_name_exits_2_and_writes_nothing(tmp_path, capsys):
    spec = tmp_path / "bad.toml"
    spec.write_text(X_ON + 'n = 2\n[factors]\ncontroller.x_of = [0.1, 0.3]\n')
    out = tmp_path / "out.zarr"
    code, _, err = run_cli(["sweep", str(spec), "--out", str(out)], capsys)
    err = err.strip()
    assert code == 2 and "no comparator 'x_of'" in err and len(err.splitlines()) == 1 and not out.exists()


def test_a_load_and_a_quoted_threshold_key_are_read(tmp_path):
    spec = parse_spec('controller = "reduced-swallow"\nload = "seaweed"\nduration_s = 20.0\n[design]\nn = 2\n'
                      '[factors]\n"controller.x_on" = [0.12, 0.16]\n')
    assert spec.closed_loop and spec.load.name == "seaweed" and spec.factor_names == ("controller.x_on",)
    assert '"load":{"after_break"' in spec.canonical_json()  # the load's every field is in the store's spec


def test_the_store_spec_keeps_the_neurons_evaluation_order():
    from dataclasses import replace

    spec = load_spec("sweep-x-on")
    ctl = spec.controller
    swapped = replace(ctl, neurons=dict(reversed(list(ctl.neurons.items()))))
    assert replace(spec, controller=swapped).canonical_json() != spec.canonical_json()


def test_shipped_x_on_example():
    spec = load_spec("sweep-x-on")
    assert spec.closed_loop and spec.controller.name == "reduced-swallow" and spec.n_members == 41


@pytest.mark.slow
def test_a_closed_loop_sweep_through_the_command_is_the_in_process_store(tmp_path):
    # real processes: the command on a local Dask cluster vs the same tasks run in this process
    import os
    import subprocess
    import sys
    from pathlib import Path

    text = X_ON + 'n = 3\n[factors]\ncontroller.x_on = [0.12, 0.3]\ni2_max_force = { values = [0.24, 0.27] }\n'
    spec_file = tmp_path / "loop.toml"
    spec_file.write_text(text)
    src = str(Path(__file__).resolve().parents[1] / "src")
    env = dict(os.environ, PYTHONPATH=src + os.pathsep + os.environ.get("PYTHONPATH", ""))
    out = tmp_path / "cli.zarr"
    r = subprocess.run([sys.executable, "-m", "buccalmass", "sweep", str(spec_file), "--out", str(out), "--workers", "2"],
                       env=env, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    run_in_process(load_spec(spec_file), tmp_path / "here.zarr", chunk_size=None)
    files = lambda store: {str(p.relative_to(store)): p.read_bytes() for p in sorted(store.rglob("*")) if p.is_file()}
    a, b = files(out), files(tmp_path / "here.zarr")
    assert sorted(a) == sorted(b) and all(a[k] == b[k] for k in a)


def test_closed_loop_batches_give_the_outputs_of_one_batch(monkeypatch):
    # members are run CLOSED_LOOP_BATCH at a time (to bound the samples held); the split must not show
    from buccalmass.sweeps import run

    ctl = load_controller("reduced-swallow")
    params = [Parameters.default()] * 5
    thresholds = {"x_on": np.array([0.12, 0.18, 0.2, 0.26, 0.3])}
    whole = run.solve_closed_loop_members(ctl, None, thresholds, params, 20.0, 1e-3)
    monkeypatch.setattr(run, "CLOSED_LOOP_BATCH", 2)
    split = run.solve_closed_loop_members(ctl, None, thresholds, params, 20.0, 1e-3)
    assert whole.keys() == split.keys() == set(st.CLOSED_LOOP_OUTPUTS)
    for name in whole:
        np.testing.assert_array_equal(whole[name], split[name], err_msg=name)
