"""Quantities behind the paper's Discussion claims that the other analyses do not compute.

* :func:`activation_overestimate`: "The long I2 activation time (8 s) overestimates I2's
  strength ... in vivo, the I2 is stimulated for a maximum of 5–6 s. This would cause the model to
  overestimate I2's activation by 20–30 %" (Discussion, citing Yu et al. 1999).
* :func:`jaw_closing_ratio`: "If I2 is not able to close the jaws, the mechanical advantage of I2
  is about half of what the model predicts" (Discussion). In the model I2's mechanical advantage
  is cos(phi) + sin(phi) X/Y (eqs 11a, 11b: the direct pull plus the squeeze I2 passes to the
  ring, which pushes the sphere through the ring's normal force); without jaw closing only the
  direct pull cos(phi) remains.
* :func:`i2_i1i3_static_limit`: Fig 4f, the largest displacement I2 and I1/I3 together can hold
  against the steady hinge force, I1/I3 added from its transition point on.
"""

from __future__ import annotations

import math

import numpy as np

from ..forces import kinematics
from ..params import Parameters
from .static import MAXIMAL_STIMULATION_HZ, MAXIMAL_STIMULATION_S, activation_after, crossing, static_curves

__all__ = ["IN_VIVO_STIMULATION_S", "activation_overestimate", "jaw_closing_ratio", "i2_i1i3_static_limit"]

#: The in vivo I2 stimulation of the Discussion: "a maximum of 5–6 s" [s].
IN_VIVO_STIMULATION_S = (5.0, 6.0)


def activation_overestimate(params: Parameters | None = None, in_vivo_s: tuple[float, float] = IN_VIVO_STIMULATION_S) -> tuple[float, float]:
    """How much 8 s at 20 Hz overestimates I2's activation against ``in_vivo_s`` [s] [-].

    Act_I2(8 s) / Act_I2(t) − 1 for t = 6 s and t = 5 s (eq 6 from rest, 20 Hz): returned as
    (against 6 s, against 5 s), the smaller first.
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
    (where its mechanical advantage is positive; "I1/I3 added after 0.25 BML")."""
    ds = static_curves(params, np.linspace(0.0, 1.0, resolution))
    x = ds.x_bml.values
    i1i3 = np.clip(ds.i1i3_max_force_n.values, 0.0, None)  # zero where I1/I3 would retract: it is not yet added
    return crossing(x, ds.i2_max_force_n.values + i1i3, ds.hinge_force_n.sel(hinge_speed_m_s=0.0).values)
