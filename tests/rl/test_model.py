"""Sparse transition statistics vs a dense-dict twin, eq. 3 backup, pool growth and overflow,
decision matrix, storage round trip and size."""

from collections import defaultdict

import numpy as np
import pytest

from rlspaace.rl.model import backup, decision_matrix, record_transition, successor_lists
from rlspaace.rl.tables import AgentTables
from rlspaace.slots import ERR_NONE, ERR_POOL_FULL

G, S, A = 2, 6, 3


def random_samples(rng, n):
    return [
        (
            int(rng.integers(G)),
            int(rng.integers(3)),
            int(rng.integers(S)),
            int(rng.integers(A)),
            int(rng.integers(S + 1)),
            float(rng.normal()),
        )
        for _ in range(n)
    ]


class DenseTwin:
    def __init__(self):
        self.n = defaultdict(int)
        self.r = defaultdict(float)
        self.succ = defaultdict(lambda: defaultdict(int))

    def add(self, g, p, s, a, s2, r):
        self.n[g, p, s, a] += 1
        self.r[g, p, s, a] += r
        self.succ[g, p, s, a][s2] += 1


def record_all(t, samples):
    for g, p, s, a, s2, r in samples:
        err = record_transition(
            t.n_sa, t.r_sum, t.head, t.succ_state, t.succ_count, t.succ_next, t.pool_used, g, p, s, a, s2, r
        )
        assert err == ERR_NONE


def assert_matches(t, twin):
    for g in range(G):
        for p in range(3):
            for s in range(S):
                for a in range(A):
                    key = (g, p, s, a)
                    assert t.n_sa[key] == twin.n.get(key, 0)
                    assert t.r_sum[key] == pytest.approx(twin.r.get(key, 0.0), abs=1e-12)
                    assert t.successors(*key) == dict(twin.succ.get(key, {}))


def test_counts_match_dense_twin():
    rng = np.random.default_rng(3)
    samples = random_samples(rng, 3000)
    t = AgentTables.allocate(G, S, A, pool_capacity=3000)
    twin = DenseTwin()
    record_all(t, samples)
    for smp in samples:
        twin.add(*smp)
    assert_matches(t, twin)
    # one pool entry per distinct (p, s, a, s') of each agent
    for g in range(G):
        distinct = {(p, s, a, s2) for gg, p, s, a, s2, _ in samples if gg == g}
        assert t.pool_used[g] == len(distinct)


def test_successor_lists_walk_every_list_in_pair_then_list_order():
    """The entries the stored form writes (store.training.agent_records): pairs in row order,
    each pair's list from its head, as a Python walk of the linked lists gives them."""
    rng = np.random.default_rng(5)
    t = AgentTables.allocate(G, S, A, pool_capacity=3000)
    record_all(t, random_samples(rng, 2000))
    for g in range(G):
        for p in range(3):
            want = []
            for s in range(S):
                for a in range(2):  # the first n_a = 2 actions only
                    k = int(t.head[g, p, s, a])
                    while k >= 0:
                        want.append((s, a, k))
                        k = int(t.succ_next[g, k])
            ss, aa, kk = successor_lists(t.head, t.succ_next, g, p, 2)
            assert list(zip(ss.tolist(), aa.tolist(), kk.tolist())) == want and want


def test_backup_is_eq3_on_empirical_model():
    rng = np.random.default_rng(4)
    t = AgentTables.allocate(G, S, A, pool_capacity=2000)
    twin = DenseTwin()
    samples = random_samples(rng, 1500)
    record_all(t, samples)
    for smp in samples:
        twin.add(*smp)
    t.q[...] = rng.normal(size=t.q.shape)
    t.q[:, :, S, :] = 0.0  # terminal row
    gamma, n_a = 0.9, 2  # only the first two actions count in max_a'
    for (g, p, s, a), n in twin.n.items():
        v_next = sum(c * (0.0 if s2 == S else t.q[g, p, s2, :n_a].max()) for s2, c in twin.succ[g, p, s, a].items())
        expected = twin.r[g, p, s, a] / n + gamma * v_next / n
        got = backup(t.q, t.n_sa, t.r_sum, t.head, t.succ_state, t.succ_count, t.succ_next, g, p, s, a, n_a, gamma)
        assert got == pytest.approx(expected, abs=1e-12)
        assert t.q[g, p, s, a] == got
    # a never-visited pair is left alone
    t.n_sa[0, 0, 0, 0] = 0
    before = t.q[0, 0, 0, 0]
    assert (
        backup(t.q, t.n_sa, t.r_sum, t.head, t.succ_state, t.succ_count, t.succ_next, 0, 0, 0, 0, n_a, gamma) == before
    )


def test_pool_growth_preserves_statistics():
    rng = np.random.default_rng(5)
    samples = random_samples(rng, 2000)
    t = AgentTables.allocate(G, S, A, pool_capacity=8)
    twin = DenseTwin()
    for chunk in range(0, len(samples), 100):
        t.ensure_capacity(100)  # as the trainer does between episodes
        record_all(t, samples[chunk : chunk + 100])
        for smp in samples[chunk : chunk + 100]:
            twin.add(*smp)
        assert_matches(t, twin) if chunk in (0, 1900) else None
    assert t.pool_capacity > 8
    assert_matches(t, twin)


def test_pool_full_returns_error_and_writes_nothing():
    t = AgentTables.allocate(1, S, A, pool_capacity=2)
    args = (t.n_sa, t.r_sum, t.head, t.succ_state, t.succ_count, t.succ_next, t.pool_used)
    assert record_transition(*args, 0, 0, 0, 0, 1, -1.0) == ERR_NONE
    assert record_transition(*args, 0, 0, 0, 0, 2, -1.0) == ERR_NONE
    snapshot = [a.copy() for a in args]
    assert record_transition(*args, 0, 0, 0, 0, 3, -1.0) == ERR_POOL_FULL
    assert record_transition(*args, 0, 1, 4, 2, 0, -1.0) == ERR_POOL_FULL
    for before, after in zip(snapshot, args):
        np.testing.assert_array_equal(before, after)
    # a known successor needs no new entry and is still recorded
    assert record_transition(*args, 0, 0, 0, 0, 1, -1.0) == ERR_NONE
    assert t.successors(0, 0, 0, 0) == {1: 2, 2: 1} and t.n_sa[0, 0, 0, 0] == 3


def twin_decision_matrix(q, visited):
    out = []
    for s in range(visited.shape[0]):
        acts = [a for a in range(visited.shape[1]) if visited[s, a]]
        out.append(-1 if not acts else max(acts, key=lambda a: (q[s, a], -a)))
    return np.array(out)


def test_decision_matrix_vs_twin_with_ties():
    rng = np.random.default_rng(6)
    q = rng.integers(-3, 1, size=(41, 7)).astype(float)  # many ties
    visited = rng.random((40, 7)) < 0.4
    np.testing.assert_array_equal(decision_matrix(q, visited), twin_decision_matrix(q, visited))
    visited[:] = False
    assert np.all(decision_matrix(q, visited) == -1)


def test_storage_round_trip_and_paper_size():
    rng = np.random.default_rng(7)
    t = AgentTables.allocate(G, S, A, pool_capacity=64)
    t.ensure_capacity(500)
    record_all(t, random_samples(rng, 500))
    t.q[:, :, :S] = rng.normal(size=(G, 3, S, A))
    d = t.to_dict()
    assert d["succ_state"].shape[1] == t.pool_used.max()  # trimmed
    u = AgentTables.from_dict(d, extra_capacity=10)
    for name in ("q", "n_sa", "r_sum", "head", "pool_used"):
        np.testing.assert_array_equal(getattr(u, name), getattr(t, name))
    for g in range(G):
        for key in [(g, p, s, a) for p in range(3) for s in range(S) for a in range(A)]:
            assert u.successors(*key) == t.successors(*key)
    assert u.free_capacity() >= 10

    # paper grid: 2500 states, 7 actions, one agent; dense part ~1.7 MB, 24 B per pool entry
    big = AgentTables.allocate(1, 2500, 7, pool_capacity=1)
    big.pool_used[0] = 200_000
    big.ensure_capacity(1)
    size = big.check_size()
    assert size < 20 * 2**20
    big.pool_used[0] = 900_000  # 1.68 MB + 21.6 MB
    big.ensure_capacity(1)
    with pytest.raises(ValueError, match="MiB per agent"):
        big.check_size()


def test_from_dict_rejects_inconsistent_arrays():
    d = AgentTables.allocate(1, S, A).to_dict()
    d["n_sa"] = d["n_sa"][:, :, :-1]
    with pytest.raises(ValueError, match="n_sa has shape"):
        AgentTables.from_dict(d)
    with pytest.raises(ValueError, match="missing"):
        AgentTables.from_dict({"q": d["q"]})
