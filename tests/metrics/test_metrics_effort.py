"""Actuator effort, saturation, peak current and PCC voltage on hand-built traces."""

import math

import numpy as np
import pytest

from rlspaace.analysis.metrics import event_metrics

T_COMM = 1e-4
DT = 1e-5  # recorded every EMT step: ten samples per decision


def _grid(n_decisions_before=5, n_decisions=10):
    """Samples every DT from 0; the event at decision n_decisions_before; the window n_decisions long."""
    t = np.arange((n_decisions_before + n_decisions) * 10) * DT
    return t, n_decisions_before * T_COMM, n_decisions * T_COMM


def _held(t, values_per_decision):
    """x'_sp held between decisions: sample k takes the value decided at the last tick <= t_k."""
    j = np.floor(t / T_COMM + 1e-6).astype(int)
    return np.asarray(values_per_decision, dtype=float)[j]


def _m(t, x_sp, issued, t_ev, window, paradigm, comm=T_COMM, **kw):
    return event_metrics(
        t,
        x_sp,
        x_sp,
        t_event_s=t_ev,
        window_s=window,
        paradigm=paradigm,
        comm_interval_s=comm,
        x_sp_issued=issued,
        **kw,
    )


def test_baseline_following_a_step_between_decisions_makes_no_move():
    t, _, window = _grid()
    t_ev = 0.00053  # between the decisions at 0.5 and 0.6 ms: x'_sp lags x_sp for 7 samples
    x_sp = np.where(t >= t_ev - 1e-12, 1.0, 0.0)
    decided = [0.0] * 6 + [1.0] * 9  # the baseline issues x_sp at each tick, from 0.6 ms on the new value
    issued = _held(t, decided)
    assert np.any(issued != x_sp)  # the lag is really in the trace
    m = _m(t, x_sp, issued, t_ev, 0.00097 - 1e-9, "increase")
    assert m.actuator_moves == 0 and m.actuator_travel_pu == 0.0
    # judged on every sample instead, the lag would read as two moves of 1 pu each
    m_all = _m(t, x_sp, issued, t_ev, 0.00097 - 1e-9, "increase", comm=None)
    assert m_all.actuator_moves == 2 and m_all.actuator_travel_pu == pytest.approx(2.0)


def test_rl_increase_hold_then_release():
    # x_sp 0 -> 1 at 0.5 ms (a decision); x'_sp = (1 - 0.5) x_sp for 3 decisions, then x_sp:
    # u = x'_sp - x_sp: 0 (last decision before), -0.5, -0.5, -0.5, 0, ... -> 2 moves, travel 0.5 + 0.5
    t, t_ev, window = _grid()
    x_sp = np.where(t >= t_ev - 1e-12, 1.0, 0.0)
    issued = _held(t, [0.0] * 5 + [0.5] * 3 + [1.0] * 7)
    m = _m(t, x_sp, issued, t_ev, window, "increase")
    assert m.actuator_moves == 2
    assert m.actuator_travel_pu == pytest.approx(1.0)


def test_chattering_between_0_2_and_1_8_pu():
    # a fault at 0.5 ms, x_sp = 1.0 unchanged; x'_sp alternates 1.8, 0.2, 1.8, ... for the 10 decisions.
    # u: 0 before, then +0.8, -0.8, ...: 1 move of 0.8 and 9 of 1.6 -> 10 moves, 0.8 + 9 * 1.6 = 15.2 pu
    t, t_ev, window = _grid()
    x_sp = np.ones_like(t)
    issued = _held(t, [1.0] * 5 + [1.8, 0.2] * 5)
    m = _m(t, x_sp, issued, t_ev, window, "disturbance")
    assert m.actuator_moves == 10
    assert m.actuator_travel_pu == pytest.approx(15.2)


def test_a_move_already_held_before_the_event_is_not_counted_again():
    # the controller pushed x'_sp to 1.2 two decisions before the event and holds it: no move in the window
    t, t_ev, window = _grid()
    x_sp = np.ones_like(t)
    issued = _held(t, [1.0] * 3 + [1.2] * 12)
    m = _m(t, x_sp, issued, t_ev, window, "disturbance")
    assert m.actuator_moves == 0 and m.actuator_travel_pu == 0.0


def test_event_at_the_start_of_the_trace_has_no_earlier_reference():
    t, _, _ = _grid(0, 10)
    x_sp = np.ones_like(t)
    issued = _held(t, [1.3] * 4 + [1.0] * 6)  # one move: 0.3 -> 0 at the 5th decision
    m = _m(t, x_sp, issued, 0.0, 10 * T_COMM, "disturbance")
    assert m.actuator_moves == 1 and m.actuator_travel_pu == pytest.approx(0.3)


def test_no_sample_on_the_decision_grid_is_an_error():
    t = 0.5 * DT + np.arange(200) * DT * 1.0  # samples shifted half a step off every tick
    x_sp = np.ones_like(t)
    with pytest.raises(ValueError, match="decision grid"):
        _m(t, x_sp, x_sp, t[50], 1e-3, "disturbance")


def test_saturation_fraction_counts_the_window_edges():
    # 20 samples every 1 ms, event at 10 ms, window 10 ms: samples 10..19, each holding 1 ms
    # (the last one the previous spacing). Saturated at sample 5 (before the window: ignored),
    # at 10 (the first) and at 18, 19 (the last two): 3 ms of 10 ms = 0.3
    h = 1e-3
    t = np.arange(20) * h
    sat = np.zeros(20)
    sat[[5, 10, 18, 19]] = 1.0
    x = np.ones(20)
    m = event_metrics(t, x, x, t_event_s=10 * h, window_s=10 * h, paradigm="disturbance", saturation=sat)
    assert m.saturation_time_frac == pytest.approx(0.3)
    m0 = event_metrics(t, x, x, t_event_s=10 * h, window_s=10 * h, paradigm="disturbance", saturation=np.zeros(20))
    assert m0.saturation_time_frac == 0.0
    m1 = event_metrics(t, x, x, t_event_s=10 * h, window_s=10 * h, paradigm="disturbance", saturation=np.ones(20))
    assert m1.saturation_time_frac == 1.0
    # uneven sampling: samples at 0, 1, 3, 4 ms (holds 1, 2, 1, 1 ms); flag on at 1 ms -> 2 / 5
    t2 = np.array([0.0, 1e-3, 3e-3, 4e-3])
    m2 = event_metrics(
        t2,
        np.ones(4),
        np.ones(4),
        t_event_s=0.0,
        window_s=5e-3,
        paradigm="disturbance",
        saturation=np.array([0.0, 1.0, 0.0, 0.0]),
    )
    assert m2.saturation_time_frac == pytest.approx(0.4)


@pytest.mark.parametrize("bad", [2.0, -1.0, float("nan")])
def test_saturation_outside_0_1_is_rejected(bad):
    t = np.arange(10) * 1e-3
    sat = np.zeros(10)
    sat[4] = bad
    with pytest.raises(ValueError, match="saturation"):
        event_metrics(t, np.ones(10), np.ones(10), t_event_s=0.0, window_s=0.01, paradigm="disturbance", saturation=sat)


def test_peak_current_and_pcc_voltage_only_inside_the_window():
    t = np.arange(10) * 1e-3  # event at 4 ms, window 4 ms: samples 4..7
    i_max = np.array([3.0, 1.0, 1.0, 1.0, 1.1, 1.7, 1.2, 1.0, 5.0, 1.0])  # 3.0 and 5.0 fall outside
    v = np.array([0.2, 1.0, 1.0, 1.0, 0.98, 0.61, 1.05, 1.0, 1.9, 1.0])
    x = np.ones(10)
    kw = dict(t_event_s=4e-3, window_s=4e-3, paradigm="disturbance")
    m = event_metrics(t, x, x, i_max_pu=i_max, v_pcc_pu=v, **kw)
    assert m.max_current_pu == 1.7
    assert m.pcc_voltage_min_pu == 0.61 and m.pcc_voltage_max_pu == 1.05
    # running min / max between samples reach further than the sampled magnitude: they win
    v_lo, v_hi = v - 0.01, v + 0.02
    m2 = event_metrics(t, x, x, v_pcc_pu=v, v_pcc_min_pu=v_lo, v_pcc_max_pu=v_hi, **kw)
    assert m2.pcc_voltage_min_pu == pytest.approx(0.60) and m2.pcc_voltage_max_pu == pytest.approx(1.07)
    m3 = event_metrics(t, x, x, v_pcc_min_pu=v_lo, **kw)  # only a running minimum: no maximum
    assert m3.pcc_voltage_min_pu == pytest.approx(0.60) and math.isnan(m3.pcc_voltage_max_pu)


def test_optional_signal_of_the_wrong_length_is_rejected():
    t = np.arange(10) * 1e-3
    with pytest.raises(ValueError, match="i_max_pu.*10"):
        event_metrics(
            t, np.ones(10), np.ones(10), t_event_s=0.0, window_s=0.01, paradigm="disturbance", i_max_pu=np.ones(9)
        )
