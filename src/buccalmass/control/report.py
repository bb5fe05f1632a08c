"""The closed-loop numbers of docs/control.md, computed: ``python -m buccalmass.control.report`` (JSON);
``python -m buccalmass.control.report --figures docs/figures`` writes its two figures.

Nothing here is a target: every number is measured from this model, and the animals' numbers
(Cullins et al. 2015 bites and swallows, Gill et al. 2020 loaded swallows; references in
docs/control.md, "Sources") and the paper's "under 7 s" are printed beside them.
"""

from __future__ import annotations

import json

import numpy as np

from ..analysis.equilibria import find_equilibria, maximal_activations
from ..params import Parameters
from .cycles import cycle_table, settled_cycle
from .run import event_table, simulate_closed_loop
from .spec import load_controller

#: Animal cycle periods [s] (mean, SD): Cullins et al. 2015 via Bennington et al. 2025's data files.
ANIMAL_PERIOD_S = {"bite": (4.36, 0.77), "swallow": (4.84, 0.98)}
#: Lengthening of the swallow by a load in animals [%] (mean, SD; Gill et al. 2020).
ANIMAL_LOADED_LENGTHENING_PCT = (33.0, 21.0)
#: The paper's bound on a cycle (Sutton et al. 2004, §3: bites and swallows take "under 7 s").
PAPER_MAX_PERIOD_S = 7.0


def _cycle_summary(ds) -> dict:
    tb = cycle_table(ds)
    k = settled_cycle(tb, 0.01)
    last = tb.iloc[-1]
    return {
        "cycles": int(len(tb)),
        "settled_from_cycle": None if k is None else int(k + 1),
        "period_s": float(last.period_s),
        "peak_bml": float(last.peak_bml),
        "i1i3_active_impulse_to_peak_ns": float(last.i1i3_active_impulse_to_peak_ns),
        "i1i3_active_impulse_ns": float(last.i1i3_active_impulse_ns),
        "behaviours": sorted(set(tb.behaviour)),
        "status": str(ds.status.item()),
    }


def unstable_equilibrium_bml(params: Parameters) -> float:
    """Unstable equilibrium of I1/I3 alone at its maximal activation [BML from rest].

    Parameters
    ----------
    params : Parameters
        The parameters.

    Returns
    -------
    float
        Its displacement from rest [BML].
    """
    _, a13 = maximal_activations(params)
    (eq,) = [e for e in find_equilibria(0.0, a13, params) if e.stability == "unstable"]
    return (eq.position_m - params["rest_position"]) / params["buccal_mass_length"]


def closed_loop_report(duration: float = 60.0, params: Parameters | None = None) -> dict:
    """The closed-loop results of docs/control.md: built-in presets against the animals' periods,
    the x_on sweep of the reduced swallow, loads, sensory switches and rejection.

    Parameters
    ----------
    duration : float
        Length of each run [s].
    params : Parameters, optional
        The parameters; the defaults when None.

    Returns
    -------
    dict
        ``duration_s``, the animals' and the paper's periods [s], ``presets`` (per preset its
        cycle summary and period against the animals'), the x_on sweep's classes and band
        [BML], ``loads`` (per controller and load the lengthening [%], breaks, rearms and largest
        load [N]), ``sensory_switch`` (the cycles around each switch) and ``rejection``.
    """
    params = params or Parameters.default()
    out: dict = {"duration_s": duration, "animals_period_s": ANIMAL_PERIOD_S, "paper_max_period_s": PAPER_MAX_PERIOD_S}
    presets = {}
    for name in ("reduced-swallow", "reduced-bite", "boolean-swallow", "boolean-bite"):
        s = _cycle_summary(simulate_closed_loop(name, params, duration))
        kind = "bite" if "bite" in name else "swallow"
        mean, sd = ANIMAL_PERIOD_S[kind]
        s["period_vs_animals_ratio"] = s["period_s"] / mean
        s["period_vs_animals_sd"] = (s["period_s"] - mean) / sd
        s["over_paper_bound_s"] = s["period_s"] - PAPER_MAX_PERIOD_S
        presets[name] = s
    out["presets"] = presets
    # only x_on changed
    x_on = np.round(np.arange(0.10, 0.3201, 0.005), 4)
    ds = simulate_closed_loop("reduced-swallow", params, duration, thresholds={"x_on": x_on})
    classes = []
    for b in range(x_on.size):
        kinds = set(cycle_table(ds.isel(member=b)).behaviour)
        classes.append("swallow" if kinds == {"swallow"} else "bite" if kinds == {"bite"} else "mixed")
    classes = np.array(classes)
    top_swallow = float(x_on[classes == "swallow"].max())
    first_bite_above = float(x_on[(classes == "bite") & (x_on > top_swallow)].min())
    band = x_on[(x_on > x_on[np.flatnonzero(classes != "swallow")[0]] - 1e-9) & (x_on < first_bite_above)]
    lowest_non_swallow = float(x_on[np.flatnonzero(classes != "swallow")[0]])
    out["x_on_sweep"] = {
        "x_on_bml": x_on.tolist(),
        "class": classes.tolist(),
        "highest_pure_swallow_below_band_bml": float(x_on[np.flatnonzero(classes != "swallow")[0] - 1]),
        "lowest_pure_bite_bml": first_bite_above,
        "mixed_band_bml": [lowest_non_swallow, float(band.max()) if band.size else lowest_non_swallow],
        "mixed_band_width_bml": first_bite_above - lowest_non_swallow,
        "unstable_equilibrium_i1i3_alone_bml": unstable_equilibrium_bml(params),
    }
    # loads
    loads = {}
    for ctl in ("reduced-swallow", "boolean-swallow"):
        base = _cycle_summary(simulate_closed_loop(ctl, params, duration))
        for ld in ("seaweed", "ramp", "seaweed-breakable", "seaweed-latching"):
            run = simulate_closed_loop(ctl, params, duration, load=ld)
            s = _cycle_summary(run)
            ev = event_table(run)
            held = ev[ev.neuron == "seaweed_attached"].value.tolist()
            s.update(
                lengthening_pct=100.0 * (s["period_s"] / base["period_s"] - 1.0),
                mean_period_s=float(cycle_table(run).period_s.iloc[-6:].mean()),
                mean_lengthening_pct=100.0 * (float(cycle_table(run).period_s.iloc[-6:].mean()) / base["period_s"] - 1.0),
                breaks=int(held.count(0)),
                rearms=int(held.count(1)),
                max_load_n=float(np.nanmax(run.load_n.values)),
            )
            loads[f"{ctl}+{ld}"] = s
    out["loads"] = loads
    out["animals_loaded_lengthening_pct"] = ANIMAL_LOADED_LENGTHENING_PCT
    # sensory switch
    switches = {}
    # bite <-> swallow by G, swallow <-> rejection by Lc alone; each input switched at 25 s
    for start, name, after in (("boolean-swallow", "G", 0), ("boolean-bite", "G", 1), ("boolean-swallow", "Lc", 0), ("boolean-reject", "Lc", 1)):
        ctl = load_controller(start).with_inputs(**{name: [(0.0, 1 - after), (25.0, after)]})
        tb = cycle_table(simulate_closed_loop(ctl, params, duration))
        switches[f"{start} {name}->{after} at 25 s"] = [
            {"start_s": float(r.start_s), "period_s": float(r.period_s), "peak_bml": float(r.peak_bml), "behaviour": r.behaviour}
            for r in tb.itertuples() if r.start_s + r.period_s > 15.0
        ][:5]
    out["sensory_switch"] = switches
    # rejection (no animal period compared with here)
    out["rejection"] = _cycle_summary(simulate_closed_loop("boolean-reject", params, duration))
    return out


def write_figures(out_dir, params: Parameters | None = None) -> list:
    """docs/figures/closed_loop.png (five runs: presets, a breakable seaweed, two sensory switches) and closed_loop_x_on.png.

    Parameters
    ----------
    out_dir : str or pathlib.Path
        The folder (e.g. docs/figures).
    params : Parameters, optional
        The parameters; the defaults when None.

    Returns
    -------
    list of pathlib.Path
        The two files written.
    """
    from pathlib import Path

    from ..io import atomic_path
    from ..io import write_png
    from ..plotting.closed_loop import plot_closed_loop_runs, plot_x_on_sweep

    params = params or Parameters.default()
    out_dir = Path(out_dir)
    eq = unstable_equilibrium_bml(params)
    runs = {
        "reduced-swallow": simulate_closed_loop("reduced-swallow", params, 30.0),
        "reduced-swallow + seaweed-breakable": simulate_closed_loop("reduced-swallow", params, 30.0, load="seaweed-breakable"),
        "reduced-bite": simulate_closed_loop("reduced-bite", params, 30.0),
        "boolean-swallow, G -> 0 (bite) at 15 s": simulate_closed_loop(
            load_controller("boolean-swallow").with_inputs(G=[(0.0, 1), (15.0, 0)]), params, 30.0),
        "boolean-swallow, Lc -> 0 (rejection) at 15 s": simulate_closed_loop(
            load_controller("boolean-swallow").with_inputs(Lc=[(0.0, 1), (15.0, 0)]), params, 30.0),
    }
    files = []
    with atomic_path(out_dir / "closed_loop.png") as tmp:
        write_png(plot_closed_loop_runs(runs, eq), tmp, 100)
    files.append(out_dir / "closed_loop.png")
    x_on = np.round(np.arange(0.10, 0.3201, 0.005), 4)
    ds = simulate_closed_loop("reduced-swallow", params, 60.0, thresholds={"x_on": x_on})
    classes, periods = [], []
    for b in range(x_on.size):
        tb = cycle_table(ds.isel(member=b))
        kinds = set(tb.behaviour)
        classes.append("swallow" if kinds == {"swallow"} else "bite" if kinds == {"bite"} else "mixed")
        periods.append(float(tb.period_s.iloc[-1]))
    with atomic_path(out_dir / "closed_loop_x_on.png") as tmp:
        write_png(plot_x_on_sweep(x_on, classes, periods, eq), tmp, 100)
    files.append(out_dir / "closed_loop_x_on.png")
    return files


if __name__ == "__main__":  # pragma: no cover
    import sys

    if len(sys.argv) > 2 and sys.argv[1] == "--figures":
        print(write_figures(sys.argv[2]))
    else:
        print(json.dumps(closed_loop_report(), indent=2))
