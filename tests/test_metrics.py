"""Metrics on analytic signals with known overshoot, settling and rise times."""

import math

import numpy as np
import pytest

from rlspaace.analysis.metrics import event_metrics, paradigm_for

DT = 1e-6
T_EV = 0.01


def _second_order(t, zeta, wn):
    """Unit step response of wn^2 / (s^2 + 2 zeta wn s + wn^2), zero for t < 0."""
    wd = wn * math.sqrt(1 - zeta**2)
    phi = math.acos(zeta)
    tt = np.maximum(t, 0.0)
    y = 1 - np.exp(-zeta * wn * tt) / math.sqrt(1 - zeta**2) * np.sin(wd * tt + phi)
    return np.where(t >= 0, y, 0.0)


def _grid(t_end=0.06):
    return np.arange(0.0, t_end, DT)


@pytest.mark.parametrize("zeta", [0.15, 0.3, 0.5])
def test_second_order_step_overshoot_and_settling(zeta):
    wn = 2 * math.pi * 200
    t = _grid()
    x_sp = np.where(t >= T_EV, 1.0, 0.0)
    x = _second_order(t - T_EV, zeta, wn)
    m = event_metrics(t, x, x_sp, t_event_s=T_EV, window_s=0.05, paradigm="increase")
    os_expected = 100 * math.exp(-math.pi * zeta / math.sqrt(1 - zeta**2))
    assert m.peak_excursion_pct == pytest.approx(os_expected, rel=1e-4)
    assert m.peak_excursion_step_pct == pytest.approx(os_expected, rel=1e-4)  # step from 0: same
    wd = wn * math.sqrt(1 - zeta**2)
    assert m.t_peak_s == pytest.approx(math.pi / wd, abs=2 * DT)
    # settling lies below the 2 % envelope bound and after the last envelope peak inside the band
    envelope_bound = -math.log(0.02 * math.sqrt(1 - zeta**2)) / (zeta * wn)
    assert m.settling_time_s <= envelope_bound + DT
    assert m.settling_time_s > envelope_bound - 2 * math.pi / wd
    after = (t - T_EV) >= m.settling_time_s - DT / 2
    assert np.all(np.abs(x[after] - 1.0) <= 0.02)
    assert abs(x[np.flatnonzero(after)[0] - 1] - 1.0) > 0.02


def test_first_order_rise_and_settling_are_exact():
    tau = 1e-3
    t = _grid()
    x_sp = np.where(t >= T_EV, 1.0, 0.0)
    x = np.where(t >= T_EV, 1 - np.exp(-(t - T_EV) / tau), 0.0)
    m = event_metrics(t, x, x_sp, t_event_s=T_EV, window_s=0.03, paradigm="increase")
    assert m.rise_time_s == pytest.approx(tau * math.log(9), rel=1e-3)
    assert m.settling_time_s == pytest.approx(tau * math.log(50), abs=2 * DT)
    assert m.peak_excursion_pct == 0.0  # no overshoot is 0, not negative
    assert m.iae == pytest.approx(tau, rel=1e-3)  # integral of exp(-t/tau)
    assert m.limit_violation_count == 0


def test_decrease_uses_paper_convention_relative_to_target():
    # 1.0 -> 0.2 pu with a second-order response: min = 0.2 - 0.8 * OS
    zeta, wn = 0.2, 2 * math.pi * 300
    t = _grid()
    x_sp = np.where(t >= T_EV, 0.2, 1.0)
    x = 1.0 - 0.8 * _second_order(t - T_EV, zeta, wn)
    m = event_metrics(t, x, x_sp, t_event_s=T_EV, window_s=0.04, paradigm="decrease")
    os = math.exp(-math.pi * zeta / math.sqrt(1 - zeta**2))
    assert m.peak_excursion_pct == pytest.approx(100 * 0.8 * os / 0.2, rel=1e-4)
    assert m.peak_excursion_step_pct == pytest.approx(100 * os, rel=1e-4)
    assert m.step == pytest.approx(-0.8) and m.target == 0.2
    # the undershoot goes far below 0.8 * x_sp: one violation of the limit band below the target
    assert m.limit_violation_count >= 1
    assert not math.isnan(m.rise_time_s)


def test_disturbance_relative_to_pre_event_value():
    t = _grid()
    x_sp = np.ones_like(t)
    bump = 0.3 * np.exp(-(t - T_EV) / 2e-3) * np.sin(2 * math.pi * 100 * (t - T_EV))
    x = 1.0 + np.where(t >= T_EV, bump, 0.0)
    m = event_metrics(t, x, x_sp, t_event_s=T_EV, window_s=0.04, paradigm="disturbance")
    assert m.peak_excursion_pct == pytest.approx(100 * np.max(np.abs(bump[t >= T_EV])), rel=1e-9)
    assert math.isnan(m.peak_excursion_step_pct) and math.isnan(m.rise_time_s)
    assert m.x_pre == 1.0


def test_s_e_samples_at_the_comm_interval():
    t = _grid(0.03)
    x_sp = np.ones_like(t)
    x = np.where(t >= T_EV, 0.5, 1.0)  # constant error 0.5 in the window
    m = event_metrics(t, x, x_sp, t_event_s=T_EV, window_s=0.01, paradigm="disturbance", comm_interval_s=1e-4)
    assert m.s_e == pytest.approx(0.5 * math.sqrt(100))
    m_all = event_metrics(t, x, x_sp, t_event_s=T_EV, window_s=0.01, paradigm="disturbance")
    assert m_all.s_e == pytest.approx(0.5 * math.sqrt(m_all.n_samples))
    assert math.isnan(m.settling_time_s)  # never returns to the band


def test_limit_violations_count_separate_excursions():
    t = _grid(0.03)
    x_sp = np.where(t >= T_EV, 1.0, 0.0)
    x = np.where(t >= T_EV, 1.0, 0.0)
    for start in (0.012, 0.016):
        x = np.where((t >= start) & (t < start + 1e-3), 1.3, x)
    x = np.where((t >= 0.02) & (t < 0.021), 0.5, x)  # below the target: not a violation for an increase
    m = event_metrics(t, x, x_sp, t_event_s=T_EV, window_s=0.02, paradigm="increase")
    assert m.limit_violation_count == 2
    assert m.limit_violation_time_s == pytest.approx(2e-3, abs=3 * DT)


def test_bad_input_is_rejected():
    t = _grid(0.02)
    with pytest.raises(ValueError, match="paradigm"):
        event_metrics(t, t, t, t_event_s=T_EV, window_s=0.01, paradigm="up")
    with pytest.raises(ValueError, match="equal length"):
        event_metrics(t, t[:-1], t, t_event_s=T_EV, window_s=0.01, paradigm="increase")
    with pytest.raises(ValueError, match="fewer than two"):
        event_metrics(t, t, t, t_event_s=1.0, window_s=0.01, paradigm="increase")


def test_paradigm_for():
    assert paradigm_for(0.0, 1.0) == "increase"
    assert paradigm_for(1.0, 0.2) == "decrease"
    assert paradigm_for(1.0, 1.0) == "disturbance"
