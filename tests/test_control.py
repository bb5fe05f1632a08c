"""Closed loop: controllers as data, the compiled event kernel, loads, the SciPy reference, the CLI."""

import math

import numpy as np
import pandas as pd
import pytest

from buccalmass.analysis.equilibria import find_equilibria, maximal_activations
from buccalmass.cli import main
from buccalmass.control import Controller, Comparator, Load, event_table, load_controller, load_load, simulate_closed_loop
from buccalmass.control.cycles import cycle_table, settled_cycle
from buccalmass.control.logic import update_neurons
from buccalmass.control.reference import simulate_reference
from buccalmass.control.spec import compile_controller, controller_from_toml, load_from_toml
from buccalmass.dynamics import quasi_static_velocity, quasi_static_velocity_loaded
from buccalmass.errors import InputError
from buccalmass.params import Parameters


@pytest.fixture(scope="module")
def swallow_cycles():
    return cycle_table(simulate_closed_loop("reduced-swallow", duration=60.0))


@pytest.fixture(scope="module")
def unstable_equilibrium_bml():
    """The unstable equilibrium of I1/I3 alone at its maximal activation (buccalmass.analysis.equilibria)."""
    p = Parameters.default()
    _, a13 = maximal_activations(p)
    unstable = [e for e in find_equilibria(0.0, a13, p) if e.stability == "unstable"]
    assert len(unstable) == 1
    return (unstable[0].position_m - p["rest_position"]) / p["buccal_mass_length"]


# --------------------------------------------------------------------------- the paper's behaviours, closed loop


def test_reduced_swallow_settles_and_retracts(swallow_cycles):
    tb = swallow_cycles
    k = settled_cycle(tb, rel_tol=0.01)
    assert k is not None and k <= 4  # acceptance of the closed loop: a stable cycle within 5 cycles
    assert (tb.i1i3_active_impulse_ns < 0).all()  # acceptance: I1/I3's active force retracts while it acts
    assert (tb.behaviour == "swallow").all()
    settled = tb.iloc[k:]
    assert settled.peak_bml.between(0.18, 0.38).all()  # acceptance: the range around the paper's 0.28 +- 0.07 BML


def test_reduced_bite_protracts_with_i1i3_assisting():
    tb = cycle_table(simulate_closed_loop("reduced-bite", duration=30.0))
    assert len(tb) >= 2
    assert (tb.peak_bml >= 0.53).all()  # acceptance (paper 0.56 +- 0.02): bites reach >= 0.53 BML
    assert (tb.i1i3_active_impulse_to_peak_ns > 0).all()  # I1/I3 assists protraction (paper §3.2 criterion)


def test_only_x_on_selects_the_behaviour(unstable_equilibrium_bml):
    # x_on well below and just above the unstable equilibrium of I1/I3 alone (0.258 BML, `buccalmass equilibria`)
    x_on = np.array([0.10, 0.14, unstable_equilibrium_bml + 0.005, 0.30])
    ds = simulate_closed_loop("reduced-swallow", duration=60.0, thresholds={"x_on": x_on})
    kinds = [set(cycle_table(ds.isel(member=b)).behaviour) for b in range(x_on.size)]
    assert kinds[0] == {"swallow"} and kinds[1] == {"swallow"}
    assert kinds[2] == {"bite"} and kinds[3] == {"bite"}
    assert np.all(ds.threshold_x_on.values == x_on)  # thresholds per member


def test_load_lengthens_the_swallow(swallow_cycles):
    loaded = cycle_table(simulate_closed_loop("reduced-swallow", duration=60.0, load="seaweed"))
    assert loaded.period_s.iloc[-1] > 1.05 * swallow_cycles.period_s.iloc[-1]  # acceptance: a load lengthens the swallow
    assert loaded.period_s.iloc[-1] < 2.0 * swallow_cycles.period_s.iloc[-1]  # and it still completes


def test_prescribed_ramp_runs_without_stalling():
    ds = simulate_closed_loop("reduced-swallow", duration=30.0, load="ramp")
    assert ds.status.item() == "ok"
    load = ds.load_n.values
    assert np.all(load[ds.time.values <= 1.5] == 0.0)  # the ramp starts at 1.5 s (CWRU)
    assert 0.0 < np.nanmax(load) <= 0.1 + 1e-12  # 100 mN x grasp x ramp (CWRU), grasp <= 1


def test_breakable_seaweed_breaks_and_rearms():
    ev = event_table(simulate_closed_loop("reduced-swallow", duration=30.0, load="seaweed-breakable"))
    held = ev[ev.neuron == "seaweed_attached"].value.tolist()
    assert held[:4] == [0, 1, 0, 1]  # breaks, re-arms, breaks, re-arms
    ds = simulate_closed_loop("reduced-swallow", duration=30.0, load="seaweed-breakable")
    assert np.nanmax(ds.load_n.values) <= load_load("seaweed-breakable").strength_n + 1e-9  # tension never exceeds the strength


def test_latching_seaweed_stays_broken():
    ev = event_table(simulate_closed_loop("reduced-swallow", duration=30.0, load="seaweed-latching"))
    assert ev[ev.neuron == "seaweed_attached"].value.tolist() == [0]


@pytest.mark.parametrize("start,after", [("boolean-swallow", "bite"), ("boolean-bite", "swallow")])
def test_sensory_input_switches_the_circuit_within_one_cycle(start, after):
    t_switch = 25.0
    g_after = 0 if after == "bite" else 1
    ctl = load_controller(start).with_inputs(G=[(0.0, 1 - g_after), (t_switch, g_after)])
    tb = cycle_table(simulate_closed_loop(ctl, duration=60.0))
    before = tb[tb.start_s + tb.period_s <= t_switch]
    assert set(before.behaviour) == {"swallow" if after == "bite" else "bite"}
    later = tb[tb.start_s >= t_switch]
    first_complete = later.iloc[0]  # the cycle starting after the switch (the one containing it may finish as before)
    assert first_complete.behaviour == after and set(later.behaviour) == {after}


def test_boolean_reject_cycles_are_rejections():
    # the circuit's rejection inputs (Lc = 0, Lm = 1, G = 1; Webster-Wood et al. 2020): every
    # cycle, identified from the mechanics, closes the grasper at the start of protraction
    # (cycles.REJECTION_CLOSING_FRACTION) and keeps cycling (no stall, no chattering)
    ds = simulate_closed_loop("boolean-reject", duration=60.0)
    tb = cycle_table(ds)
    assert ds.status.item() == "ok" and len(tb) >= 5
    assert set(tb.behaviour) == {"rejection"}
    assert (tb.peak_bml > 0.45).all()  # measured from this code: 0.50 BML (the terminator's 0.50 BML ends I1/I3)


@pytest.mark.parametrize("start,lc_after,after", [("boolean-swallow", 0, "rejection"), ("boolean-reject", 1, "swallow")])
def test_chemical_input_switches_swallow_and_rejection_within_one_cycle(start, lc_after, after):
    # only the schedule of Lc (chemical stimulus at the lips) changes at 25 s; the behaviour of
    # each cycle comes from its mechanics (grasper closing vs protraction, I1/I3's impulse)
    t_switch = 25.0
    ctl = load_controller(start).with_inputs(Lc=[(0.0, 1 - lc_after), (t_switch, lc_after)])
    tb = cycle_table(simulate_closed_loop(ctl, duration=60.0))
    before = tb[tb.start_s + tb.period_s <= t_switch]
    assert len(before) >= 2 and set(before.behaviour) == {"swallow" if after == "rejection" else "rejection"}
    later = tb[tb.start_s >= t_switch]
    assert len(later) >= 3 and later.iloc[0].behaviour == after and set(later.behaviour) == {after}


# --------------------------------------------------------------------------- numerics


@pytest.mark.parametrize("name,load", [("reduced-swallow", None), ("boolean-swallow", None), ("reduced-swallow", "seaweed-breakable"),
                                       ("boolean-bite", None)])
def test_compiled_and_scipy_event_times_agree(name, load):
    # both paths at tolerances where their event times have converged: at compiled rtol 1e-10 the
    # compiled path's own global error is 1.7e-6 s by 10 s (measured from this code, boolean-swallow);
    # at 1e-12 the two agree to 8.4e-9 s (measured with dopri.locate_zero, docs/numerics.md; the
    # former inline root-finder: 1.2e-7 s, and boolean-bite's log in another order)
    ref = simulate_reference(name, duration=10.0, load=load, rtol=1e-11)["events"]
    ev = event_table(simulate_closed_loop(name, duration=10.0, load=load, rtol=1e-12))
    assert len(ev) == len(ref) > 3 and list(ev.neuron) == list(ref.neuron) and list(ev.value) == list(ref.value)
    assert np.max(np.abs(ev.time_s.values - ref.time_s.values)) < 1e-6  # the closed loop's event-time target: within 1e-6 s


def test_event_is_on_the_threshold():
    # a controller whose only event is X rising through 0.1 BML: the state at the event lies on it
    ctl = controller_from_toml(
        '[controller]\ninitial=["a"]\n[[comparator]]\nname="c"\nsignal="x_bml"\nabove=0.1\n'
        '[neurons]\na=["a & !c"]\n[motor]\na={i2_hz=20.0}\n', "inline")
    ref = simulate_reference(ctl, duration=3.0, rtol=1e-12)
    assert sorted(ref) == ["events", "nfev", "t", "y"]  # no status: a failure raises, a result is a complete run
    t_ev = ref["events"].time_s.iloc[0]
    ds = simulate_closed_loop(ctl, duration=3.0, rtol=1e-10, output_interval=1e-4)
    assert abs(event_table(ds).time_s.iloc[0] - t_ev) < 1e-7
    x = np.interp(t_ev, ds.time.values, ds.x_bml.values)
    assert abs(x - 0.1) < 1e-5  # linear interpolation on a 0.1 ms grid: error ~ v dt^2


def test_chattering_and_stalled_statuses():
    toggle = Controller("toggle", (), {"n": (("!n",),)}, {})
    assert simulate_closed_loop(toggle, duration=1.0).status.item() == "chattering"  # no fixed point
    never = load_controller("reduced-swallow")
    ds = simulate_closed_loop(never, duration=40.0, thresholds={"x_on": 0.9})  # I2 alone never reaches 0.9 BML
    assert ds.status.item() == "stalled" and "no neuron changed" in ds.message.item()


def test_event_log_limit_and_parameter_batch():
    ds = simulate_closed_loop("reduced-swallow", duration=20.0, max_events=3)
    assert ds.status.item() == "max_events" and "raise max_events" in ds.message.item()
    with pytest.raises(Exception, match="raise max_events"):
        simulate_closed_loop("reduced-swallow", duration=20.0, max_events=3, on_failure="raise")
    base = Parameters.default()
    weak = base.replace(i2_max_force=0.5 * base["i2_max_force"])
    ds = simulate_closed_loop("reduced-swallow", [base, weak], duration=20.0)
    first = ds.event_time_s.values[:, 0]
    assert first[1] > first[0]  # a weaker I2 reaches x_on later
    assert ds.sizes["member"] == 2


def test_neuron_update_is_synchronous():
    # one-hot machine A -> B -> C: each rule reads the previous sweep, so a transition needs its source
    ctl = Controller("m", (), {"a": (("c",),), "b": (("a",),), "c": (("b",),)}, {}, initial=("a",))
    cc = compile_controller(ctl)
    neurons = cc.neuron_init.copy()
    assert update_neurons(np.zeros(0, np.int8), neurons, np.zeros(0, np.int8), cc.terms, cc.term_owner) == -1  # a ring never settles
    ctl2 = Controller("m2", (), {"a": (("a", "!a"),), "b": (("true",),)}, {})
    cc2 = compile_controller(ctl2)
    assert cc2.terms[0, cc2.neuron_names.index("a")] == 2  # the code of a literal and its negation in one product
    n2 = cc2.neuron_init.copy()
    assert update_neurons(np.zeros(0, np.int8), n2, np.zeros(0, np.int8), cc2.terms, cc2.term_owner) > 0
    assert n2.tolist() == [0, 1]  # a & !a is never true; "true" always


def test_one_entry_point_takes_a_controller():
    from buccalmass import simulate
    from buccalmass.control import ClosedLoop

    loop = ClosedLoop(load_controller("reduced-swallow"), load_load("seaweed"), {"x_on": [0.12, 0.14]})
    ds = simulate(loop, form="quasi-static", duration=12.0)
    direct = simulate_closed_loop("reduced-swallow", duration=12.0, load="seaweed", thresholds={"x_on": [0.12, 0.14]})
    assert ds.sizes["member"] == 2 and np.array_equal(ds.event_time_s.values, direct.event_time_s.values, equal_nan=True)
    with pytest.raises(InputError, match="form='quasi-static'"):
        simulate(loop, duration=12.0)
    with pytest.raises(InputError, match="needs duration"):
        simulate(loop, form="quasi-static")


def test_full_form_is_refused_and_the_advised_replay_runs():
    # the closed loop integrates only the quasi-static form; the error's advice (replay the run's
    # motor output open loop) must work, in both forms
    from buccalmass import simulate
    from buccalmass.control import replay_stimulus
    from buccalmass.solve import Tolerances

    with pytest.raises(InputError, match=r"replay_stimulus\(run, controller\), form='full'"):
        simulate(load_controller("reduced-bite"), form="full", duration=8.0)
    run = simulate_closed_loop("reduced-bite", duration=8.0, rtol=1e-10)
    stim = replay_stimulus(run, "reduced-bite")
    assert stim.i2_hz[0] == 20.0 and np.allclose(stim.time_s[1:], event_table(run).time_s.values[[1, -1]])
    qs = simulate(stim, form="quasi-static", duration=8.0, tolerances=Tolerances(1e-10))
    peak = float(run.peak_protraction_bml)
    assert abs(float(qs.peak_protraction_bml) - peak) < 1e-7  # same drive, same form (measured: 1.6e-9 BML)
    full = simulate(stim, form="full", duration=8.0)
    assert full.status.item() == "ok"
    # the inertial form's peak is that of the quasi-static one within the pipeline's warning level
    # for form differences, 0.005 BML (measured from this code: 9e-6 BML)
    assert abs(float(full.peak_protraction_bml) - peak) < 0.005


def test_summary_only_matches_full():
    full = simulate_closed_loop("boolean-swallow", duration=20.0, thresholds={"x_b64_swallow": [0.11, 0.12]})
    summ = simulate_closed_loop("boolean-swallow", duration=20.0, thresholds={"x_b64_swallow": [0.11, 0.12]}, summary_only=True)
    assert np.array_equal(full.event_time_s.values, summ.event_time_s.values, equal_nan=True)  # same steps either way
    assert np.allclose(full.peak_protraction_bml, summ.peak_protraction_bml, rtol=0, atol=1e-12)


# --------------------------------------------------------------------------- the load in the force balance


def test_loaded_velocity_reduces_to_the_unloaded_one():
    p = Parameters.default().record
    rng = np.random.default_rng(0)
    for _ in range(50):
        x = p.rest_position + rng.uniform(-0.1, 0.6) * p.buccal_mass_length
        a2, a13, fm = rng.uniform(0, 0.8), rng.uniform(0, 0.8), rng.uniform(-0.05, 0.05)
        assert quasi_static_velocity_loaded(x, a2, a13, fm, 0.0, 0.0, 0.0, p) == quasi_static_velocity(x, a2, a13, fm, p)


def test_load_pushes_anterior_and_friction_holds():
    p = Parameters.default().record
    x = p.rest_position + 0.2 * p.buccal_mass_length
    v0 = quasi_static_velocity(x, 0.0, 0.8, 0.0, p)  # I1/I3 retracts here (below 0.258 BML)
    assert v0 < 0
    v_push = quasi_static_velocity_loaded(x, 0.0, 0.8, 0.0, 0.05, 0.05, 0.05, p)
    assert v_push > v0  # an anterior load slows the retraction
    assert quasi_static_velocity_loaded(x, 0.0, 0.8, 0.0, 0.0, 0.0, 10.0, p) == 0.0  # a static hold of 10 N sticks it
    v_slip = quasi_static_velocity_loaded(x, 0.0, 0.8, 0.0, 0.0, 0.01, 0.02, p)
    assert v0 < v_slip < 0  # kinetic friction below the pull: slides back, slower


# --------------------------------------------------------------------------- bad files, the CLI


BAD_CONTROLLERS = {
    "malformed": ("[controller\n", "malformed TOML"),
    "unknown literal": ('[controller]\n[neurons]\na = ["a & !zz"]\n', "unknown literal '!zz'"),
    "unknown signal": ('[controller]\n[[comparator]]\nname="c"\nsignal="speed"\nabove=1\n[neurons]\na=["c"]\n', "unknown signal 'speed'"),
    "both directions": ('[controller]\n[[comparator]]\nname="c"\nsignal="x_bml"\nabove=1\nbelow=0\n[neurons]\na=["c"]\n', "exactly one of above"),
    "bad motor": ('[controller]\n[neurons]\na=["true"]\n[motor]\na={i2_hz=-1}\n', "motor.a.i2_hz must be"),
    "no neurons": ('[controller]\nname="x"\n[neurons]\n', "no neurons"),
}


@pytest.mark.parametrize("case", sorted(BAD_CONTROLLERS))
def test_bad_controller_file_exits_2_and_writes_nothing(case, tmp_path, capsys):
    text, message = BAD_CONTROLLERS[case]
    path = tmp_path / "bad.toml"
    path.write_text(text)
    out = tmp_path / "run.csv"
    with pytest.raises(SystemExit) as info:
        main(["simulate", "--controller", str(path), "--duration", "1", "--out", str(out)])
    err = capsys.readouterr().err
    assert info.value.code == 2 and message in err and len(err.strip().splitlines()) == 1
    assert not out.exists() and not (tmp_path / "run.events.csv").exists()


BAD_LOADS = {
    "kind": ('[load]\nkind="rope"\n', "kind must be 'ramp' or 'seaweed'"),
    "negative": ('[load]\nkind="ramp"\nforce_n=-1\n', "force_n must be >= 0"),
    "typo": ('[load]\nkind="ramp"\nforce=0.1\n', "did you mean force_n"),
    "friction": ('[load]\nkind="seaweed"\nstatic_friction=0.2\nkinetic_friction=0.3\n', "kinetic_friction <= static_friction"),
}


@pytest.mark.parametrize("case", sorted(BAD_LOADS))
def test_bad_load_file_exits_2_and_writes_nothing(case, tmp_path, capsys):
    text, message = BAD_LOADS[case]
    path = tmp_path / "bad.toml"
    path.write_text(text)
    out = tmp_path / "run.nc"
    with pytest.raises(SystemExit) as info:
        main(["simulate", "--controller", "reduced-swallow", "--load", str(path), "--duration", "1", "--out", str(out)])
    err = capsys.readouterr().err
    assert info.value.code == 2 and message in err and len(err.strip().splitlines()) == 1
    assert not out.exists()


def test_cli_failed_run_exits_2_and_writes_nothing(tmp_path, capsys):
    path = tmp_path / "toggle.toml"
    path.write_text('[controller]\nname="toggle"\n[neurons]\nn=["!n"]\n')  # no fixed point: chattering
    out = tmp_path / "run.csv"
    with pytest.raises(SystemExit) as info:
        main(["simulate", "--controller", str(path), "--duration", "1", "--out", str(out)])
    err = capsys.readouterr().err
    assert info.value.code == 2 and "chattering" in err and len(err.strip().splitlines()) == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["toggle.toml"]


def test_cli_usage_errors(tmp_path, capsys):
    for argv, message in (
        (["--controller", "nope"], "not a built-in"),
        (["--controller", "reduced-bite"], "needs --duration"),
        (["--controller", "reduced-bite", "--pulses", "i2=20@0-1", "--duration", "1"], "replaces --stimulus"),
        (["--load", "ramp", "--duration", "1"], "needs --controller"),
    ):
        with pytest.raises(SystemExit) as info:
            main(["simulate", *argv, "--out", str(tmp_path / "r.csv")])
        assert info.value.code == 2 and message in capsys.readouterr().err
    assert not list(tmp_path.iterdir())


def test_cli_writes_events_beside_csv_and_inside_netcdf(tmp_path, capsys):
    import xarray as xr

    csv = tmp_path / "run.csv"
    with pytest.raises(SystemExit) as info:
        main(["simulate", "--controller", "reduced-swallow", "--load", "seaweed-breakable", "--duration", "8", "--out", str(csv)])
        raise SystemExit(0)
    assert info.value.code == 0
    events = pd.read_csv(tmp_path / "run.events.csv")
    assert list(events.columns) == ["time_s", "neuron", "value"] and "seaweed_attached" in set(events.neuron)
    assert pd.read_csv(csv).time_s.iloc[-1] == 8.0
    nc = tmp_path / "run.nc"
    with pytest.raises(SystemExit):
        main(["simulate", "--controller", "boolean-bite", "--duration", "8", "--out", str(nc)])
        raise SystemExit(0)
    ds = xr.open_dataset(nc)
    n = int(ds.n_events)
    assert n > 0 and ds.event_time_s.attrs["units"] == "s"
    assert np.allclose(ds.event_time_s.values[:n], event_table(simulate_closed_loop("boolean-bite", duration=8.0, rtol=1e-7)).time_s.values)
    capsys.readouterr()


def test_presets_parse():
    for name in ("reduced-bite", "reduced-swallow", "boolean-bite", "boolean-swallow", "boolean-reject"):
        assert load_controller(name).name == name
    for name in ("ramp", "seaweed", "seaweed-breakable", "seaweed-latching"):
        assert isinstance(load_load(name), Load)
    with pytest.raises(InputError, match="no comparator 'x_off'"):
        load_controller("reduced-bite").thresholds(x_off=0.2)
    assert math.isinf(load_from_toml('[load]\nkind="seaweed"\nstrength_n="inf"\n', "x").strength_n)
    assert Comparator("c", "x_bml", "above", 0.1).hysteresis == 0.0


def test_an_event_log_longer_than_the_first_pass_is_the_same_run(monkeypatch):
    """Members whose log fills the first pass's rows are run again with room for all of it
    (control.run._integrate_compiled): the same events, outcome and counts as with room at once."""
    from buccalmass.control import run as loop_run

    kw = dict(duration=10.0, thresholds={"x_on": [0.12, 0.14, 0.2]}, summary_only=False, output_interval=0.01)
    whole = simulate_closed_loop("reduced-swallow", **kw)
    monkeypatch.setattr(loop_run, "FIRST_EVENT_ROWS", 3)  # fewer than these runs log (measured: 6-9 changes in 10 s)
    again = simulate_closed_loop("reduced-swallow", **kw)
    assert int(whole.n_events.min()) > 3
    for name in ("event_time_s", "event_value", "n_events", "steps", "peak_protraction_bml", "x_m", "grasp"):
        np.testing.assert_array_equal(whole[name].values, again[name].values, err_msg=name)
    assert list(whole.status.values) == list(again.status.values)
