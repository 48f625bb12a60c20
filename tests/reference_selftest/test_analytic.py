"""Self-tests of tests/reference/analytic.py: ODE residuals by central finite differences,
initial and final values, continuity across the RLC damping branches, and an independent
numerical integration (scipy solve_ivp)."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from tests.reference import analytic as an

V = 10.0
L = 1e-3
C = 1e-4
R_CRIT = 2 * math.sqrt(L / C)
RLC_CASES = {
    "under": 1.0,
    "under_light": 0.01,
    "critical": R_CRIT,
    "near_critical_under": R_CRIT * (1 - 1e-6),
    "near_critical_over": R_CRIT * (1 + 1e-6),
    "over": 50.0,
    "over_strong": 1e3,
}


def _fd(f, t, h):
    """Central difference of the function f at t."""
    return (f(t + h) - f(t - h)) / (2 * h)


def _rlc_time_scale(r):
    """(t_slow, t_fast): inverse of the slowest decay rate and of the fastest rate of the RLC."""
    alpha = r / (2 * L)
    w0 = 1 / math.sqrt(L * C)
    if alpha <= w0:  # under or critical: envelope e^{-alpha t}, oscillation (at most) w0
        return 1 / alpha, 1 / w0
    b = math.sqrt(alpha**2 - w0**2)
    return (alpha + b) / w0**2, 1 / (alpha + b)  # poles -w0^2/(alpha+b) and -(alpha+b)


@pytest.mark.parametrize("case", list(RLC_CASES))
def test_rlc_satisfies_ode_and_initial_conditions(case):
    r = RLC_CASES[case]
    t_slow, t_fast = _rlc_time_scale(r)
    t = np.linspace(0.01 * t_fast, 5 * t_slow, 2001)
    h = 1e-4 * t_fast
    vc = lambda x: an.rlc_step_capacitor_voltage(x, V, r, L, C)  # noqa: E731
    i = lambda x: an.rlc_step_current(x, V, r, L, C)  # noqa: E731
    i_scale = max(np.abs(i(t)).max(), 1e-300)
    kvl = L * _fd(i, t, h) + r * i(t) + vc(t) - V
    kcl = C * _fd(vc, t, h) - i(t)
    assert np.abs(kvl).max() < 1e-6 * V
    assert np.abs(kcl).max() < 1e-6 * i_scale
    # from rest; i' (0+) = V/L, v_C'(0+) = 0; zero before the step
    assert vc(np.array([0.0]))[0] == 0.0 and i(np.array([0.0]))[0] == 0.0
    tiny = 1e-6 * t_fast
    assert i(np.array([tiny]))[0] / tiny == pytest.approx(V / L, rel=1e-4)
    assert np.all(vc(np.array([-1.0, -1e-9])) == 0.0) and np.all(i(np.array([-1.0, -1e-9])) == 0.0)
    # final value
    assert vc(np.array([200 * t_slow]))[0] == pytest.approx(V, rel=1e-9)
    assert i(np.array([200 * t_slow]))[0] == pytest.approx(0.0, abs=1e-9 * i_scale)


@pytest.mark.parametrize("case", ["under", "critical", "over"])
def test_rlc_matches_numerical_integration(case):
    r = RLC_CASES[case]
    t_slow, _ = _rlc_time_scale(r)
    t = np.linspace(0, 5 * t_slow, 501)
    sol = solve_ivp(
        lambda _, y: [(V - r * y[0] - y[1]) / L, y[0] / C],
        (0, t[-1]),
        [0.0, 0.0],
        t_eval=t,
        method="DOP853",
        rtol=1e-12,
        atol=1e-14,
    )
    i_ref = an.rlc_step_current(t, V, r, L, C)
    v_ref = an.rlc_step_capacitor_voltage(t, V, r, L, C)
    np.testing.assert_allclose(sol.y[0], i_ref, atol=1e-8 * np.abs(i_ref).max())
    np.testing.assert_allclose(sol.y[1], v_ref, atol=1e-8 * V)


def test_rlc_branches_are_continuous_at_critical():
    t = np.linspace(0, 5e-3, 501)
    assert an.rlc_damping(RLC_CASES["near_critical_under"], L, C) == "under"
    assert an.rlc_damping(RLC_CASES["near_critical_over"], L, C) == "over"
    assert an.rlc_damping(R_CRIT, L, C) == "critical"
    crit_v = an.rlc_step_capacitor_voltage(t, V, R_CRIT, L, C)
    crit_i = an.rlc_step_current(t, V, R_CRIT, L, C)
    for case in ("near_critical_under", "near_critical_over"):
        r = RLC_CASES[case]
        np.testing.assert_allclose(an.rlc_step_capacitor_voltage(t, V, r, L, C), crit_v, atol=1e-5 * V)
        np.testing.assert_allclose(an.rlc_step_current(t, V, r, L, C), crit_i, atol=1e-5 * crit_i.max())


def test_rlc_long_times_no_overflow():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for r in RLC_CASES.values():
            v = an.rlc_step_capacitor_voltage(np.array([0.0, 1.0, 1e3]), V, r, L, C)
            assert np.all(np.isfinite(v))


def test_rl_step():
    r, tau = 2.0, L / 2.0
    t = np.linspace(0.01 * tau, 8 * tau, 801)
    i = lambda x: an.rl_step_current(x, V, r, L)  # noqa: E731
    assert np.abs(L * _fd(i, t, 1e-4 * tau) + r * i(t) - V).max() < 1e-7 * V
    assert i(np.array([0.0]))[0] == 0.0 and i(np.array([-1.0]))[0] == 0.0
    assert i(np.array([tau]))[0] == pytest.approx(V / r * (1 - math.exp(-1)), rel=1e-14)
    assert i(np.array([100 * tau]))[0] == pytest.approx(V / r, rel=1e-12)
    np.testing.assert_allclose(an.rl_step_current(t, V, 0.0, L), V * t / L, rtol=1e-14)


def test_rc_step():
    r = 3.0
    tau = r * C
    t = np.linspace(0.01 * tau, 8 * tau, 801)
    vc = lambda x: an.rc_step_voltage(x, V, r, C)  # noqa: E731
    i = lambda x: an.rc_step_current(x, V, r, C)  # noqa: E731
    assert np.abs(r * i(t) + vc(t) - V).max() < 1e-12 * V
    assert np.abs(C * _fd(vc, t, 1e-4 * tau) - i(t)).max() < 1e-7 * V / r
    assert vc(np.array([0.0]))[0] == 0.0 and i(np.array([0.0]))[0] == pytest.approx(V / r)
    assert i(np.array([-1e-9]))[0] == 0.0


@pytest.mark.parametrize("phi", [0.0, 1.0, -2.5])
def test_rl_sine(phi):
    r, w = 0.7, 2 * math.pi * 60
    t = np.linspace(0, 0.1, 2001)
    h = 1e-7
    ss = lambda x: an.rl_sine_steady_state_current(x, V, r, L, w, phi)  # noqa: E731
    on = lambda x: an.rl_sine_switch_on_current(x, V, r, L, w, phi)  # noqa: E731
    src = V * np.cos(w * t + phi)
    i_scale = V / math.hypot(r, w * L)
    assert np.abs(L * _fd(ss, t, h) + r * ss(t) - src).max() < 1e-6 * V
    tt = t[1:]
    assert np.abs(L * _fd(on, tt, h) + r * on(tt) - V * np.cos(w * tt + phi)).max() < 1e-6 * V
    assert on(np.array([0.0]))[0] == pytest.approx(0.0, abs=1e-12 * i_scale)
    assert abs(on(np.array([80 * L / r]))[0] - ss(np.array([80 * L / r]))[0]) < 1e-12 * i_scale
    ph = an.rl_sine_steady_state_phasor(V, r, L, w, phi)
    np.testing.assert_allclose(np.real(ph * np.exp(1j * w * t)), ss(t), atol=1e-13 * i_scale)
