"""External loads on the odontophore as pure compiled functions (docs/control.md, "Loads").

Every load enters the quasi-static force balance as three numbers [N], anterior positive
(:func:`buccalmass.dynamics.quasi_static_velocity_loaded`): the force while the sphere
protracts, the force while it retracts, and the largest reaction it can give at rest
against retraction (static friction).

* **Prescribed ramp** (the perturbed swallow of the Chiel lab's C++ kinetic model,
  CWRUChielLab/AplysiaFeedingKineticModel lines 117, 1624, 2476-2532, 979: 100 mN x the
  grasp activation x a ramp rising linearly over 1.5-2.5 s, added to the anterior axial
  force so it resists retraction).  Here F = F_max g ramp(t), the same on both branches.
* **Tethered seaweed** held by friction (Webster-Wood et al. 2020, AplysiaFeeding.m lines
  849-860: static 0.4 / kinetic 0.3 times the grasper force; Bennington et al. 2025: static
  1 / kinetic 0.95): while held, it resists retraction only, with mu_k F_grasp g while the
  sphere slides back and any reaction up to mu_s F_grasp g while it sticks; protraction
  slackens the tether (no force).

The grasp state g follows its command with one lag, dg/dt = (command - g)/tau_g
(Webster-Wood's muscle lag, tau 0.707 s for I4).
"""

from __future__ import annotations

from numba import njit

from ..forces import muscle_axial_forces, muscle_state
from ..hinge import hinge_elastic_force

__all__ = ["ramp_profile", "prescribed_load", "seaweed_load", "tether_tension", "retraction_pull", "grasp_rate"]


@njit(cache=True)
def ramp_profile(t: float, t_start: float, t_end: float) -> float:
    """0 before ``t_start``, rising linearly to 1 at ``t_end``, 1 after [s] -> [-]."""
    if t <= t_start:
        return 0.0
    if t >= t_end:
        return 1.0
    return (t - t_start) / (t_end - t_start)


@njit(cache=True)
def prescribed_load(t: float, grasp: float, force: float, t_start: float, t_end: float):
    """(protracting, retracting, hold) load [N] of the prescribed ramp F = force g ramp(t)."""
    f = force * grasp * ramp_profile(t, t_start, t_end)
    return f, f, f


@njit(cache=True)
def seaweed_load(grasp: float, grasp_force: float, mu_static: float, mu_kinetic: float, attached: bool):
    """(protracting, retracting, hold) load [N] of a held, tethered seaweed; zeros once broken."""
    if not attached or grasp <= 0.0:
        return 0.0, 0.0, 0.0
    normal = grasp_force * grasp
    return 0.0, mu_kinetic * normal, mu_static * normal


@njit(cache=True)
def retraction_pull(x: float, act_i2: float, act_i1i3: float, maxwell_force: float, p) -> float:
    """Net axial force at rest on the hinge's retraction branch without load [N] (< 0: pulls back)."""
    state = muscle_state(x, act_i2, act_i1i3, p)
    f_i2, f_i1i3 = muscle_axial_forces(state, 0.0, p)
    return f_i2 + f_i1i3 - hinge_elastic_force(x - p.hinge_zero_position, 0.0, p) - maxwell_force


@njit(cache=True)
def tether_tension(v: float, pull_at_rest: float, load_retracting: float, load_hold: float) -> float:
    """Force the load carries [N] given the velocity ``v`` [m/s]: 0 while protracting, the kinetic
    value while retracting, and at rest the reaction that holds the sphere, ``-pull_at_rest``
    clipped to [0, hold] (the hinge's stick zone takes the rest)."""
    if v > 0.0:
        return 0.0
    if v < 0.0:
        return load_retracting
    return min(max(-pull_at_rest, 0.0), load_hold)


@njit(cache=True)
def grasp_rate(grasp: float, command: float, tau: float) -> float:
    """dg/dt = (command - g) / tau [1/s] (one lag, tau [s])."""
    return (command - grasp) / tau
