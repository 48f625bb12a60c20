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

from collections.abc import Callable
from dataclasses import asdict, dataclass, field

import numpy as np

from rlspaace.errors import DivergenceError
from rlspaace.rl.merge import EpisodeDelta, backup_pairs, copy_tables, merge_delta, same_shapes, unique_pairs
from rlspaace.rl.planning import plan
from rlspaace.rl.tables import AgentTables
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


def transients_ended(sup_par: np.ndarray, sup_st: np.ndarray, since_s: float = -np.inf) -> bool:
    """True when there is an RL-SPAACE row and every one has seen a transient, started at or
    after `since_s`, that ended."""
    rl = sup_par[:, P_KIND] == KIND_RL_SPAACE
    if not rl.any():
        return False
    st = sup_st[rl]
    return bool(
        np.all(st[:, ST_TRANSIENTS] > 0.0)
        and np.all(st[:, ST_ACTIVE] == 0.0)
        and np.all(st[:, ST_T_START_S] >= since_s)
    )


class TransientsEnded:
    """Stop predicate of a training episode: past the last event, every RL-SPAACE agent's
    transient has ended, and with `hold_s` > 0 none started again for hold_s after that (a
    fault's ring-down can trigger a new transient a few ms after the first one settled; the
    evaluation run goes on through it, so training must see it too).

    Called as `rule(sim)` between the chunks of a run, with `sim` exposing `step_done` (the
    last simulated step), `last_event_step` (None without events), `plant.dt_s`, `sup_par`
    and `sup_st`. `watch_slots` are the `st` slots whose change at a decision makes the loop
    return to the caller at once, so the run stops at the very decision where the rule turns
    true; `steps_to_check(sim)` bounds the next chunk so the hold is checked when it ends.
    """

    watch_slots = (ST_ACTIVE, ST_TRANSIENTS)

    def __init__(self, hold_s: float = 0.0):
        self.hold_s = float(hold_s)
        self._ended_at = None  # step at which every transient was seen ended (hold running)

    def __call__(self, sim) -> bool:
        last = sim.last_event_step
        # the transient that ended must be the last event's: a fault that settled before it
        # is cleared must not end the episode before the clearing transient is learned
        since_s = (last - 0.5) * sim.plant.dt_s if last is not None else 0.0
        ended = last is not None and sim.step_done > last and transients_ended(sim.sup_par, sim.sup_st, since_s)
        if not ended or self.hold_s <= 0.0:
            self._ended_at = None
            return ended
        if self._ended_at is None:
            self._ended_at = sim.step_done
        return sim.step_done - self._ended_at >= self._hold_steps(sim)

    def steps_to_check(self, sim) -> int | None:
        """Steps until a running hold ends (None: no hold running)."""
        if self._ended_at is None:
            return None
        return max(1, self._ended_at + self._hold_steps(sim) - sim.step_done)

    def _hold_steps(self, sim) -> int:
        return int(round(self.hold_s / sim.plant.dt_s))


CURVE_FIELDS = ("episode", "epsilon", "ret", "dm_changes", "decisions", "violations", "settled", "plan_sweeps")

#: TrainingResult.stop_rule values
STOP_DECISIONS = "decision matrices unchanged"
STOP_PLATEAU = "validation plateau"
STOP_BUDGET = "episode budget"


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
    def from_state(cls, st: np.ndarray) -> EpisodeStats:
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


#: what the trainer does after merging a round (TrainerSettings.planning)
PLANNING_MODES = ("converge", "visited")


@dataclass(frozen=True)
class RoundUpdate:
    """How a round's merge updates Q: the part of the settings that workers holding resident
    tables replay (rlspaace.parallel), so it has a single definition."""

    planning: str = "converge"
    backup_sweeps: int = 1
    plan_residual: float = 1e-4
    plan_max_sweeps: int = 10_000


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
    round_episodes: int = 16  # episodes per round, all played on the round's start tables (schema default)
    backup_sweeps: int = 1  # planning "visited": backups of the round's visited pairs after its merge
    planning: str = "converge"  # after a round: "converge" (plan on the model, rl.planning) or "visited"
    plan_residual: float = 1e-4  # "converge": stop when no state value moves by more than this in a sweep
    plan_max_sweeps: int = 10_000  # "converge": sweep cap per (agent, paradigm) and round
    validation_every_episodes: int = 100  # validate the greedy policy at the first round boundary after every this many
    validation_patience: int = 5  # converged when this many validations in a row did not improve the kept policy
    validation_min_gain_pct: float = 0.1  # an improvement lowers the mean validation peak by more than this (points)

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
        if self.planning not in PLANNING_MODES:
            bad.append(f"planning in {PLANNING_MODES}")
        if not self.plan_residual > 0:
            bad.append("plan_residual > 0")
        if self.plan_max_sweeps < 1:
            bad.append("plan_max_sweeps >= 1")
        if self.validation_every_episodes < 1:
            bad.append("validation_every_episodes >= 1")
        if self.validation_patience < 1:
            bad.append("validation_patience >= 1")
        if self.validation_min_gain_pct < 0:
            bad.append("validation_min_gain_pct >= 0")
        if self.change_tolerance < 0:
            bad.append("change_tolerance >= 0")
        if self.decay_episodes is not None and self.decay_episodes < 1:
            bad.append("decay_episodes >= 1 or None")
        if bad:
            raise ValueError("invalid trainer settings, need: " + "; ".join(bad))

    def round_update(self) -> RoundUpdate:
        return RoundUpdate(self.planning, self.backup_sweeps, self.plan_residual, self.plan_max_sweeps)

    def epsilon(self, episode: int) -> float:
        """Exploration rate of episode `episode` (0-based): start at 0, end from decay on."""
        n = self.decay_episodes or self.n_episodes
        frac = min(episode / max(n - 1, 1), 1.0)
        if self.epsilon_schedule == "linear":
            return self.epsilon_start + frac * (self.epsilon_end - self.epsilon_start)
        return self.epsilon_start * (self.epsilon_end / self.epsilon_start) ** frac


@dataclass
class TrainingResult:
    """Training curve (one entry per episode), convergence verdict, settings.

    `converged` is True only when a stop rule other than the budget ended the run and, with
    validation, the kept policy is no worse than the baseline on every validation event."""

    curve: dict  # CURVE_FIELDS -> 1-D numpy array
    converged: bool
    episodes: int
    settings: dict
    decision_matrices: np.ndarray = field(repr=False)  # int64[G, 3, S] at the end
    stop_rule: str = STOP_BUDGET
    kept_tables: AgentTables | None = field(default=None, repr=False)  # the validated policy kept (None: no validation)
    kept_episode: int = -1  # episodes played when the kept policy was validated
    validations: list = field(default_factory=list)  # one dict per validation (TrainingState.validations)
    floor_failures: list = field(default_factory=list)  # validation events where the kept policy is worse than baseline


@dataclass
class TrainingState:
    """Where a training run stands between two rounds: all a checkpoint needs beside the
    tables to continue exactly as an uninterrupted run would."""

    next_episode: int  # first episode of the next round
    curve: dict  # CURVE_FIELDS -> list, one entry per finished episode
    dm_prev: np.ndarray  # int64[G, 3, S], decision matrices after the last round
    unchanged: int  # episodes since the decision matrices last changed (beyond the tolerance)
    converged: bool = False
    stop_rule: str = ""  # set when a rule ended the run (STOP_*)
    kept: AgentTables | None = None  # copy of the tables of the best validated policy
    kept_episode: int = -1
    kept_score: float = np.inf  # its mean validation peak, %
    kept_failures: int = -1  # its validation events worse than the baseline (-1: none validated yet)
    since_kept: int = 0  # validations since the kept policy last improved
    validations: list = field(default_factory=list)  # {"episodes", "mean_peak_pct", "failures", "kept"}

    @classmethod
    def fresh(cls, tables: AgentTables) -> TrainingState:
        return cls(0, {k: [] for k in CURVE_FIELDS}, tables.decision_matrices(), 0, False)

    def validation_record(self) -> dict:
        """The validation bookkeeping as JSON-able values (checkpoints; kept tables apart)."""
        return {
            "stop_rule": self.stop_rule,
            "kept_episode": self.kept_episode,
            "kept_score": None if not np.isfinite(self.kept_score) else float(self.kept_score),
            "kept_failures": self.kept_failures,
            "since_kept": self.since_kept,
            "validations": self.validations,
        }

    def restore_validation(self, rec: dict, kept: AgentTables | None) -> None:
        self.stop_rule = rec.get("stop_rule", "")
        self.kept_episode = int(rec.get("kept_episode", -1))
        score = rec.get("kept_score")
        self.kept_score = np.inf if score is None else float(score)
        self.kept_failures = int(rec.get("kept_failures", -1))
        self.since_kept = int(rec.get("since_kept", 0))
        self.validations = list(rec.get("validations", []))
        self.kept = kept


def validate_round(st: TrainingState, tables: AgentTables, validator: Callable, min_gain_pct: float) -> None:
    """Score the greedy policy of `tables` on the validation events and keep a copy if it is
    better than the kept one: fewer events worse than the baseline, or as many and a mean
    peak lower by more than `min_gain_pct` points (ties keep the earlier policy)."""
    peaks, ok = validator(tables)
    peaks, ok = np.asarray(peaks, dtype=float), np.asarray(ok, dtype=bool)
    failures = int(np.count_nonzero(~ok))
    score = float(np.mean(peaks))
    better = (
        st.kept_failures < 0
        or failures < st.kept_failures
        or (failures == st.kept_failures and score < st.kept_score - min_gain_pct)
    )
    if better:
        st.kept = copy_tables(tables, st.kept)
        st.kept_episode, st.kept_score, st.kept_failures, st.since_kept = st.next_episode, score, failures, 0
    else:
        st.since_kept += 1
    st.validations.append(
        {
            "episodes": st.next_episode,
            "mean_peak_pct": score,
            "failures": failures,
            "worst_peak_pct": float(np.max(peaks)),
            "kept": bool(better),
        }
    )


def episode_rng(seed: int, episode: int) -> np.random.Generator:
    """The generator of episode `episode`: its event and its exploration draws. Keyed by the
    episode index, never by a worker, so any split of the episodes gives the same streams."""
    return np.random.default_rng(np.random.SeedSequence([int(seed), int(episode)]))


def play_episode(
    start: AgentTables,
    run_episode: Callable,
    sample_event: Callable,
    seed: int,
    episode: int,
    epsilon: float,
    max_decisions: int,
    scratch: AgentTables | None = None,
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


def merge_round(
    tables: AgentTables,
    deltas: list,
    n_actions: np.ndarray,
    gamma: np.ndarray,
    update: RoundUpdate = RoundUpdate(),
    solved: Callable | None = None,
    planner: Callable = plan,
) -> np.ndarray | None:
    """End of a round: add the episodes' `deltas` in episode order, then update Q: planning
    "converge" solves eq. 3 on the whole model to `update.plan_residual` (rl.planning: every
    known pair, deterministic order) and returns its per-(agent, paradigm) report; "visited"
    backs up every pair the round visited, `update.backup_sweeps` times over (ascending
    (agent, paradigm, s, a) each time). The one definition of a round's update: the driver
    and the workers holding resident tables both call it.

    `solved() -> (q, report)` gives the Q and report that another process computed with this
    very function from the same tables and deltas (DaskRounds.ahead): they are taken instead
    of computing them again. `planner` is rl.planning.plan or one that gives its very bits
    (ThreadRounds.plan: the (agent, paradigm) pairs on threads)."""
    for delta in deltas:
        merge_delta(tables, delta)
    if solved is not None:
        q, report = solved()
        tables.q[...] = q
        return report
    if update.planning == "converge":
        return planner(tables, n_actions, gamma, update.plan_residual, update.plan_max_sweeps)
    pairs = unique_pairs([d.pair for d in deltas], tables.n_sa.shape)
    for _ in range(update.backup_sweeps):
        backup_pairs(tables, pairs, n_actions, gamma)
    return None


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


def round_jobs(settings: TrainerSettings, first: int) -> list:
    """[(episode, epsilon)] of the round that starts at episode `first` ([] past the budget)."""
    last = min(first + settings.round_episodes, settings.n_episodes)
    return [(ep, settings.epsilon(ep)) for ep in range(first, last)]


def _round(st, tables, map_round, ahead, settings, n_actions, gamma, update, validator, progress) -> None:
    """One round of train(): play, merge and plan, the curve, validation and the stop rules.
    With `ahead` (a map_round that can start the next round early, rlspaace.workflows.parallel)
    the next round's episodes start as soon as this round's deltas are in: the workers merge
    and plan them themselves, and `ahead` returns how to fetch their Q (merge_round's
    `solved`), so this process neither idles them nor plans the same model a third time."""
    first = st.next_episode
    jobs = round_jobs(settings, first)
    tables.ensure_capacity(settings.max_decisions_per_episode)
    outcomes = map_round(tables, jobs)
    for (ep, _), (stats, _) in zip(jobs, outcomes):
        if any(e != ERR_NONE for e in stats.errors):
            raise RuntimeError(
                f"episode {ep}: controller error codes {stats.errors} (see rlspaace.slots ERR_*); "
                "a pool overflow means max_decisions_per_episode is too small"
            )
    every = settings.validation_every_episodes
    last = jobs[-1][0] + 1
    due = validator is not None and (last // every > first // every or last >= settings.n_episodes)
    solved = None
    if ahead is not None:
        # wasted, and discarded, if a stop rule ends the run after this round. Before a
        # validation that is due (and after the budget's last round) the workers only merge
        # and plan the deltas, no episodes: the validation then finds their tables equal to
        # these and runs on them and here at once, neither side waiting out the other's block
        solved = ahead([] if due else round_jobs(settings, last))
    planner = getattr(map_round, "plan", plan)  # threads solve the pairs side by side
    report = merge_round(tables, [d for _, d in outcomes], n_actions, gamma, update, solved, planner)
    sweeps = int(report[..., 0].max()) if report is not None and report.size else settings.backup_sweeps

    dm = tables.decision_matrices()
    changes = int(np.count_nonzero(dm != st.dm_prev))
    st.dm_prev = dm
    st.unchanged = st.unchanged + len(jobs) if changes <= settings.change_tolerance else 0
    for (ep, eps), (stats, _) in zip(jobs, outcomes):
        row = {
            "episode": ep,
            "epsilon": eps,
            "ret": stats.ret,
            "dm_changes": changes,
            "decisions": stats.decisions,
            "violations": stats.violations,
            "settled": stats.settled,
            "plan_sweeps": sweeps,
        }
        for k in CURVE_FIELDS:
            st.curve[k].append(row[k])
        if progress is not None:
            progress(ep, settings.n_episodes, row)
    st.next_episode = last
    late = st.next_episode >= settings.min_episodes
    dm_rule = st.unchanged >= settings.patience and late
    if validator is not None and (dm_rule or due):
        # a round started ahead must not play beside the validation runs (DaskRounds.quiesce)
        getattr(map_round, "quiesce", lambda: None)()
        validate_round(st, tables, validator, settings.validation_min_gain_pct)
    if dm_rule:
        st.stop_rule = STOP_DECISIONS
    elif validator is not None and st.since_kept >= settings.validation_patience and late:
        st.stop_rule = STOP_PLATEAU
    st.converged = bool(st.stop_rule) and (validator is None or st.kept_failures == 0)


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
    validator: Callable | None = None,
) -> TrainingResult:
    """Algorithm 1 in rounds, until a stop rule holds or the budget ends.

    Each round of `settings.round_episodes` episodes plays every episode on the tables of
    the round's start (`map_round(tables, [(episode, epsilon), ...])` returns
    [(EpisodeStats, EpisodeDelta)] in that order, however it spreads them), merges their
    statistics in episode order and updates Q (merge_round: by default planning on the
    whole model to a stated residual). The result depends on `seed` and the settings only,
    not on how the episodes were spread.

    With a `validator(tables) -> (peak % per event, no worse than baseline per event)` the
    greedy policy is scored at the first round boundary after every
    `validation_every_episodes` episodes, when a stop rule holds and at the end of the
    budget; the best one is kept (validate_round) and returned as `kept_tables`. Stop rules,
    first that holds: the decision matrices unchanged for `patience` episodes; no better
    policy in `validation_patience` validations (both only from `min_episodes` on).

    `par` are the controller rows (gamma and action counts of each agent); `state` resumes
    from a checkpoint (`tables` then being its tables); `after_round(state, tables)` is
    called after every round (checkpoints; it may raise to stop the run);
    `progress(episode, n_episodes, row)` after each episode with its curve row.
    """
    settings.validate()
    map_round = map_round or local_rounds(run_episode, sample_event, seed, settings.max_decisions_per_episode)
    n_actions, gamma = backup_spec(par, tables.n_agents)
    update = settings.round_update()
    st = state or TrainingState.fresh(tables)
    ahead = getattr(map_round, "ahead", None)
    try:
        while not st.stop_rule and st.next_episode < settings.n_episodes:
            _round(st, tables, map_round, ahead, settings, n_actions, gamma, update, validator, progress)
            if after_round is not None:
                after_round(st, tables)
    finally:
        getattr(map_round, "settle", lambda: None)()
    failures = []
    if validator is not None and st.kept_failures > 0:
        peaks, ok = validator(st.kept)
        failures = [name for name, good in zip(validator.names, ok) if not good]
    return TrainingResult(
        curve={k: np.asarray(v) for k, v in st.curve.items()},
        converged=st.converged,
        episodes=len(st.curve["episode"]),
        settings=asdict(settings),
        decision_matrices=st.dm_prev,
        stop_rule=st.stop_rule or STOP_BUDGET,
        kept_tables=st.kept,
        kept_episode=st.kept_episode,
        validations=list(st.validations),
        floor_failures=failures,
    )
