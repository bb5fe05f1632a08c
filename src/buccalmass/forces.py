"""Forces on the sphere and the ring (paper §2.7, eqs 5, 10, 11a, 11b).

This module joins the components (geometry, muscle, hinge) into the forces that
enter the equation of motion.  Everything is a compiled pure function of the
mechanical state and the parameter record ``p`` (fields by name,
:attr:`buccalmass.params.Parameters.record`).

Integration about the axis of symmetry (eqs 11a, 11b) multiplies the tensions,
which are per radian of the axisymmetric sheet, by 2 pi:

    F1 = 2 pi T_I2 cos(phi) + F_hinge                    (axial, on the sphere)
    F2 = 2 pi (T_I2 sin(phi) + T_I1I3)                   (radial squeeze on the ring)

The ring presses on the sphere along the line joining the tube's centre and the
sphere's centre, so a squeeze F2 on a massless ring gives the sphere the axial
force F2 X / Y (the paper's F2 tan(theta)); this is I1/I3's context dependence.
"""

from __future__ import annotations

import math
from collections import namedtuple

from numba import njit

from .geometry import i1i3_length, i2_geometry, ring_radii, ring_radius_slopes
from .hinge import hinge_force
from .muscle import force_velocity, force_velocity_slope, length_tension, muscle_tension, passive_tension

__all__ = [
    "Kinematics",
    "MuscleState",
    "MuscleForces",
    "AxialForces",
    "i2_normalised_length",
    "i1i3_normalised_length",
    "i2_mechanical_advantage",
    "i1i3_mechanical_advantage",
    "muscle_forces",
    "axial_forces",
    "i1i3_active_axial_force",
]

_TWO_PI = 2.0 * math.pi

#: Ring and I2 geometry at one sphere position (:func:`kinematics`): Y [m], r [m],
#: dY/dX [-], d2Y/dX2 [1/m], phi [rad], dL_I2/dX [-], l_I2 and l_I1I3 over their optimal lengths [-].
Kinematics = namedtuple("Kinematics", "y r dy d2y phi dlength l_i2 l_i1i3")
#: The velocity-independent muscle terms (:func:`muscle_state`): the kinematics (without
#: dL_I2/dX) and, per muscle, c_active [N], c_passive [N], k [-] of f(V) = c_active FV(k V) + c_passive.
MuscleState = namedtuple(
    "MuscleState", "y r dy d2y phi l_i2 l_i1i3 c_active_i2 c_passive_i2 k_i2 c_active_i1i3 c_passive_i1i3 k_i1i3"
)
#: Geometry and tensions (:func:`muscle_forces`): as :data:`Kinematics` without dL_I2/dX, then T_I2, T_I1I3 [N] per radian (eq 5).
MuscleForces = namedtuple("MuscleForces", "y r dy d2y phi l_i2 l_i1i3 t_i2 t_i1i3")
#: Axial forces on the sphere [N] (:func:`axial_forces`) and the ring kinematics Y [m], dY/dX [-], d2Y/dX2 [1/m].
AxialForces = namedtuple("AxialForces", "f_i2 f_i1i3 f_hinge y dy d2y")


@njit(cache=True, inline="always")
def i2_normalised_length(model_length: float, p) -> float:
    """Renormalised I2 length over L_I2opt, eq 10: K1 L/L_opt + K2 [-].

    Parameters
    ----------
    model_length : float
        I2 length L of the model's geometry [m].
    p : numpy.record
        Parameter record (:attr:`buccalmass.params.Parameters.record`, SI units).

    Returns
    -------
    float
        l_I2 = K1 L/L_I2opt + K2 [-].
    """
    return p.i2_length_gain * model_length / p.i2_optimal_length + p.i2_length_offset  # [1] eq 10


@njit(cache=True, inline="always")
def i1i3_normalised_length(y: float, p) -> float:
    """I1/I3 length over L_I1I3opt: 2 pi Y / L_opt [-].

    Parameters
    ----------
    y : float
        Major radius Y of the ring [m].
    p : numpy.record
        Parameter record (:attr:`buccalmass.params.Parameters.record`, SI units).

    Returns
    -------
    float
        l_I1I3 [-].
    """
    return i1i3_length(y) / p.i1i3_optimal_length


@njit(cache=True, inline="always")
def i2_mechanical_advantage(x: float, y: float, phi: float) -> float:
    """Axial force on the sphere per unit of 2 pi T_I2 [-] (Fig 4b), at X [m], Y [m], phi [rad].

    Direct pull cos(phi) (eq 11a) plus the squeeze sin(phi) (eq 11b) passed to the
    sphere through the ring as X/Y.

    Parameters
    ----------
    x : float
        Sphere position X [m], anterior positive.
    y : float
        Major radius Y of the ring [m].
    phi : float
        Angle phi of I2 to the axis [rad].

    Returns
    -------
    float
        cos(phi) + sin(phi) X/Y [-].
    """
    return math.cos(phi) + math.sin(phi) * x / y


@njit(cache=True, inline="always")
def i1i3_mechanical_advantage(x: float, y: float) -> float:
    """Axial force on the sphere per unit of 2 pi T_I1I3: X / Y [-] (Fig 4e), X and Y in [m].

    Parameters
    ----------
    x : float
        Sphere position X [m], anterior positive.
    y : float
        Major radius Y of the ring [m].

    Returns
    -------
    float
        X/Y [-].
    """
    return x / y


@njit(cache=True)
def kinematics(x: float, p):
    """Ring and I2 geometry at sphere position ``x`` [m] (eqs 1, 2, 10).

    Returns a :data:`Kinematics` (Y [m], r [m], dY/dX [-], d2Y/dX2 [1/m], phi [rad],
    dL_I2/dX [-], l_I2 [-], l_I1I3 [-]); l are the lengths over their optimal lengths.

    Parameters
    ----------
    x : float
        Sphere position X [m], anterior positive.
    p : numpy.record
        Parameter record (:attr:`buccalmass.params.Parameters.record`, SI units).

    Returns
    -------
    Kinematics
        The named tuple above.
    """
    R = p.sphere_radius
    y, r = ring_radii(x, R, p.ring_volume)
    dy, d2y, dr = ring_radius_slopes(x, y, r, R)
    length, phi, dlength = i2_geometry(x, y, r, dy, dr, R)
    return Kinematics(y, r, dy, d2y, phi, dlength, i2_normalised_length(length, p), i1i3_normalised_length(y, p))


@njit(cache=True)
def muscle_state(x: float, act_i2: float, act_i1i3: float, p):
    """Everything about the muscles at position ``x`` [m] that does not depend on velocity.

    The axial force of each muscle on the sphere is then, exactly (eq 5 times the
    mechanical advantage of eqs 11a/11b):

        f(V) = c_active * FV(k * V) + c_passive

    with ``c_active = 2 pi F_o Act LT MA`` [N], ``c_passive = 2 pi F_o P MA`` [N]
    and ``k`` the muscle's shortening velocity per unit sphere velocity [-]
    (I2: -K1 dL_I2/dX, eq 10; I1/I3: -2 pi dY/dX).

    Parameters
    ----------
    x : float
        Sphere position X [m], anterior positive.
    act_i2, act_i1i3 : float
        Active fractions Act of I2 and I1/I3 [-], in [0, 1].
    p : numpy.record
        Parameter record (:attr:`buccalmass.params.Parameters.record`, SI units).

    Returns
    -------
    MuscleState
        (Y [m], r [m], dY/dX [-], d2Y/dX2 [1/m], phi [rad], l_I2 [-], l_I1I3 [-],
        c_active_I2, c_passive_I2 [N], k_I2 [-], c_active_I1I3, c_passive_I1I3 [N], k_I1I3 [-])
    """
    y, r, dy, d2y, phi, dlength, l_i2, l_i1i3 = kinematics(x, p)
    g1, g2, g3, g4 = p.length_tension_g1, p.length_tension_g2, p.length_tension_g3, p.length_tension_g4
    j1, j2, j3, j4 = p.passive_j1, p.passive_j2, p.passive_j3, p.passive_j4
    scale_i2 = _TWO_PI * p.i2_max_force * i2_mechanical_advantage(x, y, phi)  # [1] eqs 5, 11a, 11b
    scale_i1i3 = _TWO_PI * p.i1i3_max_force * i1i3_mechanical_advantage(x, y)  # [1] eqs 5, 11b
    return MuscleState(
        y,
        r,
        dy,
        d2y,
        phi,
        l_i2,
        l_i1i3,
        scale_i2 * act_i2 * length_tension(l_i2, g1, g2, g3, g4),
        scale_i2 * passive_tension(l_i2, j1, j2, j3, j4),
        -p.i2_length_gain * dlength,  # renormalised I2 shortens at k V [m/s] (eq 10)
        scale_i1i3 * act_i1i3 * length_tension(l_i1i3, g1, g2, g3, g4),
        scale_i1i3 * passive_tension(l_i1i3, j1, j2, j3, j4),
        -_TWO_PI * dy,  # the ring's circumference shortens at k V [m/s]
    )


@njit(cache=True)
def muscle_axial_forces(state, v: float, p) -> tuple[float, float]:
    """(f_I2, f_I1I3): the muscles' axial forces on the sphere at velocity ``v`` [m/s] → [N].

    Parameters
    ----------
    state : MuscleState
        The velocity-independent muscle terms at X (:func:`buccalmass.forces.muscle_state`).
    v : float
        Sphere velocity dX/dt [m/s].
    p : numpy.record
        Parameter record (:attr:`buccalmass.params.Parameters.record`, SI units).

    Returns
    -------
    f_i2 : float
        I2's axial force on the sphere [N], anterior positive.
    f_i1i3 : float
        I1/I3's axial force on the sphere [N].
    """
    h1, h2, h3 = p.force_velocity_h1, p.force_velocity_h2, p.force_velocity_h3
    f_i2 = state.c_active_i2 * force_velocity(state.k_i2 * v, p.i2_optimal_length, h1, h2, h3) + state.c_passive_i2  # [1] eq 8
    f_i1i3 = state.c_active_i1i3 * force_velocity(state.k_i1i3 * v, p.i1i3_optimal_length, h1, h2, h3) + state.c_passive_i1i3
    return f_i2, f_i1i3


@njit(cache=True)
def i1i3_active_axial_force(state, v: float, p) -> float:
    """The active part of I1/I3's axial force on the sphere at velocity ``v`` [m/s] → [N],
    positive anterior: 2 pi F_oI1I3 Act LT(l) FV(k V) X/Y (eqs 5, 7, 8, 11b) without the
    passive tension of eq 9, from a :data:`MuscleState` ``state``.

    The one integrand of the paper's Fig 6 criterion: the samples' ``f_i1i3_active_n``
    (:func:`buccalmass.dynamics.sample_outputs`, integrated by
    :func:`buccalmass.summary.active_summary`) and the compiled integrator's
    ``i1i3_active_impulse_ns`` quadrature (:mod:`buccalmass.dopri`) both call it.

    Parameters
    ----------
    state : MuscleState
        The velocity-independent muscle terms at X (:func:`buccalmass.forces.muscle_state`).
    v : float
        Sphere velocity dX/dt [m/s].
    p : numpy.record
        Parameter record (:attr:`buccalmass.params.Parameters.record`, SI units).

    Returns
    -------
    float
        The active part of f_I1I3 [N].
    """
    h1, h2, h3 = p.force_velocity_h1, p.force_velocity_h2, p.force_velocity_h3
    return state.c_active_i1i3 * force_velocity(state.k_i1i3 * v, p.i1i3_optimal_length, h1, h2, h3)  # [1] eqs 5, 8, 11b


@njit(cache=True)
def muscle_axial_force_slope(state, v: float, p) -> float:
    """d(f_I2 + f_I1I3)/dV at velocity ``v`` [N s/m] (<= 0 where the mechanical advantages are positive).

    Parameters
    ----------
    state : MuscleState
        The velocity-independent muscle terms at X (:func:`buccalmass.forces.muscle_state`).
    v : float
        Sphere velocity dX/dt [m/s].
    p : numpy.record
        Parameter record (:attr:`buccalmass.params.Parameters.record`, SI units).

    Returns
    -------
    float
        d(f_I2 + f_I1I3)/dV [N s/m].
    """
    h1, h2, h3 = p.force_velocity_h1, p.force_velocity_h2, p.force_velocity_h3
    k2, k3 = state.k_i2, state.k_i1i3
    return state.c_active_i2 * k2 * force_velocity_slope(k2 * v, p.i2_optimal_length, h1, h2, h3) + state.c_active_i1i3 * k3 * force_velocity_slope(
        k3 * v, p.i1i3_optimal_length, h1, h2, h3
    )


@njit(cache=True)
def muscle_forces(x: float, v: float, act_i2: float, act_i1i3: float, p):
    """Geometry and muscle tensions of the state (X [m], dX/dt [m/s], Act_I2, Act_I1I3).

    Parameters
    ----------
    x : float
        Sphere position X [m], anterior positive.
    v : float
        Sphere velocity dX/dt [m/s].
    act_i2, act_i1i3 : float
        Active fractions Act of I2 and I1/I3 [-], in [0, 1].
    p : numpy.record
        Parameter record (:attr:`buccalmass.params.Parameters.record`, SI units).

    Returns
    -------
    MuscleForces
        (Y [m], r [m], dY/dX [-], d2Y/dX2 [1/m], phi [rad], l_i2 [-], l_i1i3 [-],
        T_I2 [N], T_I1I3 [N]); tensions per radian (eq 5).
    """
    y, r, dy, d2y, phi, dlength, l_i2, l_i1i3 = kinematics(x, p)
    v_i2 = -p.i2_length_gain * dlength * v  # shortening velocity of the renormalised I2 [m/s]
    v_i1i3 = -_TWO_PI * dy * v  # shortening velocity of the ring's circumference [m/s]
    t_i2 = _tension(p.i2_max_force, act_i2, l_i2, v_i2, p.i2_optimal_length, p)
    t_i1i3 = _tension(p.i1i3_max_force, act_i1i3, l_i1i3, v_i1i3, p.i1i3_optimal_length, p)
    return MuscleForces(y, r, dy, d2y, phi, l_i2, l_i1i3, t_i2, t_i1i3)


@njit(cache=True, inline="always")
def _tension(max_force: float, act: float, l: float, v: float, l_opt: float, p) -> float:
    """Eq 5 with the shared curves of eqs 7-9 (both muscles use them, [1] §2.6) [N]."""
    lt = length_tension(l, p.length_tension_g1, p.length_tension_g2, p.length_tension_g3, p.length_tension_g4)
    fv = force_velocity(v, l_opt, p.force_velocity_h1, p.force_velocity_h2, p.force_velocity_h3)
    passive = passive_tension(l, p.passive_j1, p.passive_j2, p.passive_j3, p.passive_j4)
    return muscle_tension(max_force, act, lt, fv, passive)


@njit(cache=True)
def axial_forces(x: float, v: float, act_i2: float, act_i1i3: float, maxwell_force: float, w: float, p):
    """Axial forces on the sphere with a massless ring [N], positive anterior.

    ``x`` sphere position [m], ``v`` its velocity [m/s], ``act_*`` activations Act [-],
    ``maxwell_force`` F_M [N], ``w`` the weight of the hinge's protraction branch [-]
    (:func:`buccalmass.hinge.protraction_weight`), ``p`` the parameter record
    (:attr:`buccalmass.params.Parameters.record`).

    Parameters
    ----------
    x : float
        Sphere position X [m], anterior positive.
    v : float
        Sphere velocity dX/dt [m/s].
    act_i2, act_i1i3 : float
        Active fractions Act of I2 and I1/I3 [-], in [0, 1].
    maxwell_force : float
        Maxwell force F_M of the hinge [N].
    w : float
        Weight of the hinge's protraction branch [-] (:func:`buccalmass.hinge.protraction_weight`).
    p : numpy.record
        Parameter record (:attr:`buccalmass.params.Parameters.record`, SI units).

    Returns
    -------
    AxialForces
        (f_i2, f_i1i3, f_hinge, y, dy, d2y): I2's axial force (direct, eq 11a,
        plus through the ring, eq 11b), I1/I3's axial force through the ring
        (F2 tan theta with F2 the squeeze 2 pi (T_I2 sin phi + T_I1I3) of eq 11b),
        the hinge force [N], and the ring kinematics Y [m], dY/dX [-], d2Y/dX2 [1/m].
    """
    y, r, dy, d2y, phi, l_i2, l_i1i3, t_i2, t_i1i3 = muscle_forces(x, v, act_i2, act_i1i3, p)
    tan_theta = x / y
    f_i2 = _TWO_PI * t_i2 * i2_mechanical_advantage(x, y, phi)  # [1] eqs 11a, 11b
    f_i1i3 = _TWO_PI * t_i1i3 * tan_theta  # [1] eq 11b through the contact
    f_hinge = hinge_force(x - p.hinge_zero_position, v, maxwell_force, w, p)  # [1] eq 11a
    return AxialForces(f_i2, f_i1i3, f_hinge, y, dy, d2y)
