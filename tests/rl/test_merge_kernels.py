"""The compiled episode delta, the flat-index pair set and the reused copy against plain
numpy references, on random tables with several agents and grown pools."""

import numpy as np
import pytest

from rlspaace.rl.merge import (
    EpisodeDelta,
    copy_tables,
    merge_delta,
    pack_deltas,
    same_shapes,
    unique_pairs,
    unpack_deltas,
)
from rlspaace.rl.model import record_transition
from rlspaace.rl.tables import AgentTables

G, S, A = 2, 8, 3  # small, so transitions repeat (existing entries grow)


def record_random(t: AgentTables, rng, n: int) -> None:
    """n random transitions with rewards, recorded as the kernel records them."""
    for _ in range(n):
        g, p, s, a, s2 = rng.integers(G), rng.integers(3), rng.integers(S), rng.integers(A), rng.integers(S + 1)
        record_transition(
            t.n_sa,
            t.r_sum,
            t.head,
            t.succ_state,
            t.succ_count,
            t.succ_next,
            t.pool_used,
            g,
            p,
            s,
            a,
            s2,
            -float(rng.random()),
        )


def reference_delta(start: AgentTables, after: AgentTables) -> dict:
    """What an episode added, by plain numpy and Python loops (the definition)."""
    changed = after.n_sa != start.n_sa
    pair = np.argwhere(changed)
    old = [
        (g, k, after.succ_count[g, k] - start.succ_count[g, k])
        for g in range(G)
        for k in range(start.pool_used[g])
        if after.succ_count[g, k] != start.succ_count[g, k]
    ]
    new = []
    for g in range(G):
        rows = {}
        for _, p, s, a in pair[pair[:, 0] == g]:
            k = after.head[g, p, s, a]
            while k >= start.pool_used[g]:
                rows[k] = (g, p, s, a, after.succ_state[g, k], after.succ_count[g, k])
                k = after.succ_next[g, k]
        new += [rows[k] for k in sorted(rows)]
    return {
        "pair": pair,
        "dn": (after.n_sa - start.n_sa)[changed],
        "dr": (after.r_sum - start.r_sum)[changed],
        "old_k": np.array([o[:2] for o in old]).reshape(-1, 2),
        "old_dc": np.array([o[2] for o in old]),
        "new": np.array(new).reshape(-1, 6),
    }


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_compiled_delta_equals_the_reference_and_merges_to_the_episode_tables(seed):
    rng = np.random.default_rng(seed)
    start = AgentTables.allocate(G, S, A, pool_capacity=64)
    start.ensure_capacity(400)
    record_random(start, rng, 300)
    after = copy_tables(start)
    record_random(after, rng, 200)
    d = EpisodeDelta.between(start, after)
    ref = reference_delta(start, after)
    assert len(d.pair) > 0 and len(d.old_k) > 0 and len(d.new) > 0  # every part is exercised
    for k, v in ref.items():
        np.testing.assert_array_equal(getattr(d, k), v, err_msg=k)
    merged = copy_tables(start)
    merge_delta(merged, d)
    assert merged.n_sa.sum() == after.n_sa.sum()
    np.testing.assert_array_equal(merged.r_sum, start.r_sum + (after.r_sum - start.r_sum))
    for g in range(G):
        for p, s, a in zip(*np.nonzero(after.n_sa[g])):
            assert merged.successors(g, p, s, a) == after.successors(g, p, s, a)


def test_delta_refuses_new_entries_no_changed_pair_reaches():
    start = AgentTables.allocate(G, S, A, pool_capacity=64)
    after = copy_tables(start)
    after.pool_used[0] = 1  # an entry appeared but no pair's list leads to it
    with pytest.raises(ValueError, match="not all reachable"):
        EpisodeDelta.between(start, after)


def test_unique_pairs_are_numpy_unique_rows_ascending():
    rng = np.random.default_rng(5)
    shape = (G, 3, S, A)
    parts = [np.stack([rng.integers(n, size=30) for n in shape], axis=1) for _ in range(4)]
    np.testing.assert_array_equal(unique_pairs(parts, shape), np.unique(np.concatenate(parts), axis=0))
    assert unique_pairs([], shape).shape == (0, 4)


def test_copy_into_a_fitting_buffer_reuses_it_and_a_grown_pool_gets_new_arrays():
    rng = np.random.default_rng(7)
    t = AgentTables.allocate(G, S, A, pool_capacity=64)
    t.ensure_capacity(100)
    record_random(t, rng, 50)
    buf = AgentTables.allocate(G, S, A, pool_capacity=t.pool_capacity)
    got = copy_tables(t, buf)
    assert got is buf and all(np.array_equal(x, y) for x, y in zip(got.arrays(), t.arrays()))
    t.ensure_capacity(10 * t.pool_capacity)
    assert not same_shapes(buf, t)
    other = copy_tables(t, buf)
    assert other is not buf and same_shapes(other, t)


def test_packed_deltas_unpack_to_the_same_deltas_with_aligned_fresh_arrays():
    rng = np.random.default_rng(11)
    start = AgentTables.allocate(G, S, A, pool_capacity=64)
    start.ensure_capacity(400)
    deltas = []
    for n in (40, 0, 25):  # an episode that added nothing in the middle
        after = copy_tables(start)
        record_random(after, rng, n)
        deltas.append(EpisodeDelta.between(start, after))
    packed = pack_deltas(deltas)
    assert len(packed) == 3 and len(pack_deltas([])) == 0 and unpack_deltas(pack_deltas([])) == []

    # as over the network: each array an unaligned view of a byte buffer
    def unaligned(a):
        raw = np.empty(a.nbytes + 1, dtype=np.uint8)[1:]
        raw[:] = np.frombuffer(a.tobytes(), dtype=np.uint8)
        return raw.view(a.dtype).reshape(a.shape)

    wire = type(packed)(tuple(unaligned(a) for a in packed.arrays), packed.counts)
    assert not wire.arrays[0].flags.aligned
    for d, got in zip(deltas, unpack_deltas(wire)):
        for f in ("pair", "dn", "dr", "old_k", "old_dc", "new"):
            np.testing.assert_array_equal(getattr(got, f), getattr(d, f), err_msg=f)
            assert getattr(got, f).flags.aligned and getattr(got, f).dtype == getattr(d, f).dtype
