"""Two one-sided tests (TOST) of the animals' mean against the model's value.

The animals give a sample summary (mean m, SD s, N animals); the model gives one value mu
(deterministic). Equivalence within a bound Delta is the alternative of two one-sided t tests
(Schuirmann 1987, J Pharmacokinet Biopharm 15:657; Lakens 2017, Soc Psychol Personal Sci 8:355):

    t_lower = (m − (mu − Delta)) / (s / sqrt N),   p_lower = P(T_{N−1} > t_lower)
    t_upper = (m − (mu + Delta)) / (s / sqrt N),   p_upper = P(T_{N−1} < t_upper)

and p = max(p_lower, p_upper); the model is **equivalent** to the animals when p < alpha.

The bound is set, as Bennington et al. (2025) set theirs, so that the test has a stated power
(0.8) at the animals' N when the model is exactly right: Delta = d s with

    d = (t_{1−alpha, N−1} + t_{(1+power)/2, N−1}) / sqrt N

(the t form of the one-sample equivalence sample-size formula, Chow, Shao & Wang 2008, "Sample
size calculations in clinical research", 2nd ed., §3.1.3, with the true difference 0). At alpha =
0.05, power 0.8 it gives d = 1.28 (N = 7), 0.91 (N = 12), 1.64 (N = 5): Bennington et al.'s
margins 1.27, 0.92 and 1.65.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

# Student's t through scipy.special (what scipy.stats.t evaluates: the same numbers, tested): the
# module imports in about 0.8 s against about 2 s with scipy.stats (measured); the command saves
# less, as much of scipy.stats' own imports are shared with the rest of it
from scipy.special import stdtr, stdtrit

__all__ = ["ALPHA", "POWER", "equivalence_d", "tost", "Tost"]

#: Significance level of each one-sided test [-], and the power the bounds are set for [-].
ALPHA, POWER = 0.05, 0.8


def equivalence_d(n: int, power: float = POWER, alpha: float = ALPHA) -> float:
    """Equivalence bound over the animals' SD [-] for ``power`` at ``n`` animals (module docstring).

    Parameters
    ----------
    n : int
        Number of animals, >= 2.
    power : float
        Power of the test when the true difference is 0 [-].
    alpha : float
        Level of each one-sided test [-].

    Returns
    -------
    float
        (t_{1-alpha, n-1} + t_{(1+power)/2, n-1}) / sqrt(n) [-].

    Raises
    ------
    ValueError
        For ``n`` < 2.
    """
    if n < 2:
        raise ValueError(f"n = {n}: a t test needs at least 2 animals")
    df = n - 1
    return float((stdtrit(df, 1.0 - alpha) + stdtrit(df, 0.5 * (1.0 + power))) / math.sqrt(n))  # t quantiles


@dataclass(frozen=True)
class Tost:
    """Result of :func:`tost`: the bound [unit of the data], both t statistics [-], p [-], and the verdict."""

    bound: float
    t_lower: float
    t_upper: float
    p: float
    equivalent: bool

    def as_dict(self) -> dict:
        """The result as a plain dict (for JSON).

        Returns
        -------
        dict
            ``bound``, ``t_lower``, ``t_upper``, ``p`` and ``equivalent``.
        """
        return asdict(self)


def tost(mean: float, sd: float, n: int, model: float, bound: float | None = None, alpha: float = ALPHA,
         power: float = POWER) -> Tost:
    """TOST of the animals' ``mean`` ± ``sd`` (``n`` animals) against the model's value ``model``.

    ``bound`` [unit of the data] defaults to :func:`equivalence_d` x ``sd``.

    Parameters
    ----------
    mean : float
        The animals' mean [unit of the data].
    sd : float
        Their standard deviation [unit of the data].
    n : int
        Number of animals, >= 2.
    model : float
        The model's value [unit of the data].
    bound : float, optional
        Equivalence bound [unit of the data]; :func:`equivalence_d` times ``sd`` when None.
    alpha : float
        Level of each one-sided test [-].
    power : float
        Power the default bound is set for [-].

    Returns
    -------
    Tost
        The bound, both t statistics, p = the larger one-sided p, and ``equivalent`` (p < alpha).
    """
    if bound is None:
        bound = equivalence_d(n, power, alpha) * sd
    se = sd / math.sqrt(n)
    df = n - 1
    t_lower = (mean - (model - bound)) / se
    t_upper = (mean - (model + bound)) / se
    p = max(float(stdtr(df, -t_lower)), float(stdtr(df, t_upper)))  # P(T > t_lower), P(T < t_upper)
    return Tost(bound=float(bound), t_lower=float(t_lower), t_upper=float(t_upper), p=p, equivalent=bool(p < alpha))
