"""Global sensitivity of the sweep's summary outputs: Sobol' indices and Morris screening (SALib).

The samples are a sweep like any other (design ``saltelli`` or ``morris`` in the store's
spec), so they run on Dask, resume after an interruption and are kept in
``DIR/samples.zarr``; this module only makes the samples and analyses the outputs.

* **Sobol'** (Saltelli 2002; Saltelli et al. 2010, *Comput Phys Commun* 181:259): first-order
  ``S1`` and total ``ST`` indices from Saltelli's sampling scheme (``N (D + 2)`` runs for ``D``
  factors, second-order indices off) with bootstrap confidence intervals (95 %, 1,000
  resamples), :func:`SALib.sample.sobol.sample` and :func:`SALib.analyze.sobol.analyze`.
* **Morris** (Morris 1991; Campolongo et al. 2007): elementary effects over ``N``
  trajectories of ``D + 1`` runs on a 4-level grid: ``mu_star`` (mean absolute effect) with its
  bootstrap interval and ``sigma``, :func:`SALib.sample.morris.sample`, :func:`SALib.analyze.morris.analyze`.

Convergence: SALib's Saltelli and Morris samples for ``N/2`` are the first rows of those for
``N`` (same seed), so the indices at ``N/2`` come from the same runs and are reported beside
those at ``N``.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import InputError
if TYPE_CHECKING:  # the spec module imports this one (its sensitivity designs); this one only names its class
    from .spec import SweepSpec

__all__ = ["METHODS", "OUTPUTS", "sample", "problem", "analyze", "check_for_sensitivity", "CONF_LEVEL", "RESAMPLES"]

METHODS = ("sobol", "morris")
#: The summary outputs analysed [their units in the store].
OUTPUTS = ("peak_protraction_bml", "peak_time_s", "i1i3_protraction_impulse_ns", "i1i3_active_impulse_ns", "i1i3_active_time_s",
           "end_equilibrium_bml")
#: The summary outputs analysed for a closed-loop spec (controller thresholds as factors).
CLOSED_LOOP_OUTPUTS = ("peak_protraction_bml", "cycle_period_s", "mean_cycle_period_s")
CONF_LEVEL = 0.95
RESAMPLES = 1000
MORRIS_LEVELS = 4
DEFAULT_SEED = 1


def problem(spec: SweepSpec) -> dict[str, Any]:
    """SALib's problem definition of the spec's factors (their ranges, in their units).

    Parameters
    ----------
    spec : SweepSpec
        The sweep's specification.

    Returns
    -------
    dict
        ``num_vars``, ``names`` and ``bounds`` ([low, high] per factor, in its unit).
    """
    return {"num_vars": len(spec.factors), "names": list(spec.factor_names), "bounds": [[f.low, f.high] for f in spec.factors]}


def check_for_sensitivity(spec: SweepSpec, method: str, n: int) -> SweepSpec:
    """The spec with the sensitivity design (``N`` base samples or trajectories); InputError if unusable.

    Parameters
    ----------
    spec : SweepSpec
        The sweep's specification; every factor a range [low, high], at least 2.
    method : {"sobol", "morris"}
        The method.
    n : int
        Base samples N (Saltelli, a power of 2, >= 4) or trajectories (Morris, >= 4).

    Returns
    -------
    SweepSpec
        ``spec`` with ``design`` ("saltelli" or "morris"), ``n`` and a seed.

    Raises
    ------
    InputError
        For an unknown method, a factor given as a list, too small or not a power of 2 ``n``,
        or fewer than 2 factors.
    """
    if method not in METHODS:
        raise InputError(f"--method must be one of {', '.join(METHODS)}, got {method!r}")
    listed = [f.name for f in spec.factors if f.values is not None]
    if listed:
        raise InputError(f"{spec.where}: [factors] {listed[0]}: sensitivity needs a range [low, high], not a list of values")
    if method == "sobol" and (n < 4 or n & (n - 1)):
        raise InputError(f"--n {n}: Saltelli sampling needs N a power of 2, at least 4 (so N/2 is one too); try {max(4, 1 << max(2, (n - 1).bit_length()))}")
    if method == "morris" and n < 4:
        raise InputError(f"--n {n}: Morris screening needs at least 4 trajectories")
    if len(spec.factors) < 2:
        raise InputError(f"{spec.where}: sensitivity needs at least 2 factors, got {len(spec.factors)}")
    from dataclasses import replace

    return replace(spec, design="saltelli" if method == "sobol" else "morris", n=n, seed=spec.seed if spec.seed is not None else DEFAULT_SEED)


def sample(spec: SweepSpec) -> np.ndarray:
    """The sample matrix (members x factors) of a ``saltelli`` or ``morris`` design [factor units].

    Parameters
    ----------
    spec : SweepSpec
        A spec from :func:`check_for_sensitivity`.

    Returns
    -------
    numpy.ndarray
        Shape (members, factors), in the factors' units: N (k + 2) rows for Saltelli without
        second-order indices, N (k + 1) for Morris, k the number of factors.

    Raises
    ------
    InputError
        When the spec's design is not a sensitivity design.
    """
    if spec.design == "saltelli":
        from SALib.sample import sobol

        return sobol.sample(problem(spec), spec.n, calc_second_order=False, scramble=True, seed=spec.seed)
    if spec.design == "morris":
        from SALib.sample import morris

        return morris.sample(problem(spec), spec.n, num_levels=MORRIS_LEVELS, seed=spec.seed)
    raise InputError(f"design {spec.design!r} is not a sensitivity design")


def _analyze_one(spec: SweepSpec, x: np.ndarray, y: np.ndarray, n: int) -> dict[str, dict[str, float]]:
    d = len(spec.factors)
    prob = problem(spec)
    if spec.design == "saltelli":
        from SALib.analyze import sobol

        rows = n * (d + 2)
        res = sobol.analyze(prob, y[:rows], calc_second_order=False, num_resamples=RESAMPLES, conf_level=CONF_LEVEL, seed=spec.seed)
        keys = ("S1", "S1_conf", "ST", "ST_conf")
    else:
        from SALib.analyze import morris

        rows = n * (d + 1)
        res = morris.analyze(prob, x[:rows], y[:rows], num_resamples=RESAMPLES, conf_level=CONF_LEVEL, num_levels=MORRIS_LEVELS, seed=spec.seed)
        keys = ("mu_star", "mu_star_conf", "sigma")
    return {name: {k: float(np.asarray(res[k])[i]) for k in keys} for i, name in enumerate(spec.factor_names)}


def analyze(spec: SweepSpec, ds) -> dict[str, Any]:
    """Indices of every output at ``N`` and at ``N/2``.

    Returns ``{"indices": {output: {factor: {...}}}, "half": {...}, "skipped": {output: reason}}``.
    An output with a failed member (NaN) is skipped with the reason, since the estimators
    need every run.

    Parameters
    ----------
    spec : SweepSpec
        The spec the samples came from.
    ds : xarray.Dataset
        The sweep's results: one variable per factor and per output, over members, in the
        order of :func:`sample`.

    Returns
    -------
    dict
        As above: Sobol indices [-]; Morris mu_star and sigma in the output's unit (elementary
        effects over each factor's range scaled to [0, 1]).
    """
    x = np.column_stack([ds[name].values for name in spec.factor_names])
    full: dict[str, Any] = {}
    half: dict[str, Any] = {}
    skipped: dict[str, str] = {}
    for out in CLOSED_LOOP_OUTPUTS if spec.closed_loop else OUTPUTS:
        y = np.asarray(ds[out].values, dtype=float)
        bad = int((~np.isfinite(y)).sum())
        if bad:
            skipped[out] = f"{bad} of {y.size} runs failed (see status/message in samples.zarr)"
            continue
        if np.ptp(y) == 0:
            skipped[out] = "constant over the samples: every index is 0/0"
            continue
        full[out] = _analyze_one(spec, x, y, spec.n)
        half[out] = _analyze_one(spec, x, y, spec.n // 2)
    return {"indices": full, "half": half, "skipped": skipped}


def to_rows(spec: SweepSpec, result: dict[str, Any]) -> list[dict[str, Any]]:
    """One row per (output, factor): the indices at N and at N/2 (``*_half``).

    Parameters
    ----------
    spec : SweepSpec
        The spec the samples came from.
    result : dict
        :func:`analyze`'s result.

    Returns
    -------
    list of dict
        Rows with ``output``, ``factor``, ``n``, the indices and their ``*_half`` values.
    """
    rows = []
    for out, table in result["indices"].items():
        for factor, values in table.items():
            row = {"output": out, "factor": factor, "n": spec.n}
            row.update(values)
            row.update({f"{k}_half": v for k, v in result["half"][out][factor].items()})
            rows.append(row)
    return rows


def convergence_note(spec: SweepSpec, result: dict[str, Any]) -> str:
    """One line: the largest change of the main index between N/2 and N, against its interval.

    Parameters
    ----------
    spec : SweepSpec
        The spec the samples came from.
    result : dict
        :func:`analyze`'s result.

    Returns
    -------
    str
        The line.
    """
    key, conf = ("ST", "ST_conf") if spec.design == "saltelli" else ("mu_star", "mu_star_conf")
    worst = None
    for out, table in result["indices"].items():
        for factor, v in table.items():
            change = abs(v[key] - result["half"][out][factor][key])
            if worst is None or change > worst[0]:
                worst = (change, out, factor, v[conf])
    if worst is None:
        return "no output could be analysed"
    change, out, factor, c = worst
    verdict = "within" if change <= c or math.isclose(change, 0.0, abs_tol=1e-12) else "OUTSIDE"
    return (f"largest change of {key} from N/2={spec.n // 2} to N={spec.n}: {change:.3g} ({out}, {factor}), "
            f"{verdict} its {CONF_LEVEL:.0%} interval +-{c:.3g}")
