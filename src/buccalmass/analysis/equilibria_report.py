"""The equilibria at constant activations as JSON-ready data (``buccalmass equilibria``, a movie
frame, Fig 7): positions in BML and metres, stability, each edge's linearisation, and where a
run from rest settles."""

from __future__ import annotations

import math

import numpy as np

from .equilibria import DEFAULT_RANGE_BML, _values, find_equilibria
from .settling import settle

__all__ = ["equilibria_list", "equilibria_report"]



def _bml(x, p):
    return float((x - p.rest_position) / p.buccal_mass_length)


def _complex_list(values):
    return [[float(np.real(v)), float(np.imag(v))] for v in values]


def equilibria_list(act_i2: float, act_i1i3: float, params=None) -> list[dict]:
    """The ``equilibria`` entry of :func:`equilibria_report` alone (no run from rest): what a movie
    frame draws (:func:`buccalmass.movie.movie_frames`).

    Parameters
    ----------
    act_i2, act_i1i3 : float
        Activations Act [-].
    params : Parameters, record or None
        The parameters; ``None``: the defaults.

    Returns
    -------
    list of dict
        The equilibria, posterior to anterior (the fields of :func:`equilibria_report`'s ``equilibria``).
    """
    p = _values(params)
    eq = find_equilibria(act_i2, act_i1i3, p)
    out = []
    for e in eq:
        edges = []
        for g in e.edges:
            edges.append({
                "side": g.side,
                "branch": g.branch,
                "x_bml": _bml(g.x_m, p),
                "force_slope_n_per_m": None if math.isnan(g.force_slope_n_m) else g.force_slope_n_m,
                "eigenvalues_per_s": _complex_list(g.eigenvalues),
                "eigenvalues_quasi_static_per_s": _complex_list(g.eigenvalues_quasi_static),
                "attracting": g.attracting,
                "hyperbolic": g.hyperbolic,
            })
        out.append({
            "kind": e.kind,
            "stability": e.stability,
            "position_bml": _bml(e.position_m, p),
            "lo_bml": _bml(e.lo_m, p),
            "hi_bml": _bml(e.hi_m, p),
            "position_m": e.position_m,
            "lo_m": e.lo_m,
            "hi_m": e.hi_m,
            "edges": edges,
        })
    return out


def equilibria_report(act_i2: float, act_i1i3: float, params=None) -> dict:
    """Every equilibrium at constant activations, JSON-ready (``buccalmass equilibria``).

    Parameters
    ----------
    act_i2, act_i1i3 : float
        Activations Act [-].
    params : Parameters, record or None
        The parameters; ``None``: the defaults.

    Returns
    -------
    dict
        ``act_i2``, ``act_i1i3`` [-]; ``buccal_mass_length_m``, ``rest_position_m``
        [m]; ``range_bml``; ``reached_from_rest_bml`` (where a run from rest at these
        activations settles, :func:`settle`) [BML]; ``equilibria``: list (posterior to anterior) of
        {``kind``, ``stability``, ``position_bml`` (midpoint), ``lo_bml``,
        ``hi_bml``, ``position_m``, ``lo_m``, ``hi_m``, ``edges``: [{``side``,
        ``branch``, ``x_bml``, ``force_slope_n_per_m``, ``eigenvalues_per_s``
        ([re, im] pairs, full form), ``eigenvalues_quasi_static_per_s``,
        ``attracting``}]}.
    """
    p = _values(params)
    out = equilibria_list(act_i2, act_i1i3, p)
    return {
        "act_i2": float(act_i2),
        "act_i1i3": float(act_i1i3),
        # where a run from rest (0 BML, F_M = 0) at these activations settles: Fig 7b's number
        "reached_from_rest_bml": settle(0.0, act_i2, act_i1i3, p),
        "buccal_mass_length_m": float(p.buccal_mass_length),
        "rest_position_m": float(p.rest_position),
        "range_bml": list(DEFAULT_RANGE_BML),
        "equilibria": out,
    }
