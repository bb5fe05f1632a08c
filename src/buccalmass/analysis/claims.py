"""Quantities behind the paper's Discussion claims that the other analyses do not compute.

* :func:`activation_overestimate`: "The long I2 activation time (8 s) overestimates I2's
  strength ... in vivo, the I2 is stimulated for a maximum of 5–6 s. This would cause the model to
  overestimate I2's activation by 20–30 %" (Discussion, citing Yu et al. 1999).
* :func:`jaw_closing_ratio`: "If I2 is not able to close the jaws, the mechanical advantage of I2
  is about half of what the model predicts" (Discussion). In the model I2's mechanical advantage
  is cos(phi) + sin(phi) X/Y (eqs 11a, 11b: the direct pull plus the squeeze I2 passes to the
  ring, which pushes the sphere through the ring's normal force); without jaw closing only the
  direct pull cos(phi) remains.
* :func:`fig4_shapes`: the Results' statements on the shapes of Fig 4a-c: protraction makes I2
  "shorten and descend along its length–tension curve" (4a); "the changing geometry of the model
  I2 causes tension in I2 to result in less net force", until "once the I3 is positioned on the
  posterior half of the radula/odontophore ... jaw closure ... increasing I2's mechanical
  advantage" (4b); "the maximum anterior force that the model I2 can apply ... decreases as the
  radula/odontophore protracts" and "the hinge force resisting protraction increases" (4c).
* :func:`i2_activation_sensitivity`: "at rest, nervous stimulation of I2 will cause large motions
  of the radula/odontophore to the jaws, with larger stimulations of the I2 generating larger
  motions. If the radula/odontophore is protracted, however, the system is insensitive to
  increased stimulation of I2" (Discussion), and "larger activations of I2 moving this stable
  equilibrium point farther from rest" (Discussion, Fig 7b).
* :func:`i2_i1i3_static_limit`: Fig 4f, the largest displacement I2 and I1/I3 together can hold
  against the steady hinge force, I1/I3 added from its transition point on.
"""

from __future__ import annotations

import math

import numpy as np

from ..forces import kinematics
from ..params import Parameters
from .static import MAXIMAL_STIMULATION_HZ, MAXIMAL_STIMULATION_S, activation_after, crossing, static_curves

__all__ = ["IN_VIVO_STIMULATION_S", "activation_overestimate", "jaw_closing_ratio", "fig4_shapes", "i2_activation_sensitivity",
           "i2_i1i3_static_limit"]

#: The in vivo I2 stimulation of the Discussion: "a maximum of 5–6 s" [s].
IN_VIVO_STIMULATION_S = (5.0, 6.0)


def activation_overestimate(params: Parameters | None = None, in_vivo_s: tuple[float, float] = IN_VIVO_STIMULATION_S) -> tuple[float, float]:
    """How much 8 s at 20 Hz overestimates I2's activation against ``in_vivo_s`` [s] [-].

    Act_I2(8 s) / Act_I2(t) − 1 for t = 6 s and t = 5 s (eq 6 from rest, 20 Hz): returned as
    (against 6 s, against 5 s), the smaller first.

    Parameters
    ----------
    params : Parameters, optional
        The parameters; the defaults when None.
    in_vivo_s : tuple of float
        The in vivo stimulation times (shorter, longer) [s].

    Returns
    -------
    against_longer, against_shorter : float
        Act_I2(8 s)/Act_I2(t) - 1 [-] for the longer and the shorter time.
    """
    p = (params or Parameters.default()).record
    act8 = activation_after(MAXIMAL_STIMULATION_HZ, MAXIMAL_STIMULATION_S, p, "i2")
    hi, lo = (act8 / activation_after(MAXIMAL_STIMULATION_HZ, t, p, "i2") - 1.0 for t in in_vivo_s)
    return float(lo), float(hi)


def _ma_columns(params: Parameters, x_bml: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(full, direct pull only) I2 mechanical advantages [-] at ``x_bml`` [BML from rest]."""
    p = params.record
    full, direct = np.empty(x_bml.size), np.empty(x_bml.size)
    for i, xb in enumerate(x_bml):
        x = params["rest_position"] + xb * params["buccal_mass_length"]
        y, _, _, _, phi, _, _, _ = kinematics(x, p)
        direct[i] = math.cos(phi)  # [1] eq 11a
        full[i] = direct[i] + math.sin(phi) * x / y  # [1] eqs 11a + 11b through the ring
    return full, direct


def jaw_closing_ratio(params: Parameters | None = None, upto_bml: float | None = None, n: int = 451) -> dict:
    """I2's mechanical advantage without jaw closing over the model's, from rest to ``upto_bml``.

    Parameters
    ----------
    params : Parameters, optional
    upto_bml : float, optional
        End of the range [BML]; default the I2-only static limit (where I2 acts, Fig 4c).
    n : int
        Points of the range.

    Returns
    -------
    dict
        ``ratio_of_means`` [-] (mean direct-pull MA over the mean full MA on the range),
        ``min``, ``max`` [-] of the pointwise ratio, ``x_bml`` and ``ratio`` (the curve),
        ``upto_bml``.
    """
    from .static import i2_static_limit

    params = params or Parameters.default()
    upto = i2_static_limit(params) if upto_bml is None else upto_bml
    x = np.linspace(0.0, upto, n)
    full, direct = _ma_columns(params, x)
    ratio = direct / full
    return {"ratio_of_means": float(direct.mean() / full.mean()), "min": float(ratio.min()), "max": float(ratio.max()),
            "upto_bml": float(upto), "x_bml": x.tolist(), "ratio": ratio.tolist()}


def i2_i1i3_static_limit(params: Parameters | None = None, resolution: int = 2001) -> float:
    """Fig 4f: largest displacement from rest [BML] that I2 and I1/I3 together (both after 8 s at
    20 Hz) hold against the steady hinge force, I1/I3 acting only anterior of its transition
    (where its mechanical advantage is positive; "I1/I3 added after 0.25 BML").

    Parameters
    ----------
    params : Parameters, optional
        The parameters; the defaults when None.
    resolution : int
        Number of displacements from 0 to 1 BML searched.

    Returns
    -------
    float
        The limit [BML]; NaN if the forces hold beyond 1 BML.
    """
    ds = static_curves(params, np.linspace(0.0, 1.0, resolution))
    x = ds.x_bml.values
    i1i3 = np.clip(ds.i1i3_max_force_n.values, 0.0, None)  # zero where I1/I3 would retract: it is not yet added
    return crossing(x, ds.i2_max_force_n.values + i1i3, ds.hinge_force_n.sel(hinge_speed_m_s=0.0).values)


def _equilibrium(x: np.ndarray, force: np.ndarray, resistance: np.ndarray) -> float:
    """Where a quasi-static protraction from rest stops [same unit as ``x``]: ``x[0]`` (rest) if
    ``force`` does not exceed ``resistance`` there, else the first crossing (:func:`crossing`)."""
    return float(x[0]) if force[0] <= resistance[0] else crossing(x, force, resistance)


def i2_activation_sensitivity(params: Parameters | None = None, n_levels: int = 201, resolution: int = 4001) -> dict:
    """How far I2's static equilibrium moves per increment of I2 activation, at rest and protracted.

    I2's resultant force is linear in its activation (eq 11a; ``i2_max_force_n`` of
    :func:`~buccalmass.analysis.static.static_curves` is its value at Act_max, after 8 s at 20 Hz),
    so at the fraction s = Act / Act_max the equilibrium x_eq(s) against the steady hinge force H
    solves s F(x) = H(x). By the implicit function theorem its sensitivity is

        dx_eq / dAct = F(x_eq) / (H'(x_eq) − s F'(x_eq)) / Act_max,

    evaluated at rest (s just large enough to move the sphere, s_0 = H(0) / F(0)) and at the
    maximal activation (s = 1, the sphere protracted to the I2-only static limit).

    Parameters
    ----------
    params : Parameters, optional
    n_levels : int
        Activation fractions from s_0 to 1 for the equilibrium curve.
    resolution : int
        Points of the displacement grid, 0 to 1 BML from rest.

    Returns
    -------
    dict
        ``at_rest_bml_per_act``, ``protracted_bml_per_act`` [BML per unit Act], their
        ``ratio`` [-] (protracted over rest), ``onset_fraction`` s_0 [-], ``act_max`` [-],
        ``protracted_bml`` x_eq(1) [BML], ``levels`` (s) and ``equilibrium_bml`` (x_eq(s))
        [BML], and ``increasing`` (whether x_eq grows with every level).
    """
    ds = static_curves(params, np.linspace(0.0, 1.0, resolution))
    x = ds.x_bml.values
    force = ds.i2_max_force_n.values
    hinge = ds.hinge_force_n.sel(hinge_speed_m_s=0.0).values
    act_max = float(ds.attrs["act_i2"])
    dforce, dhinge = np.gradient(force, x), np.gradient(hinge, x)

    def slope(s: float, xe: float) -> float:
        f, fp, hp = (np.interp(xe, x, c) for c in (force, dforce, dhinge))
        return float(f / (hp - s * fp) / act_max)

    onset = float(hinge[0] / force[0])
    levels = np.linspace(onset, 1.0, n_levels)
    eq = np.array([_equilibrium(x, s * force, hinge) for s in levels])
    at_rest, protracted = slope(onset, float(x[0])), slope(1.0, float(eq[-1]))
    return {"at_rest_bml_per_act": at_rest, "protracted_bml_per_act": protracted, "ratio": protracted / at_rest,
            "onset_fraction": onset, "act_max": act_max, "protracted_bml": float(eq[-1]),
            "levels": levels.tolist(), "equilibrium_bml": eq.tolist(), "increasing": bool(np.all(np.diff(eq) > 0))}


def _rises(x: np.ndarray, y: np.ndarray) -> list[tuple[float, float]]:
    """The intervals of ``x`` [BML] over which ``y`` increases (consecutive rising steps joined)."""
    up = np.flatnonzero(np.diff(y) > 0)
    if up.size == 0:
        return []
    breaks = np.flatnonzero(np.diff(up) > 1)
    starts, ends = np.r_[up[0], up[breaks + 1]], np.r_[up[breaks], up[-1]]
    return [(float(x[a]), float(x[b + 1])) for a, b in zip(starts, ends)]


def fig4_shapes(params: Parameters | None = None, upto_bml: float = 0.7, resolution: int = 1401) -> dict:
    """The shapes of Fig 4a-c from rest to ``upto_bml`` [BML] (the figure's range).

    Parameters
    ----------
    params : Parameters, optional
        The parameters; the defaults when None.
    upto_bml : float
        End of the range [BML].
    resolution : int
        Number of displacements in the range.

    Returns
    -------
    dict
        ``i2_limit_bml`` (I2-only static limit, [BML]); ``i2_length_tension_rises`` and
        ``i2_force_rises`` (intervals [BML] where I2's length–tension factor, its maximal
        resultant force after 8 s at 20 Hz rise; empty: non-increasing); ``i2_force_rise_fraction``
        [-] (the largest rise of the force over its value where the rise starts); ``hinge_falls``
        (intervals where the steady hinge force falls); ``ma_min_bml`` [BML] (where I2's
        mechanical advantage is least) with ``ma_falls_before`` and ``ma_rises_after`` (strictly,
        on each side of that minimum).
    """
    from .static import i2_static_limit

    ds = static_curves(params, np.linspace(0.0, upto_bml, resolution))
    x = ds.x_bml.values
    lt, force = ds.i2_length_tension.values, ds.i2_max_force_n.values
    ma, hinge = ds.i2_mechanical_advantage.values, ds.hinge_force_n.sel(hinge_speed_m_s=0.0).values
    force_rises = _rises(x, force)
    rise_fraction = max((np.interp(b, x, force) / np.interp(a, x, force) - 1.0 for a, b in force_rises), default=0.0)
    k = int(np.argmin(ma))
    return {"i2_limit_bml": i2_static_limit(params), "upto_bml": float(upto_bml),
            "i2_length_tension_rises": _rises(x, lt), "i2_force_rises": force_rises,
            "i2_force_rise_fraction": float(rise_fraction), "hinge_falls": _rises(x, -hinge),
            "ma_min_bml": float(x[k]), "ma_falls_before": bool(np.all(np.diff(ma[: k + 1]) < 0)),
            "ma_rises_after": bool(np.all(np.diff(ma[k:]) > 0))}
