"""s_e_per_s = sqrt(integral e^2 dt) does not depend on the communication interval; S_e does."""

import math

import numpy as np
import pytest

from rlspaace.analysis.metrics import event_metrics

A, TAU, F = 0.8, 2e-3, 200.0  # e(t) = A exp(-t/tau) cos(2 pi f t) after the event
T_EV, WINDOW = 0.01, 0.04  # the window holds 20 tau: the tail beyond it is exp(-40), negligible


def _exact_l2():
    # integral_0^inf A^2 exp(-2t/tau) cos^2(w t) dt = A^2/2 [tau/2 + a / (a^2 + (2w)^2)], a = 2/tau
    a, w = 2 / TAU, 2 * math.pi * F
    return math.sqrt(A**2 / 2 * (TAU / 2 + a / (a**2 + (2 * w) ** 2)))


def _trace(dt):
    t = np.arange(0.0, T_EV + WINDOW + 10 * dt, dt)
    tt = t - T_EV
    e = np.where(tt >= -1e-12, A * np.exp(-np.maximum(tt, 0) / TAU) * np.cos(2 * math.pi * F * tt), 0.0)
    x_sp = np.ones_like(t)
    return t, x_sp - e, x_sp


@pytest.mark.parametrize("recorded_dt", [1e-5, None])
def test_same_waveform_at_50_100_200_us(recorded_dt):
    exact = _exact_l2()  # 0.019072 pu*sqrt(s), the integral 3.637e-4 pu^2 s
    got, s_e = {}, {}
    for comm in (50e-6, 100e-6, 200e-6):
        # recorded every 10 us and sampled at comm, or recorded at comm itself
        t, x, x_sp = _trace(recorded_dt or comm)
        m = event_metrics(t, x, x_sp, t_event_s=T_EV, window_s=WINDOW, paradigm="disturbance", comm_interval_s=comm)
        got[comm], s_e[comm] = m.s_e_per_s, m.s_e
    # S_e^2 = sum e_k^2 = (integral + T e(0)^2 / 2 + O(T^2)) / T (Euler-Maclaurin for the plain sum):
    # 2.756, 1.989, 1.462 at 50, 100, 200 us; it depends on T, by nearly sqrt(2) per halving
    for comm, v in s_e.items():
        assert v == pytest.approx(math.sqrt((exact**2 + comm * A**2 / 2) / comm), rel=0.005)
    assert s_e[50e-6] / s_e[200e-6] > 1.8
    # the trapezoidal rule's error is T^2 / 12 * (f'(end) - f'(0)) (Euler-Maclaurin), f = e^2,
    # f'(0) = -2 A^2 / tau = -640 pu^2/s: 200 us -> 2.1e-6 of 3.64e-4 pu^2 s = 0.59 % of the
    # integral, 0.29 % of its root; every interval lies within 1.25 x that bound of the exact value
    for comm, v in got.items():
        bound = 1.25 * 0.5 * (comm**2 / 12 * 2 * A**2 / TAU) / exact**2
        assert abs(v / exact - 1) < bound, (comm, v, exact)
    assert abs(got[50e-6] / got[200e-6] - 1) < 0.005  # S_e for the same pair differs by a factor 2
    # second order: halving T quarters the error
    err = {c: abs(got[c] - exact) for c in got}
    assert math.log2(err[200e-6] / err[100e-6]) == pytest.approx(2.0, abs=0.15)
    assert math.log2(err[100e-6] / err[50e-6]) == pytest.approx(2.0, abs=0.15)


def test_constant_error_by_hand():
    # e = 0.5 pu for 10 ms at T = 100 us: 100 samples at t_ev + j T, j = 0..99, span 9.9 ms;
    # trapezoid of e^2 = 0.25 * 0.0099 -> sqrt = 0.049749 pu*sqrt(s); S_e = 0.5 * sqrt(100) = 5
    t = np.arange(0.0, 0.03, 1e-6)
    x_sp = np.ones_like(t)
    x = np.where(t >= 0.01, 0.5, 1.0)
    m = event_metrics(t, x, x_sp, t_event_s=0.01, window_s=0.01, paradigm="disturbance", comm_interval_s=1e-4)
    assert m.s_e == pytest.approx(5.0)
    assert m.s_e_per_s == pytest.approx(math.sqrt(0.25 * 0.0099))
