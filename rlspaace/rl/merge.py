"""Exact merge of RTDP model statistics (counts N(s, a), N(s, a, s'), reward sums) between
tables, and the eq. 3 backup of a set of pairs: the driver side of parallel training.

An episode runs on its own copy of the round's start tables; `EpisodeDelta.between(start,
after)` is what the episode added: visits and reward sums per pair, and per successor the
count it added (existing pool entries by index, new ones with their pair, in arrival
order). `merge_delta` adds one delta to the driver's tables. Counts are integers, so the
merged counts are exactly those of one table that recorded every transition; a reward sum
grows by the episode's difference `after - start`, added in episode order.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from rlspaace.rl.model import backup, successor_entry
from rlspaace.rl.tables import AgentTables


@dataclass(frozen=True)
class EpisodeDelta:
    """What one episode added to its start tables (all arrays 1-D, one row per item)."""

    pair: np.ndarray  # int64[n, 4]: (g, p, s, a) of every pair whose N(s, a) grew
    dn: np.ndarray  # int64[n]: visits added
    dr: np.ndarray  # float64[n]: reward sum added (after - start)
    old_k: np.ndarray  # int64[m, 2]: (g, pool index) of existing successor entries that grew
    old_dc: np.ndarray  # int64[m]
    new: np.ndarray  # int64[k, 6]: (g, p, s, a, s_next, count) of new successor entries, arrival order

    @classmethod
    def between(cls, start: AgentTables, after: AgentTables) -> EpisodeDelta:
        n0, n1 = start.n_sa.ravel(), after.n_sa.ravel()
        flat = np.flatnonzero(n1 != n0)
        pair = np.stack(np.unravel_index(flat, start.n_sa.shape), axis=1).astype(np.int64).reshape(-1, 4)
        r0, r1 = start.r_sum.ravel(), after.r_sum.ravel()
        old_k, old_dc = [], []
        for g in range(start.n_agents):
            u0 = int(start.pool_used[g])
            c0, c1 = start.succ_count[g, :u0], after.succ_count[g, :u0]
            k = np.flatnonzero(c1 != c0)
            old_k.append(np.stack([np.full(len(k), g), k], axis=1))
            old_dc.append(c1[k] - c0[k])
        new, complete = _new_rows(
            pair, start.pool_used, after.pool_used, after.head, after.succ_state, after.succ_count, after.succ_next
        )
        if not complete:
            raise ValueError("new pool entries are not all reachable from a changed pair")
        return cls(
            pair=pair,
            dn=(n1[flat] - n0[flat]).astype(np.int64),
            dr=(r1[flat] - r0[flat]).astype(np.float64),
            old_k=np.concatenate(old_k).astype(np.int64).reshape(-1, 2),
            old_dc=np.concatenate(old_dc).astype(np.int64),
            new=new,
        )

    @property
    def decisions(self) -> int:
        return int(self.dn.sum())


@numba.njit(cache=True)
def _new_rows(pair, pu0, pu1, head, succ_state, succ_count, succ_next):
    """(g, p, s, a, s_next, count) of the pool entries pu0[g]..pu1[g]-1 of every agent, by
    (agent, pool index), and whether every one was reached from a changed pair.

    New entries are prepended, so each changed pair's list starts with its new ones."""
    G = pu0.shape[0]
    offset = np.zeros(G + 1, dtype=np.int64)
    for g in range(G):
        offset[g + 1] = offset[g] + pu1[g] - pu0[g]
    new = np.full((offset[G], 6), -1, dtype=np.int64)
    for i in range(pair.shape[0]):
        g, p, s, a = pair[i, 0], pair[i, 1], pair[i, 2], pair[i, 3]
        k = head[g, p, s, a]
        while k >= pu0[g]:
            r = offset[g] + k - pu0[g]
            new[r, 0], new[r, 1], new[r, 2], new[r, 3] = g, p, s, a
            new[r, 4], new[r, 5] = succ_state[g, k], succ_count[g, k]
            k = succ_next[g, k]
    complete = True
    for r in range(offset[G]):
        if new[r, 0] < 0:
            complete = False
    return new, complete


@numba.njit(cache=True)
def _add_successors(head, succ_state, succ_count, succ_next, pool_used, new):
    """Add each (g, p, s, a, s_next, count) row to its successor entry (found or prepended,
    as record_transition does). False if a pool filled up (the caller ensured room)."""
    for i in range(new.shape[0]):
        g, p, s, a, s_next, c = new[i, 0], new[i, 1], new[i, 2], new[i, 3], new[i, 4], new[i, 5]
        k = successor_entry(head, succ_state, succ_count, succ_next, pool_used, g, p, s, a, s_next)
        if k < 0:
            return False
        succ_count[g, k] += c
    return True


def merge_delta(tables: AgentTables, d: EpisodeDelta) -> None:
    """Add one episode's statistics to `tables` (whose pool entries below the episode's
    start `pool_used` are those the episode started from)."""
    free = np.zeros(tables.n_agents, dtype=np.int64)
    np.add.at(free, d.new[:, 0], 1)
    if free.size and free.max() > 0:
        tables.ensure_capacity(int(free.max()))
    if d.pair.size:
        g, p, s, a = d.pair.T
        tables.n_sa[g, p, s, a] += d.dn
        tables.r_sum[g, p, s, a] += d.dr
    if d.old_k.size:
        tables.succ_count[d.old_k[:, 0], d.old_k[:, 1]] += d.old_dc
    if not _add_successors(
        tables.head,
        tables.succ_state,
        tables.succ_count,
        tables.succ_next,
        tables.pool_used,
        np.ascontiguousarray(d.new),
    ):
        raise RuntimeError("successor pool full while merging, after ensure_capacity")


@numba.njit(cache=True)
def _backup_pairs(q, n_sa, r_sum, head, succ_state, succ_count, succ_next, pairs, n_actions, gamma):
    for i in range(pairs.shape[0]):
        g, p, s, a = pairs[i, 0], pairs[i, 1], pairs[i, 2], pairs[i, 3]
        backup(q, n_sa, r_sum, head, succ_state, succ_count, succ_next, g, p, s, a, n_actions[g, p], gamma[g])


def backup_pairs(tables: AgentTables, pairs: np.ndarray, n_actions: np.ndarray, gamma: np.ndarray) -> None:
    """Eq. 3 once at every (g, p, s, a) row of `pairs`, in the given order.

    `n_actions[g, p]` is each paradigm's action count, `gamma[g]` each agent's discount."""
    pairs = np.ascontiguousarray(pairs, dtype=np.int64).reshape(-1, 4)
    _backup_pairs(
        tables.q,
        tables.n_sa,
        tables.r_sum,
        tables.head,
        tables.succ_state,
        tables.succ_count,
        tables.succ_next,
        pairs,
        np.ascontiguousarray(n_actions, dtype=np.int64),
        np.ascontiguousarray(gamma, dtype=np.float64),
    )


def copy_tables(t: AgentTables, out: AgentTables | None = None) -> AgentTables:
    """An independent copy of `t` (same pool capacity): into `out` if its shapes fit
    (an episode's scratch, reused to spare the allocation), else new arrays."""
    if out is not None and same_shapes(out, t):
        for o, a in zip(out.arrays(), t.arrays()):
            np.copyto(o, a)
        return out
    return AgentTables(*(a.copy() for a in t.arrays()))


def same_shapes(a: AgentTables, b: AgentTables) -> bool:
    """True if every array of `a` has the shape of `b`'s (one can be copied into the other)."""
    return all(x.shape == y.shape for x, y in zip(a.arrays(), b.arrays()))


def unique_pairs(pairs: list, shape: tuple) -> np.ndarray:
    """The distinct (g, p, s, a) rows of the int64[n, 4] arrays `pairs`, ascending, for
    tables of n_sa shape `shape` (np.unique on flat indices: the rows' lexicographic order)."""
    if not pairs:
        return np.zeros((0, 4), dtype=np.int64)
    rows = np.concatenate(pairs).reshape(-1, 4)
    flat = np.unique(np.ravel_multi_index(tuple(rows.T), shape))
    return np.stack(np.unravel_index(flat, shape), axis=1).astype(np.int64)


#: EpisodeDelta fields, their dtypes and row shapes (for packing)
_DELTA_FIELDS = (
    ("pair", np.int64, (4,)),
    ("dn", np.int64, ()),
    ("dr", np.float64, ()),
    ("old_k", np.int64, (2,)),
    ("old_dc", np.int64, ()),
    ("new", np.int64, (6,)),
)


@dataclass(frozen=True)
class PackedDeltas:
    """Episode deltas as one array per field (rows of every delta in order) and their row
    counts: cheap to send (a few large buffers instead of six small arrays per episode)."""

    arrays: tuple  # one array per EpisodeDelta field, the deltas' rows concatenated
    counts: np.ndarray  # int64[n_deltas, 6]: rows of each delta in each field

    def __len__(self) -> int:
        return int(self.counts.shape[0])


def pack_deltas(deltas: list) -> PackedDeltas:
    """The deltas in order, as PackedDeltas."""
    counts = np.array([[len(getattr(d, f)) for f, _, _ in _DELTA_FIELDS] for d in deltas], dtype=np.int64).reshape(
        -1, len(_DELTA_FIELDS)
    )
    arrays = tuple(
        np.concatenate([getattr(d, f) for d in deltas]) if deltas else np.zeros((0,) + shape, dtype)
        for f, dtype, shape in _DELTA_FIELDS
    )
    return PackedDeltas(arrays, counts)


def unpack_deltas(p: PackedDeltas) -> list:
    """The EpisodeDelta list of `p`, as views of fresh copies of its arrays (arrays that
    arrive over the network may be unaligned views of the message, and numba compiles a
    second, slower variant of every kernel for unaligned arrays)."""
    arrays = [np.array(a, dtype=dtype).reshape((-1,) + shape) for a, (_, dtype, shape) in zip(p.arrays, _DELTA_FIELDS)]
    ends = np.cumsum(p.counts, axis=0)
    out = []
    for i in range(len(p)):
        parts = [a[e - c : e] for a, e, c in zip(arrays, ends[i], p.counts[i])]
        out.append(EpisodeDelta(*parts))
    return out
