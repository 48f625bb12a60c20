"""Sparse transition statistics, eq. 3 backups and action choice (numba kernels).

Array layout (one set for all agents; g = agent row, p = paradigm, S = n_e * n_de states,
A = table width >= every paradigm's action count):

    q          float64[G, 3, S+1, A]  action values; row S is the terminal state, always 0
    n_sa       int64  [G, 3, S, A]    visits N(s, a)
    r_sum      float64[G, 3, S, A]    sum of rewards received after (s, a)
    head       int64  [G, 3, S, A]    first pool entry of the successor list of (s, a), -1 empty
    succ_state int64  [G, C]          successor state s' of a pool entry (S = terminal)
    succ_count int64  [G, C]          N(s, a, s') of a pool entry
    succ_next  int64  [G, C]          next pool entry of the same (s, a), -1 ends the list
    pool_used  int64  [G]             pool entries in use per agent (entries 0..used-1)

Each agent owns one pool shared by its three paradigms. A recorded transition adds at most
one pool entry, so a free capacity of D guarantees D decisions without running out.
"""

from __future__ import annotations

import numba
import numpy as np
from numba.extending import overload
from numba.np.random.generator_core import next_uint32
from numba.np.random.random_methods import buffered_bounded_lemire_uint32

from rlspaace.slots import ERR_NONE, ERR_POOL_FULL


@numba.njit(cache=True, inline="always")
def successor_entry(head, succ_state, succ_count, succ_next, pool_used, g, p, s, a, s_next):
    """Pool entry of s_next in the successor list of (s, a): the existing one, else a new
    entry with count 0 prepended to the list; -1 if the agent's pool is full (nothing written).

    The one walk of a successor list that adds: record_transition and the merge of episode
    deltas (rl/merge.py) both go through it, so a merged table has the list order one
    table that recorded every transition would have."""
    k = head[g, p, s, a]
    while k >= 0:
        if succ_state[g, k] == s_next:
            return k
        k = succ_next[g, k]
    k = pool_used[g]
    if k >= succ_state.shape[1]:
        return -1
    # prepend: the list order is fixed by arrival order, so results are reproducible
    succ_state[g, k] = s_next
    succ_count[g, k] = 0
    succ_next[g, k] = head[g, p, s, a]
    head[g, p, s, a] = k
    pool_used[g] = k + 1
    return k


@numba.njit(cache=True)
def record_transition(n_sa, r_sum, head, succ_state, succ_count, succ_next, pool_used, g, p, s, a, s_next, r):
    """Add one observed (s, a, r, s_next) to the statistics; ERR_POOL_FULL writes nothing."""
    k = successor_entry(head, succ_state, succ_count, succ_next, pool_used, g, p, s, a, s_next)
    if k < 0:
        return ERR_POOL_FULL
    succ_count[g, k] += 1
    n_sa[g, p, s, a] += 1
    r_sum[g, p, s, a] += r
    return ERR_NONE


@numba.njit(cache=True)
def state_value(q, g, p, s, n_a):
    """max_a' Q(s, a') over the first n_a actions; 0 for the terminal index S."""
    if s == q.shape[2] - 1:
        return 0.0
    v = q[g, p, s, 0]
    for a in range(1, n_a):
        if q[g, p, s, a] > v:
            v = q[g, p, s, a]
    return v


@numba.njit(cache=True)
def backup(q, n_sa, r_sum, head, succ_state, succ_count, succ_next, g, p, s, a, n_a, gamma):
    """Eq. 3 at one pair: Q(s,a) = R(s,a) + gamma * sum_s' P(s'|s,a) max_a' Q(s',a').

    R and P are the empirical mean reward and successor frequencies. Returns the new Q(s,a);
    a never-visited pair is left unchanged.
    """
    n = n_sa[g, p, s, a]
    if n == 0:
        return q[g, p, s, a]
    acc = 0.0
    k = head[g, p, s, a]
    while k >= 0:
        acc += succ_count[g, k] * state_value(q, g, p, succ_state[g, k], n_a)
        k = succ_next[g, k]
    val = r_sum[g, p, s, a] / n + gamma * acc / n
    q[g, p, s, a] = val
    return val


@numba.njit(cache=True)
def greedy_optimistic(q, g, p, s, n_a):
    """argmax_a Q(s, a) over all n_a actions, lowest index on ties (learning policy)."""
    best = 0
    v = q[g, p, s, 0]
    for a in range(1, n_a):
        if q[g, p, s, a] > v:
            v = q[g, p, s, a]
            best = a
    return best


@numba.njit(cache=True)
def greedy_visited(q, n_sa, g, p, s, n_a):
    """argmax_a Q(s, a) over actions with N(s, a) > 0, lowest index on ties; -1 if none."""
    best = -1
    v = 0.0
    for a in range(n_a):
        if n_sa[g, p, s, a] > 0 and (best < 0 or q[g, p, s, a] > v):
            v = q[g, p, s, a]
            best = a
    return best


def draw_below(rng, n):
    """rng.integers(0, n) for 1 <= n <= 2**32. Compiled (the overload below), the very draw
    numba's integers makes (its scalar path, random_bounded_uint64_fill) without the
    one-element array it allocates: decide() runs inside the engine's reference-count-free
    loop, where nothing may allocate."""
    return rng.integers(0, n)


@overload(draw_below)
def _draw_below_compiled(rng, n):
    def impl(rng, n):
        if n < 1:
            raise ValueError("draw_below: n must be at least 1")
        high = np.int64(n) - np.int64(1)
        if high == 0:
            return np.int64(0)
        if high == 0xFFFFFFFF:
            return np.int64(next_uint32(rng.bit_generator))
        return np.int64(buffered_bounded_lemire_uint32(rng.bit_generator, high))

    return impl


@numba.njit(cache=True)
def choose_action(q, n_sa, g, p, s, n_a, default_action, rng, learn, epsilon):
    """(action, explored). Learning: epsilon-greedy on the optimistic argmax (untried actions
    keep Q = 0 >= any return, which makes RTDP explore them). Evaluation: the greedy action
    among tried ones, `default_action` in a never-visited state; no random numbers drawn.
    """
    if learn:
        if epsilon > 0.0 and rng.random() < epsilon:
            return draw_below(rng, n_a), True
        return greedy_optimistic(q, g, p, s, n_a), False
    a = greedy_visited(q, n_sa, g, p, s, n_a)
    if a < 0:
        return default_action, False
    return a, False


@numba.njit(cache=True)
def decision_matrix(q, visited):
    """Greedy action per state of one (agent, paradigm): q float64[S or S+1, A], visited
    bool[S, A]. Argmax over visited actions (lowest index on ties), -1 where none visited.
    """
    n_s = visited.shape[0]
    out = np.empty(n_s, dtype=np.int64)
    for s in range(n_s):
        best = -1
        v = 0.0
        for a in range(visited.shape[1]):
            if visited[s, a] and (best < 0 or q[s, a] > v):
                v = q[s, a]
                best = a
        out[s] = best
    return out


@numba.njit(cache=True)
def successor_lists(head, succ_next, g, p, n_a):
    """Every pool entry of (g, p)'s successor lists in list order, the pairs (s, a) in row
    order: (s int64[M], a int64[M], pool entry int64[M])."""
    n_s = head.shape[2]
    m = 0
    for s in range(n_s):
        for a in range(n_a):
            k = head[g, p, s, a]
            while k >= 0:
                m += 1
                k = succ_next[g, k]
    ss = np.empty(m, dtype=np.int64)
    aa = np.empty(m, dtype=np.int64)
    kk = np.empty(m, dtype=np.int64)
    j = 0
    for s in range(n_s):
        for a in range(n_a):
            k = head[g, p, s, a]
            while k >= 0:
                ss[j], aa[j], kk[j] = s, a, k
                j += 1
                k = succ_next[g, k]
    return ss, aa, kk
