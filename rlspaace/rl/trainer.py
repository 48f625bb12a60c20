"""Training loop of RL-SPAACE (paper Algorithm 1), model-based RTDP inside decide().

The plant is injected:

    run_episode(tables, event_sample, rng, epsilon, learn) -> EpisodeStats

runs one simulation of `event_sample` with every RL-SPAACE inverter calling
supplementary.decide(..., rng, learn, epsilon) on `tables.arrays()` (fetch the arrays inside
run_episode: the trainer may reallocate the pool between episodes), calls end_run on every
st row, and returns EpisodeStats.from_state(st). The trainer guarantees, before each call,
`settings.max_decisions_per_episode` free pool entries per agent.

    sample_event(rng) -> event_sample      (the scenario's training distribution)

Parallel training (rlspaace.workflows.parallel) supplies `map_round`: the round structure below makes
the tables independent of how many processes played the episodes.

`TransientsEnded` is the trainer's early-stop rule for an episode: the closed loop runs in
chunks and asks it between chunks whether the episode has anything left to learn.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Callable

import numpy as np

from rlspaace.errors import DivergenceError
from rlspaace.slots import (
    ERR_NONE,
    KIND_RL_SPAACE,
    N_PARADIGMS,
    P_AGENT,
    P_GAMMA,
    P_KIND,
    PB_N_ACTIONS,
    ST_ACTIVE,
    ST_DECISIONS,
    ST_ERROR,
    ST_EXPLORATORY,
    ST_RETURN,
    ST_SETTLED,
    ST_T_START_S,
    ST_TERMINAL_REASON,
    ST_TRANSIENTS,
    ST_VIOLATIONS,
    paradigm_slot,
)
from rlspaace.rl.merge import EpisodeDelta, backup_pairs, copy_tables, merge_delta, same_shapes, unique_pairs
from rlspaace.rl.tables import AgentTables

def transients_ended(sup_par: np.ndarray, sup_st: np.ndarray, since_s: float = -np.inf) -> bool:
    """True when there is an RL-SPAACE row and every one has seen a transient, started at or
    after `since_s`, that ended."""
    rl = sup_par[:, P_KIND] == KIND_RL_SPAACE
    if not rl.any():
        return False
    st = sup_st[rl]
    return bool(np.all(st[:, ST_TRANSIENTS] > 0.0) and np.all(st[:, ST_ACTIVE] == 0.0)
                and np.all(st[:, ST_T_START_S] >= since_s))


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
        # the transient that ended must be the last event's: a fault that settled before it
        # is cleared must not end the episode before the clearing transient is learned
        since_s = (last - 0.5) * sim.plant.dt_s if last is not None else 0.0
        return last is not None and sim.step_done > last and transients_ended(sim.sup_par, sim.sup_st, since_s)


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
    patience: int = 50  # converged when the decision matrices are unchanged this many episodes (whole rounds)
    min_episodes: int = 0  # never declare convergence before this many episodes
    change_tolerance: int = 0  # a round is "unchanged" if at most this many states changed
    round_episodes: int = 4  # episodes per round, all played on the round's start tables (schema default)
    backup_sweeps: int = 1  # backups of the round's visited pairs after its merge (schema default)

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
        if self.round_episodes < 1:
            bad.append("round_episodes >= 1")
        if self.backup_sweeps < 1:
            bad.append("backup_sweeps >= 1")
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


@dataclass
class TrainingState:
    """Where a training run stands between two rounds: all a checkpoint needs beside the
    tables to continue exactly as an uninterrupted run would."""

    next_episode: int  # first episode of the next round
    curve: dict  # CURVE_FIELDS -> list, one entry per finished episode
    dm_prev: np.ndarray  # int64[G, 3, S], decision matrices after the last round
    unchanged: int  # episodes since the decision matrices last changed (beyond the tolerance)
    converged: bool = False

    @classmethod
    def fresh(cls, tables: AgentTables) -> "TrainingState":
        return cls(0, {k: [] for k in CURVE_FIELDS}, tables.decision_matrices(), 0, False)


def episode_rng(seed: int, episode: int) -> np.random.Generator:
    """The generator of episode `episode`: its event and its exploration draws. Keyed by the
    episode index, never by a worker, so any split of the episodes gives the same streams."""
    return np.random.default_rng(np.random.SeedSequence([int(seed), int(episode)]))


def play_episode(start: AgentTables, run_episode: Callable, sample_event: Callable, seed: int, episode: int,
                 epsilon: float, max_decisions: int, scratch: AgentTables | None = None
                 ) -> tuple[EpisodeStats, EpisodeDelta]:
    """One learning episode on a private copy of `start`; (stats, what it added to the model).

    Within the episode RTDP records and backs up on its copy (Algorithm 1 steps 1-8); the
    copy's Q is dropped, its statistics are returned for the driver to merge. The copy is
    made into `scratch` when its shapes fit (the caller's reused buffer)."""
    local = copy_tables(start, scratch)
    local.ensure_capacity(max_decisions)
    rng = episode_rng(seed, episode)
    event = sample_event(rng)
    try:
        stats = run_episode(local, event, rng, epsilon, True)
    except DivergenceError as exc:
        # the episode's index in the curve: a worker's own count would differ per process
        raise DivergenceError(f"training episode {episode} {exc}") from None
    return stats, EpisodeDelta.between(start, local)


def backup_spec(par: np.ndarray, n_agents: int) -> tuple[np.ndarray, np.ndarray]:
    """(n_actions int64[G, 3], gamma float64[G]) of the RL-SPAACE rows of controller rows `par`."""
    par = np.atleast_2d(par)
    n_actions = np.zeros((n_agents, N_PARADIGMS), dtype=np.int64)
    gamma = np.zeros(n_agents)
    for row in par[par[:, P_KIND] == KIND_RL_SPAACE]:
        g = int(row[P_AGENT])
        gamma[g] = row[P_GAMMA]
        for p in range(N_PARADIGMS):
            n_actions[g, p] = int(row[paradigm_slot(p, PB_N_ACTIONS)])
    return n_actions, gamma


def merge_round(tables: AgentTables, deltas: list, n_actions: np.ndarray, gamma: np.ndarray,
                sweeps: int = 1) -> None:
    """End of a round: add the episodes' `deltas` in episode order, then back up every pair
    the round visited, `sweeps` times over (eq. 3, ascending (agent, paradigm, s, a) each
    time). The one definition of a round's update: the driver and the workers holding
    resident tables both call it."""
    for delta in deltas:
        merge_delta(tables, delta)
    pairs = unique_pairs([d.pair for d in deltas], tables.n_sa.shape)
    for _ in range(sweeps):
        backup_pairs(tables, pairs, n_actions, gamma)


def local_rounds(run_episode: Callable, sample_event: Callable, seed: int, max_decisions: int) -> Callable:
    """map_round for one process: the round's episodes one after the other."""

    scratch = []  # one reused episode copy (an allocation per episode cost as much as the copy)

    def map_round(tables: AgentTables, jobs: list) -> list:
        if not scratch or not same_shapes(scratch[0], tables):  # the pool grew: a new buffer
            scratch[:] = [copy_tables(tables)]
        out = []
        for ep, eps in jobs:
            out.append(play_episode(tables, run_episode, sample_event, seed, ep, eps, max_decisions, scratch[0]))
        return out

    return map_round


def train(
    tables: AgentTables,
    run_episode: Callable,
    sample_event: Callable,
    seed: int,
    settings: TrainerSettings = TrainerSettings(),
    progress: Callable | None = None,
    *,
    par: np.ndarray,
    map_round: Callable | None = None,
    state: TrainingState | None = None,
    after_round: Callable | None = None,
) -> TrainingResult:
    """Algorithm 1 in rounds, until the decision matrices stop changing or the budget ends.

    Each round of `settings.round_episodes` episodes plays every episode on the tables of
    the round's start (`map_round(tables, [(episode, epsilon), ...])` returns
    [(EpisodeStats, EpisodeDelta)] in that order, however it spreads them), merges their
    statistics in episode order, backs up every pair the round visited once (eq. 3, pairs
    in ascending (agent, paradigm, s, a) order) and judges convergence. The result depends
    on `seed` and the settings only, not on how the episodes were spread.

    `par` are the controller rows (gamma and action counts of each agent); `state` resumes
    from a checkpoint (`tables` then being its tables); `after_round(state, tables)` is
    called after every round (checkpoints; it may raise to stop the run);
    `progress(episode, n_episodes, row)` after each episode with its curve row.
    """
    settings.validate()
    map_round = map_round or local_rounds(run_episode, sample_event, seed, settings.max_decisions_per_episode)
    n_actions, gamma = backup_spec(par, tables.n_agents)
    st = state or TrainingState.fresh(tables)

    while not st.converged and st.next_episode < settings.n_episodes:
        first = st.next_episode
        jobs = [(ep, settings.epsilon(ep)) for ep in range(first, min(first + settings.round_episodes,
                                                                        settings.n_episodes))]
        tables.ensure_capacity(settings.max_decisions_per_episode)
        outcomes = map_round(tables, jobs)
        for (ep, _), (stats, _) in zip(jobs, outcomes):
            if any(e != ERR_NONE for e in stats.errors):
                raise RuntimeError(
                    f"episode {ep}: controller error codes {stats.errors} (see rlspaace.slots ERR_*); "
                    "a pool overflow means max_decisions_per_episode is too small"
                )
        merge_round(tables, [d for _, d in outcomes], n_actions, gamma, settings.backup_sweeps)

        dm = tables.decision_matrices()
        changes = int(np.count_nonzero(dm != st.dm_prev))
        st.dm_prev = dm
        st.unchanged = st.unchanged + len(jobs) if changes <= settings.change_tolerance else 0
        for (ep, eps), (stats, _) in zip(jobs, outcomes):
            row = {"episode": ep, "epsilon": eps, "ret": stats.ret, "dm_changes": changes,
                   "decisions": stats.decisions, "violations": stats.violations, "settled": stats.settled}
            for k in CURVE_FIELDS:
                st.curve[k].append(row[k])
            if progress is not None:
                progress(ep, settings.n_episodes, row)
        st.next_episode = jobs[-1][0] + 1
        st.converged = st.unchanged >= settings.patience and st.next_episode >= settings.min_episodes
        if after_round is not None:
            after_round(st, tables)

    return TrainingResult(
        curve={k: np.asarray(v) for k, v in st.curve.items()},
        converged=st.converged,
        episodes=len(st.curve["episode"]),
        settings=asdict(settings),
        decision_matrices=st.dm_prev,
    )
