"""Hill-type muscle without tendon (paper §2.6, eqs 5-9; Yu et al. 1999).

Dimensionless curves of normalised length ``l = L_m / L_opt`` and velocity, scaled
to a tension by :func:`muscle_tension` (eq 5).  Shortening velocity is positive
(eq 8b), lengthening negative (eq 8a).  All functions are compiled with numba.

Departures from the paper (docs/model.md):

* eq 6a: Table 1 prints C = -1.98e-2; we use C = -0.198 /Hz with
  u = A - B exp(C f).  With the printed value u < 0 at 20 Hz and I2 never
  activates; with ours u = 0.95 at 20 Hz and Act = 0.76 after 8 s.
* eq 7 turns upward again below l ~ 0.39 and negative above l ~ 1.3; we keep only
  its main hump: LT = 0 below its local minimum, and LT >= 0.
* eq 9 is negative below l ~ 0.92; passive tension is clipped at 0.
* I1/I3 below its threshold frequency (5 Hz): u = u_min (the relaxation of an
  unstimulated I2, paper §2.6).
* I1/I3's activation state rests at, and is bounded below by,
  ``i1i3_activation_floor`` = 0 instead of eq 6b's -a_0, so that Table 1's
  B_I1I3 gives the paper's 0.5 s latency (docs/model.md, "I1/I3 rest state").
"""

from __future__ import annotations

import math

from numba import njit

__all__ = [
    "activation_input",
    "activation_rate",
    "active_fraction",
    "length_tension",
    "force_velocity",
    "force_velocity_slope",
    "passive_tension",
    "muscle_tension",
]


@njit(cache=True, inline="always")
def activation_input(freq: float, a: float, b: float, c: float, u_min: float, threshold: float) -> float:
    """Neural input u of eq 6a for a stimulation frequency ``freq`` [Hz] → [-].

    u = A - B exp(C freq), u >= u_min; u = u_min below ``threshold`` [Hz]
    (I1/I3's 5 Hz threshold; pass 0 for I2).  ``c`` is in [1/Hz].

    Parameters
    ----------
    freq : float
        Stimulation frequency [Hz].
    a, b : float
        A [-] and B [-] of eq 6a.
    c : float
        C [1/Hz] of eq 6a.
    u_min : float
        Lower bound of u [-].
    threshold : float
        Frequency below which u = ``u_min`` [Hz]; 0 for none.

    Returns
    -------
    float
        Neural input u [-].
    """
    if freq < threshold:
        return u_min
    u = a - b * math.exp(c * freq)  # [1] eq 6a (sign convention: docs/model.md)
    return max(u, u_min)


@njit(cache=True, inline="always")
def activation_rate(state: float, u: float, beta: float, tau: float, floor: float) -> float:
    """da/dt of eq 6b [1/s] for activation state ``state`` [-] and input ``u`` [-].

    The lower bound a >= ``floor`` [-] (eq 6b: -a_0; I1/I3: its rest state,
    docs/model.md) is enforced by returning no further decrease at the bound.
    ``tau`` in [s].

    Parameters
    ----------
    state : float
        Activation state a [-].
    u : float
        Neural input u [-] (:func:`activation_input`).
    beta : float
        beta [-] of eq 6b.
    tau : float
        Time constant tau [s].
    floor : float
        Lower bound of a [-].

    Returns
    -------
    float
        da/dt [1/s].
    """
    rate = (u - (beta + (1.0 - beta) * u) * state) / tau  # [1] eq 6b
    if state <= floor and rate < 0.0:
        return 0.0
    return rate


@njit(cache=True)
def active_fraction(state: float, a0: float) -> float:
    """Act = a - a0, clipped to [0, 1] (eq 6c) [-].

    Parameters
    ----------
    state : float
        Activation state a [-].
    a0 : float
        Resting offset a_0 [-].

    Returns
    -------
    float
        Act [-], in [0, 1].
    """
    return min(max(state - a0, 0.0), 1.0)  # [1] eq 6c


@njit(cache=True, inline="always")
def length_tension_floor(g2: float, g3: float, g4: float) -> float:
    """Normalised length of the local minimum of eq 7 below the peak [-].

    Below it the cubic turns upward again and is not a length-tension curve.

    Parameters
    ----------
    g2, g3, g4 : float
        G_2, G_3, G_4 of eq 7 [-].

    Returns
    -------
    float
        The smaller root of d LT/dl = 0 [-].
    """
    # d/dl (G1 - G2 l + G3 l^2 - G4 l^3) = -G2 + 2 G3 l - 3 G4 l^2 = 0, smaller root
    disc = max(4.0 * g3 * g3 - 12.0 * g4 * g2, 0.0)
    return (2.0 * g3 - math.sqrt(disc)) / (6.0 * g4)


@njit(cache=True)
def length_tension(l: float, g1: float, g2: float, g3: float, g4: float) -> float:
    """Length-tension factor of eq 7 at normalised length ``l = L_m/L_opt`` [-] → [-].

    Peaks at about 1.0 at l = 1; main hump only, clipped at 0.

    Parameters
    ----------
    l : float
        Normalised length L_m/L_opt [-].
    g1, g2, g3, g4 : float
        G_1..G_4 of eq 7 [-].

    Returns
    -------
    float
        LT [-], >= 0; 0 below :func:`length_tension_floor`.
    """
    if l <= length_tension_floor(g2, g3, g4):
        return 0.0
    lt = g1 - g2 * l + g3 * l * l - g4 * l * l * l  # [1] eq 7
    return max(lt, 0.0)


@njit(cache=True)
def force_velocity(v: float, l_opt: float, h1: float, h2: float, h3: float) -> float:
    """Force-velocity factor, eqs 8a (lengthening, v < 0) and 8b (shortening) [-].

    Parameters
    ----------
    v : float
        Muscle shortening velocity [m/s] (positive = shortening).
    l_opt : float
        Optimal length [m].
    h1, h2, h3 : float
        H_1 [-], H_2 [1/s], H_3 [s].

    Returns
    -------
    float
        FV [-]: in (1, 1 + H_1) when lengthening, in (0, 1] when shortening.
    """
    if v < 0.0:
        return 1.0 + h1 / (1.0 - l_opt * h2 / v)  # [1] eq 8a (sign as corrected in [1])
    return 1.0 / (1.0 + v * h3 / l_opt)  # [1] eq 8b


@njit(cache=True, inline="always")
def force_velocity_slope(v: float, l_opt: float, h1: float, h2: float, h3: float) -> float:
    """d FV / d v of eqs 8a/8b [s/m]; negative everywhere (FV decreases with shortening velocity).

    Parameters
    ----------
    v : float
        Muscle shortening velocity [m/s] (positive = shortening).
    l_opt : float
        Optimal length [m].
    h1, h2, h3 : float
        H_1 [-], H_2 [1/s], H_3 [s].

    Returns
    -------
    float
        d FV/d v [s/m], < 0.
    """
    if v < 0.0:
        a = l_opt * h2
        return -h1 * a / (a - v) ** 2  # d/dv of 1 + H1 (-v)/(a - v), eq 8a
    d = 1.0 + v * h3 / l_opt
    return -(h3 / l_opt) / (d * d)  # eq 8b


@njit(cache=True, inline="always")
def passive_tension(l: float, j1: float, j2: float, j3: float, j4: float) -> float:
    """Passive tension factor of eq 9 at normalised length ``l`` [-] → [-], clipped at 0.

    Parameters
    ----------
    l : float
        Normalised length L_m/L_opt [-].
    j1, j2, j3, j4 : float
        J_1 [-], J_2 [-], J_3 [-], J_4 [-] of eq 9.

    Returns
    -------
    float
        max(J_1 + J_2 exp((l - J_3)/J_4), 0) [-].
    """
    return max(j1 + j2 * math.exp((l - j3) / j4), 0.0)  # [1] eq 9


@njit(cache=True, inline="always")
def muscle_tension(max_force: float, act: float, lt: float, fv: float, passive: float) -> float:
    """Muscle tension, eq 5: F_o (Act LT FV + passive) [N] (per radian of sheet).

    Parameters
    ----------
    max_force : float
        F_o [N] (per radian of sheet).
    act : float
        Active fraction Act [-] (:func:`active_fraction`).
    lt : float
        Length-tension factor LT [-] (:func:`length_tension`).
    fv : float
        Force-velocity factor FV [-] (:func:`force_velocity`).
    passive : float
        Passive tension factor [-] (:func:`passive_tension`).

    Returns
    -------
    float
        Tension [N] (per radian of sheet).
    """
    return max_force * (act * lt * fv + passive)  # [1] eq 5
