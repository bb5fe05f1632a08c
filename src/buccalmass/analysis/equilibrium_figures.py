"""Data of the equilibrium figures: Fig 7's phase portraits and the bifurcation diagram.

Built on the physics of :mod:`buccalmass.analysis.equilibria`; drawn by
:mod:`buccalmass.plotting.fig7` and :mod:`buccalmass.plotting.bifurcation`.
"""

from __future__ import annotations

import numbers

import numpy as np

from ..dynamics import quasi_static_velocity
from ..errors import InputError
from .equilibria import _check_activation, _values, find_equilibria, maximal_activations
from .equilibria_report import equilibria_report
from .settling import constant_activation_run, settle

__all__ = ["FIG7_STARTS_BML", "fig7_cases", "fig7", "fig7_data", "fig7_summary", "bifurcation"]

#: Start positions of the Fig 7 trajectories [BML].
FIG7_STARTS_BML = (-0.2, -0.1, 0.05, 0.15, 0.22, 0.24, 0.27, 0.3, 0.4, 0.5, 0.6, 0.7, 0.85)


def fig7_cases(params=None) -> dict:
    """The three activations of Fig 7: {name: (Act_I2, Act_I1I3)}.

    Parameters
    ----------
    params : Parameters or numpy.record, optional
        The parameters; the defaults when None.

    Returns
    -------
    dict of str to (float, float)
        ``"rest"``, ``"i2_max"`` and ``"i1i3_max"`` -> (Act_I2, Act_I1I3) [-].
    """
    a2, a13 = maximal_activations(params)
    return {"rest": (0.0, 0.0), "i2_max": (a2, 0.0), "i1i3_max": (0.0, a13)}


def fig7(params=None, *, starts_bml=FIG7_STARTS_BML, duration: float = 6.0, curve_points: int = 601) -> dict:
    """Data of the Fig 7 phase portraits.

    Parameters
    ----------
    params : Parameters or numpy.record, optional
        The parameters; the defaults when None.
    starts_bml : sequence of float
        Starting displacements of the trajectories [BML].
    duration : float
        Length of each trajectory [s].
    curve_points : int
        Points of the phase curve from -0.2 to 0.9 BML.

    Returns
    -------
    dict
        {case: {``act_i2``, ``act_i1i3``, ``equilibria`` (list of Equilibrium,
        positions also in BML through ``report``), ``report`` (as
        :func:`equilibria_report`), ``curve_x_bml``, ``curve_v_m_s`` (the
        quasi-static velocity at F_M = 0 along X: the phase curve the
        trajectories relax onto), ``trajectories``: list of
        :func:`constant_activation_run` dicts}} for cases "rest", "i2_max",
        "i1i3_max".
    """
    p = _values(params)
    bml, rest = p.buccal_mass_length, p.rest_position
    out = {}
    xb = np.linspace(-0.2, 0.9, curve_points)
    for name, (a2, a13) in fig7_cases(p).items():
        v = np.array([quasi_static_velocity(rest + x * bml, a2, a13, 0.0, p) for x in xb])
        trajs = [constant_activation_run(x0, a2, a13, p, duration=duration, n_out=300) for x0 in starts_bml]
        out[name] = {
            "act_i2": a2,
            "act_i1i3": a13,
            "equilibria": find_equilibria(a2, a13, p),
            "report": equilibria_report(a2, a13, p),
            "curve_x_bml": xb,
            "curve_v_m_s": v,
            "trajectories": trajs,
        }
    return out


def _summary_entries(report: dict) -> list:
    entries = []
    for e in report["equilibria"]:
        pos = [e["lo_bml"], e["hi_bml"]] if e["kind"] == "zone" else e["position_bml"]
        entries.append({"position_bml": pos, "stability": e["stability"], "kind": e["kind"]})
    return entries


def fig7_summary(params=None, data: dict | None = None) -> dict:
    """Fig 7 summary entries, JSON-ready.

    ``data`` (from :func:`fig7`) is reused when given.

    Parameters
    ----------
    params : Parameters or numpy.record, optional
        The parameters; the defaults when None.
    data : dict, optional
        :func:`fig7`'s result, reused when given.

    Returns
    -------
    dict
        ``eq_rest_zone_bml``, ``eq_i2_max_bml``, ``eq_i1i3_max_bml``: lists of
        {``position_bml`` (a number, or [lo, hi] for a zone), ``stability``,
        ``kind``}; ``eq_rest_zone_reached_from_rest_bml``, ``eq_i2_max_reached_from_rest_bml``,
        ``eq_i1i3_max_reached_from_rest_bml`` (where a run from rest settles) [BML]; and
        ``act_i2_max``, ``act_i1i3_max`` [-].
    """
    p = _values(params)
    cases = fig7_cases(p)
    keys = {"rest": "eq_rest_zone_bml", "i2_max": "eq_i2_max_bml", "i1i3_max": "eq_i1i3_max_bml"}
    if data is not None:
        out = {keys[k]: _summary_entries(data[k]["report"]) for k in keys}
    else:
        out = {keys[k]: _summary_entries(equilibria_report(a2, a13, p)) for k, (a2, a13) in cases.items()}
    reports = {k: data[k]["report"] for k in keys} if data is not None else None
    for k, (a2, a13) in cases.items():
        reached = reports[k]["reached_from_rest_bml"] if reports is not None else settle(0.0, a2, a13, p)
        out[f"{keys[k].removesuffix('_bml')}_reached_from_rest_bml"] = float(reached)
    out["act_i2_max"] = float(cases["i2_max"][0])
    out["act_i1i3_max"] = float(cases["i1i3_max"][1])
    return out


#: Alias used by ``buccalmass reproduce``.
fig7_data = fig7


def bifurcation(params=None, *, sweep: str = "i2", levels=(0.0, 0.25, 0.5, 0.8), n: int = 101,
                resolution: int = 601):
    """Equilibria as one activation goes 0 -> 1 at fixed levels of the other.

    Parameters
    ----------
    params : Parameters or numpy.record, optional
        The parameters; the defaults when None.
    sweep : {"i2", "i1i3"}
        The activation swept; ``levels`` are the other muscle's activations [-].
    levels : sequence of float
        The other muscle's activations [-], each in [0, 1].
    n : int
        Swept values.
    resolution : int
        Number of positions searched for equilibria at each value.

    Returns
    -------
    xarray.Dataset
        Dimension ``entry`` (one per equilibrium set found): ``level``,
        ``activation`` [-], ``lo_bml``, ``hi_bml``, ``position_bml`` [BML],
        ``stability`` (str), ``kind`` (str); and dimension ``fold`` (where two
        sets merge or appear as the activation grows: the number of sets changes
        at a level): ``fold_level``, ``fold_activation``, ``fold_position_bml``.
        Attribute ``sweep``.
    """
    import xarray as xr

    if sweep not in ("i2", "i1i3"):
        raise InputError(f"sweep must be 'i2' or 'i1i3', got {sweep!r}")
    if not (isinstance(n, numbers.Integral) and n >= 2):
        raise InputError(f"n must be an integer >= 2, got {n!r}")
    levels = [_check_activation(v, "level") for v in levels]
    if not levels:
        raise InputError("levels must not be empty")
    p = _values(params)
    bml, rest = p.buccal_mass_length, p.rest_position
    acts = np.linspace(0.0, 1.0, int(n))
    rows = []
    folds = []
    for lev in levels:
        prev = None
        for a in acts:
            a2, a13 = (a, lev) if sweep == "i2" else (lev, a)
            eq = find_equilibria(a2, a13, p, resolution=resolution)
            for e in eq:
                rows.append((lev, a, (e.lo_m - rest) / bml, (e.hi_m - rest) / bml, (e.position_m - rest) / bml,
                             e.stability, e.kind))
            if prev is not None and len(eq) != len(prev[1]):
                # A fold: sets appear or merge between prev and this activation.  Locate it at the
                # unstable set of the side that has it (where a saddle meets a node).
                side = eq if len(eq) > len(prev[1]) else prev[1]
                a_side = a if side is eq else prev[0]
                unstable = [e for e in side if e.stability in ("unstable", "semi-stable")]
                for e in unstable or side[:1]:
                    folds.append((lev, 0.5 * (a + prev[0]), (e.position_m - rest) / bml))
                del a_side
            prev = (a, eq)
    cols = list(zip(*rows)) if rows else [[]] * 7
    fcols = list(zip(*folds)) if folds else [[], [], []]
    return xr.Dataset(
        {
            "level": ("entry", np.asarray(cols[0], float), {"units": "1"}),
            "activation": ("entry", np.asarray(cols[1], float), {"units": "1"}),
            "lo_bml": ("entry", np.asarray(cols[2], float), {"units": "BML"}),
            "hi_bml": ("entry", np.asarray(cols[3], float), {"units": "BML"}),
            "position_bml": ("entry", np.asarray(cols[4], float), {"units": "BML"}),
            "stability": ("entry", np.asarray(cols[5], dtype=str)),
            "kind": ("entry", np.asarray(cols[6], dtype=str)),
            "fold_level": ("fold", np.asarray(fcols[0], float), {"units": "1"}),
            "fold_activation": ("fold", np.asarray(fcols[1], float), {"units": "1"}),
            "fold_position_bml": ("fold", np.asarray(fcols[2], float), {"units": "BML"}),
        },
        attrs={"sweep": sweep, "swept": "I2" if sweep == "i2" else "I1/I3", "held": "I1/I3" if sweep == "i2" else "I2",
               "levels": list(levels)},
    )
