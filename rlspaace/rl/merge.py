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

from rlspaace.rl.model import backup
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
    def between(cls, start: AgentTables, after: AgentTables) -> "EpisodeDelta":
        changed = after.n_sa != start.n_sa
        idx = np.argwhere(changed).astype(np.int64)
        dn = (after.n_sa - start.n_sa)[changed]
        dr = (after.r_sum - start.r_sum)[changed]
        old_k, old_dc, new = [], [], []
        for g in range(start.n_agents):
            u0, u1 = int(start.pool_used[g]), int(after.pool_used[g])
            dc = after.succ_count[g, :u0] - start.succ_count[g, :u0]
            for k in np.nonzero(dc)[0]:
                old_k.append((g, int(k)))
                old_dc.append(int(dc[k]))
            if u1 > u0:
                new.append(_new_entries(after, idx[idx[:, 0] == g], g, u0, u1))
        new_arr = np.concatenate(new) if new else np.zeros((0, 6), dtype=np.int64)
        return cls(pair=idx, dn=dn.astype(np.int64), dr=dr.astype(np.float64),
                   old_k=np.array(old_k, dtype=np.int64).reshape(-1, 2), old_dc=np.array(old_dc, dtype=np.int64),
                   new=new_arr)

    @property
    def decisions(self) -> int:
        return int(self.dn.sum())


def _new_entries(after: AgentTables, pairs: np.ndarray, g: int, u0: int, u1: int) -> np.ndarray:
    """(g, p, s, a, s_next, count) of pool entries u0..u1-1 of agent g, by pool index.

    New entries are prepended, so each changed pair's list starts with its new ones."""
    rows = np.full((u1 - u0, 6), -1, dtype=np.int64)
    for _, p, s, a in pairs:
        k = int(after.head[g, p, s, a])
        while k >= u0:
            rows[k - u0] = (g, p, s, a, after.succ_state[g, k], after.succ_count[g, k])
            k = int(after.succ_next[g, k])
    if np.any(rows[:, 0] < 0):
        raise ValueError(f"agent {g}: new pool entries {u0}..{u1 - 1} are not all reachable from a changed pair")
    return rows


@numba.njit(cache=True)
def _add_successors(head, succ_state, succ_count, succ_next, pool_used, new):
    """Add each (g, p, s, a, s_next, count) row: to its entry if the list has s_next, else
    as a new entry prepended to the list (the order record_transition would give)."""
    for i in range(new.shape[0]):
        g, p, s, a, s_next, c = new[i, 0], new[i, 1], new[i, 2], new[i, 3], new[i, 4], new[i, 5]
        k = head[g, p, s, a]
        while k >= 0:
            if succ_state[g, k] == s_next:
                break
            k = succ_next[g, k]
        if k < 0:
            k = pool_used[g]
            succ_state[g, k] = s_next
            succ_count[g, k] = 0
            succ_next[g, k] = head[g, p, s, a]
            head[g, p, s, a] = k
            pool_used[g] = k + 1
        succ_count[g, k] += c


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
    _add_successors(tables.head, tables.succ_state, tables.succ_count, tables.succ_next, tables.pool_used,
                    np.ascontiguousarray(d.new))


@numba.njit(cache=True)
def _backup_pairs(q, n_sa, r_sum, head, succ_state, succ_count, succ_next, pairs, n_actions, gamma):
    for i in range(pairs.shape[0]):
        g, p, s, a = pairs[i, 0], pairs[i, 1], pairs[i, 2], pairs[i, 3]
        backup(q, n_sa, r_sum, head, succ_state, succ_count, succ_next, g, p, s, a, n_actions[g, p], gamma[g])


def backup_pairs(tables: AgentTables, pairs: np.ndarray, n_actions: np.ndarray, gamma: np.ndarray) -> None:
    """Eq. 3 once at every (g, p, s, a) row of `pairs`, in the given order.

    `n_actions[g, p]` is each paradigm's action count, `gamma[g]` each agent's discount."""
    pairs = np.ascontiguousarray(pairs, dtype=np.int64).reshape(-1, 4)
    _backup_pairs(tables.q, tables.n_sa, tables.r_sum, tables.head, tables.succ_state, tables.succ_count,
                  tables.succ_next, pairs, np.ascontiguousarray(n_actions, dtype=np.int64),
                  np.ascontiguousarray(gamma, dtype=np.float64))


def copy_tables(t: AgentTables) -> AgentTables:
    """An independent copy (same pool capacity)."""
    return AgentTables(*(a.copy() for a in t.arrays()))
