"""The package's one event locator, dopri.locate_zero (Illinois), on switching functions with known zeros."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numba import njit

from buccalmass import dopri


@njit(cache=True)
def _exp_minus(t, ye, args):
    """g = exp(c * state_0) - level, or state_0 - level for c = 0; counts its evaluations in args[2][0]."""
    c, level, count = args
    count[0] += 1
    return math.exp(c * ye[0]) - level if c != 0.0 else ye[0] - level


@njit(cache=True)
def _locate(y0, y1, h, c, level, count):
    """locate_zero on a step whose dense output is the straight line from y0 to y1 (k0 = k6 =
    (y1 - y0)/h and r5 = 0 make Shampine's extension linear: dopri._dense)."""
    y = np.array([y0])
    yn = np.array([y1])
    k = np.zeros((7, 1))
    k[0, 0] = k[6, 0] = (y1 - y0) / h
    r5 = np.zeros(1)
    ye = np.empty(1)
    args = (c, level, count)
    g0 = _exp_minus(0.0, y, args)
    g1 = _exp_minus(h, yn, args)
    return dopri.locate_zero(_exp_minus, args, 0.0, g0, 1.0, g1, 0.0, h, y, yn, k, r5, ye, 1)


def test_iterate_exactly_on_the_zero_is_not_the_event():
    # g = state - 0 on the line from -1 to 1: regula falsi's first iterate is th = 0.5, where g is
    # exactly 0.0; the located point must be past it (g > 0) within the tolerance
    # (independent derivation: the zero of a straight line through (0, -1) and (1, 1) is 0.5)
    h = 0.1
    count = np.zeros(1, dtype=np.int64)
    th = _locate(-1.0, 1.0, h, 0.0, 0.0, count)
    assert count[0] - 2 == 2  # the iterate on the zero, then half a tolerance past it
    assert 0.5 < th
    assert (th - 0.5) * h <= dopri.EVENT_TIME_TOLERANCE


@pytest.mark.parametrize("c,most", [(1.0, 10), (3.0, 15), (30.0, 45)])
def test_zero_of_a_curved_switching_function(c, most):
    # exp(c x) - 2 on x from -1 to 1 over 0.1 s: the zero is at x = ln 2 / c, i.e.
    # th = (1 + ln 2 / c) / 2 (independent derivation); strongly curved for c = 30
    h = 0.1
    count = np.zeros(1, dtype=np.int64)
    th = _locate(-1.0, 1.0, h, c, 2.0, count)
    exact = 0.5 * (1.0 + math.log(2.0) / c)
    assert 0.0 <= (th - exact) * h <= dopri.EVENT_TIME_TOLERANCE + 1e-16  # the right end of the bracket, past the zero
    # bisection needs ceil(log2(h / 1e-10)) = 30 evaluations here (independent count); the
    # Illinois method fewer unless g is extremely curved (g(1) = e^30 - 2 for c = 30): measured
    # from this code (commit 3cfd9f0): 9, 13, 42 for c = 1, 3, 30
    assert count[0] - 2 <= most


def test_straight_line_takes_two_evaluations():
    # regula falsi finds a straight line's zero at once; the next try, half a tolerance past it,
    # closes the bracket (independent derivation); bisection would take 30
    count = np.zeros(1, dtype=np.int64)
    th = _locate(-1.0, 3.0, 0.1, 0.0, 0.0, count)  # x = 0 at th = 0.25
    assert count[0] - 2 == 2
    assert 0.0 < (th - 0.25) * 0.1 <= dopri.EVENT_TIME_TOLERANCE


def test_start_on_the_zero_is_located_just_after_it():
    # g(0) = 0 exactly (a comparator sitting on its threshold at a restart): located within one
    # tolerance of the start, not at the step's end
    h = 0.1
    count = np.zeros(1, dtype=np.int64)
    th = _locate(0.0, 1.0, h, 0.0, 0.0, count)
    assert 0.0 < th * h <= dopri.EVENT_TIME_TOLERANCE
