"""The I1/I3 timing map (paper Results Fig 6, Discussion)."""

import numpy as np
import pytest
import xarray as xr

from buccalmass.analysis.timing import BITE_SWALLOW_THRESHOLD_BML, TimingProtocol, timing_map
from buccalmass.errors import InputError


@pytest.fixture(scope="module")
def small_map():
    return timing_map(grid=(17, 5), progress=False)


def test_threshold_between_in_vivo_ranges():
    # paper Results: swallow 0.28 +- 0.07, bite 0.56 +- 0.02 BML
    assert 0.35 < BITE_SWALLOW_THRESHOLD_BML < 0.54


def test_early_onset_bites_late_onset_swallows(small_map):
    peak = small_map["peak_protraction_bml"]
    hi = peak.sel(i1i3_hz=30.0)
    # I1/I3 switched on during I2's protraction (after the sphere passed the unstable point): bite-sized
    assert float(hi.sel(delay_s=2.0)) > 0.54
    # switched on after I2 stopped and the sphere fell back: swallow-sized (I2 alone)
    late = float(hi.sel(delay_s=7.0))
    assert 0.21 <= late <= 0.35
    # below I1/I3's 5-Hz threshold nothing changes with the delay (I2 alone)
    assert np.ptp(peak.sel(i1i3_hz=0.0).values) < 1e-6
    # too early (sphere still posterior of the unstable point): I1/I3 retracts (paper: the 2 failed bites)
    assert float(hi.sel(delay_s=0.0)) < 0.2


def test_paper_criterion_in_the_map(small_map):
    force = small_map["i1i3_force"]
    # below I1/I3's 5-Hz threshold (paper §2.6) I1/I3 never acts: neither
    assert np.all(force.sel(i1i3_hz=0.0).values == 0)
    hi = force.sel(i1i3_hz=30.0)
    # on during I2's protraction, past the unstable point: its active force protracts (a bite, paper Discussion);
    # switched on too early, behind it: it retracts (paper: the 2 failed bites)
    assert int(hi.sel(delay_s=2.0)) == 1 and int(hi.sel(delay_s=0.0)) == -1


def test_boundary_agrees_with_basin_prediction(small_map):
    assert small_map.attrs["prediction_agreement"] >= 0.85
    assert small_map.attrs["boundary_bracketed_fraction"] >= 0.75


def test_plot_returns_a_figure_and_writes_nothing(small_map, tmp_path, monkeypatch):
    import io

    from matplotlib.figure import Figure

    from buccalmass.plotting.timing import plot_timing_map

    monkeypatch.chdir(tmp_path)
    fig = plot_timing_map(small_map)
    assert isinstance(fig, Figure) and not list(tmp_path.iterdir())
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    assert buf.getvalue()[:4] == b"\x89PNG"


@pytest.mark.parametrize("bad", [0, 1, (0, 5), (5,), "40", 4.5, None, True])
def test_bad_grid(bad):
    with pytest.raises(InputError, match="grid"):
        timing_map(grid=bad, progress=False)


def test_protocol_duration():
    assert TimingProtocol().duration_s == 12.0


def test_basin_table_computes_only_the_nodes_it_needs_and_the_same_values(monkeypatch):
    # the table computed node by node on first use, against the whole table computed up front, on a
    # 5 x 5 grid (25 find_equilibria); independent derivation: bilinear interpolation of basin_boundary
    from buccalmass.analysis import timing
    from buccalmass.analysis.settling import basin_boundary
    from buccalmass.params import Parameters

    p = Parameters.default().record
    acts = np.linspace(0.0, 1.0, 5)
    full = np.array([[basin_boundary(a13, p, act_i2=a2) for a13 in acts] for a2 in acts])
    assert np.isfinite(full).any() and np.isnan(full).any()  # both kinds of node are looked up
    calls = []
    monkeypatch.setattr(timing, "basin_boundary", lambda *a, **k: calls.append(a) or basin_boundary(*a, **k))
    lookup = timing._basin_table(p, n=5)
    a2, a13 = np.array([0.1, 0.6, 0.999, 0.0]), np.array([0.9, 0.1, 0.95, 0.0])
    got = lookup(a2, a13)
    assert len(calls) == 16  # the 4 corners of each of the 4 points, all different cells
    assert np.array_equal(lookup(a2, a13), got, equal_nan=True) and len(calls) == 16  # nothing computed twice
    u, v = a2 * 4, a13 * 4
    i, j = u.astype(int), v.astype(int)
    fu, fv = u - i, v - j
    want = ((1 - fu) * (1 - fv) * full[i, j] + fu * (1 - fv) * full[i + 1, j]
            + (1 - fu) * fv * full[i, j + 1] + fu * fv * full[i + 1, j + 1])
    np.testing.assert_array_equal(got, want)


def test_the_command_writes_the_png_and_the_netcdf(tmp_path, capsys):
    from cli_helpers import run_cli

    code, out, err = run_cli(["timing-map", "--grid", "2", "--out", str(tmp_path / "tm")], capsys)
    assert code == 0, err
    assert (tmp_path / "tm" / "timing_map.png").read_bytes()[:4] == b"\x89PNG"
    back = xr.open_dataset(tmp_path / "tm" / "timing_map.nc")
    assert back["peak_protraction_bml"].shape == (2, 2) and "timing_map.png, timing_map.nc" in out
    assert sorted(p.name for p in (tmp_path / "tm").iterdir()) == ["timing_map.nc", "timing_map.png"]


def test_the_i2_only_trace_of_the_prediction_is_accurate_to_its_stated_bound():
    """predicted_bite reads x_2(t) from the compiled solver at I2_ONLY_TOLERANCES; the comment there
    states it lies within 6e-7 BML of a tight run (bound 1e-6 here; measured from this code: 5.8e-7
    against SciPy's DOP853 at rtol 1e-11, an independent integrator)."""
    from buccalmass.analysis.timing import I2_ONLY_TOLERANCES
    from buccalmass.solve import SaveAt, simulate
    from buccalmass.solvers import DOP853, Tolerances
    from buccalmass.stimulus import square_pulses

    pr = TimingProtocol()
    stim = square_pulses(i2=[(pr.i2_hz, 0.0, pr.i2_duration_s)])
    run = lambda **kw: simulate(stim, form="quasi-static", duration=pr.duration_s + 1.0, save=SaveAt(courses=("x_bml",)), **kw)  # noqa: E731
    x = run(tolerances=I2_ONLY_TOLERANCES).x_bml.values
    ref = run(solver=DOP853(), tolerances=Tolerances(1e-11, 1e-11)).x_bml.values
    assert np.max(np.abs(x - ref)) < 1e-6
