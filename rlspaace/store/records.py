"""In-memory records the store writes and reads (no HDF5 here)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np


@dataclass
class Signal:
    """One recorded waveform; ``units`` is mandatory ("pu", "s", "A", "1" for dimensionless)."""

    data: np.ndarray
    units: str
    description: str = ""


@dataclass
class RunRecord:
    """One simulated run: a shared time axis and named signals.

    Signal names may contain ``/`` to group them, by convention ``<inverter>/<signal>``
    with at least ``x``, ``x_sp``, ``x_sp_issued``, ``error`` per supervised inverter.
    """

    name: str
    time_s: np.ndarray
    signals: dict[str, Signal]
    attrs: dict = field(default_factory=dict)


@dataclass
class SparseTransitions:
    """Transition counts ``N(s, a, s')`` as COO triplets (entries with count > 0).

    ``pool_index`` (optional) is each entry's slot in the agent's successor pool
    (rlspaace.rl.model); with it AgentTables is rebuilt with the same list order, so
    further training adds in the same order and gives the same bits.
    """

    s: np.ndarray
    a: np.ndarray
    s_next: np.ndarray
    count: np.ndarray
    pool_index: np.ndarray | None = None

    def __post_init__(self):
        self.s = np.asarray(self.s, dtype=np.int32)
        self.a = np.asarray(self.a, dtype=np.int32)
        self.s_next = np.asarray(self.s_next, dtype=np.int32)
        self.count = np.asarray(self.count, dtype=np.int64)
        n = self.s.size
        if not (self.a.size == self.s_next.size == self.count.size == n and self.s.ndim == 1):
            raise ValueError("SparseTransitions arrays must be 1-D of equal length")
        if self.pool_index is not None:
            self.pool_index = np.asarray(self.pool_index, dtype=np.int64)
            if self.pool_index.shape != (n,):
                raise ValueError(f"pool_index has shape {self.pool_index.shape}, expected ({n},)")

    @classmethod
    def from_dict(cls, counts: Mapping[tuple[int, int, int], int]) -> SparseTransitions:
        keys = sorted(counts)
        arr = np.array(keys, dtype=np.int64).reshape(-1, 3)
        return cls(arr[:, 0], arr[:, 1], arr[:, 2], np.array([counts[k] for k in keys], dtype=np.int64))

    def to_dense(self, n_states: int, n_actions: int) -> np.ndarray:
        """int64[S, A, S+1]: column S is the terminal successor."""
        dense = np.zeros((n_states, n_actions, n_states + 1), dtype=np.int64)
        np.add.at(dense, (self.s, self.a, self.s_next), self.count)
        return dense


@dataclass
class AgentRecord:
    """One agent's (inverter's) table for one paradigm, as stored under /agents/<inverter>/<paradigm>.

    ``decision_matrix`` is the greedy action index per state, shape ``(n_e_bins, n_de_bins)``,
    -1 where the state was never visited. ``decision_history`` and ``training_curve`` are
    optional column dicts of equal-length 1-D arrays (a training file keeps its one curve
    at /training_curve instead).
    """

    inverter: str
    paradigm: str
    q: np.ndarray
    actions_m: np.ndarray
    visits: np.ndarray
    reward_sum: np.ndarray
    transitions: SparseTransitions
    decision_matrix: np.ndarray
    decision_history: dict[str, np.ndarray] = field(default_factory=dict)
    training_curve: dict[str, np.ndarray] = field(default_factory=dict)
    attrs: dict = field(default_factory=dict)


@dataclass(frozen=True)
class AgentMeta:
    """What the store cannot read off AgentTables for one (agent, paradigm).

    ``agent_index`` is the agent's row in the tables (one row per supervised inverter);
    the paradigm's index is its position in rlspaace.slots.PARADIGM_NAMES.
    ``e_range`` / ``de_dt_range_per_s`` span the (normalised) error bins, 1 and 1/s.
    ``onset_state``: the tables hold one more state after the n_e * n_de bins (a disturbance's
    first decision, rlspaace.control.supplementary), stored beside the decision matrix.
    """

    inverter: str
    paradigm: str
    agent_index: int
    actions_m: tuple[float, ...]
    n_e: int
    n_de: int
    e_range: tuple[float, float]
    de_dt_range_per_s: tuple[float, float]
    normalise_by: str = ""
    action_reference: str = ""
    onset_state: bool = False
