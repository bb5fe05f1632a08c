"""Calibration of the three quantities the paper does not give.

The paper states neither the buccal-mass length (BML) in metres, nor where the
hinge's zero displacement lies, nor the model's rest position.  We fix them, and
only them, from three conditions the paper states about the model itself
(docs/calibration.md):

1. **Rest is a static equilibrium** of the hinge and the passive I2 and I1/I3
   with no stimulation (Discussion: "the position where the hinge, I2, and I1/I3
   are at static equilibrium").  We take the equilibrium on the hinge's
   protraction branch: at rest the passive muscle force equals the hinge's
   protraction elastic force, so rest is the posterior edge of the zone of
   neutral stability and any I2 activation protracts.
2. **I1/I3's mechanical advantage changes sign 0.25 BML anterior of rest**
   (Fig 4f: I1/I3 is added "after 0.25 BML", read as the transition point of
   Fig 4e): rest_position = -0.25 BML.
3. **I2 alone holds at most 0.45 BML** against the steady hinge force after 8 s
   at 20 Hz (Fig 4c, Results).

So the I2-only static limit is an input of the calibration, not a prediction;
every other number of the paper (rest I2 length 0.95 L_opt, the dynamic peaks,
the neuromodulation results, the equilibria, the behaviour counts) is an output.
Condition 1 and the paper's "I2 at 95 % of its optimal length at rest" cannot
both hold with condition 3; we keep 3 and report the rest I2 length (0.93) as a
check.

:func:`calibrate` recomputes the values; the test suite checks that the
defaults shipped in ``data/parameters.toml`` equal its result.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from .analysis.static import i2_static_limit
from .dynamics import net_force
from .forces import axial_forces
from .hinge import hinge_elastic_force
from .params import Parameters

__all__ = ["Calibration", "calibrate", "rest_net_force", "TARGET_TRANSITION_BML", "TARGET_I2_LIMIT_BML"]

#: Condition 2: displacement from rest at which I1/I3 turns protractor [BML] (paper Fig 4f).
TARGET_TRANSITION_BML = 0.25
#: Condition 3: I2-only static limit [BML] (paper Fig 4c).
TARGET_I2_LIMIT_BML = 0.45


@dataclass(frozen=True)
class Calibration:
    """Calibrated values [m] and the residuals of the three conditions."""

    buccal_mass_length: float
    hinge_zero_position: float
    rest_position: float
    rest_force_residual_n: float
    transition_bml: float
    i2_limit_bml: float

    def apply(self, params: Parameters) -> Parameters:
        """``params`` with the calibrated BML, X_h0 and X_rest.

        Parameters
        ----------
        params : Parameters
            The set to calibrate.

        Returns
        -------
        Parameters
            ``params`` with ``buccal_mass_length``, ``hinge_zero_position`` and ``rest_position``
            [m] replaced by this calibration's values.
        """
        return params.replace(
            buccal_mass_length=self.buccal_mass_length,
            hinge_zero_position=self.hinge_zero_position,
            rest_position=self.rest_position,
        )


def rest_net_force(params: Parameters, x: float | None = None, branch_weight: float = 1.0) -> float:
    """Net axial force [N] on the unstimulated sphere at rest (v = 0, F_M = 0) at ``x`` [m].

    Parameters
    ----------
    params : Parameters
        The parameter set.
    x : float, optional
        Sphere position [m]; the set's ``rest_position`` when None.
    branch_weight : float
        Weight of the hinge's protraction branch [-] (1: protraction, 0: retraction).

    Returns
    -------
    float
        Net axial force [N], anterior positive (condition 1 holds where it is 0).
    """
    p = params.record
    x = p.rest_position if x is None else x
    return net_force(x, 0.0, 0.0, 0.0, 0.0, branch_weight, p)


def _hinge_zero_for_rest(params: Parameters, rest: float) -> float:
    """X_h0 [m] that makes ``rest`` [m] an equilibrium (condition 1)."""
    p = params.record
    f_i2, f_i1i3, _, _, _, _ = axial_forces(rest, 0.0, 0.0, 0.0, 0.0, 1.0, p)
    passive = f_i2 + f_i1i3  # passive muscle force at rest [N]
    xh = brentq(lambda xh: hinge_elastic_force(xh, 1.0, p) - passive, p.hinge_elastic_min_protraction, 0.1, xtol=1e-15)
    return rest - xh


def _candidate(params: Parameters, rest: float) -> Parameters:
    bml = -rest / TARGET_TRANSITION_BML  # condition 2 (the ring plane X = 0 is the transition)
    trial = params.replace(buccal_mass_length=bml, rest_position=rest)
    return trial.replace(hinge_zero_position=_hinge_zero_for_rest(trial, rest))  # condition 1


def calibrate(params: Parameters | None = None, search_m: tuple[float, float] = (-3.8e-3, -6.0e-3)) -> Calibration:
    """Solve conditions 1-3 for (BML, X_h0, X_rest), all other parameters as given.

    Parameters
    ----------
    params : Parameters, optional
        The other parameters; :meth:`Parameters.default` when None.
    search_m : tuple of float
        Interval of rest positions searched [m] (23 grid points, then Brent's method).

    Returns
    -------
    Calibration
        The three values [m] and the residuals of the three conditions.

    Raises
    ------
    ValueError
        When no rest position in ``search_m`` satisfies condition 3.
    """
    params = params or Parameters.default()

    def residual(rest: float) -> float:
        return i2_static_limit(_candidate(params, rest)) - TARGET_I2_LIMIT_BML  # condition 3

    grid = np.linspace(search_m[0], search_m[1], 23)
    values = []
    for rest in grid:
        try:
            values.append(residual(rest))
        except ValueError:
            values.append(np.nan)
    values = np.array(values)
    ok = np.flatnonzero(np.isfinite(values[:-1]) & np.isfinite(values[1:]) & (np.sign(values[:-1]) != np.sign(values[1:])))
    if ok.size == 0:
        raise ValueError("calibration: no rest position in the search range satisfies the three conditions")
    i = ok[0]
    rest = brentq(residual, grid[i], grid[i + 1], xtol=1e-12)
    final = _candidate(params, rest)
    return Calibration(
        buccal_mass_length=final["buccal_mass_length"],
        hinge_zero_position=final["hinge_zero_position"],
        rest_position=rest,
        rest_force_residual_n=rest_net_force(final),
        transition_bml=-rest / final["buccal_mass_length"],
        i2_limit_bml=i2_static_limit(final),
    )
