"""Sweep specs and designs (buccalmass.sweeps.spec), checked without running the engine."""

import math
import time

import numpy as np
import pytest

from buccalmass.errors import InputError
from buccalmass.params import SPECS
from buccalmass.sweeps.run import DEFAULT_CHUNK, TASK_MULTIPLE, chunk_size_for, sweep_duration
from buccalmass.timegrid import output_grid
from buccalmass.sweeps.spec import check_out, design_table, member_stimulus, parse_spec

BASE = """
stimulus = "i2={i2_hz}@0-5;i1i3=20@{onset_s}-8.5"
[design]
kind = "{kind}"
n = {n}
seed = 1
[factors]
i2_max_force = [0.18, 0.30]
onset_s = [1.0, 5.0]
i2_hz = {{ values = [10, 15, 20] }}
"""


def spec_of(kind="lhs", n=64):
    return parse_spec(BASE.replace("{kind}", kind).replace("{n}", str(n)).replace("{{", "{").replace("}}", "}"))


def test_grid_is_the_full_factorial():
    spec = spec_of("grid", 4)
    table = design_table(spec)
    # independent count: 4 points for each of 2 ranges times the 3 listed values
    assert spec.n_members == 4 * 4 * 3 == table["onset_s"].size
    rows = set(zip(table["i2_max_force"], table["onset_s"], table["i2_hz"]))
    assert len(rows) == spec.n_members  # every combination once
    assert sorted(set(table["onset_s"])) == pytest.approx([1.0, 1 + 4 / 3, 1 + 8 / 3, 5.0])  # linspace(1, 5, 4)


@pytest.mark.parametrize("kind", ["sobol", "lhs", "random"])
def test_sampled_designs_stay_in_range_and_repeat_with_the_seed(kind):
    a, b = design_table(spec_of(kind, 64)), design_table(spec_of(kind, 64))
    for name in a:
        np.testing.assert_array_equal(a[name], b[name])  # same seed, same members
    assert np.all((0.18 <= a["i2_max_force"]) & (a["i2_max_force"] <= 0.30))
    assert np.all((1.0 <= a["onset_s"]) & (a["onset_s"] <= 5.0))
    assert set(a["i2_hz"]) <= {10.0, 15.0, 20.0}


@pytest.mark.parametrize("kind", ["sobol", "lhs"])
def test_stratified_designs_fill_every_bin_once(kind):
    # a Latin hypercube has exactly one sample in each of n equal bins per factor (by construction);
    # a base-2 Sobol' net of 2^m points has the same property in each coordinate (Owen scrambling keeps it)
    n = 64
    x = design_table(spec_of(kind, n))["onset_s"]
    bins = np.floor((x - 1.0) / 4.0 * n).astype(int)
    assert sorted(bins) == list(range(n))


def test_value_lists_are_used_in_balanced_proportions():
    # sobol: each third of [0, 1) holds 64/3 points up to the net's discrepancy (<= 1 per bin at 2^6)
    counts = np.unique(design_table(spec_of("sobol", 64))["i2_hz"], return_counts=True)[1]
    assert counts.sum() == 64 and counts.min() >= 20


def test_placeholders_are_filled_and_their_units_known():
    spec = spec_of("lhs", 8)
    units = {f.name: f.unit for f in spec.factors}
    assert units == {"i2_max_force": "N", "onset_s": "s", "i2_hz": "Hz"}
    stim = member_stimulus(spec.stimulus_template, {"i2_hz": 15.0, "onset_s": 2.5})
    assert stim.time_s.tolist() == [0.0, 2.5, 5.0, 8.5]
    assert stim.i2_hz.tolist() == [15.0, 15.0, 0.0, 0.0]


def test_default_duration_is_the_latest_end_of_any_member():
    spec = parse_spec('stimulus = "i2=20@0-{end_s}"\n[design]\nkind="grid"\nn=3\n[factors]\nend_s=[2.0, 6.0]')
    assert sweep_duration(spec, design_table(spec)) == 6.0


def test_chunks_depend_on_the_sweep_only():
    # 100,000 / DEFAULT_CHUNK (4,096) is 25 tasks (ceil(100,000 / 16) = 6,250 members is more than
    # DEFAULT_CHUNK), rounded up to a multiple of TASK_MULTIPLE (4): 28 chunks of ceil(100,000 / 28)
    assert chunk_size_for(100_000) == math.ceil(100_000 / 28) == 3572
    assert chunk_size_for(300) == math.ceil(300 / 16)  # MIN_TASKS, already a multiple of 4
    # every summary-only sweep of more than 225 members: equal shares for 1, 2 or 4 workers
    for n in range(226, 60_000, 97):
        size = chunk_size_for(n)
        assert size <= DEFAULT_CHUNK and -(-n // size) % TASK_MULTIPLE == 0, n
    # time courses: one variable's chunk at most 4 MiB
    assert chunk_size_for(100_000, 8501) * 8501 * 8 <= 4 * 2**20
    grid = output_grid(8.5, 1e-3)
    assert grid.size == 8501 and grid[-1] == 8.5


BAD = [
    ('stimulus = "i2=20@0-5"\n[design]\nkind="grid"\nn=2\n[factors]\ni2_max_forse=[0.1, 0.2]', "did you mean i2_max_force"),
    ('stimulus = "i2=20@0-5"\n[design]\nkind="grid"\nn=2\n[factors]\nonset_s=[1, 2]', "not a parameter or a stimulus placeholder"),
    ('stimulus = "i2=20@{onset_s}-5"\n[design]\nkind="grid"\nn=2\n[factors]\ni2_max_force=[0.1, 0.2]', "placeholder {onset_s} has no entry"),
    ('stimulus = "i2=20@0-5"\n[design]\nkind="grid"\nn=2\n[factors]\ni2_max_force=[-1, 0.2]', "i2_max_force must be >= 0"),
    ('stimulus = "i2=20@0-5"\n[design]\nkind="grid"\nn=2\n[factors]\nsphere_radius=[0.001, 0.1]', "sphere_radius must be <= 0.05"),
    ('stimulus = "i2=20@0-5"\n[design]\nkind="grid"\nn=2\n[factors]\n', "[factors] is empty"),
    ('stimulus = "i2=20@0-5"\n[design]\nkind="sobol"\nn=100\nseed=1\n[factors]\ni2_max_force=[0.1, 0.2]', "power of 2"),
    ('stimulus = "i2=20@0-5"\n[design]\nkind="lhs"\nn=0\nseed=1\n[factors]\ni2_max_force=[0.1, 0.2]', "n must be a positive integer"),
    ('stimulus = "i2=20@0-5"\n[design]\nkind="halton"\nn=8\n[factors]\ni2_max_force=[0.1, 0.2]', "kind must be one of"),
    ('stimulus = "i2=20@0-5"\n[design]\nkind="lhs"\nn=8\n[factors]\ni2_max_force=[0.1, 0.2]', "needs a seed"),
    ('stimulus = "i2=20@0-5"\n[design]\nkind="grid"\nn=2\n[factors]\ni2_max_force=[0.2, 0.1]', "is empty; need low < high"),
    ('stimulus = "i2=20@0-5;i1i3=20@{on}-8.5"\n[design]\nkind="grid"\nn=2\n[factors]\non=[1, 9]', "need 0 <= start < end"),
    ('stimulus = "i2=20@0-5"\nstimulus_file="x.csv"\n[factors]\ni2_max_force=[0.1, 0.2]', "exactly one of stimulus"),
    ('stimulus = "i2=20@0-5"\nform="fast"\n[factors]\ni2_max_force=[0.1, 0.2]', "form must be one of"),
    ('stimulus = "i2=20@0-5"\n[save]\ndt=0\n[design]\nn=2\n[factors]\ni2_max_force=[0.1, 0.2]', "dt must be > 0"),
    ('stimulus = "i2=20@0-5"\nextra=1\n[factors]\ni2_max_force=[0.1, 0.2]', "unknown key 'extra'"),
    ('stimulus = "i2=20@0-5"\n[design]\nn=2\n[set]\ni2_max_force=0.3\n[factors]\ni2_max_force=[0.1, 0.2]', "also fixed in [set]"),
    ('stimulus = "i2=20@0-5"\n[design]\nn=2\n[factors]\ni2_max_force={values=[]}', "non-empty list"),
    ("stimulus = 'i2=20@0-5'\n[design\n", "not valid TOML"),
    # the template is read by the --pulses grammar (buccalmass.stimulus.pulse_fields): what it does not define is refused here
    ('stimulus = "i2=20@0-5;;i1i3=20@{on}-8.5"\n[design]\nn=2\n[factors]\non=[1, 2]', "s.toml: stimulus: pulse 2 is empty"),
    ('stimulus = "i2=20@0-5;"\n[design]\nn=2\n[factors]\ni2_max_force=[0.1, 0.2]', "s.toml: stimulus: pulse 2 is empty"),
    ('stimulus = "i2=20@0-{e"\n[design]\nn=2\n[factors]\ni2_max_force=[0.1, 0.2]', "s.toml: stimulus: cannot read 'i2=20@0-{e'"),
    ('stimulus = "i2=-20@0-5"\n[design]\nn=2\n[factors]\ni2_max_force=[0.1, 0.2]', "s.toml: stimulus: cannot read"),
    ('stimulus = " "\n[design]\nn=2\n[factors]\ni2_max_force=[0.1, 0.2]', "s.toml: stimulus: empty"),
]


@pytest.mark.parametrize("text,message", BAD)
def test_bad_specs_are_one_line_errors(text, message):
    with pytest.raises(InputError) as info:
        parse_spec(text, where="s.toml")
    assert message in str(info.value)
    assert "\n" not in str(info.value) and str(info.value).startswith("s.toml")


def test_limits_come_from_the_parameter_table():
    # the allowed range of parameters.toml, not a copy here: its upper bound passes, just past it fails
    top = SPECS["sphere_radius"].max
    parse_spec(f'stimulus = "i2=20@0-5"\n[design]\nn=2\n[factors]\nsphere_radius=[0.004, {top!r}]')
    with pytest.raises(InputError, match="sphere_radius must be <="):
        parse_spec(f'stimulus = "i2=20@0-5"\n[design]\nn=2\n[factors]\nsphere_radius=[0.004, {top * 1.01!r}]')


def test_shipped_examples_are_valid():
    from importlib import resources

    from buccalmass.sweeps.spec import load_spec

    examples = sorted(p for p in resources.files("buccalmass").joinpath("data/examples").iterdir() if p.name.endswith(".toml"))
    assert len(examples) >= 3
    for path in examples:
        spec = load_spec(path, design_required=not path.name.startswith("sensitivity"))
        assert spec.n_members >= 1


def test_time_courses_are_stored_per_member_and_match_the_summary(tmp_path):
    # tasks run in this process (no cluster): the chunk function is the same the workers run
    import xarray as xr

    from buccalmass.sweeps import store as st
    from buccalmass.sweeps.run import _factor_attrs, compute_chunk, plan_sweep

    spec = parse_spec(
        'stimulus = "i2=20@0-5;i1i3=20@{onset_s}-8.5"\n[design]\nkind="grid"\nn=3\n'
        "[factors]\nonset_s=[2.0, 4.0]\ni2_max_force={values=[0.24, 0.3]}\n[save]\ntime_courses=true\ndt=0.01"
    )
    plan = plan_sweep(spec, tmp_path / "tc.zarr", chunk_size=4)
    st.create_store(plan.out, plan.table, _factor_attrs(spec), plan.attrs, plan.job.chunk_size, plan.times)
    assert not st.done_chunks(plan.out).any()
    for chunk in range(plan.n_chunks):
        assert compute_chunk(plan.job, chunk) == min(4, 6 - 4 * chunk)
    ds = xr.open_zarr(plan.out).load()
    assert bool(ds.chunk_done.all()) and ds.x_bml.shape == (6, 851)  # 8.5 s every 10 ms, both ends
    assert ds.time.values[-1] == 8.5
    # the summary is over the same samples (plus the stimulus's breakpoints, which lie on the grid here)
    np.testing.assert_allclose(ds.x_bml.max("time"), ds.peak_protraction_bml, rtol=0, atol=1e-12)
    assert np.all(ds.act_i1i3.sel(time=1.0) == ds.act_i1i3.sel(time=0.0))  # I1/I3 off before its onset (>= 2 s)


def test_members_are_the_objects_the_checked_constructors_make(tmp_path):
    from buccalmass.params import Parameters
    from buccalmass.sweeps.run import build_members, plan_sweep

    spec = spec_of("lhs", 32)
    plan = plan_sweep(spec, tmp_path / "m.zarr")
    stimuli, params = build_members(plan.job, plan.table)
    for k in (0, 13, 31):
        values = {name: plan.table[name][k] for name in ("i2_hz", "onset_s")}
        ref = member_stimulus(spec.stimulus_template, values)  # parse_pulses, every check
        for column in ("time_s", "i2_hz", "i1i3_hz"):
            np.testing.assert_array_equal(getattr(stimuli[k], column), getattr(ref, column))
        expected = Parameters.default().replace(i2_max_force=plan.table["i2_max_force"][k])
        np.testing.assert_array_equal(params[k].values, expected.values)
        assert not params[k].values.flags.writeable and not stimuli[k].time_s.flags.writeable


def test_template_members_equal_the_parsed_pulses_when_breakpoints_coincide():
    from buccalmass.sweeps.members import PulseTemplate

    # an onset on I2's end or at 0 makes two breakpoints one; a member's levels are those of
    # its own pulse string parsed with every check (parse_pulses)
    template = "i2={f}@0-5;i1i3=20@{on}-8.5"
    values = {"f": np.array([20.0, 7.5, 0.0, 30.0]), "on": np.array([5.0, 0.0, 3.25, 8.0])}
    stimuli = PulseTemplate.parse(template).build(values, 4)
    for k, stim in enumerate(stimuli):
        ref = member_stimulus(template, {name: v[k] for name, v in values.items()})
        for column in ("time_s", "i2_hz", "i1i3_hz"):
            np.testing.assert_array_equal(getattr(stim, column), getattr(ref, column))
            assert not getattr(stim, column).flags.writeable


def test_design_check_names_the_bad_member():
    from buccalmass.sweeps.members import PulseTemplate

    template = PulseTemplate.parse("i2=20@0-{e};i2=10@{s}-8")
    values = {"e": np.array([1.0, 2.5, 1.0]), "s": np.array([2.0, 2.0, 3.0])}
    with pytest.raises(InputError, match=r"member 1 \(e=2.5, s=2\): pulse i2: pulses overlap"):
        template.check(values, 3, "s.toml")
    template.check({"e": values["e"][[0, 2]], "s": values["s"][[0, 2]]}, 2, "s.toml")  # the others are fine


def test_a_template_outside_the_pulse_grammar_is_refused_not_skipped():
    from buccalmass.sweeps.members import PulseTemplate

    assert PulseTemplate.parse(" i2 = 20 @ 0 - {e} ").pulses == (("i2", 20.0, 0.0, "e"),)
    for bad in ("i2=20@0-5;;i2=10@6-8", "i2=20@0-5 i2=10@6-8", "i3=20@0-5"):
        with pytest.raises(InputError, match="^s.toml: stimulus: "):
            PulseTemplate.parse(bad, "s.toml: stimulus")


def test_out_is_checked_before_any_work(tmp_path):
    (tmp_path / "taken.zarr").write_text("a file")
    with pytest.raises(InputError, match="is a file, not a Zarr folder"):
        check_out(tmp_path / "taken.zarr")
    with pytest.raises(InputError, match="cannot write in"):
        check_out(tmp_path / "taken.zarr" / "inner.zarr")  # its nearest existing "folder" is that file
    with pytest.raises(InputError, match="name it"):
        check_out(tmp_path / "store")
    assert check_out(tmp_path / "new" / "s.zarr") == tmp_path / "new" / "s.zarr"  # a folder still to be made is not an error here


def test_a_new_stores_chunk_tasks_wait_for_the_skeleton_task(tmp_path):
    # A new store's skeleton is a task (write_skeleton) and its chunk tasks get their factors with
    # them: a chunk task computes, then waits for the skeleton's Event before it writes.  On an
    # in-process Dask cluster (threads): the chunk is not finished while the store does not exist,
    # and once the skeleton is written it is, with the outputs of the same chunk run without Dask.
    import dataclasses

    import xarray as xr
    from dask.distributed import Client, LocalCluster

    from buccalmass.sweeps import store as st
    from buccalmass.sweeps.run import _chunk_factors, _factor_attrs, _outputs, compute_chunk, plan_sweep, write_skeleton

    spec = spec_of("lhs", 8)
    plan = plan_sweep(spec, tmp_path / "new.zarr", chunk_size=4)
    job = dataclasses.replace(plan.job, skeleton_event="test-skeleton")
    with LocalCluster(n_workers=1, threads_per_worker=2, processes=False, dashboard_address=None) as cluster, Client(cluster) as client:
        chunk = client.submit(compute_chunk, job, 1, _chunk_factors(plan, 1), pure=False)
        time.sleep(1.0)  # ample for 4 members (a few ms each): the task is waiting, not computing
        assert not chunk.done() and not plan.out.exists()
        skeleton = (write_skeleton, job.skeleton_event, plan.out, plan.table, _factor_attrs(spec), plan.attrs,
                    job.chunk_size, plan.times, _outputs(spec))
        client.submit(*skeleton, pure=False).result()
        assert chunk.result(timeout=60) == 4
        # Dask reruns a finished task whose worker died while the client holds its future: the
        # skeleton task run again in this run must leave the written chunk alone (seen in CI's
        # killed-worker test: "6 chunks not marked done after the run")
        client.submit(*skeleton, pure=False).result()
    assert st.done_chunks(plan.out).tolist() == [False, True]
    via_dask = xr.open_zarr(plan.out).isel(member=slice(4, 8)).load()
    other = plan_sweep(spec, tmp_path / "ref.zarr", chunk_size=4)  # the same chunk, read from its store, no Dask
    st.create_store(other.out, other.table, _factor_attrs(spec), other.attrs, other.job.chunk_size, other.times, _outputs(spec))
    compute_chunk(other.job, 1)
    direct = xr.open_zarr(other.out).isel(member=slice(4, 8)).load()
    for name in ("peak_protraction_bml", "end_equilibrium_bml", "i2_hz", "onset_s"):
        np.testing.assert_array_equal(via_dask[name].values, direct[name].values)


def test_leftovers_of_a_cut_short_skeleton_are_removed(tmp_path):
    # create_store writes a skeleton in ".NAME.<random>.partial" beside the store, then renames it;
    # a writer killed before the rename leaves that folder, which the sweep removes (and nothing else)
    from buccalmass.sweeps.store import remove_skeleton_leftovers

    for name in (".s.zarr.abc123.partial", ".s.zarr.old-1f2e", "s.zarr", ".t.zarr.abc123.partial"):
        (tmp_path / name).mkdir()
        (tmp_path / name / "zarr.json").write_text("{}")
    assert remove_skeleton_leftovers(tmp_path / "s.zarr") == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == [".s.zarr.old-1f2e", ".t.zarr.abc123.partial", "s.zarr"]


@pytest.mark.parametrize("time_courses", [False, True])
def test_the_skeleton_zarr_writes_is_the_store_xarray_writes(tmp_path, time_courses):
    # create_store writes with Zarr alone (a worker never imports xarray); the reference here is
    # xarray's own writer, Dataset.to_zarr, given the same variables: xarray must read both alike,
    # and every array must have the same type, shape, chunks, fill value and dimensions
    import warnings

    import xarray as xr
    import zarr

    from buccalmass.sweeps import store as st
    from buccalmass.sweeps.run import _factor_attrs, plan_sweep

    spec = spec_of("lhs", 10)
    if time_courses:
        spec = parse_spec(BASE.replace("{kind}", "lhs").replace("{n}", "10").replace("{{", "{").replace("}}", "}")
                          + "[save]\ntime_courses = true\ndt = 0.5\n")
    plan = plan_sweep(spec, tmp_path / "ours.zarr", chunk_size=4)
    st.create_store(plan.out, plan.table, _factor_attrs(spec), plan.attrs, 4, plan.times)

    n, fills = 10, {"str": "", "bool": False}
    variables = {name: ("member", plan.table[name], attrs) for name, attrs in _factor_attrs(spec).items()}
    for name, (dtype, fill, units, long_name) in st.OUTPUTS.items():
        variables[name] = ("member", np.full(n, fill, dtype=object if dtype == "str" else dtype), {"units": units, "long_name": long_name})
    coords = {"member": ("member", np.arange(n), {"long_name": "sweep member"})}
    encoding = {name: {"chunks": (4,), "fill_value": fill} for name, (dtype, fill, *_) in st.OUTPUTS.items() if dtype != "str"}
    if time_courses:
        coords["time"] = ("time", plan.times, {"units": "s", "long_name": "time"})
        for name, (units, long_name) in st.TIME_COURSES.items():
            variables[name] = (("member", "time"), np.full((n, plan.times.size), np.nan), {"units": units, "long_name": long_name})
            encoding[name] = {"chunks": (4, plan.times.size), "fill_value": np.nan}
    variables["chunk_done"] = ("chunk", np.zeros(3, dtype=bool), {"long_name": "all outputs of this chunk of members are written", "units": "1"})
    encoding.update({name: {"chunks": (4,)} for name in [*plan.table, "member", *(n for n in st.OUTPUTS if st.OUTPUTS[n][0] == "str")]})
    encoding["chunk_done"] = {"chunks": (1,), "fill_value": False}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # Zarr's warnings on consolidated metadata and strings in format 3
        xr.Dataset(variables, coords=coords, attrs=plan.attrs).to_zarr(tmp_path / "xarray.zarr", zarr_format=3, consolidated=True, encoding=encoding)

    ours, theirs = xr.open_zarr(plan.out).load(), xr.open_zarr(tmp_path / "xarray.zarr").load()
    xr.testing.assert_identical(ours, theirs)
    a, b = zarr.open_group(plan.out, mode="r"), zarr.open_group(tmp_path / "xarray.zarr", mode="r")
    assert sorted(a.array_keys()) == sorted(b.array_keys())
    for name in a.array_keys():
        x, y = a[name].metadata, b[name].metadata
        assert (x.shape, x.chunks, x.dimension_names) == (y.shape, y.chunks, y.dimension_names), name
        kind = lambda meta: str(getattr(meta.data_type, "value", meta.data_type))
        if kind(y) == "int8" and kind(x) == "bool":
            # older xarray (2025.10 and before, as measured) encodes a bool variable as int8 in Zarr 3; the store
            # writes Zarr's bool, which every xarray reads back as bool (assert_identical above)
            continue
        assert x.data_type == y.data_type, name
        if "fill_value" in encoding.get(name, {}):  # the fills the store defines; where none is set,
            # the reference's fill is xarray's default, which differs between xarray versions (0.0 or NaN)
            assert str(x.fill_value) == str(y.fill_value), name  # NaN == NaN as text
