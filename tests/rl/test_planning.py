"""Planning on the learned model (rl.planning): the stated Bellman residual is reached, the
result is the empirical model's value-iteration solution, and it is deterministic."""

import numpy as np

from rlspaace.rl.model import record_transition
from rlspaace.rl.planning import plan
from rlspaace.rl.tables import AgentTables

S, A, GAMMA = 6, 3, 0.99


def random_model(seed, n=4000):
    """Tables holding `n` random transitions of a chain with self-loops (slow to converge)."""
    rng = np.random.default_rng(seed)
    t = AgentTables.allocate(1, S, A, pool_capacity=S * A * (S + 1))
    for _ in range(n):
        s, a = int(rng.integers(S)), int(rng.integers(A))
        s2 = S if rng.random() < 0.05 else int(np.clip(s + rng.integers(-1, 3) * (a != 2), 0, S - 1))
        r = -abs(s2 - 2) - 0.3 * a - (1000.0 if s2 == 5 and a == 1 else 0.0)
        assert (
            record_transition(
                t.n_sa, t.r_sum, t.head, t.succ_state, t.succ_count, t.succ_next, t.pool_used, 0, 0, s, a, s2, r
            )
            == 0
        )
    return t


def model_arrays(t):
    """Empirical P[s, a, s'] and mean R[s, a] of paradigm 0."""
    P = np.zeros((S, A, S + 1))
    for s in range(S):
        for a in range(A):
            for s2, c in t.successors(0, 0, s, a).items():
                P[s, a, s2] = c / t.n_sa[0, 0, s, a]
    return P, t.r_sum[0, 0] / np.maximum(t.n_sa[0, 0], 1)


def bellman_residual(t):
    P, R = model_arrays(t)
    v = np.append(t.q[0, 0, :S].max(axis=1), 0.0)
    return float(np.max(np.abs(R + GAMMA * P @ v - t.q[0, 0, :S])))


def test_plan_reaches_the_stated_residual_and_the_value_iteration_solution():
    t = random_model(1)
    n_actions, gamma = np.array([[A, 0, 0]]), np.array([GAMMA])
    report = plan(t, n_actions, gamma, 1e-8, 100_000)
    assert report[0, 0, 2] <= 1e-8 and report[0, 0, 0] < 100_000
    assert bellman_residual(t) <= GAMMA * 1e-8 * 1.0001 + 1e-12
    P, R = model_arrays(t)
    q = np.zeros((S, A))
    for _ in range(20_000):  # plain value iteration to machine precision
        q = R + GAMMA * P @ np.append(q.max(axis=1), 0.0)
    assert np.allclose(t.q[0, 0, :S], q, atol=1e-5)
    assert np.all(report[0, 1:] == 0)  # paradigms without actions are left alone


def test_plan_is_deterministic_and_a_coarse_residual_stops_earlier():
    a, b, c = random_model(2), random_model(2), random_model(2)
    n_actions, gamma = np.array([[A, 0, 0]]), np.array([GAMMA])
    ra = plan(a, n_actions, gamma, 1e-6, 100_000)
    rb = plan(b, n_actions, gamma, 1e-6, 100_000)
    assert np.array_equal(a.q, b.q) and np.array_equal(ra, rb)
    rc = plan(c, n_actions, gamma, 1e-1, 100_000)
    assert rc[0, 0, 0] < ra[0, 0, 0] and rc[0, 0, 2] <= 1e-1
    capped = random_model(2)
    rcap = plan(capped, n_actions, gamma, 1e-12, 3)
    assert rcap[0, 0, 0] == 3 and rcap[0, 0, 2] > 1e-12  # the cap is reported, not hidden


def test_an_unvisited_action_keeps_its_optimistic_zero():
    t = random_model(3, n=8)
    unvisited = t.n_sa[0, 0] == 0
    plan(t, np.array([[A, 0, 0]]), np.array([GAMMA]), 1e-6, 10_000)
    assert unvisited.any() and np.all(t.q[0, 0, :S][unvisited] == 0.0)


def reference_plan(t, n_a, gamma, residual, max_sweeps):
    """The worklist Gauss-Seidel of rl.planning written with model.backup on the linked
    successor lists, in plain Python (the planner before its successor arrays)."""
    from rlspaace.rl.model import backup, state_value

    preds = {s: [] for s in range(S)}
    for s in range(S):
        for a in range(n_a):
            for s2 in t.successors(0, 0, s, a):
                if s2 < S:
                    preds[s2].append(s)
    dirty = [bool(t.n_sa[0, 0, s, :n_a].any()) for s in range(S)]
    nxt, pending = [False] * S, [0.0] * S
    for _ in range(max_sweeps):
        moved = False
        for s in range(S):
            if not dirty[s]:
                continue
            dirty[s] = False
            v0 = state_value(t.q, 0, 0, s, n_a)
            for a in range(n_a):
                if t.n_sa[0, 0, s, a] > 0:
                    arrays = (t.q, t.n_sa, t.r_sum, t.head, t.succ_state, t.succ_count, t.succ_next)
                    backup(*arrays, 0, 0, s, a, n_a, gamma)
            pending[s] += abs(state_value(t.q, 0, 0, s, n_a) - v0)
            if pending[s] > residual:
                pending[s], moved = 0.0, True
                for s0 in preds[s]:
                    if s0 > s:
                        dirty[s0] = True
                    else:
                        nxt[s0] = True
        if not moved:
            break
        dirty = [d or x for d, x in zip(dirty, nxt)]
        nxt = [False] * S


def test_plan_gives_the_bits_of_backups_on_the_successor_lists():
    """The planner's successor arrays and value copies change no bit: its Q equals that of
    the same sweeps done with model.backup, cold and warm-started."""
    for seed in (2, 3):
        t = random_model(seed)
        ref = AgentTables.from_dict(t.to_dict())
        plan(t, np.array([[A, 0, 0]]), np.array([GAMMA]), 1e-6, 100_000)
        reference_plan(ref, A, GAMMA, 1e-6, 100_000)
        assert np.array_equal(t.q.view(np.int64), ref.q.view(np.int64))
        t.q[...] *= 1.01  # a warm start away from the solution, as after a round's new data
        ref.q[...] = t.q
        plan(t, np.array([[A, 0, 0]]), np.array([GAMMA]), 1e-6, 100_000)
        reference_plan(ref, A, GAMMA, 1e-6, 100_000)
        assert np.array_equal(t.q.view(np.int64), ref.q.view(np.int64))
