"""Planning on the learned model: eq. 3 over every known pair until a stated Bellman residual.

The model (counts N(s, a, s') and reward sums, rlspaace.rl.model) is exact and small, so
between training rounds the trainer can solve it instead of backing up only the pairs a
round visited. `plan` runs Gauss-Seidel sweeps of eq. 3 with a worklist (prioritised by
state order, not by magnitude, so the result is deterministic): the first sweep backs up
every visited pair of every (agent, paradigm); later sweeps only the pairs with a
successor whose value moved by more than `residual`. It stops when no state value moved by
more than `residual` in a sweep, so every pair's Bellman residual is then at most
gamma * residual, or after `max_sweeps` sweeps (reported).

State values are max_a Q(s, a) over all of a paradigm's actions, as in `backup` (an untried
action keeps its optimistic Q = 0): planning never changes which actions RTDP explores.
"""

from __future__ import annotations

import numba
import numpy as np

from rlspaace.rl.model import state_value


@numba.njit(cache=True)
def _predecessors(n_sa, head, succ_state, succ_next, g, p, n_a):
    """CSR of the pairs leading to each state of (g, p): ptr int64[S+1], pair s*A + a."""
    n_s = n_sa.shape[2]
    width = n_sa.shape[3]
    count = np.zeros(n_s + 1, dtype=np.int64)
    for s in range(n_s):
        for a in range(n_a):
            k = head[g, p, s, a]
            while k >= 0:
                sn = succ_state[g, k]
                if sn < n_s:
                    count[sn + 1] += 1
                k = succ_next[g, k]
    for s in range(n_s):
        count[s + 1] += count[s]
    ptr = count.copy()
    fill = count[:n_s].copy()
    pairs = np.empty(ptr[n_s], dtype=np.int64)
    for s in range(n_s):
        for a in range(n_a):
            k = head[g, p, s, a]
            while k >= 0:
                sn = succ_state[g, k]
                if sn < n_s:
                    pairs[fill[sn]] = s * width + a
                    fill[sn] += 1
                k = succ_next[g, k]
    return ptr, pairs


@numba.njit(cache=True)
def _successors(n_sa, head, succ_state, succ_count, succ_next, g, p, n_a):
    """The successor lists of (g, p) as CSR in list order: ptr int64[S*n_a+1] (pair s*n_a + a),
    successor states int64 and counts float64 (a count times a value is the same product
    whether the count is converted here or in `backup`)."""
    n_s = n_sa.shape[2]
    ptr = np.zeros(n_s * n_a + 1, dtype=np.int64)
    for s in range(n_s):
        for a in range(n_a):
            c = 0
            k = head[g, p, s, a]
            while k >= 0:
                c += 1
                k = succ_next[g, k]
            ptr[s * n_a + a + 1] = ptr[s * n_a + a] + c
    nxt = np.empty(ptr[-1], dtype=np.int64)
    cnt = np.empty(ptr[-1], dtype=np.float64)
    for s in range(n_s):
        for a in range(n_a):
            j = ptr[s * n_a + a]
            k = head[g, p, s, a]
            while k >= 0:
                nxt[j] = succ_state[g, k]
                cnt[j] = succ_count[g, k]
                j += 1
                k = succ_next[g, k]
    return ptr, nxt, cnt


@numba.njit(cache=True)
def _plan_one(q, n_sa, r_sum, head, succ_state, succ_count, succ_next, g, p, n_a, gamma, residual, max_sweeps):
    """Plan one (agent, paradigm); (sweeps, backups, largest value change of the last sweep).

    Each backup is eq. 3 as `backup` computes it, on copies made once per call: the
    successor lists as contiguous arrays and the state values V(s) = max_a Q(s, a), updated
    after every backup (V of the terminal index stays 0). Same operations in the same order,
    so the same bits; 3x faster on Case 1's tables (docs/results.md), the list walk and the
    max over a successor's actions at every term were the time."""
    n_s = n_sa.shape[2]
    width = n_sa.shape[3]
    ptr, preds = _predecessors(n_sa, head, succ_state, succ_next, g, p, n_a)
    sp, sn, sc = _successors(n_sa, head, succ_state, succ_count, succ_next, g, p, n_a)
    v = np.zeros(n_s + 1)
    dirty = np.zeros(n_s, dtype=np.bool_)
    for s in range(n_s):
        v[s] = state_value(q, g, p, s, n_a)
        for a in range(n_a):
            if n_sa[g, p, s, a] > 0:
                dirty[s] = True
    nxt = np.zeros(n_s, dtype=np.bool_)
    pending = np.zeros(n_s)  # change of V(s) not yet passed on to the pairs leading to s
    sweeps = 0
    backups = 0
    last = 0.0
    while sweeps < max_sweeps:
        sweeps += 1
        last = 0.0
        moved = False
        for s in range(n_s):
            if not dirty[s]:
                continue
            dirty[s] = False
            v0 = v[s]
            for a in range(n_a):
                n = n_sa[g, p, s, a]
                if n > 0:
                    acc = 0.0
                    for j in range(sp[s * n_a + a], sp[s * n_a + a + 1]):
                        acc += sc[j] * v[sn[j]]
                    q[g, p, s, a] = r_sum[g, p, s, a] / n + gamma * acc / n
                    v[s] = state_value(q, g, p, s, n_a)
                    backups += 1
            dv = abs(v[s] - v0)
            if dv > last:
                last = dv
            pending[s] += dv
            if pending[s] > residual:
                pending[s] = 0.0
                moved = True
                for j in range(ptr[s], ptr[s + 1]):
                    s0 = preds[j] // width
                    if s0 > s:
                        dirty[s0] = True  # still ahead in this sweep (Gauss-Seidel)
                    else:
                        nxt[s0] = True
        if not moved:
            break
        for s in range(n_s):
            if nxt[s]:
                dirty[s] = True
                nxt[s] = False
    return sweeps, backups, last


@numba.njit(cache=True, nogil=True)
def _plan(q, n_sa, r_sum, head, succ_state, succ_count, succ_next, n_actions, gamma, residual, max_sweeps, out):
    for g in range(n_actions.shape[0]):
        for p in range(n_actions.shape[1]):
            n_a = n_actions[g, p]
            if n_a <= 0:
                continue
            sw, nb, last = _plan_one(
                q, n_sa, r_sum, head, succ_state, succ_count, succ_next, g, p, n_a, gamma[g], residual, max_sweeps
            )
            out[g, p, 0] = sw
            out[g, p, 1] = nb
            out[g, p, 2] = last


def plan(tables, n_actions: np.ndarray, gamma: np.ndarray, residual: float, max_sweeps: int) -> np.ndarray:
    """Solve eq. 3 on `tables`' model in place (module docstring). Returns float64[G, 3, 3]:
    per (agent, paradigm) the sweeps run, the backups done and the largest state-value change
    of the last sweep (<= residual unless the sweep cap was hit)."""
    out = np.zeros(tuple(np.shape(n_actions)) + (3,))
    _plan(
        tables.q,
        tables.n_sa,
        tables.r_sum,
        tables.head,
        tables.succ_state,
        tables.succ_count,
        tables.succ_next,
        np.ascontiguousarray(n_actions, dtype=np.int64),
        np.ascontiguousarray(gamma, dtype=np.float64),
        float(residual),
        int(max_sweeps),
        out,
    )
    return out
