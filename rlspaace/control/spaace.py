"""SPAACE with a linear predictor (paper eq. 4)."""

from __future__ import annotations

import numba


@numba.njit(cache=True)
def spaace_predict(x, x_prev, comm_interval_s, t_pred_s):
    """x_hat(t + t_pred) = x(t) + t_pred * (x(t) - x(t - T)) / T, T = comm_interval_s."""
    return x + t_pred_s * (x - x_prev) / comm_interval_s


@numba.njit(cache=True)
def spaace_limits(x_sp, relative, x_min, x_max):
    """(lo, hi) band of eq. 4: absolute pu, or (x_min, x_max) * x_sp when `relative`.

    In relative mode the pair is ordered so that a negative x_sp still gives lo <= hi.
    """
    if relative:
        a = x_min * x_sp
        b = x_max * x_sp
        if a <= b:
            return a, b
        return b, a
    return x_min, x_max


@numba.njit(cache=True)
def spaace_setpoint(x_sp, x, x_prev, comm_interval_s, t_pred_s, m, relative, x_min, x_max):
    """x'_sp of eq. 4: x_sp(1+m) if x_hat < lo, x_sp(1-m) if x_hat > hi, else x_sp."""
    x_hat = spaace_predict(x, x_prev, comm_interval_s, t_pred_s)
    lo, hi = spaace_limits(x_sp, relative, x_min, x_max)
    if x_hat < lo:
        return x_sp * (1.0 + m)
    if x_hat > hi:
        return x_sp * (1.0 - m)
    return x_sp
