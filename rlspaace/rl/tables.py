"""AgentTables: the allocating, validating Python owner of the RL-SPAACE arrays.

Layout of the arrays is documented in `rlspaace.rl.model`. One AgentTables holds every
agent of a run (Case 2: one agent per inverter, rows selected by par[P_AGENT]).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rlspaace.rl.model import decision_matrix
from rlspaace.slots import N_PARADIGMS, PARADIGM_NAMES

AGENT_SIZE_LIMIT_BYTES = 20 * 1024 * 1024  # DESIGN target: one agent's tables < 20 MB
_POOL_FIELDS = ("succ_state", "succ_count", "succ_next")
_FIELDS = ("q", "n_sa", "r_sum", "head") + _POOL_FIELDS + ("pool_used",)


@dataclass
class AgentTables:
    """Q-tables and sparse transition statistics of `n_agents` independent agents."""

    q: np.ndarray  # float64[G, 3, S+1, A]
    n_sa: np.ndarray  # int64[G, 3, S, A]
    r_sum: np.ndarray  # float64[G, 3, S, A]
    head: np.ndarray  # int64[G, 3, S, A], -1 empty
    succ_state: np.ndarray  # int64[G, C]
    succ_count: np.ndarray  # int64[G, C]
    succ_next: np.ndarray  # int64[G, C], -1 ends a list
    pool_used: np.ndarray  # int64[G]

    @classmethod
    def allocate(cls, n_agents: int, n_states: int, n_actions: int, pool_capacity: int = 4096):
        """Empty tables: Q = 0 (optimistic, rewards are <= 0), no statistics."""
        if n_agents < 1 or n_states < 1 or n_actions < 1 or pool_capacity < 1:
            raise ValueError(
                f"need n_agents, n_states, n_actions, pool_capacity >= 1, got "
                f"{n_agents}, {n_states}, {n_actions}, {pool_capacity}"
            )
        g, s, a, c = n_agents, n_states, n_actions, pool_capacity
        return cls(
            q=np.zeros((g, N_PARADIGMS, s + 1, a)),
            n_sa=np.zeros((g, N_PARADIGMS, s, a), dtype=np.int64),
            r_sum=np.zeros((g, N_PARADIGMS, s, a)),
            head=np.full((g, N_PARADIGMS, s, a), -1, dtype=np.int64),
            succ_state=np.zeros((g, c), dtype=np.int64),
            succ_count=np.zeros((g, c), dtype=np.int64),
            succ_next=np.full((g, c), -1, dtype=np.int64),
            pool_used=np.zeros(g, dtype=np.int64),
        )

    @classmethod
    def dummy(cls):
        """Smallest valid tables, for inverters without RL-SPAACE (decide() never reads them)."""
        return cls.allocate(1, 1, 1, 1)

    # --- shape ------------------------------------------------------------------------------
    @property
    def n_agents(self) -> int:
        return self.q.shape[0]

    @property
    def n_states(self) -> int:
        return self.n_sa.shape[2]

    @property
    def n_actions(self) -> int:
        return self.q.shape[3]

    @property
    def pool_capacity(self) -> int:
        return self.succ_state.shape[1]

    def arrays(self) -> tuple:
        """The arrays in decide() argument order (q ... pool_used)."""
        return tuple(getattr(self, f) for f in _FIELDS)

    # --- pool growth ----------------------------------------------------------------------
    def free_capacity(self) -> int:
        """Pool entries still free in the fullest agent."""
        return int(self.pool_capacity - self.pool_used.max())

    def ensure_capacity(self, free_entries: int) -> bool:
        """Grow the pool (at least doubling) so every agent has `free_entries` free entries.

        Call between episodes with the maximum decisions of an episode. Returns True if the
        arrays were reallocated (callers holding the old arrays must fetch them again).
        """
        need = int(self.pool_used.max()) + int(free_entries)
        if need <= self.pool_capacity:
            return False
        cap = max(need, 2 * self.pool_capacity)
        g, old = self.n_agents, self.pool_capacity
        for name, fill in (("succ_state", 0), ("succ_count", 0), ("succ_next", -1)):
            new = np.full((g, cap), fill, dtype=np.int64)
            new[:, :old] = getattr(self, name)
            setattr(self, name, new)
        return True

    # --- views ------------------------------------------------------------------------------
    def decision_matrix(self, agent: int, paradigm: int) -> np.ndarray:
        """Greedy action per state (int64[S]), -1 where no action was ever taken."""
        return decision_matrix(self.q[agent, paradigm], self.n_sa[agent, paradigm] > 0)

    def decision_matrices(self) -> np.ndarray:
        """int64[G, 3, S]: decision_matrix for every agent and paradigm."""
        out = np.empty((self.n_agents, N_PARADIGMS, self.n_states), dtype=np.int64)
        for g in range(self.n_agents):
            for p in range(N_PARADIGMS):
                out[g, p] = self.decision_matrix(g, p)
        return out

    def successors(self, agent: int, paradigm: int, s: int, a: int) -> dict:
        """{s': N(s, a, s')} of one pair (slow; for tests and inspection)."""
        out = {}
        k = int(self.head[agent, paradigm, s, a])
        while k >= 0:
            out[int(self.succ_state[agent, k])] = int(self.succ_count[agent, k])
            k = int(self.succ_next[agent, k])
        return out

    # --- storage ---------------------------------------------------------------------------
    def nbytes(self, agent: int | None = None, trimmed: bool = True) -> int:
        """Bytes of all agents (or one); `trimmed` counts only used pool entries, as stored."""
        dense = sum(getattr(self, f).nbytes for f in ("q", "n_sa", "r_sum", "head"))
        entries = int(self.pool_used.max()) if trimmed else self.pool_capacity
        pool = 3 * 8 * entries * self.n_agents + self.pool_used.nbytes
        total = dense + pool
        if agent is None:
            return total
        return total // self.n_agents

    def check_size(self, limit_bytes: int = AGENT_SIZE_LIMIT_BYTES) -> int:
        """Per-agent stored size in bytes; raises ValueError above `limit_bytes`."""
        size = self.nbytes(agent=0)
        if size > limit_bytes:
            raise ValueError(
                f"agent tables take {size / 2**20:.1f} MiB per agent, limit "
                f"{limit_bytes / 2**20:.1f} MiB: reduce n_e * n_de or the action count"
            )
        return size

    def to_dict(self) -> dict:
        """Plain numpy arrays for HDF5; the pool is trimmed to the used entries."""
        used = max(int(self.pool_used.max()), 1)
        out = {f: getattr(self, f).copy() for f in ("q", "n_sa", "r_sum", "head", "pool_used")}
        for f in _POOL_FIELDS:
            out[f] = getattr(self, f)[:, :used].copy()
        out["paradigm_names"] = np.array(PARADIGM_NAMES)
        return out

    @classmethod
    def from_dict(cls, d: dict, extra_capacity: int = 4096):
        """Inverse of to_dict, with `extra_capacity` free pool entries for further training."""
        missing = [f for f in _FIELDS if f not in d]
        if missing:
            raise ValueError(f"agent tables are missing {missing}; have {sorted(d)}")
        t = cls(
            q=np.array(d["q"], dtype=np.float64),
            n_sa=np.array(d["n_sa"], dtype=np.int64),
            r_sum=np.array(d["r_sum"], dtype=np.float64),
            head=np.array(d["head"], dtype=np.int64),
            succ_state=np.array(d["succ_state"], dtype=np.int64),
            succ_count=np.array(d["succ_count"], dtype=np.int64),
            succ_next=np.array(d["succ_next"], dtype=np.int64),
            pool_used=np.array(d["pool_used"], dtype=np.int64),
        )
        t.validate()
        t.ensure_capacity(extra_capacity)
        return t

    def validate(self) -> None:
        """Raise ValueError on inconsistent shapes or dangling pool indices."""
        g, p, s1, a = self.q.shape
        want = (g, p, s1 - 1, a)
        for f in ("n_sa", "r_sum", "head"):
            if getattr(self, f).shape != want:
                raise ValueError(f"{f} has shape {getattr(self, f).shape}, expected {want}")
        for f in _POOL_FIELDS:
            if getattr(self, f).shape[0] != g or getattr(self, f).ndim != 2:
                raise ValueError(f"{f} must have shape ({g}, capacity)")
        if self.pool_used.shape != (g,) or np.any(self.pool_used > self.pool_capacity):
            raise ValueError("pool_used must have one entry per agent, each <= capacity")
        if np.any(self.head >= self.pool_used.max()) or np.any(self.succ_state > s1 - 1):
            raise ValueError("pool indices or successor states out of range")
