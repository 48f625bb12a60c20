"""Paradigm classifier on crafted traces: increase, decrease, disturbance, settle, violation,
restart, lock."""

import pytest

from rlspaace import slots as L
from rlspaace.control.paradigm import STATUS_ACTIVE as A
from rlspaace.control.paradigm import STATUS_IDLE as I
from rlspaace.control.paradigm import STATUS_SETTLED as S
from rlspaace.control.paradigm import STATUS_VIOLATION_END as V
from rlspaace.control.paradigm import classify
from tests.rows import row

T = 1e-3


def make(**kw):
    base = dict(comm_interval_s=T, settle_band=0.02, settle_count=3, trigger_band=0.05, limit_band=0.2, scale_floor=0.1)
    base.update(kw)
    return row("rl_spaace", **base)


def run(par, sp, xs, learn=True):
    """Drive classify like decide does: previous values stored after each call."""
    st = L.new_state()
    st[L.ST_INITIALISED] = 1
    st[L.ST_X_SP_PREV] = sp[0]
    st[L.ST_X_PREV] = xs[0]
    statuses, snaps = [], []
    for k, (x_sp, x) in enumerate(zip(sp, xs)):
        statuses.append(classify(par, st, x_sp, x, k * T, learn))
        snaps.append(st.copy())
        st[L.ST_X_SP_PREV] = x_sp
        st[L.ST_X_PREV] = x
    return statuses, snaps, st


def test_increase_rise_is_not_violation_and_settles():
    sp = [0, 1, 1, 1, 1, 1, 1, 1]
    xs = [0, 0, 0.5, 1.1, 1.19, 1.0, 1.01, 0.99]
    status, snaps, st = run(make(), sp, xs)
    assert status == [I, A, A, A, A, A, A, S]
    assert snaps[1][L.ST_PARADIGM] == L.PARADIGM_INCREASE and snaps[1][L.ST_SCALE] == 1.0
    assert snaps[2][L.ST_E_NORM] == pytest.approx(0.5)
    assert snaps[2][L.ST_DE_NORM_PER_S] == pytest.approx(-500.0)  # -(0.5 - 0) / (1 * 1 ms)
    assert st[L.ST_VIOLATIONS] == 0 and st[L.ST_SETTLED] == 1
    assert st[L.ST_TERMINAL_REASON] == L.REASON_SETTLED and st[L.ST_ACTIVE] == 0


def test_increase_violation_beyond_target():
    status, _, st = run(make(), [0, 1, 1, 1], [0, 0.6, 1.2000001, 1.3])
    assert status[:3] == [I, A, V]
    assert st[L.ST_LOCKED] == 1 and st[L.ST_TERMINAL_REASON] == L.REASON_VIOLATION
    assert status[3] == I  # locked: no disturbance trigger although |e| = 0.3


def test_decrease_scale_and_undershoot_violation_band():
    # 1.0 -> 0.2: scale 0.8; violation below 0.2 - 0.2 * 0.2 = 0.16
    status, snaps, _ = run(make(), [1, 0.2, 0.2, 0.2], [1, 1, 0.5, 0.17])
    assert status == [I, A, A, A]
    assert snaps[1][L.ST_PARADIGM] == L.PARADIGM_DECREASE
    assert snaps[1][L.ST_SCALE] == pytest.approx(0.8)
    assert snaps[2][L.ST_E_NORM] == pytest.approx((0.2 - 0.5) / 0.8)
    status, _, _ = run(make(), [1, 0.2, 0.2], [1, 1, 0.15])
    assert status == [I, A, V]


def test_violation_in_evaluation_keeps_controller_active_and_counts_entries():
    sp = [1, 0.2, 0.2, 0.2, 0.2, 0.2, 0.2]
    xs = [1, 1, 0.1, 0.1, 0.18, 0.1, 0.19]
    status, _, st = run(make(), sp, xs, learn=False)
    assert status == [I, A, A, A, A, A, A]
    assert st[L.ST_VIOLATIONS] == 2  # entered twice (decisions 2 and 5)
    assert st[L.ST_LOCKED] == 0


def test_lock_released_by_next_setpoint_change():
    status, snaps, _ = run(make(), [0, 1, 1, 0.5], [0, 0.9, 1.5, 1.5])
    assert status == [I, A, V, A]
    assert snaps[3][L.ST_PARADIGM] == L.PARADIGM_DECREASE and snaps[3][L.ST_LOCKED] == 0


def test_disturbance_trigger_scale_and_limit():
    sp = [1, 1, 1, 1, 1]
    xs = [1, 1.04, 1.1, 1.15, 1.25]  # 0.04 < trigger 0.05; 0.1 starts; 0.25 > 0.2 violates
    status, snaps, _ = run(make(), sp, xs)
    assert status == [I, I, A, A, V]
    assert snaps[2][L.ST_PARADIGM] == L.PARADIGM_DISTURBANCE and snaps[2][L.ST_SCALE] == 1.0
    assert snaps[2][L.ST_E_NORM] == pytest.approx(-0.1)
    # an undershoot is a disturbance too
    status, _, _ = run(make(), sp, [1, 0.9, 0.9, 0.9, 0.7])
    assert status == [I, A, A, A, V]


def test_disturbance_scale_floor_and_fixed_mode():
    _, snaps, _ = run(make(), [0.05, 0.05, 0.05], [0.05, 0.05, 0.0])
    assert snaps[2][L.ST_SCALE] == pytest.approx(0.1)  # max(|0.05|, floor 0.1)
    par = make(dist_scale_mode=L.DIST_SCALE_FIXED, scale_floor=0.5)
    status, snaps, _ = run(par, [1, 1, 1], [1, 0.98, 0.9])
    assert status == [I, I, A]  # trigger 0.05 * 0.5 = 0.025 < 0.1; 0.02 is not above it
    assert snaps[2][L.ST_SCALE] == 0.5


def test_settle_needs_consecutive_decisions():
    sp = [0, 1, 1, 1, 1, 1, 1]
    xs = [0, 0.5, 1.0, 1.1, 1.0, 1.0, 1.0]
    status, _, _ = run(make(), sp, xs)
    assert status == [I, A, A, A, A, A, S]


def test_restart_during_transient():
    sp = [0, 1, 1, 0.5, 0.5]
    xs = [0, 0.2, 0.8, 1.0, 0.9]
    status, snaps, st = run(make(), sp, xs)
    assert status == [I, A, A, A, A]
    assert snaps[3][L.ST_PARADIGM] == L.PARADIGM_DECREASE
    assert snaps[3][L.ST_SCALE] == pytest.approx(0.5)
    assert st[L.ST_RESTARTS] == 1 and st[L.ST_TRANSIENTS] == 2
    assert snaps[3][L.ST_TERMINAL_REASON] == L.REASON_RESTARTED


def test_change_below_tolerance_is_ignored():
    par = make(sp_change_tol=1e-3)
    status, _, _ = run(par, [1, 1.0005, 1.0005], [1, 1, 1])
    assert status == [I, I, I]
    status, snaps, _ = run(par, [1, 1.002, 1.002], [1, 1, 1])
    assert status[1] == A and snaps[1][L.ST_SCALE] == pytest.approx(0.002)
    assert snaps[1][L.ST_E_NORM] == pytest.approx(1.0)


def test_predictive_trigger_meets_a_fast_disturbance_in_its_first_sample():
    """Case 4's fault moves i_d 0.21 % in the first 50 us; the measured |e| crosses the
    trigger two samples later. The predicted e = e + t_pred de/dt crosses it at once."""
    sp = [1.0] * 8
    xs = [1.0, 1.0, 1.0, 1.0, 1.0021, 1.0112, 1.0307, 1.0616]  # quiet for 3 decisions first
    status, snaps, _ = run(make(trigger_band=0.025), sp, xs)
    assert status.index(A) == 6  # measured: 3.07 % > 2.5 %
    status, snaps, _ = run(make(trigger_band=0.025, trigger_t_pred_s=16 * T), sp, xs)
    assert status.index(A) == 4  # 0.21 % + 16 T x 0.21 % per T = 3.6 % > 2.5 %
    assert snaps[4][L.ST_PARADIGM] == L.PARADIGM_DISTURBANCE
    assert snaps[4][L.ST_E_NORM] == pytest.approx(-0.0021)  # the reward's e stays the measured one


def test_predictive_trigger_waits_for_quiet_after_a_transient():
    """A ring-down (small e, steep slope) right after a settled transient does not start a
    new one: the predictive trigger arms after settle_count quiet idle decisions."""
    par = make(trigger_band=0.025, trigger_t_pred_s=16 * T, settle_count=3)
    sp = [1.0] * 6
    quiet_then_ring = [1.0, 1.0, 1.0, 1.0, 1.0, 1.003]
    status, _, _ = run(par, sp, quiet_then_ring)
    assert status[-1] == A  # armed after 3 quiet decisions: 0.3 % + 16 x 0.3 % > 2.5 %
    ringing = [1.0, 1.003, 1.0, 1.003, 1.0, 1.003]  # slope every decision: never quiet
    status, _, st = run(par, sp, ringing)
    assert status == [I] * 6 and st[L.ST_QUIET_RUN] == 0
