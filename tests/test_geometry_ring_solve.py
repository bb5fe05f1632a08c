"""The ring's root-find (eqs 1-2): residuals at float64 rounding, its work, an independent solve.

The bounds are derived in docs/model.md, "Ring solve", from float64 rounding (u = 2**-53):

* eq 2, |2 pi**2 r**2 Y - V| <= 6 u V: the returned r is tube_radius(Y), four roundings and
  the float pi (5.7 u to first order);
* eq 1, |X**2 + Y**2 - (R + r)**2| <= 20 u (R + r)**2: g's own evaluation (11 u), the last
  step's rounding (2 u), and r's rounding inside (R + r)**2 (6 u).

Both residuals are computed exactly (fractions, pi to 40 digits) at the returned floats, so
they measure the solve, not the test's arithmetic.  The grids cover the default parameters
(Table 1) far beyond the sphere's travel, both signs, and the corners of the allowed ranges of
R and V_I1I3 (data/parameters.toml).
"""

import math
from decimal import Decimal, localcontext
from fractions import Fraction

import numpy as np
import pytest
from scipy.optimize import brentq

from buccalmass.geometry import ring_radii, ring_solve, tube_radius

U = 2.0**-53  # unit roundoff of float64
PI_40 = "3.141592653589793238462643383279502884197"  # pi to 40 digits
PI = Fraction(PI_40)

R_DEFAULT, V_DEFAULT = 5e-3, 1.2e-7  # Table 1
# the corners and the middle of the allowed ranges (data/parameters.toml: R in (0, 0.05] m,
# V_I1I3 in (0, 1e-5] m^3; 1e-4 m and 1e-10 m^3 stand for their open lower ends)
CORNERS = [(r, v) for r in (1e-4, 5e-3, 0.05) for v in (1e-10, 1.2e-7, 1e-5)]


def _default_grid():
    """X from -20 to +20 mm (the sphere travels -4.3..+5.3 mm), the equator and the axis exactly."""
    special = [0.0, 5e-324, R_DEFAULT, -R_DEFAULT, np.nextafter(R_DEFAULT, 1.0), 1.0, -1.0]
    return np.concatenate([np.linspace(-20e-3, 20e-3, 4001), np.linspace(-4e-3, 12e-3, 1601), special])


def _corner_grid(r, v, n=801):
    """X over +-6 outer ring radii (R + r(R)) and out to 1000 of them."""
    scale = r + tube_radius(r, v)
    return np.concatenate([np.linspace(-6 * scale, 6 * scale, n), scale * np.array([-1e3, -30.0, 30.0, 1e3]), [r, -r]])


def _residuals(x, y, r, R, V):
    """Exact residuals of eq 1 (over (R + r)**2) and eq 2 (over V) at the floats given [-]."""
    fx, fy, fr, fR = Fraction(x), Fraction(y), Fraction(r), Fraction(R)
    e1 = fx * fx + fy * fy - (fR + fr) ** 2  # [1] eq 1
    e2 = 2 * PI * PI * fr * fr * fy - Fraction(V)  # [1] eq 2
    return abs(float(e1 / (fR + fr) ** 2)), abs(float(e2 / Fraction(V)))


def _cases():
    yield "default", R_DEFAULT, V_DEFAULT, _default_grid()
    for r, v in CORNERS:
        yield f"R={r:g},V={v:g}", r, v, _corner_grid(r, v)


@pytest.mark.parametrize("label,R,V,xs", list(_cases()), ids=[c[0] for c in _cases()])
def test_residuals_of_eqs_1_and_2_are_at_float64_rounding(label, R, V, xs):
    worst1 = worst2 = 0.0
    for x in xs:
        y, r = ring_radii(float(x), R, V)
        assert 0.0 < y < R + tube_radius(R, V), (label, x, y)  # Y < R + r(R) (docs/model.md)
        e1, e2 = _residuals(float(x), y, r, R, V)
        worst1, worst2 = max(worst1, e1), max(worst2, e2)
    assert worst1 <= 20 * U, (label, worst1 / U)
    assert worst2 <= 6 * U, (label, worst2 / U)


def test_evaluations_stay_few():
    """Measured from this code: at most 5 evaluations of g over the default grid, 2.1 on average
    over the sphere's travel (at most 3), at most 6 on these grids at the corners of the ranges
    (8 on grids of 2,001 points).  The Newton solve from the resting estimate alone took 14.6 on
    average over -4..10 mm and up to 90 at the corners."""
    counts = np.array([ring_solve(float(x), R_DEFAULT, V_DEFAULT)[2] for x in _default_grid()])
    assert counts.max() <= 5
    travel = np.linspace(-4.3e-3, 5.3e-3, 961)
    assert np.mean([ring_solve(float(x), R_DEFAULT, V_DEFAULT)[2] for x in travel]) <= 2.4
    for r, v in CORNERS:
        assert max(ring_solve(float(x), r, v)[2] for x in _corner_grid(r, v)) <= 8, (r, v)


def _g_exact(x, R, V):
    """g(Y) of eq 1 with r from eq 2, in 40-digit decimals (sign exact away from the root)."""
    dx, dR, dV = Decimal(float(x)), Decimal(R), Decimal(V)
    pi = Decimal(PI_40)

    def g(y):
        with localcontext() as ctx:
            ctx.prec = 40
            dy = Decimal(y)
            r = (dV / (2 * pi * pi * dy)).sqrt()  # [1] eq 2
            return float(dx * dx + dy * dy - (dR + r) ** 2)  # [1] eq 1

    return g


@pytest.mark.parametrize("label,R,V,xs", list(_cases()), ids=[c[0] for c in _cases()])
def test_root_equals_an_independent_solve(label, R, V, xs):
    """Brent's method (SciPy) on the exactly evaluated g, to its tightest tolerance (4 eps).

    The float64 root can differ from the exact one by g's rounding over its slope,
    11 u (R + r)**2 / g'(Y) (docs/model.md, "Ring solve"); where the root is well conditioned
    that is below 1e-13 Y, and 1e-13 relative is the bound."""
    for x in xs[:: max(1, len(xs) // 160)]:
        y, r = ring_radii(float(x), R, V)
        ref = brentq(_g_exact(x, R, V), 1e-300, R + tube_radius(R, V) + abs(float(x)), xtol=1e-300, rtol=8.9e-16, maxiter=400)
        slope = 2 * y + (R + r) * r / y
        allowed = max(1e-13 * ref, 11 * U * (R + r) ** 2 / slope)
        assert abs(y - ref) <= allowed, (label, x, y, ref, abs(y / ref - 1))



def test_a_sphere_at_any_distance_gives_a_ring_and_nan_stays_nan():
    """Far past the sphere's travel (a diverging trial step) the solve returns a positive finite
    Y instead of dividing by zero; NaN in, NaN out."""
    for x in (1e100, 1e300, math.inf, -math.inf):
        y, r = ring_radii(x, R_DEFAULT, V_DEFAULT)
        assert 0.0 < y < 1e-100 and math.isfinite(r), x
    assert all(math.isnan(v) for v in ring_radii(math.nan, R_DEFAULT, V_DEFAULT))
