"""Model-based RTDP (record_transition + eq. 3 backup at the visited pair + epsilon-greedy)
on a hand-built stochastic chain converges to the value-iteration solution."""

import numpy as np

from rlspaace.rl.model import backup, choose_action, greedy_visited, record_transition
from rlspaace.rl.tables import AgentTables

S, A, GAMMA = 5, 3, 0.9
TERM = S  # reaching s >= 5 ends the episode


def chain_model():
    """P[s, a, s'] and R[s, a, s'] over s' in 0..S (S = terminal)."""
    P = np.zeros((S, A, S + 1))
    R = np.zeros((S, A, S + 1))
    for s in range(S):
        # walk: +1 w.p. 0.7, stay w.p. 0.3, cost 1
        P[s, 0, min(s + 1, TERM)] += 0.7
        P[s, 0, s] += 0.3
        R[s, 0, :] = -1.0
        # run: +2 w.p. 0.6, back 1 w.p. 0.4, cost 2
        P[s, 1, min(s + 2, TERM)] += 0.6
        P[s, 1, max(s - 1, 0)] += 0.4
        R[s, 1, :] = -2.0
        # wait: stay, cost 0.7
        P[s, 2, s] = 1.0
        R[s, 2, :] = -0.7
    R[:, :, 3] -= 3.0  # landing on state 3 (a pit) costs 3 more: reward depends on s'
    return P, R


def value_iteration(P, R, gamma, tol=1e-13):
    q = np.zeros((S, A))
    while True:
        v = np.append(q.max(axis=1), 0.0)
        q_new = np.einsum("ijk,ijk->ij", P, R) + gamma * P @ v
        if np.max(np.abs(q_new - q)) < tol:
            return q_new
        q = q_new


def run_rtdp(seed, episodes=3000, epsilon=0.5, max_steps=30):
    P, R = chain_model()
    rng = np.random.default_rng(seed)
    t = AgentTables.allocate(1, S, A, pool_capacity=S * A * (S + 1))
    for _ in range(episodes):
        s = int(rng.integers(S))  # exploring starts
        for _ in range(max_steps):  # the step limit is a truncation: no terminal update
            a, _ = choose_action(t.q, t.n_sa, 0, 0, s, A, 0, rng, True, epsilon)
            s2 = int(rng.choice(S + 1, p=P[s, a]))
            err = record_transition(
                t.n_sa,
                t.r_sum,
                t.head,
                t.succ_state,
                t.succ_count,
                t.succ_next,
                t.pool_used,
                0,
                0,
                s,
                a,
                s2,
                R[s, a, s2],
            )
            assert err == 0
            backup(t.q, t.n_sa, t.r_sum, t.head, t.succ_state, t.succ_count, t.succ_next, 0, 0, s, a, A, GAMMA)
            if s2 == TERM:
                break
            s = s2
    return t


def test_rtdp_converges_to_value_iteration():
    P, R = chain_model()
    q_star = value_iteration(P, R, GAMMA)
    t = run_rtdp(seed=11)
    q = t.q[0, 0, :S]
    assert t.n_sa[0, 0].min() > 200  # every pair explored enough for the tolerance below

    # sampling error of the empirical P with >= 200 visits per pair is <= 0.035 per entry
    # and propagates through up to 1/(1 - gamma) = 10 discounted steps; observed errors are
    # 0.06-0.09 over seeds, so 0.25 (about 3x) on |Q| ~ 1.4-8 is safe, while a wrong backup
    # or discount misses by more than 0.5 (see test_wrong_discount_is_detected)
    assert np.max(np.abs(q - q_star)) < 0.25

    # greedy policy is the optimal one wherever the optimal action gap exceeds 2 x 0.1
    gaps = np.sort(q_star, axis=1)
    clear = gaps[:, -1] - gaps[:, -2] > 0.2
    assert clear.sum() >= 2
    greedy = np.array([greedy_visited(t.q, t.n_sa, 0, 0, s, A) for s in range(S)])
    np.testing.assert_array_equal(greedy[clear], q_star.argmax(axis=1)[clear])

    # against VI on the *empirical* model the only error is RTDP's asynchronous lag
    n = t.n_sa[0, 0].astype(float)
    P_hat = np.zeros((S, A, S + 1))
    for s in range(S):
        for a in range(A):
            for s2, c in t.successors(0, 0, s, a).items():
                P_hat[s, a, s2] = c / n[s, a]
    R_hat = (t.r_sum[0, 0] / n)[:, :, None] * np.ones(S + 1)  # mean reward, any s'
    q_hat = value_iteration(P_hat, R_hat, GAMMA)
    assert np.max(np.abs(q - q_hat)) < 0.05


def test_wrong_discount_is_detected():
    """The tolerance above is meaningful: VI with another gamma is far outside it."""
    P, R = chain_model()
    assert np.max(np.abs(value_iteration(P, R, 0.85) - value_iteration(P, R, GAMMA))) > 0.5
