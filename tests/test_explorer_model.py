"""What the explorer computes (explorer.model, no browser): presets, the command line it
offers, the parameters file, the timing-map cells; and the explore command's input errors."""

import json
import shlex
import socket

import numpy as np
import pandas as pd
import pytest

from buccalmass.errors import InputError
from buccalmass.explorer import model
from buccalmass.params import Parameters
from cli_helpers import run_cli as cli




@pytest.fixture(scope="module")
def base():
    return Parameters.default()


@pytest.mark.parametrize("settings", [
    model.Settings(i2_hz=20, i2_on_s=0, i2_off_s=5, i1i3_hz=17.5, i1i3_on_s=2.85, i1i3_off_s=8.5, duration_s=9),
    model.Settings(i2_hz=20, i2_on_s=0.5, i2_off_s=8, duration_s=8, overrides=(("activation_time_constant", 2.45 / 3),)),
])
def test_the_offered_command_line_computes_the_same_run(settings, base, tmp_path, capsys):
    run = model.simulate_settings(settings, base)
    argv = shlex.split(model.command_line(settings, out=str(tmp_path / "run.csv")))
    assert argv[:2] == ["buccalmass", "simulate"]
    code, text, err = cli(argv[1:], capsys)
    assert code == 0, err
    written = pd.read_csv(tmp_path / "run.csv", float_precision="round_trip")  # exact on pandas 2 as on 3
    assert np.array_equal(written.x_m.values, run["x_m"].values)  # bit for bit: same stimulus, parameters, tolerance
    assert f"peak protraction {model.summary_value(run, 'peak_protraction_bml'):.4f} BML" in text


def test_presets_give_the_papers_behaviours(base):
    peak = {name: model.summary_value(model.simulate_settings(model.preset_settings(name, base), base), "peak_protraction_bml")
            for name in model.PRESETS[:5]}
    assert peak["bite (paper, Fig 4f)"] >= 0.53  # paper Fig 4f: biting, 0.56 +- 0.02 BML (bounds of reproduce's report)
    assert peak["Fig 5 A: F_oI2 x 3"] >= 0.53  # paper Fig 5 A: biting
    assert peak["Fig 5 B: tau / 3"] < 0.50  # paper Fig 5 B: not biting
    assert 0.36 <= peak["I2 alone (Fig 4c)"] <= 0.50  # paper Fig 4c: I2 alone stays below its static limit 0.45
    from buccalmass.analysis.timing import BITE_SWALLOW_THRESHOLD_BML

    assert peak["swallow (I1/I3 early)"] < BITE_SWALLOW_THRESHOLD_BML  # paper Discussion: early I1/I3 retracts


def test_bite_preset_onset_is_the_transition_time(base):
    from buccalmass.analysis.protocols import onset_time, transition_bml
    from buccalmass.solve import Tolerances, simulate
    from buccalmass.stimulus import square_pulses

    s = model.preset_settings("bite (paper, Fig 4f)", base)
    i2_only = simulate(square_pulses(i2=[(20.0, 0.0, 8.0)]), base, form="quasi-static", tolerances=Tolerances(1e-7), duration=8.0)
    # independent: the I2-only run crosses the ring plane (Fig 4e's "Trans.") at this time; the preset rounds to 10 ms
    assert s.i1i3_on_s == pytest.approx(onset_time(i2_only, transition_bml(base)), abs=0.005)


def test_run_summary_of_a_bite_and_of_i2_alone(base):
    bite = model.preset_settings("bite (paper, Fig 4f)", base)
    s = model.run_summary(model.simulate_settings(bite, base), base)
    assert s["i1i3_protracts"]  # paper Fig 4f: I1/I3 assists protraction
    eq = s["nearest_equilibrium"]
    # paper Discussion / Fig 7c: I1/I3 carries the sphere to its protracted stable state
    assert s["equilibrium_reached"] and eq["stability"] == "stable" and eq["position_bml"] > 0.5
    alone = model.run_summary(model.simulate_settings(model.preset_settings("I2 alone (Fig 4c)", base), base), base)
    assert not alone["equilibrium_reached"]  # paper Fig 4c: after 8 s I2 is still protracting the sphere


def test_parameters_file_reads_back(base, tmp_path):
    s = model.preset_settings("Fig 5 A: F_oI2 x 3", base).with_override("sphere_radius", 0.0052)
    path = tmp_path / "p.json"
    path.write_text(model.parameters_file_text(s, base))
    assert json.loads(path.read_text()) == {"sphere_radius": 0.0052, "i2_max_force": 0.72}  # 0.24 x 3, Table 1
    assert np.array_equal(Parameters.from_file(path).values, model.parameters_of(s, base).values)


def test_override_outside_its_range_is_refused():
    with pytest.raises(InputError, match="parameter sphere_radius must be > 0"):
        model.Settings().with_override("sphere_radius", 0.0)
    with pytest.raises(InputError, match="unknown parameter"):
        model.Settings().with_override("sphere_radiu", 0.005)


def test_timing_cell_is_the_timing_maps_stimulus():
    from buccalmass.analysis.timing import TimingProtocol, timing_stimulus

    cell = model.timing_cell_settings(3.5, 22.0, model.Settings())
    a, b = model.stimulus_of(cell), timing_stimulus(3.5, 22.0)
    for name in ("time_s", "i2_hz", "i1i3_hz"):
        assert np.array_equal(getattr(a, name), getattr(b, name))
    assert cell.duration_s == TimingProtocol().duration_s


def test_explore_refuses_a_busy_port_and_a_bad_params_file(tmp_path, capsys):
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        code, _, err = cli(["explore", "--port", str(port), "--no-browser"], capsys)
    assert code == 2 and f"--port {port}: already in use" in err and len(err.strip().splitlines()) == 1
    bad = tmp_path / "p.json"
    bad.write_text('{"sphere_radius": -1}')
    code, _, err = cli(["explore", "--params", str(bad), "--no-browser"], capsys)
    assert code == 2 and "sphere_radius" in err


def test_the_page_uses_no_parameter_this_panel_deprecates():
    """The widgets are built with the names the installed Panel knows (explorer.app._widget):
    Panel 1.9 deprecates ``name`` and ``button_type`` (PendingDeprecationWarning), Panel 1.5 (the
    lowest allowed, run by CI's lowest-versions suite) has only those."""
    pytest.importorskip("panel")
    import warnings

    from buccalmass.explorer.app import Explorer

    with warnings.catch_warnings():
        warnings.simplefilter("error", PendingDeprecationWarning)
        warnings.simplefilter("error", DeprecationWarning)
        page = Explorer()
    assert page.preset.name == "preset" and page.reset.name == "reset to defaults"


def test_downloads_give_the_run_the_parameters_and_the_command(tmp_path):
    pytest.importorskip("panel")
    from buccalmass.explorer.app import Explorer
    from buccalmass.movie import load_run

    page = Explorer()
    page.i1i3_on.value = 3.0  # a change from the controls, as in the browser
    (tmp_path / "run.csv").write_bytes(page.download_csv.callback().getvalue())
    (tmp_path / "run.nc").write_bytes(page.download_nc.callback().getvalue())
    for name in ("run.csv", "run.nc"):
        assert np.array_equal(load_run(tmp_path / name)["x_m"].values, page.run["x_m"].values)
    assert "i1i3=20@3-8" in page.download_command.callback().getvalue().decode()
    assert json.loads(page.download_params.callback().getvalue()) == {}  # nothing changed from the defaults
    assert f"{page.summary_values['peak_protraction_bml']:.4f}" in page.summary.object


@pytest.mark.slow
@pytest.mark.parametrize("signum, code", [(2, 130), (15, 143)])  # SIGINT, SIGTERM
def test_explore_stops_on_signals_with_130_and_143(signum, code):
    import os
    import subprocess
    import sys
    import time
    from pathlib import Path

    pytest.importorskip("panel")
    root = Path(__file__).resolve().parents[1]
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    proc = subprocess.Popen([sys.executable, "-m", "buccalmass", "explore", "--port", str(port), "--no-browser"],
                            env=dict(os.environ, PYTHONPATH=str(root / "src")), stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    deadline = time.time() + 120
    while time.time() < deadline:
        try:
            socket.create_connection(("127.0.0.1", port), timeout=1).close()
            break
        except OSError:
            assert proc.poll() is None, proc.communicate()
            time.sleep(0.2)
    proc.send_signal(signum)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == code and b"Traceback" not in err
