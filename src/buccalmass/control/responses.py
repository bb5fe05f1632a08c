"""The cycle's linear responses: the period and event times to a load (lTRC), the phase
response (iPRC), the shape response (iSRC), the durations of its phases and its behaviour; the
report of ``buccalmass cycle``; the loaded swallows against Gill & Chiel 2020.
"""

from __future__ import annotations

import math

import numpy as np

from ..dopri import OK
from ..errors import SolverError
from ..forces import i1i3_active_axial_force, muscle_state
from ..muscle import active_fraction
from .cycles import GRASP_CLOSED, classify_cycle
from .hybrid import STATE_UNITS, HybridLoop
from .logic import motor_outputs
from .mode_field import PROTRACT, RETRACT
from .orbit import Cycle, i2_onset, is_stable, periodic_orbit
from .variational import adjoint_segment

__all__ = ["period_sensitivity", "durations", "orbit_samples", "behaviour", "phase_response", "shape_response", "cycle_report",
           "loaded_swallow_response", "GILL_CHIEL_2020"]



def period_sensitivity(cyc: Cycle) -> dict:
    """The linear response of the cycle to its load's magnitude eps (the variational equations
    with eps a state, eps' = 0): the local timing response (lTRC) of every event.

    Parameters
    ----------
    cyc : Cycle
        The orbit.

    Returns
    -------
    dict
        ``du0_deps`` (the fixed point's shift, n) [state units per N], ``dtimes_deps`` (each
        event time's dt_k/deps) [s/N], ``dperiod_deps`` (dT/deps) [s/N].
    """
    loop = cyc.loop
    n, m = loop.n, loop.n_phys
    DP = cyc.return_jacobian
    A = DP[:m, :m] - np.eye(m)
    du0 = np.zeros(n)
    du0[:m] = np.linalg.solve(A, -DP[:m, n - 1])
    du0[n - 1] = 1.0
    times = []
    for ev in cyc.events:
        d = ev.phi_before @ du0
        times.append(-float(ev.normal @ d) / float(ev.normal @ ev.field_before))
    return {"du0_deps": du0, "dtimes_deps": np.array(times), "dperiod_deps": times[-1]}


def durations(cyc: Cycle, dtimes=None) -> dict:
    """Durations of the phases of one cycle and their derivatives in the load's magnitude.

    Parameters
    ----------
    cyc : Cycle
        The orbit.
    dtimes : array_like, optional
        dt_k/deps of its events [s/N] (:func:`period_sensitivity`); zeros if not given.

    Returns
    -------
    dict
        {name: (duration [s], d duration / d eps [s/N])} for ``period_s``, ``i2_burst_s`` (I2's
        drive on), ``i1i3_burst_s`` (I1/I3's drive on), ``inward_movement_s`` (the hinge
        retracting, V < 0), ``outward_movement_s`` (V > 0).
    """
    loop = cyc.loop
    t0 = cyc.extras["t_start"]
    ev = cyc.events
    times = np.array([e.time_s - t0 for e in ev])
    d = np.zeros(len(ev)) if dtimes is None else np.asarray(dtimes)
    T = times[-1]
    dT = d[-1]
    out = {}

    def total(on_at_start: bool, switch_on, switch_off):
        val, der = 0.0, 0.0
        on, t_on, dt_on = on_at_start, 0.0, 0.0
        for k, e in enumerate(ev):
            if not on and switch_on(e):
                on, t_on, dt_on = True, times[k], d[k]
            elif on and switch_off(e):
                val += times[k] - t_on
                der += d[k] - dt_on
                on = False
        if on:
            val += T - t_on
            der += dT - dt_on
        return val, der

    f2_0, f13_0, _ = motor_outputs(cyc.mode0.neurons, loop.cc.motor)
    out["period_s"] = (T, dT)
    out["i2_burst_s"] = total(f2_0 > 0, lambda e: e.drive_after[0] > 0, lambda e: e.drive_after[0] == 0)
    out["i1i3_burst_s"] = total(f13_0 > 0, lambda e: e.drive_after[1] > 0, lambda e: e.drive_after[1] == 0)
    out["inward_movement_s"] = total(cyc.mode0.mech == RETRACT, lambda e: e.mode_after.mech == RETRACT and e.mode_before.mech != RETRACT,
                                     lambda e: e.mode_before.mech == RETRACT and e.mode_after.mech != RETRACT)
    out["outward_movement_s"] = total(cyc.mode0.mech == PROTRACT, lambda e: e.mode_after.mech == PROTRACT and e.mode_before.mech != PROTRACT,
                                      lambda e: e.mode_before.mech == PROTRACT and e.mode_after.mech != PROTRACT)
    return out


def orbit_samples(cyc: Cycle, n_samples: int = 400) -> dict:
    """The orbit on a uniform grid of one period.

    Parameters
    ----------
    cyc : Cycle
        The orbit.
    n_samples : int
        Number of samples.

    Returns
    -------
    dict
        ``t_s`` [s from the section], ``u`` (samples x n) [SI], ``x_bml`` [BML], ``v_m_s``
        [m/s], ``f_i1i3_active_n`` [N], ``grasp`` [-], ``phi`` (the fundamental matrix at each
        sample, incl. the saltations before it) [-], ``segment`` index.
    """
    loop = cyc.loop
    t0 = cyc.extras["t_start"]
    ts = np.linspace(0.0, cyc.period_s, n_samples, endpoint=False)
    n = loop.n
    segs = cyc.segments
    ends = np.array([s[1] for s in segs])
    seg_index = np.minimum(np.searchsorted(ends, ts + t0, side="right"), len(segs) - 1)
    Y = np.empty((ts.size, n + n * n))
    for k in np.unique(seg_index):
        ta, tb, dense, _ = segs[k]
        sel = seg_index == k
        Y[sel] = dense.at(np.clip(ts[sel] + t0, ta, tb))
    U = Y[:, :n]
    v = np.array([loop.velocity(U[i], segs[seg_index[i]][3]) for i in range(ts.size)])
    a0 = loop.p.activation_offset
    fa = np.array([i1i3_active_axial_force(muscle_state(U[i, 0], active_fraction(U[i, 1], a0), active_fraction(U[i, 2], a0), loop.p), v[i],
                                           loop.p) for i in range(ts.size)])
    bml, rest = loop.p.buccal_mass_length, loop.p.rest_position
    return {"t_s": ts, "u": U, "x_bml": (U[:, 0] - rest) / bml, "v_m_s": v, "f_i1i3_active_n": fa, "grasp": U[:, 4],
            "phi": Y[:, n:].reshape(ts.size, n, n), "segment": seg_index}


def behaviour(cyc: Cycle, samples: dict | None = None) -> dict:
    """What the cycle does, by the package's one classification (:func:`buccalmass.control.cycles.classify_cycle`).

    Each feeding cycle within the period (onset to onset of I2's drive; a period may hold
    several, e.g. a bite then a swallow) is a rejection when the grasper closes while protracting
    before X reaches :data:`buccalmass.control.cycles.REJECTION_CLOSING_FRACTION` of the cycle's
    peak, else a bite when I1/I3's active impulse up to its peak is positive, else a swallow.

    Parameters
    ----------
    cyc : Cycle
        The orbit.
    samples : dict, optional
        :func:`orbit_samples` of it (computed if not given).

    Returns
    -------
    dict
        ``behaviour`` ("bite", "swallow", "rejection", or the sequence joined by "+"),
        ``feeding_cycles`` (onsets per period), ``peak_bml`` (the period's highest) [BML] and
        per cycle ``peaks_bml`` [BML], ``i1i3_active_impulse_to_peak_ns`` [N s],
        ``grasp_close_x_bml`` [BML].
    """
    from scipy.integrate import trapezoid  # NumPy has it only from 2.0

    s = samples or orbit_samples(cyc)
    t, x, fa = s["t_s"], s["x_bml"], s["f_i1i3_active_n"]
    acting = s["u"][:, 2] > cyc.loop.p.activation_offset
    closed = s["grasp"] >= GRASP_CLOSED
    onset = i2_onset(cyc.loop)
    t0 = cyc.extras["t_start"]
    bounds = [0.0] + [e.time_s - t0 for e in cyc.events[:-1] if onset(e)] + [cyc.period_s]
    kinds, peaks, impulses, closes = [], [], [], []
    for lo, hi in zip(bounds[:-1], bounds[1:]):
        idx = np.flatnonzero((t >= lo) & (t < hi))
        if idx.size < 2:
            continue
        k = idx[int(np.argmax(x[idx]))]
        sel = idx[idx <= k]
        imp = float(trapezoid(np.where(acting[sel], fa[sel], 0.0), t[sel])) if sel.size > 1 else 0.0
        rise = sel[1:][closed[sel[1:]] & ~closed[sel[:-1]]]
        x_close = float(x[rise[0]]) if rise.size else math.nan
        kinds.append(classify_cycle(imp, x_close, float(x[k])))
        peaks.append(float(x[k]))
        impulses.append(imp)
        closes.append(x_close)
    return {"behaviour": "+".join(kinds), "feeding_cycles": len(kinds), "peak_bml": float(np.max(x)), "peaks_bml": peaks,
            "i1i3_active_impulse_to_peak_ns": impulses, "grasp_close_x_bml": closes}


def phase_response(cyc: Cycle, n_samples: int = 200) -> dict:
    """The infinitesimal phase response curve of the cycle.

    z(0) is the left eigenvector of the monodromy for multiplier 1, normalised so that z . f = 1
    just after the section (a perturbation du advances the cycle by z . du seconds); then the
    adjoint z' = -J^T z runs backward over the cycle in compiled code
    (:func:`buccalmass.control.variational.adjoint_segment`) with the jumps z(t_k-) = S_k^T z(t_k+)
    at the events (the non-smooth iPRC of Park, Shaw, Chiel & Thomas 2018, Wang et al. 2021).

    Parameters
    ----------
    cyc : Cycle
        The orbit.
    n_samples : int
        Number of phases.

    Returns
    -------
    dict
        ``t_s`` [s from the section], ``z`` (samples x n_phys) [s per state unit], ``z_load``
        (z . df/deps: the phase advance per brief pulse of load [s per N s]), ``z0``.
    """
    loop = cyc.loop
    n, m = loop.n, loop.n_phys
    w, vl = np.linalg.eig(cyc.monodromy.T)
    z = np.real(vl[:, int(np.argmin(np.abs(w - 1.0)))])
    z = z / float(z @ loop.field(cyc.u0, cyc.mode0)[:m])
    t0 = cyc.extras["t_start"]
    ts = np.linspace(0.0, cyc.period_s, n_samples, endpoint=False) + t0
    Z = np.full((ts.size, m), np.nan)
    zload = np.full(ts.size, np.nan)
    zc = z.copy()  # z just after the section event closing the period = z(0+)
    atol = np.full(m, loop.rtol * float(np.max(np.abs(z))))
    for si in range(len(cyc.segments) - 1, -1, -1):
        ta, tb, dense, mode = cyc.segments[si]
        zc = cyc.events[si].saltation[:m, :m].T @ zc  # across the event at the segment's end
        if tb <= ta:
            continue
        sel = np.flatnonzero((ts >= ta) & (ts < tb))[::-1]
        zc, zs, status = adjoint_segment(zc, ta, tb, ts[sel], loop.args(mode), loop.steps, n, dense.record, dense.n_steps, loop.rtol, atol)
        if status != OK:
            raise SolverError(f"cycle ({loop.controller.name}): the adjoint's integration failed (status {status}) before t = {tb:.6g} s")
        Z[sel] = zs
        for i, zi in zip(sel, zs):
            zload[i] = float(zi @ loop.jacobian(dense(ts[i])[:n], mode)[:m, n - 1])
    return {"t_s": ts - t0, "z": Z, "z_load": zload, "z0": z}


def shape_response(cyc: Cycle, samples: dict, sens: dict) -> np.ndarray:
    """The infinitesimal shape response of X to the load (iSRC) with one uniform time rescaling.

    dX/deps at fixed phase t/T: the fundamental matrix applied to the fixed point's shift, plus
    the field times the phase's share of dT/deps (Wang et al. 2021, uniform rescaling).

    Parameters
    ----------
    cyc : Cycle
        The orbit.
    samples : dict
        :func:`orbit_samples` of it.
    sens : dict
        :func:`period_sensitivity` of it.

    Returns
    -------
    ndarray
        dX/deps at each sample [m/N].
    """
    loop = cyc.loop
    du = np.einsum("kij,j->ki", samples["phi"], sens["du0_deps"])
    fx = np.array([loop.field(samples["u"][i], cyc.segments[samples["segment"][i]][3])[0] for i in range(samples["t_s"].size)])
    return du[:, 0] + samples["t_s"] / cyc.period_s * sens["dperiod_deps"] * fx


def cycle_report(cyc: Cycle, *, with_prc: bool = True, n_samples: int = 200) -> dict:
    """The cycle as JSON-ready data (``buccalmass cycle``'s cycle.json; docs/cycles.md, "Outputs").

    Parameters
    ----------
    cyc : Cycle
        The orbit.
    with_prc : bool
        Include the phase response and the shape response.
    n_samples : int
        Phases of the phase response.

    Returns
    -------
    dict
        The report.
    """
    loop = cyc.loop
    sens = period_sensitivity(cyc)
    dur = durations(cyc, sens["dtimes_deps"])
    samples = orbit_samples(cyc, 400)
    beh = behaviour(cyc, samples)
    out = {
        "controller": loop.controller.name,
        "thresholds": loop.thresholds,
        "load": loop.load_label,
        "load_magnitude_n": cyc.magnitude_n,
        "period_s": cyc.period_s,
        "multipliers": [[float(np.real(z)), float(np.imag(z))] for z in cyc.multipliers],
        "multiplier_moduli": [float(abs(z)) for z in cyc.multipliers],
        "trivial_multiplier_error": float(np.min(np.abs(cyc.multipliers - 1.0))),
        "stable": is_stable(cyc.multipliers),
        "dperiod_dload_s_per_n": float(sens["dperiod_deps"]),
        "durations_s": {k: v[0] for k, v in dur.items()},
        "dduration_dload_s_per_n": {k: v[1] for k, v in dur.items()},
        "section": {"event": cyc.section["event"], "what": "the comparator crossing at which the controller's I2 drive rises from 0",
                    "state_names": loop.state_names(), "state_units": list(STATE_UNITS) + ["s"] * loop.n_clk,
                    "state": cyc.u0[: loop.n_phys].tolist()},
        "behaviour": beh["behaviour"],
        "peak_bml": beh["peak_bml"],
        "feeding_cycles_per_period": beh["feeding_cycles"],
        "peaks_bml": beh["peaks_bml"],
        "i1i3_active_impulse_to_peak_ns": beh["i1i3_active_impulse_to_peak_ns"],
        "shooting_residual": cyc.newton_residual,
        "newton_iterations": cyc.newton_iterations,
        "events": [{"time_s": e.time_s - cyc.extras["t_start"], "kind": e.kind, "changes": [list(c) for c in e.changes]} for e in cyc.events],
        "orbit": {"t_s": samples["t_s"].tolist(), "x_bml": samples["x_bml"].tolist()},
    }
    if with_prc:
        prc = phase_response(cyc, n_samples)
        out["prc"] = {"t_s": prc["t_s"].tolist(), "state_names": loop.state_names(),
                      "z_s_per_unit": prc["z"].tolist(), "z_load_s_per_n_s": prc["z_load"].tolist()}
        src = shape_response(cyc, samples, sens)
        out["isrc"] = {"t_s": samples["t_s"].tolist(), "dx_deps_m_per_n": src.tolist(),
                       "rescaling": "uniform (one timing sensitivity dT/deps over the whole cycle)"}
    return out


#: Gill & Chiel 2020 (eNeuro 7(3)), loaded vs unloaded swallows, 5 animals: mean and SEM of the
#: relative change [-] (shared/ANIMAL-DATA-NOTES.md).  Compared, never fitted.
GILL_CHIEL_2020 = {
    "period_s": (0.32, 0.09),  # interval between swallows
    "inward_movement_s": (0.60, 0.17),  # duration of the inward (retraction) movement
    "i2_burst_s": (-0.18, 0.08),  # I2 burst duration
    "i1i3_burst_s": (0.69, 0.16),  # B3/B6/B9 burst duration (this model's I1/I3 drive)
}


def loaded_swallow_response(controller, load="seaweed", params=None, *, rtol: float = 1e-10) -> dict:
    """The model's linear and full responses to a load, against Gill & Chiel 2020's loaded swallows.

    The load family is ``load`` with its magnitude eps (its grasp force for a seaweed) from 0
    (unloaded) to the load's own value.  *Linear*: (dD/deps at eps = 0) x eps / D for each
    duration D (:func:`period_sensitivity`, :func:`durations`); *full*: the cycle shot again at
    the load's value, (D_loaded - D) / D.

    Parameters
    ----------
    controller : str or Controller
        The closed loop's controller.
    load : str or Load
        The load (default the tethered, unbreakable seaweed).
    params : Parameters, optional
        Model parameters.
    rtol : float
        Relative tolerance [-].

    Returns
    -------
    dict
        ``controller``, ``load``, ``magnitude_n`` [N] and ``metrics``: {metric: {"unloaded_s",
        "loaded_s" [s], "linear", "full" [-], "animals_mean", "animals_sem" [-],
        "full_within_1_sem", "full_within_2_sem"}}.
    """
    free = HybridLoop(controller, params, load=load, load_n=0.0, rtol=rtol)
    c0 = periodic_orbit(free)
    sens = period_sensitivity(c0)
    d0 = durations(c0, sens["dtimes_deps"])
    loaded = HybridLoop(controller, params, load=load, rtol=rtol)
    eps = loaded.magnitude0
    c1 = periodic_orbit(loaded)
    d1 = durations(c1)
    out = {"controller": free.controller.name, "load": free.load_label, "magnitude_n": eps, "metrics": {}}
    for key, (mean, sem) in GILL_CHIEL_2020.items():
        D0, dD = d0[key]
        full = (d1[key][0] - D0) / D0 if D0 > 0 else math.nan
        out["metrics"][key] = {
            "unloaded_s": D0, "loaded_s": d1[key][0], "linear": dD * eps / D0 if D0 > 0 else math.nan, "full": full,
            "animals_mean": mean, "animals_sem": sem,
            "full_within_1_sem": bool(abs(full - mean) <= sem), "full_within_2_sem": bool(abs(full - mean) <= 2 * sem),
        }
    return out
