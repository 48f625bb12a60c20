"""decide() for RL-SPAACE: reward/model bookkeeping vs a twin, greedy mode leaves tables and
rng alone, errors are reported not raised, determinism."""

import numpy as np
import pytest

from rlspaace import slots as L
from rlspaace.control.supplementary import AgentTables, decide, end_run
from rlspaace.rl.discretise import state_index
from tests.rows import row

T = 1e-3


def par_rl(**kw):
    base = dict(
        comm_interval_s=T, settle_count=3, n_e=5, n_de=4, e_range=((-1, 1),) * 3, de_range_per_s=((-500, 500),) * 3
    )
    base.update(kw)
    return row("rl_spaace", **base)


def trace():
    sp = [0.0] * 3 + [1.0] * 12
    xs = [0.0, 0.0, 0.0, 0.0, 0.3, 0.7, 1.0, 1.15, 1.1, 1.0, 0.97, 1.0, 1.005, 0.999, 1.0]
    return sp, xs


def test_rewards_and_model_match_twin():
    par = par_rl()
    st = L.new_state()
    t = AgentTables.allocate(1, L.n_states(par), L.n_actions_max(par), 64)
    rng = np.random.default_rng(0)
    sp, xs = trace()
    m_inc = L.m_values(par, L.PARADIGM_INCREASE)
    issued, records = [], []
    for k, (x_sp, x) in enumerate(zip(sp, xs)):
        issued.append(decide(par, st, *t.arrays(), x_sp, x, k * T, rng, True, 0.5))
        records.append(st.copy())
    end_run(st)

    # twin: the transient starts at k = 3 (scale 1) and settles at k = 13 (3 in-band)
    lam, S = 0.1, L.n_states(par)
    exp_ret, trans, m_prev = 0.0, [], 0.0
    pend = None
    for k in range(3, 14):
        e = (1.0 - xs[k]) / 1.0
        de = -(xs[k] - xs[k - 1]) / T
        s = state_index(e, de, -1, 1, -500, 500, 5, 4)
        terminal = k == 13
        if pend is not None:
            ps, pa, dm = pend
            r = -abs(e) - lam * dm
            exp_ret += r
            trans.append((ps, pa, S if terminal else s, r))
        if terminal:
            break
        a = int(records[k][L.ST_PEND_ACTION])
        assert records[k][L.ST_STATE] == s
        assert issued[k] == pytest.approx((1 - m_inc[a]) * 1.0)
        pend = (s, a, abs(m_inc[a] - m_prev))
        m_prev = m_inc[a]
    assert issued[:3] == [0.0, 0.0, 0.0] and issued[13:] == [1.0, 1.0]
    assert st[L.ST_RETURN] == pytest.approx(exp_ret, abs=1e-12)
    assert st[L.ST_TERMINAL_REASON] == L.REASON_SETTLED and st[L.ST_DECISIONS] == 10
    assert st[L.ST_N_UPDATES] == len(trans) == 10

    n = np.zeros_like(t.n_sa[0, 0])
    r_sum = np.zeros_like(t.r_sum[0, 0])
    for ps, pa, _s2, r in trans:
        n[ps, pa] += 1
        r_sum[ps, pa] += r
    np.testing.assert_array_equal(t.n_sa[0, 0], n)
    np.testing.assert_allclose(t.r_sum[0, 0], r_sum, atol=1e-12)
    assert t.n_sa[0, 1:].sum() == 0  # other paradigms untouched
    assert S in t.successors(0, 0, trans[-1][0], trans[-1][1])  # settled -> terminal


def test_violation_is_terminal_with_penalty_while_learning():
    par = par_rl()
    st = L.new_state()
    t = AgentTables.allocate(1, L.n_states(par), L.n_actions_max(par), 64)
    rng = np.random.default_rng(1)
    for k, (x_sp, x) in enumerate([(0, 0), (1, 0), (1, 0.8), (1, 1.3), (1, 1.3), (1, 1.0)]):
        decide(par, st, *t.arrays(), float(x_sp), x, k * T, rng, True, 0.0)
    assert st[L.ST_TERMINAL_REASON] == L.REASON_VIOLATION and st[L.ST_LOCKED] == 1
    assert st[L.ST_N_UPDATES] == 2 and st[L.ST_DECISIONS] == 2
    assert st[L.ST_RETURN] == pytest.approx(-0.2 - 0.0 - 1000.0)  # eps 0: greedy a=0, m=0
    S = L.n_states(par)
    assert t.q[0, 0].min() == pytest.approx(-1000.0)  # r + gamma * V(terminal) = -1000
    assert t.successors(0, 0, int(st[L.ST_PEND_STATE]), 0) == {S: 1}


def test_greedy_mode_touches_neither_tables_nor_rng():
    par = par_rl()
    t = AgentTables.allocate(1, L.n_states(par), L.n_actions_max(par), 256)
    rng = np.random.default_rng(2)
    sp, xs = trace()
    for _ in range(5):
        st = L.new_state()
        for k, (x_sp, x) in enumerate(zip(sp, xs)):
            decide(par, st, *t.arrays(), x_sp, x, k * T, rng, True, 0.5)
    before = [a.copy() for a in t.arrays()]
    rng_state = rng.bit_generator.state
    st = L.new_state()
    out = [decide(par, st, *t.arrays(), x_sp, x, k * T, rng, False, 0.9) for k, (x_sp, x) in enumerate(zip(sp, xs))]
    for b, a in zip(before, t.arrays()):
        np.testing.assert_array_equal(b, a)
    assert rng.bit_generator.state == rng_state
    assert st[L.ST_EXPLORATORY] == 0
    # each issued set point is the greedy-visited action (default m = 0 when unvisited)
    assert all(np.isfinite(out))


def test_errors_are_reported_not_raised():
    par = par_rl()
    rng = np.random.default_rng(0)
    small = AgentTables.allocate(1, 3, 7)  # wrong state count
    st = L.new_state()
    assert decide(par, st, *small.arrays(), 0.0, 0.0, 0.0, rng, True, 0.1) == 0.0
    assert decide(par, st, *small.arrays(), 1.0, 0.0, T, rng, True, 0.1) == 1.0
    assert st[L.ST_ERROR] == L.ERR_TABLE_SHAPE
    st = L.new_state()
    t = AgentTables.allocate(1, L.n_states(par), 7)
    assert decide(par, st, *t.arrays(), 1.0, float("nan"), 0.0, rng, True, 0.1) == 1.0
    assert st[L.ST_ERROR] == L.ERR_NONFINITE
    # pool overflow: error code, set point still issued
    t = AgentTables.allocate(1, L.n_states(par), 7, pool_capacity=1)
    st = L.new_state()
    sp, xs = trace()
    for k, (x_sp, x) in enumerate(zip(sp, xs)):
        assert np.isfinite(decide(par, st, *t.arrays(), x_sp, x, k * T, rng, True, 1.0))
    assert st[L.ST_ERROR] == L.ERR_POOL_FULL and t.pool_used[0] == 1


def test_end_run_marks_truncation():
    par = par_rl()
    st = L.new_state()
    t = AgentTables.allocate(1, L.n_states(par), 7)
    rng = np.random.default_rng(0)
    for k, (x_sp, x) in enumerate([(0, 0), (1, 0), (1, 0.5)]):
        decide(par, st, *t.arrays(), float(x_sp), x, k * T, rng, True, 0.0)
    n_before = t.n_sa.sum()
    end_run(st)
    assert st[L.ST_TERMINAL_REASON] == L.REASON_TRUNCATED
    assert t.n_sa.sum() == n_before  # no terminal transition recorded for a time-out


@pytest.mark.parametrize("of_scale, expected", [(False, (1 + 0.875) * 0.2), (True, 0.2 + 0.875 * 0.8)])
def test_action_reference_setpoint_is_eq1_and_scale_is_in_step_units(of_scale, expected):
    # a greedy decrease table that always picks m = 0.875 (index 2 of linspace(0, 1.75, 5))
    par = par_rl(action_of_scale=(False, of_scale, False))
    t = AgentTables.allocate(1, L.n_states(par), L.n_actions_max(par), 64)
    t.n_sa[0, L.PARADIGM_DECREASE, :, :5] = 1
    t.q[0, L.PARADIGM_DECREASE, :, :5] = -1.0
    t.q[0, L.PARADIGM_DECREASE, :, 2] = 0.0
    st = L.new_state()
    rng = np.random.default_rng(3)
    decide(par, st, *t.arrays(), 1.0, 1.0, 0.0, rng, False, 0.0)
    out = decide(par, st, *t.arrays(), 0.2, 1.0, T, rng, False, 0.0)  # step 1.0 -> 0.2 pu
    assert st[L.ST_PARADIGM] == L.PARADIGM_DECREASE and st[L.ST_SCALE] == pytest.approx(0.8)
    assert out == pytest.approx(expected, rel=1e-12)


def test_disturbance_state_and_pass_through_use_the_predicted_error():
    """With trigger_t_pred_s the disturbance agent sees e + t_pred de/dt: the first sample of
    a fast rise is out of the settle band (it acts there) and lands in the predicted e's bin,
    while the reward stays on the measured e."""
    t_pred = 32 * T
    par = par_rl(trigger_band=0.025, trigger_t_pred_s=t_pred, n_e=20, e_range=((-0.5, 0.5),) * 3)
    st = L.new_state()
    t = AgentTables.allocate(1, L.n_states(par), L.n_actions_max(par), 64)
    xs = [1.0] * 5 + [1.0021, 1.0112]
    for k, x in enumerate(xs):
        out = decide(par, st, *t.arrays(), 1.0, x, k * T, np.random.default_rng(1), False, 0.0)
        if k == 5:
            e, de = -0.0021, -0.0021 / T
            assert st[L.ST_E_NORM] == pytest.approx(e)
            assert st[L.ST_STATE] == state_index(e + t_pred * de, de, -0.5, 0.5, -500, 500, 20, 4)
            assert st[L.ST_STATE] != state_index(e, de, -0.5, 0.5, -500, 500, 20, 4)
            assert st[L.ST_DECISIONS] == 1  # acted: |e| = 0.21 % alone is inside the 2 % band
    assert out == pytest.approx(1.0)  # greedy in never-visited states: the m = 0 action
    par0 = par_rl(trigger_band=0.025, n_e=20, e_range=((-0.5, 0.5),) * 3)
    st = L.new_state()
    for k, x in enumerate(xs):
        decide(par0, st, *t.arrays(), 1.0, x, k * T, np.random.default_rng(1), False, 0.0)
    assert st[L.ST_TRANSIENTS] == 0  # measured trigger: 1.12 % is still below 2.5 %


def test_onset_state_is_the_first_disturbance_decision_only():
    """With onset_state the decision at which the disturbance trigger fires is in state n_e * n_de
    (one past the bins; the terminal state moves to n_e * n_de + 1), the later ones in their
    (e, de/dt) bins; the onset's transition is learned like any other. Off: the bins' state."""
    t_pred = 32 * T
    kw = dict(trigger_band=0.025, trigger_t_pred_s=t_pred, n_e=20, e_range=((-0.5, 0.5),) * 3)
    xs = [1.0] * 5 + [1.0021, 1.0112, 1.0307, 1.0616]
    for onset in (True, False):
        par = par_rl(onset_state=onset, **kw)
        n_grid = 20 * 4
        assert L.n_states(par) == n_grid + onset
        st = L.new_state()
        t = AgentTables.allocate(1, L.n_states(par), L.n_actions_max(par), 64)
        states = []
        for k, x in enumerate(xs):
            decide(par, st, *t.arrays(), 1.0, x, k * T, np.random.default_rng(1), True, 0.3)
            states.append(int(st[L.ST_STATE]))
        e = [1.0 - x for x in xs]
        grid = [
            state_index(e[k] - t_pred * (e[k - 1] - e[k]) / T, -(e[k - 1] - e[k]) / T, -0.5, 0.5, -500, 500, 20, 4)
            for k in range(5, len(xs))
        ]
        assert states[:5] == [-1] * 5  # idle before the trigger
        assert states[5:] == ([n_grid] if onset else grid[:1]) + grid[1:]
        assert all(s < n_grid for s in grid)
        if onset:  # learned once, its successor the next decision's bin
            d = L.PARADIGM_DISTURBANCE
            assert t.n_sa[0, d, n_grid].sum() == 1
            a = int(np.flatnonzero(t.n_sa[0, d, n_grid])[0])
            assert t.successors(0, d, n_grid, a) == {grid[1]: 1}
    # the tables of the bins alone do not fit an onset row: refused, x_sp passed through
    par = par_rl(onset_state=True, **kw)
    st = L.new_state()
    t = AgentTables.allocate(1, 20 * 4, L.n_actions_max(par), 64)
    for k, x in enumerate(xs):
        out = decide(par, st, *t.arrays(), 1.0, x, k * T, np.random.default_rng(1), True, 0.3)
    assert st[L.ST_ERROR] == L.ERR_TABLE_SHAPE and out == 1.0
