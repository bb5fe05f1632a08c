"""What a fit gives: an estimate per free parameter and the fit's result, with ``fit.json``."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..params import Parameters
from .problem import FitProblem

__all__ = ["ParameterEstimate", "FitResult", "EXIT_NOT_CONVERGED", "LEVEL", "FLOOR_REFERENCE_RTOL", "FLOOR_REFERENCE_DT"]

#: Reference of the numerical floor: the engine at this tolerance [-] on this output grid [s].
FLOOR_REFERENCE_RTOL, FLOOR_REFERENCE_DT = 1e-10, 1e-3
#: Exit code of ``buccalmass fit`` when the fit did not converge (outputs are still written).
EXIT_NOT_CONVERGED = 3
#: Confidence level of every interval [-].
LEVEL = 0.95


# --------------------------------------------------------------------------- results


@dataclass
class ParameterEstimate:
    """The estimate of one free parameter (SI units of the parameter)."""

    name: str
    unit: str
    bounds: tuple[float, float]
    estimate: float
    stderr: float  # inf when the Jacobian does not determine it
    ci95: tuple[float, float]
    profile_ci95: tuple[float | None, float | None]  # None: open on that side (the data allow the bound)
    identified: str  # "identified" | "in_combination" | "not_identified"
    partner: str | None = None
    slope: float | None = None  # d partner / d this along the profile [partner unit / unit]
    profile_values: np.ndarray = field(default_factory=lambda: np.empty(0))
    profile_rss_m2: np.ndarray = field(default_factory=lambda: np.empty(0))
    profile_others: np.ndarray = field(default_factory=lambda: np.empty((0, 0)))  # re-optimised free params along the profile (SI)
    profile_offset_m: np.ndarray = field(default_factory=lambda: np.empty(0))  # re-optimised offset along the profile [m]
    floor: float = 0.0  # largest shift of the estimate the forward model's numerical error can cause (SI); in both intervals


@dataclass
class FitResult:
    """Everything a fit produced (SI units).  :meth:`to_json` gives ``fit.json``."""

    problem: FitProblem
    parameters: list[ParameterEstimate]
    offset_m: float
    offset_stderr_m: float
    offset_ci95_m: tuple[float, float]
    rss_m2: float
    rms_residual_m: float
    sigma_m: float  # s = sqrt(RSS / (n - q))
    correlations: np.ndarray  # (q, q), offset last if fitted
    model_m: np.ndarray  # fitted model + offset at the data times (concatenated) [m]
    profile_threshold_m2: float
    n_evaluations: int
    n_failed: int
    converged: bool
    status: str
    message: str
    starts: list[dict]
    notes: list[str] = field(default_factory=list)
    floor_rms_m: float = 0.0  # rms over the data of the numerical floor (the larger of the two errors, sample by sample) [m]
    floor_max_m: float = 0.0  # its largest value [m]
    offset_floor_m: float = 0.0  # the floor's share of the offset's interval [m]

    @property
    def theta(self) -> np.ndarray:
        """The estimates of the free parameters [their SI units]."""
        return np.array([e.estimate for e in self.parameters])

    def fitted_parameters(self) -> Parameters:
        """The base parameter set with the estimates.

        Returns
        -------
        Parameters
            The base set with the estimates [SI units].
        """
        return self.problem.parameters(self.theta)

    def to_json(self) -> dict:
        """The content of ``fit.json`` (numbers SI; ``null`` for undetermined / open).

        Returns
        -------
        dict
            ``fit.json``'s content.
        """

        def num(v):
            return None if v is None or not math.isfinite(v) else float(v)

        names = list(self.problem.names) + (["offset"] if self.problem.fit_offset else [])
        params = {}
        for e in self.parameters:
            params[e.name] = {
                "estimate": e.estimate,
                "stderr": num(e.stderr),
                "ci95": [num(e.ci95[0]), num(e.ci95[1])],
                "profile_ci95": [num(e.profile_ci95[0]), num(e.profile_ci95[1])],
                "identified": e.identified,
                "partner": e.partner,
                "profile_slope": num(e.slope),
                "numerical_floor": num(e.floor),
                "unit": e.unit,
                "bounds": list(e.bounds),
            }
        corr = {a: {b: num(self.correlations[i, j]) for j, b in enumerate(names)} for i, a in enumerate(names)}
        return {
            "parameters": params,
            "offset_m": self.offset_m,
            "offset_mm": self.offset_m * 1e3,
            "offset_stderr_m": num(self.offset_stderr_m),
            "offset_ci95_m": [num(v) for v in self.offset_ci95_m],
            "offset_fitted": self.problem.fit_offset,
            "rms_residual_m": self.rms_residual_m,
            "residual_sd_m": self.sigma_m,
            "rss_m2": self.rss_m2,
            "profile_threshold_rss_m2": self.profile_threshold_m2,
            "numerical_floor": {
                "rms_m": self.floor_rms_m, "max_m": self.floor_max_m, "offset_m": self.offset_floor_m,
                "reference": f"engine at rtol {FLOOR_REFERENCE_RTOL:g} on a {FLOOR_REFERENCE_DT:g}-s grid",
                "rule": "floor of a parameter = sum_j |pinv(J)_ij| max(|x_fit - x_ref|, |x_default - x_ref|)_j at the estimate "
                        "(x_fit: the fit's model; x_default: the engine at its default tolerance and grid, as simulate writes); "
                        "both intervals widened by it on each side (docs/fitting.md)",
            },
            "n_data": self.problem.n_data,
            "n_fitted": self.problem.n_fitted,
            "correlations": corr,
            "n_evaluations": self.n_evaluations,
            "n_failed_evaluations": self.n_failed,
            "status": self.status,
            "message": self.message,
            "starts": self.starts,
            "notes": self.notes,
            "traces": [{"file": t.name, "samples": int(t.time_s.size), "end_s": t.end_s} for t in self.problem.traces],
            "method": (
                f"bounded least squares (scipy least_squares, trf), multistart Sobol; stderr from J (cov = s^2 (J^T J)^-1); "
                f"ci95 = estimate +- (t(0.975, n-q) stderr + numerical_floor); profile_ci95: RSS <= RSS_min (1 + F(0.95; 1, n-q)/(n-q)), "
                f"widened by numerical_floor on each side; "
                f"null = not determined / open to the bound; engine rtol {self.problem.rtol:g}, output grid {self.problem.model_dt:g} s"
            ),
            "units": {
                "estimate": "unit of the parameter (see 'unit')", "stderr": "unit of the parameter",
                "offset_m": "m", "offset_mm": "mm", "rms_residual_m": "m", "residual_sd_m": "m", "rss_m2": "m^2",
                "profile_slope": "partner's unit per this parameter's unit", "numerical_floor": "unit of the parameter",
            },
        }
