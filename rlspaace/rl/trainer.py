"""Training loop of RL-SPAACE (paper Algorithm 1), model-based RTDP inside decide().

The plant is injected:

    run_episode(tables, event_sample, rng, epsilon, learn) -> EpisodeStats

runs one simulation of `event_sample` with every RL-SPAACE inverter calling
supplementary.decide(..., rng, learn, epsilon) on `tables.arrays()` (fetch the arrays inside
run_episode: the trainer may reallocate the pool between episodes), calls end_run on every
st row, and returns EpisodeStats.from_state(st). The trainer guarantees, before each call,
`settings.max_decisions_per_episode` free pool entries per agent.

    sample_event(rng) -> event_sample      (the scenario's training distribution)

`TransientsEnded` is the trainer's early-stop rule for an episode: the closed loop runs in
chunks and asks it between chunks whether the episode has anything left to learn.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Callable

import numpy as np

from rlspaace.slots import (
    ERR_NONE,
    KIND_RL_SPAACE,
    P_KIND,
    ST_ACTIVE,
    ST_DECISIONS,
    ST_ERROR,
    ST_EXPLORATORY,
    ST_RETURN,
    ST_SETTLED,
    ST_TERMINAL_REASON,
    ST_TRANSIENTS,
    ST_VIOLATIONS,
)
from rlspaace.rl.tables import AgentTables

def transients_ended(sup_par: np.ndarray, sup_st: np.ndarray) -> bool:
    """True when there is an RL-SPAACE row and every one has seen a transient that ended."""
    rl = sup_par[:, P_KIND] == KIND_RL_SPAACE
    if not rl.any():
        return False
    st = sup_st[rl]
    return bool(np.all(st[:, ST_TRANSIENTS] > 0.0) and np.all(st[:, ST_ACTIVE] == 0.0))


class TransientsEnded:
    """Stop predicate of a training episode: past the last event, every RL-SPAACE agent's
    transient has ended (a training episode needs nothing after that).

    Called as `rule(sim)` between the chunks of a run, with `sim` exposing `step_done` (the
    last simulated step), `last_event_step` (None without events), `sup_par` and `sup_st`.
    `watch_slots` are the `st` slots whose change at a decision makes the loop return to
    the caller at once, so the run stops at the very decision where the rule turns true.
    """

    watch_slots = (ST_ACTIVE, ST_TRANSIENTS)

    def __call__(self, sim) -> bool:
        last = sim.last_event_step
        return last is not None and sim.step_done > last and transients_ended(sim.sup_par, sim.sup_st)


CURVE_FIELDS = ("episode", "epsilon", "ret", "dm_changes", "decisions", "violations", "settled")


@dataclass(frozen=True)
class EpisodeStats:
    """Per-episode bookkeeping, summed over the inverters of the run."""

    ret: float  # sum of eq. 2 rewards
    decisions: int  # RL actions chosen
    exploratory: int  # of which epsilon-random
    transients: int
    settled: int
    violations: int
    terminal_reasons: tuple  # REASON_* per inverter (most recent transient)
    errors: tuple  # ERR_* per inverter

    @classmethod
    def from_state(cls, st: np.ndarray) -> "EpisodeStats":
        """From an (N_ST,) or (n_inverters, N_ST) state array after end_run."""
        st = np.atleast_2d(st)
        return cls(
            ret=float(st[:, ST_RETURN].sum()),
            decisions=int(st[:, ST_DECISIONS].sum()),
            exploratory=int(st[:, ST_EXPLORATORY].sum()),
            transients=int(st[:, ST_TRANSIENTS].sum()),
            settled=int(st[:, ST_SETTLED].sum()),
            violations=int(st[:, ST_VIOLATIONS].sum()),
            terminal_reasons=tuple(int(v) for v in st[:, ST_TERMINAL_REASON]),
            errors=tuple(int(v) for v in st[:, ST_ERROR]),
        )


@dataclass(frozen=True)
class TrainerSettings:
    """Hyperparameters of the loop; stored with the run (asdict)."""

    n_episodes: int = 500  # episode budget
    max_decisions_per_episode: int = 10_000  # pool headroom guaranteed before each episode
    epsilon_start: float = 0.3
    epsilon_end: float = 0.1
    epsilon_schedule: str = "linear"  # "linear" or "exponential", start -> end
    decay_episodes: int | None = None  # episodes to reach epsilon_end; None: n_episodes
    patience: int = 50  # converged when the decision matrices are unchanged this many episodes
    min_episodes: int = 0  # never declare convergence before this many episodes
    change_tolerance: int = 0  # an episode is "unchanged" if at most this many states changed

    def validate(self) -> None:
        bad = []
        if self.n_episodes < 1:
            bad.append("n_episodes >= 1")
        if self.max_decisions_per_episode < 1:
            bad.append("max_decisions_per_episode >= 1")
        if not (0 <= self.epsilon_end <= 1 and 0 <= self.epsilon_start <= 1):
            bad.append("0 <= epsilon_start, epsilon_end <= 1")
        if self.epsilon_schedule not in ("linear", "exponential"):
            bad.append("epsilon_schedule in ('linear', 'exponential')")
        if self.epsilon_schedule == "exponential" and min(self.epsilon_start, self.epsilon_end) <= 0:
            bad.append("exponential schedule needs epsilon_start, epsilon_end > 0")
        if self.patience < 1:
            bad.append("patience >= 1")
        if self.change_tolerance < 0:
            bad.append("change_tolerance >= 0")
        if self.decay_episodes is not None and self.decay_episodes < 1:
            bad.append("decay_episodes >= 1 or None")
        if bad:
            raise ValueError("invalid trainer settings, need: " + "; ".join(bad))

    def epsilon(self, episode: int) -> float:
        """Exploration rate of episode `episode` (0-based): start at 0, end from decay on."""
        n = self.decay_episodes or self.n_episodes
        frac = min(episode / max(n - 1, 1), 1.0)
        if self.epsilon_schedule == "linear":
            return self.epsilon_start + frac * (self.epsilon_end - self.epsilon_start)
        return self.epsilon_start * (self.epsilon_end / self.epsilon_start) ** frac


@dataclass
class TrainingResult:
    """Training curve (one entry per episode), convergence verdict, settings."""

    curve: dict  # CURVE_FIELDS -> 1-D numpy array
    converged: bool
    episodes: int
    settings: dict
    decision_matrices: np.ndarray = field(repr=False)  # int64[G, 3, S] at the end


def train(
    tables: AgentTables,
    run_episode: Callable,
    sample_event: Callable,
    rng: np.random.Generator,
    settings: TrainerSettings = TrainerSettings(),
    progress: Callable | None = None,
) -> TrainingResult:
    """Algorithm 1: run episodes until the decision matrices stop changing or the budget ends.

    `progress(episode, n_episodes, row)` is called after each episode with the curve row.
    """
    settings.validate()
    curve = {k: [] for k in CURVE_FIELDS}
    dm_prev = tables.decision_matrices()
    unchanged = 0
    converged = False

    for episode in range(settings.n_episodes):
        epsilon = settings.epsilon(episode)
        tables.ensure_capacity(settings.max_decisions_per_episode)
        event = sample_event(rng)

        # steps 1-8 of Algorithm 1 happen per decision inside supplementary.decide
        stats = run_episode(tables, event, rng, epsilon, True)
        if any(e != ERR_NONE for e in stats.errors):
            raise RuntimeError(
                f"episode {episode}: controller error codes {stats.errors} (see rlspaace.slots ERR_*); "
                "a pool overflow means max_decisions_per_episode is too small"
            )

        dm = tables.decision_matrices()
        changes = int(np.count_nonzero(dm != dm_prev))
        dm_prev = dm
        unchanged = unchanged + 1 if changes <= settings.change_tolerance else 0

        row = {
            "episode": episode,
            "epsilon": epsilon,
            "ret": stats.ret,
            "dm_changes": changes,
            "decisions": stats.decisions,
            "violations": stats.violations,
            "settled": stats.settled,
        }
        for k in CURVE_FIELDS:
            curve[k].append(row[k])
        if progress is not None:
            progress(episode, settings.n_episodes, row)

        if unchanged >= settings.patience and episode + 1 >= settings.min_episodes:
            converged = True
            break

    return TrainingResult(
        curve={k: np.asarray(v) for k, v in curve.items()},
        converged=converged,
        episodes=len(curve["episode"]),
        settings=asdict(settings),
        decision_matrices=dm_prev,
    )
