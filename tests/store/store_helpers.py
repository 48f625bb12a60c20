"""Shared builders for the store tests: realistic agent tables grown by the real kernels.

(A uniquely named module, not conftest: `from conftest import` would pick whichever
conftest of the suite was imported first.)"""

import os
import pathlib
import sys

import numpy as np

ROOT = str(pathlib.Path(__file__).resolve().parents[2])
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)
os.environ.setdefault("RLSPAACE_NUMBA_CACHE", os.path.join(ROOT, ".numba_cache"))

from rlspaace import store  # noqa: E402
from rlspaace.rl.model import backup, record_transition  # noqa: E402
from rlspaace.rl.tables import AgentTables  # noqa: E402
from rlspaace.slots import ERR_NONE, PARADIGM_NAMES  # noqa: E402
from rlspaace.store import provenance  # noqa: E402

N_E, N_DE = 4, 5
ACTIONS = {
    "increase": (0.0, 0.2, 0.4, 0.6, 0.95),
    "decrease": (0.0, 0.4, 0.8, 1.2, 1.75),
    "disturbance": (-0.8, -0.5, -0.2, 0.0, 0.2, 0.5, 0.8),
}
INVERTERS = ("IBR2", "IBR3")
GAMMA = 0.95


def prov(command="rlspaace test"):
    return provenance.collect(
        scenario_text="name: t\n", seed=7, command=command, wall_time_start_s=100.0, wall_time_end_s=112.5
    )


def metas():
    return [
        store.AgentMeta(
            inverter=inv,
            paradigm=p,
            agent_index=g,
            actions_m=ACTIONS[p],
            n_e=N_E,
            n_de=N_DE,
            e_range=(-0.3, 1.05),
            de_dt_range_per_s=(-5000.0, 5000.0),
            normalise_by="step_size",
            action_reference="setpoint",
        )
        for g, inv in enumerate(INVERTERS)
        for p in PARADIGM_NAMES
    ]


def learn(tables: AgentTables, rng: np.random.Generator, n_steps: int) -> None:
    """Random transitions with eq. 3 backups, interleaving agents and paradigms in one pool."""
    s_all = tables.n_states
    for _ in range(n_steps):
        g = int(rng.integers(tables.n_agents))
        p = int(rng.integers(3))
        n_a = len(ACTIONS[PARADIGM_NAMES[p]])
        s, a = int(rng.integers(s_all - 3)), int(rng.integers(n_a))  # the last 3 states: never visited
        s_next = int(rng.integers(s_all + 1)) if rng.random() < 0.9 else s_all  # s_all: terminal
        err = record_transition(
            tables.n_sa,
            tables.r_sum,
            tables.head,
            tables.succ_state,
            tables.succ_count,
            tables.succ_next,
            tables.pool_used,
            g,
            p,
            s,
            a,
            min(s_next, s_all),
            -float(rng.random()),
        )
        assert err == ERR_NONE
        backup(
            tables.q,
            tables.n_sa,
            tables.r_sum,
            tables.head,
            tables.succ_state,
            tables.succ_count,
            tables.succ_next,
            g,
            p,
            s,
            a,
            n_a,
            GAMMA,
        )


def curve(n=6):
    return {
        "episode": np.arange(n),
        "ret": -np.linspace(5, 1, n),
        "dm_changes": np.array([9, 5, 3, 2, 0, 0])[:n],
        "epsilon": np.linspace(0.3, 0.05, n),
    }


def grown_tables() -> AgentTables:
    """Two agents, three paradigms, one pool each, grown between episodes as the trainer does."""
    t = AgentTables.allocate(len(INVERTERS), N_E * N_DE, max(len(a) for a in ACTIONS.values()), pool_capacity=64)
    rng = np.random.default_rng(3)
    for _ in range(6):  # grow the pool between "episodes" as the trainer does
        t.ensure_capacity(200)
        learn(t, rng, 200)
    return t
