"""Geometry of the sphere (radula/odontophore), the I1/I3 torus and the I2 sheet.

Coordinates (paper Fig 1d): ``X`` is the position of the sphere's centre relative
to the plane of the I1/I3 ring, positive anterior (toward the jaws) [m].  The ring
lies in the plane x = 0 with major radius ``Y`` and tube radius ``r`` [m].  Given
``X``, the ring follows from two constraints:

* contact, eq 1:        X**2 + Y**2 = (R + r)**2
* isovolumetric, eq 2:  2 * pi**2 * r**2 * Y = V_I1I3

so ``Y`` is not an independent state.  I2 is, in the meridional cut, a straight
segment from its attachment on the posterior edge of the ring, P = (-r, Y),
tangent to the sphere, then an arc wrapping the sphere's posterior surface to the
axis.  Once the tangent point reaches the posterior pole (X >= R - r) I2 has left
the sphere and spans the ring straight across.  The derivations, with every
derivative used here, are in ``docs/model.md``.

All functions but :func:`cut_through` (a plain-Python helper for drawing) are compiled
with numba and take and return floats in SI units.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from numba import njit

__all__ = [
    "RING_STEP_RTOL",
    "ring_solve",
    "ring_radii",
    "ring_radius_slopes",
    "i2_geometry",
    "i1i3_length",
    "CutThrough",
    "cut_through",
]

_PI = math.pi


@njit(cache=True)
def tube_radius(major_radius: float, ring_volume: float) -> float:
    """Tube radius r of the isovolumetric torus, eq 2 [m].

    Parameters
    ----------
    major_radius : float
        Y [m].
    ring_volume : float
        V_I1I3 [m^3].

    Returns
    -------
    float
        r = sqrt(V_I1I3 / (2 pi**2 Y)) [m].
    """
    return math.sqrt(ring_volume / (2.0 * _PI * _PI * major_radius))  # [1] eq 2


#: The ring's solve stops after a Halley step smaller than this fraction of Y [-]: the error
#: left is at most (1e-6)**3 Y = 1e-18 Y, far below Y's rounding (docs/model.md, "Ring solve").
RING_STEP_RTOL = 1e-6


@njit(cache=True, inline="always")
def ring_solve(x: float, sphere_radius: float, ring_volume: float) -> tuple[float, float, int]:
    """Major and tube radii (Y, r) of the ring for a sphere at ``x`` [m], and the solve's work.

    Solves g(Y) = X**2 + Y**2 - (R + r(Y))**2 = 0 (eq 1 with r from eq 2) by Halley's
    method, kept inside a bracket [lo, hi] with g(lo) < 0 < g(hi) (bisection when a step
    leaves it); g is increasing in Y, so the root is unique.  The start is the ring with
    its resting tube, Y = sqrt((R + r(R))**2 - X**2); once the sphere's centre is more than
    R from the ring's plane (|X| > R) it is kept between two bounds of the root from eqs 1
    and 2 (the closing ring).  The solve stops after a step below ``RING_STEP_RTOL`` Y.  The
    bounds, the convergence and the residual this leaves are derived in docs/model.md,
    "Ring solve".

    Parameters
    ----------
    x : float
        Sphere position X [m] (centre of the sphere relative to the ring's plane).
    sphere_radius : float
        R [m].
    ring_volume : float
        V_I1I3 [m^3].

    Returns
    -------
    y : float
        Major radius Y [m].
    r : float
        Tube radius r [m].
    evaluations : int
        Evaluations of g the solve took [-].
    """
    R = sphere_radius
    r_rest = tube_radius(R, ring_volume)  # [1] eq 2 at Y = R
    # Bracket: g(lo) < 0 for Y -> 0 (r -> inf); g(hi) > 0 for Y = R + r(R) + |X|.
    lo = 0.0
    hi = R + r_rest + abs(x)
    y = math.sqrt(max((R + r_rest) ** 2 - x * x, 0.0))  # [1] eq 1 with the resting tube r(R)
    r_closed = abs(x) - R
    if r_closed > 0.0:
        # Past the sphere's equator the ring closes: r > |X| - R (eq 1), so eq 2 bounds Y from
        # above; eq 1 at that bound bounds r from above, and eq 2 then Y from below.
        y_up = min(hi, ring_volume / (2.0 * _PI * _PI * r_closed * r_closed))  # [1] eqs 1, 2
        r_up = math.sqrt(x * x + y_up * y_up) - R  # [1] eq 1
        y = min(y_up, max(y, ring_volume / (2.0 * _PI * _PI * r_up * r_up)))  # [1] eq 2
    y = max(y, 1e-150)  # Y**2 a normal float: no division by zero however far X is (|X| > 1e70 m)
    collapsed = 1e-15 * (R + r_rest)  # a bracket this narrow is the root (Y < R + r(R) always)
    evaluations = 0
    for _ in range(100):
        r = tube_radius(y, ring_volume)  # [1] eq 2
        s = R + r
        g = x * x + y * y - s * s  # [1] eq 1
        evaluations += 1
        if g == 0.0:
            break
        if g > 0.0:
            hi = y
        else:
            lo = y
        dg = 2.0 * y + s * r / y  # dg/dY with dr/dY = -r/(2Y)
        d2g = 2.0 - r * (r + 3.0 * s) / (2.0 * y * y)  # d2g/dY2
        step = -g / dg  # Newton
        damping = 1.0 + 0.5 * step * d2g / dg
        if damping > 0.5:
            step /= damping  # Halley
        y_new = y + step
        if abs(step) <= RING_STEP_RTOL * y:
            y = y_new
            break
        if not (lo < y_new < hi):
            y_new = 0.5 * (lo + hi)
        if abs(y_new - y) <= collapsed:
            y = y_new
            break
        y = y_new
    return y, tube_radius(y, ring_volume), evaluations


@njit(cache=True)
def ring_radii(x: float, sphere_radius: float, ring_volume: float) -> tuple[float, float]:
    """Major and tube radii (Y, r) of the ring for a sphere at ``x`` [m] → ([m], [m]).

    The roots of eq 1 with r from eq 2 (:func:`ring_solve`, without its count).

    Parameters
    ----------
    x : float
        Sphere position X [m] (centre of the sphere relative to the ring's plane).
    sphere_radius : float
        R [m].
    ring_volume : float
        V_I1I3 [m^3].

    Returns
    -------
    y : float
        Major radius Y [m].
    r : float
        Tube radius r [m].
    """
    y, r, _ = ring_solve(x, sphere_radius, ring_volume)
    return y, r


@njit(cache=True, inline="always")
def ring_radius_slopes(x: float, y: float, r: float, sphere_radius: float) -> tuple[float, float, float]:
    """Derivatives of the ring's radii along the constraint manifold.

    Returns (dY/dX [-], d2Y/dX2 [1/m], dr/dX [-]).  From eq 1 and eq 2
    (docs/model.md, "Ring kinematics"):

        D = 2 Y**2 + (R + r) r,   dY/dX = -2 X Y / D,   dr/dX = -r/(2Y) dY/dX.

    Parameters
    ----------
    x : float
        Sphere position X [m].
    y : float
        Major radius Y [m] at ``x`` (:func:`ring_radii`).
    r : float
        Tube radius r [m] at ``x``.
    sphere_radius : float
        R [m].

    Returns
    -------
    dy : float
        dY/dX [-].
    d2y : float
        d2Y/dX2 [1/m].
    dr : float
        dr/dX [-].
    """
    R = sphere_radius
    D = 2.0 * y * y + (R + r) * r
    dy = -2.0 * x * y / D
    dr = -r / (2.0 * y) * dy
    dD = 4.0 * y * dy + (R + 2.0 * r) * dr
    d2y = -2.0 * (y + x * dy) / D + 2.0 * x * y * dD / (D * D)
    return dy, d2y, dr


@njit(cache=True, inline="always")
def i2_geometry(x: float, y: float, r: float, dy: float, dr: float, sphere_radius: float) -> tuple[float, float, float]:
    """Length, angle and length slope of the I2 sheet in the meridional cut.

    Parameters
    ----------
    x : float
        Sphere centre relative to the ring plane, anterior positive [m].
    y, r : float
        Ring major and tube radius [m].
    dy, dr : float
        dY/dX and dr/dX along the constraints [-].
    sphere_radius : float
        R [m].

    Returns
    -------
    length : float
        Model I2 length, both halves of the cut: 2 (straight + R * wrap) [m].
    phi : float
        Angle of the straight segment to the anterior axis [rad]; I2 pulls the
        sphere forward with cos(phi) and squeezes the ring with sin(phi)
        (eqs 11a, 11b).  Negative phi: I2 passes over the sphere's top and pulls
        the ring outward.
    dlength_dx : float
        d(length)/dX along the constraints [-].
    """
    R = sphere_radius
    ex = -r - x  # attachment P = (-r, Y) relative to the sphere centre (X, 0)
    ey = y
    d2 = ex * ex + ey * ey
    d = math.sqrt(d2)
    t = math.sqrt(max(d2 - R * R, 0.0))  # tangent length
    alpha = math.atan2(ey, ex) + math.acos(min(R / d, 1.0))  # polar angle of the tangent point
    if alpha < _PI:
        wrap = _PI - alpha
        # d(half length) = (t/d) d(d) - R d(psi), psi = atan2(ey, ex)  (docs/model.md)
        dex = -dr - 1.0
        dey = dy
        dd = (ex * dex + ey * dey) / d
        dpsi = (ex * dey - ey * dex) / d2
        half = t + R * wrap
        dhalf = (t / d) * dd - R * dpsi
        phi = alpha - 0.5 * _PI
    else:
        # I2 has left the sphere: it spans the ring from (-r, Y) to (-r, -Y).
        half = y
        dhalf = dy
        phi = 0.5 * _PI
    return 2.0 * half, phi, 2.0 * dhalf


@njit(cache=True, inline="always")
def i1i3_length(y: float) -> float:
    """I1/I3 length: the circumference of the ring's centre line, 2 pi Y [m].

    Parameters
    ----------
    y : float
        Major radius Y [m].

    Returns
    -------
    float
        2 pi Y [m].
    """
    return 2.0 * _PI * y


class CutThrough(NamedTuple):
    """The mid-sagittal cut of the buccal mass at one sphere position (upper half; the
    lower half is its mirror image in the axis).  Lengths [m], angles [rad].

    ``x``: sphere centre X; ``ring_major_radius`` Y and ``tube_radius`` r (eqs 1, 2):
    the ring's tubes are circles of radius r centred at (0, +-Y).  ``attachment``:
    I2's attachment on the ring, P = (-r, Y).  ``on_sphere``: whether I2 still
    touches the sphere; then ``tangent_point`` is where its straight part meets the
    sphere, at polar angle ``tangent_angle`` alpha (from +x, about the sphere's
    centre), and I2 wraps the sphere over ``wrap_angle`` = pi - alpha to the
    posterior pole (X - R, 0).  Once I2 has left the sphere (X >= R - r) it runs
    straight from P to (-r, -Y): ``tangent_point`` is (-r, 0), the wrap angle 0.
    """

    x: float
    ring_major_radius: float
    tube_radius: float
    attachment: tuple[float, float]
    on_sphere: bool
    tangent_point: tuple[float, float]
    tangent_angle: float
    wrap_angle: float


def cut_through(x: float, sphere_radius: float, ring_volume: float) -> CutThrough:
    """The cut-through of the model at sphere position ``x`` [m] (for drawing).

    Parameters
    ----------
    x : float
        Sphere centre relative to the ring plane, anterior positive [m].
    sphere_radius : float
        R [m].
    ring_volume : float
        V_I1I3 [m^3].

    Returns
    -------
    CutThrough
        The ring's radii from eq 1 (contact) and eq 2 (constant volume), and I2's path:
        the straight segment from P = (-r, Y) tangent to the sphere and the arc on it,
        the construction of :func:`i2_geometry` (docs/model.md, "I2").

    Examples
    --------
    >>> c = cut_through(0.0, 0.005, 1.2e-7)
    >>> round(math.hypot(c.x, c.ring_major_radius) / (0.005 + c.tube_radius), 12)  # eq 1
    1.0
    """
    x = float(x)
    R = float(sphere_radius)
    y, r = ring_radii(x, R, float(ring_volume))  # [1] eqs 1, 2
    ex, ey = -r - x, y  # P relative to the sphere's centre
    d = math.hypot(ex, ey)
    alpha = math.atan2(ey, ex) + math.acos(min(R / d, 1.0))
    if alpha < _PI:
        tangent = (x + R * math.cos(alpha), R * math.sin(alpha))
        return CutThrough(x, y, r, (-r, y), True, tangent, alpha, _PI - alpha)
    return CutThrough(x, y, r, (-r, y), False, (-r, 0.0), _PI, 0.0)
