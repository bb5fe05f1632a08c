"""The variational equations of a mode and their adjoint, integrated in compiled code by the
engine's own step loop (:func:`buccalmass.dopri.integrate`).

Forward, in one mode (:mod:`buccalmass.control.mode_field`), the integrator carries

    y = [u, Phi]      u' = f(u),   Phi' = J(u) Phi      (Phi row-major, n x n)

(or u alone), with every component in the error norm, and stops at the first zero of the mode's
largest switching function (the engine's event locator, :func:`buccalmass.dopri.locate_zero`).
J is the mode's Jacobian by central differences of the field
(:func:`~buccalmass.control.mode_field.mode_field_jacobian`).  Each accepted step's dense-output
data (Shampine's continuous extension of Dormand-Prince 5(4)) is recorded, so the orbit, the
fundamental matrix and the state under the adjoint are known at any time of the segment.  The
integrator is asked for one step at a time (``max_steps`` one more than its count): its carry
keeps step size and controller memory, so the steps are those of one uninterrupted call, and the
stage data of each step is read between calls.

Backward, the adjoint z' = -J(u(t))^T z of the physical state (the iPRC between events) runs
in reversed time s = -t, dz/ds = J^T z, with u(t) from the forward record and the samples
written by the integrator's own output at the requested times.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..dopri import C_H, C_J_OUT, C_NEED_K1, C_STEPS, C_T, MAX_STEPS, _dense, fresh_carry, integrate, level_crossing
from .mode_field import largest_switching_function, mode_field, mode_field_jacobian

__all__ = ["variational_rates", "integrate_mode", "dense_states", "adjoint_segment", "new_record", "BUFFER_FULL", "INITIAL_STEP_S"]

#: Status of :func:`integrate_mode` when the step record is full (the caller gives a new one and calls again).
BUFFER_FULL = -10
#: First trial step of a run [s] (the step controller grows it by up to 10x per step).
INITIAL_STEP_S = 1e-5


@njit(cache=True)
def variational_rates(t, y, args, out):
    """d/dt of [u, Phi] in one mode (module docstring), the rates form of :func:`buccalmass.dopri.integrate`.

    Parameters
    ----------
    t : float
        Time [s] (the field is autonomous).
    y : ndarray
        [u, Phi row-major] (size n + n^2), or u alone (size n) [SI].
    args : tuple
        (fargs of :func:`~buccalmass.control.mode_field.mode_field`, difference steps (n)
        [state units], n).
    out : ndarray
        Output, the size of ``y`` [SI per s].
    """
    fargs, steps, n = args
    u = y[:n].copy()
    if y.size == n:
        mode_field(u, fargs, out)
        return
    f0 = np.empty(n)
    jac = np.empty((n, n))
    mode_field_jacobian(u, fargs, steps, f0, jac)
    for i in range(n):
        out[i] = f0[i]
        for j in range(n):
            acc = 0.0
            for q in range(n):
                acc += jac[i, q] * y[n + q * n + j]
            out[n + i * n + j] = acc


@njit(cache=True)
def new_record(capacity, size):
    """Empty step record: (t, h, y at the start, y at the end, k_1, k_7, Shampine's r5).

    Parameters
    ----------
    capacity : int
        Steps it holds.
    size : int
        Size of the integrated vector.

    Returns
    -------
    tuple of ndarray
        Times [s] and step sizes [s] (capacity), then four (capacity x size) arrays.
    """
    return (np.empty(capacity), np.empty(capacity), np.empty((capacity, size)), np.empty((capacity, size)),
            np.empty((capacity, size)), np.empty((capacity, size)), np.empty((capacity, size)))


@njit(cache=True)
def integrate_mode(work, k, carry, t_end, fargs, sargs, steps, n, rtol, atol, record, n_rec, max_steps):
    """Integrate one mode from the carried state to ``t_end`` [s] or its first event, recording each step.

    Parameters
    ----------
    work : ndarray
        The integrated vector ([u, Phi] or u), updated in place [SI].
    k : ndarray
        Stages (7 x size), kept between calls.
    carry : ndarray
        The integrator's carry (:func:`buccalmass.dopri.fresh_carry`; time and step size set).
    t_end : float
        End time [s].
    fargs : tuple
        The mode's field arguments (:func:`~buccalmass.control.mode_field.mode_field`).
    sargs : tuple
        The mode's switching arguments (:func:`~buccalmass.control.mode_field.comparator_signals`).
    steps : ndarray
        Difference steps of the Jacobian [state units].
    n : int
        Size of the state u.
    rtol : float
        Relative tolerance [-].
    atol : ndarray
        Absolute tolerances, one per component [SI].
    record : tuple
        A step record (:func:`new_record`).
    n_rec : int
        Steps already in it.
    max_steps : int
        Largest number of step attempts.

    Returns
    -------
    tuple of int
        (status: :data:`buccalmass.dopri.EVENT`, OK, a failure, or :data:`BUFFER_FULL`; steps in the record).
    """
    size = work.size
    ys, yn, r5, ye = np.empty(size), np.empty(size), np.empty(size), np.empty(size)
    rargs = (fargs, steps, n)
    gargs = (fargs, sargs, np.empty(sargs[0].size + 4))
    t_out = np.empty(0)
    states_out = np.empty((0, 0))
    p = fargs[13]
    rec_t, rec_h, rec_y0, rec_y1, rec_k0, rec_k6, rec_r5 = record
    y0 = np.empty(size)
    if carry[C_H] <= 0.0:
        carry[C_H] = INITIAL_STEP_S
    while True:
        if n_rec == rec_t.size:
            return BUFFER_FULL, n_rec
        if carry[C_STEPS] >= max_steps:
            return MAX_STEPS, n_rec
        if carry[C_NEED_K1] != 0.0:
            variational_rates(carry[C_T], work, rargs, k[0])
            carry[C_NEED_K1] = 0.0
        t_old, h_try = carry[C_T], carry[C_H]
        y0[:] = work
        rec_k0[n_rec] = k[0]
        status = integrate(variational_rates, rargs, largest_switching_function, gargs, work, k, ys, yn, r5, ye, size, size, size,
                           carry, t_end, t_out, p, True, states_out, -1, -1, 0.0, -1, rtol, atol, int(carry[C_STEPS]) + 1, math.inf)
        if carry[C_T] > t_old:  # a step was accepted: its dense-output data
            rec_t[n_rec] = t_old
            rec_h[n_rec] = t_end - t_old if t_old + 1.01 * h_try >= t_end else h_try  # as integrate clips its last step
            rec_y0[n_rec] = y0
            rec_y1[n_rec] = yn
            rec_k6[n_rec] = k[6]
            rec_r5[n_rec] = r5
            n_rec += 1
        if status != MAX_STEPS:
            return status, n_rec


@njit(cache=True)
def _dense_at(t, record, n_rec, n_comp, out):
    """Components 0..n_comp-1 of the recorded solution at ``t`` [s] into ``out``."""
    rec_t, rec_h, rec_y0, rec_y1, rec_k0, rec_k6, rec_r5 = record
    i = np.searchsorted(rec_t[:n_rec], t, side="right") - 1
    i = min(max(i, 0), n_rec - 1)
    h = rec_h[i]
    th = (t - rec_t[i]) / h
    size = rec_y0.shape[1]
    k = np.empty((7, size))
    k[0] = rec_k0[i]
    k[6] = rec_k6[i]
    for c in range(n_comp):
        out[c] = _dense(c, th, h, rec_y0[i], rec_y1[i], k, rec_r5[i])


@njit(cache=True)
def dense_states(times, record, n_rec):
    """The recorded solution at ``times`` [s] (each within the recorded steps).

    Parameters
    ----------
    times : ndarray
        Times [s].
    record : tuple
        A step record (:func:`new_record`).
    n_rec : int
        Steps in it.

    Returns
    -------
    ndarray
        (times x size) [SI].
    """
    size = record[2].shape[1]
    out = np.empty((times.size, size))
    for j in range(times.size):
        _dense_at(times[j], record, n_rec, size, out[j])
    return out


@njit(cache=True)
def _adjoint_rates(s, z, args, out):
    """dz/ds = J(u(-s))^T z of the physical state (m components) in reversed time s = -t."""
    fargs, steps, n, m, record, n_rec = args
    u = np.empty(n)
    _dense_at(-s, record, n_rec, n, u)
    f0 = np.empty(n)
    jac = np.empty((n, n))
    mode_field_jacobian(u, fargs, steps, f0, jac)
    for i in range(m):
        acc = 0.0
        for q in range(m):
            acc += jac[q, i] * z[q]
        out[i] = acc


@njit(cache=True)
def adjoint_segment(z_end, t_a, t_b, sample_times, fargs, steps, n, record, n_rec, rtol, atol):
    """The adjoint z' = -J^T z integrated backward over one mode's segment [t_a, t_b] [s].

    Parameters
    ----------
    z_end : ndarray
        z at t_b (just before the event that ends the segment) [s per state unit].
    t_a, t_b : float
        The segment's start and end [s].
    sample_times : ndarray
        Times in [t_a, t_b] at which z is wanted, decreasing [s].
    fargs : tuple
        The mode's field arguments (:func:`~buccalmass.control.mode_field.mode_field`).
    steps : ndarray
        Difference steps of the Jacobian [state units].
    n : int
        Size of the state u (the forward record's first n components).
    record : tuple
        The segment's forward step record (:func:`new_record`).
    n_rec : int
        Steps in it.
    rtol : float
        Relative tolerance [-].
    atol : ndarray
        Absolute tolerances (size of z) [s per state unit].

    Returns
    -------
    tuple
        (z at t_a, z at the samples (samples x size of z), status of the integration).
    """
    m = z_end.size
    z = z_end.copy()
    k = np.empty((7, m))
    ys, yn, r5, ye = np.empty(m), np.empty(m), np.empty(m), np.empty(m)
    carry = fresh_carry()
    carry[C_T] = -t_b
    carry[C_J_OUT] = 0.0
    states = np.empty((sample_times.size, m))
    s_out = -sample_times
    p = fargs[13]
    args = (fargs, steps, n, m, record, n_rec)
    status = integrate(_adjoint_rates, args, level_crossing, (-1, 0.0, 0.0, z), z, k, ys, yn, r5, ye, m, m, m, carry, -t_a, s_out, p,
                       False, states, -1, -1, 0.0, -1, rtol, atol, 10_000_000, math.inf)
    return z, states, status

