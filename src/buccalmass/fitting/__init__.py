"""Fitting the model to measured kinematics: bounded least squares with honest uncertainty.

Given one or more measured odontophore trajectories (time [s], position x [m] relative to the
ring's plane, as ``simulate`` writes it) and the stimulus that drove each, find the values of
chosen parameters that make the quasi-static model reproduce them, with standard errors,
correlations, profile-likelihood intervals and a verdict on whether the data determine each
parameter.  The method and how to read its output are in ``docs/fitting.md``.

Model of the data (one animal, K traces, all measured from the same landmark)::

    x_data_k(t_i) = x_model(t_i; stimulus_k, theta) + c + e_ki,   e_ki ~ N(0, s^2) independent

theta are the free parameters, c is one constant offset shared by every trace of the fit (the
unknown landmark, fitted with ``fit_offset=True``, else 0).  The model is the quasi-static form
(eqs 1-12 of Sutton et al. 2004 with the inertial terms dropped, docs/model.md) integrated by the
compiled Dormand-Prince solver through ``buccalmass.solve.simulate`` (all members of a batch in
parallel); ``x_model`` at the data times is interpolated linearly from the engine's
output grid (``model_dt``, default 5 ms: the interpolation error on the paper's bite is
2.5e-7 m, measured by ``benchmarks/fit.py --check-interpolation``).

Method
------
* Parameters are worked in scaled form z = (theta - low) / (high - low) in [0, 1] (one scale for
  all of them: conditioning), the offset in millimetres, the residuals in millimetres.
* Starts: a scrambled Sobol sample (``scipy.stats.qmc``) over the bounds plus the base
  parameter set, all evaluated in ONE batch of the engine; the best few are refined by SciPy's
  ``least_squares`` (trust-region reflective, bounds) stacked into one problem, so every
  evaluation of every start is one batch; the best is polished alone.
* Jacobians are finite differences computed by our own ``jac`` callable: every perturbed
  parameter set of every stacked problem in one batch (forward differences during the
  iterations, central differences at the estimate).  The offset's column is exact (ones).
* Covariance from the Jacobian at the estimate: ``cov = s^2 (J^T J)^-1`` with
  ``s^2 = RSS / (n - q)`` (q: fitted quantities including the offset); 95 % intervals
  ``estimate +- t(0.975, n - q) stderr``.
* Profile likelihood: each free parameter fixed on a grid, the others re-optimised; all grid
  points of one parameter are one stacked ``least_squares`` problem, so each of its evaluations
  is one batch.  95 % interval: where the profile RSS stays below
  ``RSS_min (1 + F(0.95; 1, n - q) / (n - q))`` (the F form of the likelihood-ratio test with the
  noise variance estimated: Bates & Watts 1988, Nonlinear Regression Analysis, §6.1; for large n
  it is ``RSS - RSS_min <= 3.84 s^2``).
* Verdict per parameter: ``identified`` when the profile interval is closed by the data on both
  sides; ``in_combination`` (partner named) when it is open or closed only where a partner
  reaches its bound, and moving the parameter alone (the others at the estimate) does raise the
  RSS past the threshold, i.e. the data fix a combination of the two; ``not_identified`` when
  the profile is open and the data do not notice the parameter even when it moves alone.

Why SciPy's ``least_squares`` and our own profile loop rather than lmfit (installed): lmfit
wraps the same SciPy solver, and its ``conf_interval`` re-optimises one profile point after
another; here every point set (starts, Jacobian columns, profile grid) must be one batch of the
engine, which needs the ``jac`` callable and the stacking of independent problems above.

Departures and choices (ours; the paper fits nothing): the engine's tolerance for fitting is
rtol 1e-8 (at the default 1e-6 the adaptive steps make finite differences noisy: 12 % between
two step sizes of 0.17 %, against 0.7 % at 1e-8; ``benchmarks/fit.py`` measures it); one
offset per fit, not per trace (one animal, one landmark); equal weights (one noise level for
every sample of every trace).
"""

from __future__ import annotations

import math
from typing import Callable

import numpy as np

from ..errors import InputError
from .intervals import PROFILE_STEPS, _linearised, _profile, numerical_floor, widen_profile_interval
from .problem import (
    FIT_RTOL,
    MIN_TRACE_POINTS,
    MODEL_DT,
    POSITION_SCALE,
    FitProblem,
    FreeParameter,
    FreeSpace,
    Trace,
    _Evaluator,
    free_parameter,
    make_trace,
    model_positions,
    parse_free,
    read_trace,
)
from .result import EXIT_NOT_CONVERGED, FitResult, ParameterEstimate
from .search import _search, fit_replicates

__all__ = [
    "Trace",
    "FreeParameter",
    "FreeSpace",
    "FitProblem",
    "FitResult",
    "ParameterEstimate",
    "read_trace",
    "make_trace",
    "parse_free",
    "free_parameter",
    "model_positions",
    "fit",
    "fit_replicates",
    "numerical_floor",
    "widen_profile_interval",
    "FIT_RTOL",
    "MODEL_DT",
    "MIN_TRACE_POINTS",
    "EXIT_NOT_CONVERGED",
]


def fit(
    problem: FitProblem,
    *,
    n_starts: int = 16,
    n_local: int = 3,
    seed: int = 0,
    profiles: bool = True,
    profile_steps: tuple = PROFILE_STEPS,
    progress: Callable[[str], None] | None = None,
) -> FitResult:
    """Fit the free parameters (and the offset) of ``problem`` to its traces.

    Parameters
    ----------
    problem : FitProblem
    n_starts : int
        Sobol starts over the bounds (rounded up to a power of two), plus the base values.
    n_local : int
        How many of the best starts are refined by ``least_squares`` (together, one batch each).
    seed : int
        Seed of the scrambled Sobol sample (reproducible).
    profiles : bool
        Compute the profile-likelihood intervals and the verdicts (else ``identified`` is
        decided from the linearised intervals only and ``profile_ci95`` is empty).
    profile_steps : tuple of float
        Inner profile grid in linearised stderr on each side of the estimate (ending at 4) [-].
    progress : callable, optional
        Called with a short text at each stage.

    Returns
    -------
    FitResult
    """
    say = progress or (lambda text: None)
    if isinstance(n_starts, bool) or not isinstance(n_starts, (int, np.integer)) or n_starts < 1:
        raise InputError(f"--starts must be a positive whole number, got {n_starts!r}")
    if isinstance(n_local, bool) or not isinstance(n_local, (int, np.integer)) or n_local < 1:
        raise InputError(f"n_local must be a positive whole number, got {n_local!r}")
    ev = _Evaluator(problem)
    data_mm = problem.data / POSITION_SCALE
    final, start_report = _search(ev, data_mm, n_starts, n_local, seed, say)
    say("Jacobian at the estimate")
    result, J, sd_z = _linearised(ev, final, data_mm, start_report)
    say("numerical floor at the estimate")
    numerical_floor(ev, result, final.z[0], J)
    if profiles:
        z_hat, off_hat, rss = final.z[0], float(final.offset_mm[0]), float(final.rss_mm2[0])
        threshold = result.profile_threshold_m2 / POSITION_SCALE**2
        for i in range(problem.n_free):
            say(f"profile of {problem.names[i]}")
            _profile(ev, result, i, z_hat, off_hat, rss, threshold, sd_z, data_mm, J, profile_steps)
            widen_profile_interval(result.parameters[i])
        best_profile = min((float(np.min(e.profile_rss_m2)) for e in result.parameters if e.profile_rss_m2.size), default=math.inf)
        if best_profile < result.rss_m2 * (1 - 1e-6):
            result.notes.append(
                f"a profile found a lower RSS ({best_profile:.6g} m^2 < {result.rss_m2:.6g} m^2): the fit may not be the best; try more --starts"
            )
    result.n_evaluations = ev.n_evaluations
    result.n_failed = ev.n_failed
    return result
