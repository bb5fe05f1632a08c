"""The passive hinge: a Kelvin element in parallel with a Maxwell element.

Model of Sutton et al. (2004, J Comp Physiol A 190:501) with the parameters of
Table 1 of Sutton et al. (2004, Biol Cybern).  The hinge acts on the hinge
displacement ``x_h = X - X_h0`` [m] and has separate curves for protraction
(velocity >= 0) and retraction (velocity < 0):

* Kelvin spring S0 [N/m]: protraction sigmoid A2 + (A1 - A2)/(1 + exp((x_h - X_o)/D_x)),
  retraction cubic B1 + B2 x_h + B3 x_h**2 + B4 x_h**3; elastic force S0 x_h >= 0,
  zero below the lower end of the measured range (x_h,min,p / x_h,min,r).
* Kelvin dashpot E1 [N s/m].
* Maxwell spring S1 [N/m]: C1 + C2 x_h + C3 x_h**2 (protraction), D1 + D2 x_h
  (retraction), clipped at 0.
* Maxwell dashpot c [N s/m]: F1 + F2 x_h + F3 x_h**2 (protraction),
  -(G1 + G2 x_h) (retraction; Table 1 prints G1, G2 negative and a dashpot must
  dissipate).
* Maxwell force F_M [N]: dF_M/dt = S1 v - (S1/c) F_M.

Every function takes the weight ``w`` of the protraction branch (1 protraction,
0 retraction).  The full form blends the branches smoothly over the velocity
scale v_s (``hinge_switch_velocity``), w = (1 + tanh(v/v_s))/2; the quasi-static
form switches exactly (a Filippov stick zone at v = 0).  Reasons and the effect
of the blend in docs/model.md.

The force the hinge puts on the sphere is ``-(elastic + E1 v + F_M)``: it opposes
protraction (eq 11a).
"""

from __future__ import annotations

import math

from numba import njit


__all__ = [
    "protraction_weight",
    "elastic_stiffness_protraction",
    "elastic_stiffness_retraction",
    "hinge_elastic_force",
    "maxwell_stiffness",
    "maxwell_damping",
    "hinge_force",
    "maxwell_force_rate",
]


@njit(cache=True)
def protraction_weight(v: float, v_switch: float) -> float:
    """Weight w of the protraction branch at velocity ``v`` [m/s] → [-] in [0, 1].

    ``v_switch > 0``: the smooth blend (1 + tanh(v/v_switch))/2 of the full form.
    ``v_switch == 0``: the exact switch, 1 for v > 0, 0 for v < 0, 1/2 at rest.

    Parameters
    ----------
    v : float
        Sphere velocity dX/dt [m/s].
    v_switch : float
        Velocity scale v_s of the blend [m/s]; 0 for the exact switch.

    Returns
    -------
    float
        Weight w of the protraction branch [-], in [0, 1].
    """
    if v_switch > 0.0:
        return 0.5 * (1.0 + math.tanh(v / v_switch))
    if v > 0.0:
        return 1.0
    if v < 0.0:
        return 0.0
    return 0.5


@njit(cache=True, inline="always")
def elastic_stiffness_protraction(xh: float, p) -> float:
    """Kelvin spring S0 on protraction, sigmoid in x_h [m] → [N/m].

    Parameters
    ----------
    xh : float
        Hinge displacement x_h [m].
    p : numpy.record
        Parameter record (:attr:`buccalmass.params.Parameters.record`, SI units).

    Returns
    -------
    float
        S0 = A2 + (A1 - A2)/(1 + exp((x_h - X_o)/D_x)) [N/m].
    """
    a1, a2 = p.hinge_a1, p.hinge_a2
    return a2 + (a1 - a2) / (1.0 + math.exp((xh - p.hinge_x0) / p.hinge_dx))


@njit(cache=True, inline="always")
def elastic_stiffness_retraction(xh: float, p) -> float:
    """Kelvin spring S0 on retraction, cubic in x_h [m] → [N/m].

    Parameters
    ----------
    xh : float
        Hinge displacement x_h [m].
    p : numpy.record
        Parameter record (:attr:`buccalmass.params.Parameters.record`, SI units).

    Returns
    -------
    float
        S0 = B1 + B2 x_h + B3 x_h**2 + B4 x_h**3 [N/m].
    """
    return p.hinge_b1 + xh * (p.hinge_b2 + xh * (p.hinge_b3 + xh * p.hinge_b4))


@njit(cache=True, inline="always")
def _elastic_branch(xh: float, stiffness: float, xh_min: float) -> float:
    if xh < xh_min:
        return 0.0
    return max(stiffness * xh, 0.0)


@njit(cache=True)
def hinge_elastic_force(xh: float, w: float, p) -> float:
    """Elastic (Kelvin spring) force S0 x_h [N], >= 0, for protraction weight ``w``.

    Parameters
    ----------
    xh : float
        Hinge displacement x_h [m].
    w : float
        Protraction weight, :func:`protraction_weight` [-].
    p : numpy.record
        Parameter record (:attr:`buccalmass.params.Parameters.record`, SI units).

    Returns
    -------
    float
        w S0_p x_h + (1 - w) S0_r x_h [N], each branch clipped at 0 and zero below its
        x_h,min.
    """
    fp = _elastic_branch(xh, elastic_stiffness_protraction(xh, p), p.hinge_elastic_min_protraction)
    fr = _elastic_branch(xh, elastic_stiffness_retraction(xh, p), p.hinge_elastic_min_retraction)
    return w * fp + (1.0 - w) * fr


@njit(cache=True, inline="always")
def maxwell_stiffness(xh: float, w: float, p) -> float:
    """Maxwell spring S1 [N/m] at x_h [m], >= 0.

    Parameters
    ----------
    xh : float
        Hinge displacement x_h [m].
    w : float
        Protraction weight, :func:`protraction_weight` [-].
    p : numpy.record
        Parameter record (:attr:`buccalmass.params.Parameters.record`, SI units).

    Returns
    -------
    float
        S1 [N/m]: the protraction quadratic and retraction line, each clipped at 0, blended
        by w.
    """
    sp = p.hinge_c1 + xh * (p.hinge_c2 + xh * p.hinge_c3)
    sr = p.hinge_d1 + xh * p.hinge_d2
    return w * max(sp, 0.0) + (1.0 - w) * max(sr, 0.0)


@njit(cache=True)
def maxwell_damping(xh: float, w: float, p) -> float:
    """Maxwell dashpot coefficient c [N s/m] at x_h [m], > 0.

    Parameters
    ----------
    xh : float
        Hinge displacement x_h [m].
    w : float
        Protraction weight, :func:`protraction_weight` [-].
    p : numpy.record
        Parameter record (:attr:`buccalmass.params.Parameters.record`, SI units).

    Returns
    -------
    float
        c [N s/m]: the protraction quadratic and the retraction line -(G1 + G2 x_h), each
        floored at 1e-6 N s/m, blended by w.
    """
    cp = p.hinge_f1 + xh * (p.hinge_f2 + xh * p.hinge_f3)
    cr = -(p.hinge_g1 + xh * p.hinge_g2)
    floor = 1e-6  # [N s/m] keeps S1/c finite where a fitted polynomial would reach 0
    return w * max(cp, floor) + (1.0 - w) * max(cr, floor)


@njit(cache=True, inline="always")
def hinge_force(xh: float, v: float, maxwell_force: float, w: float, p) -> float:
    """Axial force of the hinge on the sphere [N], positive anterior.

    Parameters
    ----------
    xh : float
        Hinge displacement x_h [m].
    v : float
        Sphere velocity dX/dt [m/s].
    maxwell_force : float
        Maxwell element force F_M [N].
    w : float
        Protraction weight, :func:`protraction_weight` [-].

    p : numpy.record
        Parameter record (:attr:`buccalmass.params.Parameters.record`, SI units).

    Returns
    -------
    float
        -(S0 x_h + E1 v + F_M) [N], positive anterior (eq 11a).
    """
    return -(hinge_elastic_force(xh, w, p) + p.hinge_e1 * v + maxwell_force)


@njit(cache=True, inline="always")
def maxwell_force_rate(xh: float, v: float, maxwell_force: float, w: float, p) -> float:
    """dF_M/dt = S1 v - (S1/c) F_M [N/s], for protraction weight ``w`` [-].

    Parameters
    ----------
    xh : float
        Hinge displacement x_h [m].
    v : float
        Sphere velocity dX/dt [m/s].
    maxwell_force : float
        Maxwell element force F_M [N].
    w : float
        Protraction weight, :func:`protraction_weight` [-].
    p : numpy.record
        Parameter record (:attr:`buccalmass.params.Parameters.record`, SI units).

    Returns
    -------
    float
        dF_M/dt [N/s].
    """
    s1 = maxwell_stiffness(xh, w, p)
    return s1 * v - s1 / maxwell_damping(xh, w, p) * maxwell_force


@njit(cache=True, inline="always")
def hinge_steady_force(xh: float, v: float, w: float, p) -> float:
    """Hinge force [N] opposing a constant velocity ``v`` [m/s] held long enough
    for the Maxwell element to reach its steady state F_M = c v (Fig 4c).

    Parameters
    ----------
    xh : float
        Hinge displacement x_h [m].
    v : float
        Sphere velocity dX/dt [m/s], held constant.
    w : float
        Protraction weight, :func:`protraction_weight` [-].
    p : numpy.record
        Parameter record (:attr:`buccalmass.params.Parameters.record`, SI units).

    Returns
    -------
    float
        -(S0 x_h + (E1 + c) v) [N], positive anterior.
    """
    return -(hinge_elastic_force(xh, w, p) + (p.hinge_e1 + maxwell_damping(xh, w, p)) * v)
