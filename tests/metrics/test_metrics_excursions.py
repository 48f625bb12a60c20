"""Overshoot / undershoot after the first crossing, rebound after the band entry: hand-computed traces.

Every trace is sampled every 1 ms with the event at sample 2 (t = 2 ms); the window runs to the
last sample, so the window holds the samples from index 2 on."""

import math

import numpy as np
import pytest

from rlspaace.analysis.metrics import EventMetrics, event_metrics
from rlspaace.report.tables import format_table

H = 1e-3
K_EV = 2


def _metrics(x, x_sp, paradigm, **kw):
    x = np.asarray(x, dtype=float)
    t = np.arange(x.size) * H
    return event_metrics(
        t, x, np.asarray(x_sp, dtype=float), t_event_s=K_EV * H, window_s=(x.size - K_EV) * H, paradigm=paradigm, **kw
    )


def _steps(before, after, n):
    return [before] * K_EV + [after] * (n - K_EV)


def test_undershoot_after_reaching_the_target_grid_forming_step():
    # 0.1 -> 0.9 pu: reaches 0.9 at sample 4, overshoots to 1.08, then dips to 0.7065.
    x = [0.1, 0.1, 0.3, 0.6, 0.9, 1.08, 0.9, 0.7065, 0.85, 0.9, 0.9, 0.9]
    m = _metrics(x, _steps(0.1, 0.9, len(x)), "increase")
    assert m.t_cross_s == pytest.approx(2 * H)  # sample 4 at 4 ms, event at 2 ms
    # overshoot 1.08 - 0.9 = 0.18: 0.18 / 0.9 = 20 % (paper), 0.18 / 0.8 = 22.5 % (step)
    assert m.overshoot_pct == pytest.approx(20.0)
    assert m.overshoot_step_pct == pytest.approx(22.5)
    # undershoot 0.9 - 0.7065 = 0.1935: / 0.9 = 21.5 %, / 0.8 = 24.1875 %; the rise from 0.1 before
    # the crossing (0.8 below the target, 88.9 %) is not an undershoot
    assert m.undershoot_pct == pytest.approx(21.5)
    assert m.undershoot_step_pct == pytest.approx(24.1875)
    assert m.peak_excursion_pct == pytest.approx(20.0)  # today's field: the overshoot only
    # band 0.02 * 0.8 = 0.016: enters at sample 4 (0.9), leaves; worst later |x - 0.9| is the
    # dip's 0.1935 (above the overshoot's 0.18): 21.5 %
    assert m.rebound_pct == pytest.approx(21.5)


def test_decrease_that_rebounds_above_the_start():
    # 1.0 -> 0.2 pu: crosses at sample 4 (0.2), undershoots to 0.05, rebounds to 1.11, settles.
    x = [1.0, 1.0, 1.0, 0.6, 0.2, 0.05, 0.6, 1.11, 0.5, 0.2, 0.2, 0.2]
    m = _metrics(x, _steps(1.0, 0.2, len(x)), "decrease")
    # over: 1.11 - 0.2 = 0.91 -> 0.91 / 0.2 = 455 %, 0.91 / 0.8 = 113.75 %
    assert m.overshoot_pct == pytest.approx(455.0)
    assert m.overshoot_step_pct == pytest.approx(113.75)
    # under: 0.2 - 0.05 = 0.15 -> 75 % and 18.75 %; today's peak field sees only this side
    assert m.undershoot_pct == pytest.approx(75.0)
    assert m.undershoot_step_pct == pytest.approx(18.75)
    assert m.peak_excursion_pct == pytest.approx(75.0)
    # first band entry at 0.2 (sample 4, |0 | <= 0.016); worst later |x - 0.2| = 0.91
    assert m.rebound_pct == pytest.approx(455.0)
    assert m.rebound_step_pct == pytest.approx(113.75)


def test_rebound_after_settling_is_apart_from_the_overshoot():
    # 0.1 -> 0.9: overshoot to 1.08 while outside the band, enters at 0.9 (sample 6),
    # leaves to 0.93 (|0.03| > 0.016), comes back.
    x = [0.1, 0.1, 0.5, 1.08, 0.95, 0.92, 0.9, 0.9, 0.93, 0.9, 0.9]
    m = _metrics(x, _steps(0.1, 0.9, len(x)), "increase")
    assert m.overshoot_pct == pytest.approx(20.0)  # 0.18 / 0.9
    assert m.undershoot_pct == 0.0  # never below 0.9 after the crossing at sample 3
    assert m.rebound_pct == pytest.approx(100 * 0.03 / 0.9)  # 3.333 %
    assert m.rebound_step_pct == pytest.approx(100 * 0.03 / 0.8)  # 3.75 %
    assert m.settling_time_s == pytest.approx(7 * H)  # last outside sample 8, settled from sample 9


def test_never_crosses_the_target():
    # first-order-like approach from below: 0.1 -> 1.0, ends at 0.995 (inside the band 0.018)
    x = [0.1, 0.1, 0.5, 0.8, 0.95, 0.99, 0.995, 0.995]
    m = _metrics(x, _steps(0.1, 1.0, len(x)), "increase")
    assert math.isnan(m.t_cross_s)
    assert m.overshoot_pct == 0.0 and m.undershoot_pct == 0.0
    assert m.overshoot_step_pct == 0.0 and m.undershoot_step_pct == 0.0
    assert m.rebound_pct == 0.0  # enters at 0.99 (|0.01| <= 0.018) and stays


def test_never_enters_the_band():
    # stuck at half way: no crossing, no band entry, not settled
    x = [0.0, 0.0, 0.3, 0.5, 0.5, 0.5, 0.5]
    m = _metrics(x, _steps(0.0, 1.0, len(x)), "increase")
    assert math.isnan(m.rebound_pct) and math.isnan(m.rebound_step_pct)
    assert math.isnan(m.settling_time_s) and math.isnan(m.t_cross_s)
    # issue 21: a response that never got there has no peak (it used to show "peak 0.0 %")
    assert m.reached == 0
    for f in ("peak_excursion_pct", "peak_excursion_step_pct", "overshoot_pct", "undershoot_pct"):
        assert math.isnan(getattr(m, f)), f
    row = {"controller": "baseline", "inverter": "IBR1", "event": "up", **m.as_dict()}
    text = format_table([row])
    assert "not reached" in text and "neither reached its target" in text


def test_a_vanishing_reference_falls_back_to_the_rating():
    # a 2 MW load while i_d holds 0: x_pre measured -1.5e-15 pu, the excursion 0.3 pu
    x = [-1.5e-15, -1.5e-15, 0.3, 0.1, 0.0, 0.0, 0.0]
    m = _metrics(x, [0.0] * len(x), "disturbance")
    assert m.pct_reference == "rating" and m.peak_excursion_pct == pytest.approx(30.0)
    assert m.settling_time_s == pytest.approx(2 * H)  # band 2 % of the rating, not of 0 pu
    assert m.limit_violation_count == 1  # 0.3 pu beyond 0.2 x 1 pu
    row = {"controller": "baseline", "inverter": "IBR1", "event": "load", **m.as_dict()}
    text = format_table([row])
    assert "30.0*" in text and "relative to the inverter's rating" in text
    # a step down to 0 pu: the target vanishes, the step does not
    x = [1.0, 1.0, 0.5, -0.1, 0.0, 0.0, 0.0]
    m = _metrics(x, _steps(1.0, 0.0, len(x)), "decrease")
    assert m.pct_reference == "rating" and m.step_pct_reference == "step"
    assert m.peak_excursion_pct == pytest.approx(10.0) and m.peak_excursion_step_pct == pytest.approx(10.0)


def test_every_printed_pct_above_1e4_carries_a_flag():
    x = [0.06, 0.06, 0.06 + 7.0, 0.06, 0.06, 0.06, 0.06]  # 7 pu excursion on a 0.06 pu reference
    m = _metrics(x, [0.06] * len(x), "disturbance")
    assert m.pct_reference == "x_pre" and m.peak_excursion_pct > 1e4
    text = format_table([{"controller": "baseline", "inverter": "IBR1", "event": "e", **m.as_dict()}])
    assert "!" in text and "above 10000 %" in text


def test_disturbance_relative_to_the_pre_event_value():
    # x_sp 1.0 throughout, x_pre 0.98 (a steady error), dip to 0.7, swing to 1.1, back, leave again
    x = [0.98, 0.98, 0.7, 1.1, 1.0, 1.0, 1.05, 1.0]
    m = _metrics(x, [1.0] * len(x), "disturbance")
    assert m.t_cross_s == 0.0  # a disturbance starts at its target: the whole window counts
    assert m.overshoot_pct == pytest.approx(100 * 0.1 / 0.98)  # 1.1 - 1.0 over |x_pre| = 10.204 %
    assert m.undershoot_pct == pytest.approx(100 * 0.3 / 0.98)  # 1.0 - 0.7 -> 30.612 %
    assert math.isnan(m.overshoot_step_pct) and math.isnan(m.undershoot_step_pct)
    # band 0.02 * |1.0|: first outside 0.7, first inside 1.0 (sample 4), leaves to 1.05 -> 0.05 / 0.98
    assert m.rebound_pct == pytest.approx(100 * 0.05 / 0.98)
    assert math.isnan(m.rebound_step_pct)


def test_disturbance_that_stays_in_the_band_has_no_rebound():
    x = [1.0, 1.0, 0.99, 1.01, 1.0, 1.0]
    m = _metrics(x, [1.0] * len(x), "disturbance")
    assert m.rebound_pct == 0.0
    assert m.overshoot_pct == pytest.approx(1.0) and m.undershoot_pct == pytest.approx(1.0)


def test_second_order_step_overshoot_matches_the_analytic_value():
    # unit step of wn^2/(s^2 + 2 zeta wn s + wn^2): overshoot exp(-pi zeta / sqrt(1 - zeta^2)) and
    # the next undershoot its square (Ogata, Modern Control Engineering, 5.3), here 0.3: 37.2 %, 13.9 %
    zeta, wn, dt, t_ev = 0.3, 2 * math.pi * 200, 1e-6, 0.01
    t = np.arange(0.0, 0.06, dt)
    tt = np.maximum(t - t_ev, 0.0)
    wd = wn * math.sqrt(1 - zeta**2)
    y = 1 - np.exp(-zeta * wn * tt) / math.sqrt(1 - zeta**2) * np.sin(wd * tt + math.acos(zeta))
    y = np.where(t >= t_ev, y, 0.0)
    x_sp = np.where(t >= t_ev, 1.0, 0.0)
    m = event_metrics(t, y, x_sp, t_event_s=t_ev, window_s=0.05, paradigm="increase")
    os = math.exp(-math.pi * zeta / math.sqrt(1 - zeta**2))
    assert m.overshoot_pct == pytest.approx(100 * os, rel=1e-4)
    assert m.undershoot_pct == pytest.approx(100 * os**2, rel=1e-4)
    assert m.rebound_pct == pytest.approx(100 * os, rel=1e-4)  # the 2 % band is passed on the way up


def test_new_signals_leave_todays_fields_unchanged_and_default_to_nan():
    x = [0.1, 0.1, 0.3, 0.6, 0.9, 1.08, 0.9, 0.7065, 0.85, 0.9, 0.9, 0.9]
    x_sp = _steps(0.1, 0.9, len(x))
    plain = _metrics(x, x_sp, "increase")
    n = len(x)
    full = _metrics(
        x, x_sp, "increase", x_sp_issued=x_sp, saturation=np.zeros(n), i_max_pu=np.ones(n), v_pcc_pu=np.ones(n)
    )
    today = (
        "paradigm",
        "target",
        "step",
        "x_pre",
        "peak_value",
        "t_peak_s",
        "peak_excursion_pct",
        "peak_excursion_step_pct",
        "s_e",
        "settling_time_s",
        "rise_time_s",
        "iae",
        "limit_violation_count",
        "limit_violation_time_s",
        "n_samples",
    )
    a, b = plain.as_dict(), full.as_dict()
    assert {k: a[k] for k in today} == {k: b[k] for k in today}
    assert list(a)[: len(today)] == list(today)  # today's fields keep their place
    for k in (
        "actuator_moves",
        "actuator_travel_pu",
        "saturation_time_frac",
        "max_current_pu",
        "pcc_voltage_min_pu",
        "pcc_voltage_max_pu",
    ):
        assert math.isnan(a[k]), k
        assert not math.isnan(b[k]), k
    assert isinstance(full, EventMetrics)
