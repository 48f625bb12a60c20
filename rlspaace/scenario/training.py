"""The training distribution and budget of RL-SPAACE (Algorithm 1)."""

from __future__ import annotations

from typing import Literal

from pydantic import Field, StrictInt, model_validator

from rlspaace.scenario.base import MAX_DISTRIBUTIONS, Model, nested_error
from rlspaace.scenario.events import DecreaseDistribution, IncreaseDistribution, TrainingDistribution

#: keys of format 1 and what replaced them (rlspaace migrate rewrites them)
RENAMED_TRAINING_KEYS = {"settle_time_s": "pre_event_s", "episode_length_s": "post_event_s"}


def _default_distributions() -> list:
    return [IncreaseDistribution(kind="setpoint_increase"), DecreaseDistribution(kind="setpoint_decrease")]


class TrainingSpec(Model):
    distributions: list[TrainingDistribution] = Field(
        default_factory=_default_distributions,
        min_length=1,
        max_length=MAX_DISTRIBUTIONS,
        description="what a training episode does; each episode draws one (by weight) from the seeded generator",
    )
    max_episodes: StrictInt = Field(2000, ge=1, le=10_000_000, description="episode budget")
    patience_episodes: StrictInt = Field(
        50, ge=1, description="stop when the decision matrix is unchanged for this many successive episodes"
    )
    convergence_tolerance_states: StrictInt = Field(
        0,
        ge=0,
        description="an episode counts as unchanged when at most this many states changed their greedy action "
        "(0: the strict reading; with epsilon > 0 exploration keeps adding states)",
    )
    # 16 (issue 18): with planning on the learned model and the kept validated policy, rounds of
    # 16 and 64 no longer break Case 5 or Case 1 seeds; 16 gave the tightest Case 1 decrease
    # (seeds 101-105: 21.4-23.2 %, against 17-38 % at 64), and two workers gain from it
    # (docs/results.md, docs/scaling.md).
    round_episodes: StrictInt = Field(
        16,
        ge=1,
        le=100_000,
        description="episodes per training round: a round's episodes all start from the tables of the round's "
        "start, their statistics are merged and Q is backed up before the next round (the unit of "
        "parallel training: up to this many workers help; the result does not depend on their number)",
    )
    backup_sweeps: StrictInt = Field(
        1,
        ge=1,
        le=1000,
        description="eq. 3 backups of every pair a round visited, repeated this many times in ascending order after "
        "the round's statistics are merged (more carry values further along the visited states per "
        "round; with rounds of 16, 5 sweeps kept Case 5 at 4-5 % where 1 gave 8-42 %, docs/scaling.md)",
    )
    planning: Literal["converge", "visited"] = Field(
        "converge",
        description="Q update after each round's merge: 'converge' solves eq. 3 on the whole learned model (every "
        "known pair, Gauss-Seidel sweeps in state order) until no state value moves by more than "
        "plan_residual, so the tables do not depend on how many episodes a round held; 'visited' backs "
        "up only the round's visited pairs, backup_sweeps times (the trainer before issue 18)",
    )
    plan_residual: float = Field(
        1e-4,
        gt=0,
        le=1.0,
        description="planning 'converge': stop sweeping when no state value changed by more than this (reward "
        "units); every pair's Bellman residual is then at most gamma times it",
    )
    plan_max_sweeps: StrictInt = Field(
        10_000,
        ge=1,
        le=10_000_000,
        description="planning 'converge': sweep cap per agent, paradigm and round (the training curve's "
        "plan_sweeps shows how many ran)",
    )
    validation_events: StrictInt = Field(
        8,
        ge=0,
        le=10_000,
        description="events of the fixed validation set (drawn from the training distribution with generator "
        "seed + 3000017, each training distribution its weight's share, never the evaluation events) on "
        "which the greedy policy is scored during training; the best policy is kept, and a kept policy "
        "worse than the baseline on any of them is reported by name and never called converged. 0: no "
        "validation, the last tables are kept",
    )
    validation_strata: Literal["distribution", "none"] = Field(
        "distribution",
        description="distribution: each training distribution gets its weight's share of the validation events "
        "(Case 1 validates on 4 increases and 4 decreases for every seed); none: each event's distribution is "
        "drawn by weight, as before issue 18's second pass (docs/results.md has both)",
    )
    validation_every_episodes: StrictInt = Field(
        100,
        ge=1,
        le=10_000_000,
        description="validate at the first round boundary after every this many episodes (and when a stop rule "
        "holds or the budget ends)",
    )
    validation_patience: StrictInt = Field(
        5,
        ge=1,
        le=100_000,
        description="stop rule 'validation plateau': this many validations in a row without a better policy",
    )
    validation_min_gain_pct: float = Field(
        0.1,
        ge=0,
        le=100.0,
        description="a policy is better when it beats the baseline on more validation events, or on as many "
        "and lowers the mean validation peak by more than this many points",
    )
    validation_s_e_ratio: float = Field(
        2.0,
        gt=0,
        le=1000.0,
        description="safety floor: a validation event counts as worse than the baseline when its peak exceeds the "
        "baseline's, its S_e exceeds this multiple of the baseline's, or a set point step never reaches "
        "its target (1.0 would refuse every Case 3 policy: they lower the peak at 1.2-1.5x the S_e; a "
        "Case 5 policy kept without this bound had 3x)",
    )
    checkpoint_every_episodes: StrictInt = Field(
        200,
        ge=1,
        description="write a training checkpoint (results/<scenario>/training.checkpoint.h5) at the first round "
        "boundary after every this many episodes; `rlspaace train --resume` continues from it",
    )
    pre_event_s: float = Field(
        1e-3,
        gt=0,
        le=10.0,
        description="time from the start of an episode to its event, s (the plant starts in exact steady "
        "state, so a few communication intervals suffice)",
    )
    post_event_s: float = Field(
        0.3,
        gt=0,
        le=10.0,
        description="simulated time after the event, s; an episode ends earlier once every agent's transient has ended",
    )
    end_hold_s: float = Field(
        0.0,
        ge=0,
        le=10.0,
        description=(
            "a training episode that would end (every agent's transient ended) runs on this long, s, and goes on "
            "learning if a transient starts again (a fault's ring-down can re-trigger a few ms after the first "
            "settled; the evaluation sees it). 0: it ends at once"
        ),
    )

    @model_validator(mode="before")
    @classmethod
    def _format1_keys(cls, data):
        if isinstance(data, dict):
            old = [k for k in RENAMED_TRAINING_KEYS if k in data]
            if old:
                renames = ", ".join(f"{k} -> {RENAMED_TRAINING_KEYS[k]}" for k in old)
                raise ValueError(
                    f"{old[0]}: renamed in scenario format 2 ({renames}; the episode's event came at "
                    "min(settle_time_s, 1 ms) and it ran episode_length_s after it); "
                    "run `rlspaace migrate FILE` to rewrite the file"
                )
        return data

    @model_validator(mode="after")
    def _ranges(self) -> TrainingSpec:
        issues = []
        for i, d in enumerate(self.distributions):
            for name, lo, hi in d.bounds():
                if lo > hi:
                    issues.append((f"distributions[{i}].{name}", f"lower end {lo!r} exceeds upper end {hi!r}"))
            issues.extend((f"distributions[{i}].{name}", msg) for name, msg in d.order_issues())
        if issues:
            raise nested_error(issues)
        return self

    @property
    def t_end_s(self) -> float:
        return self.pre_event_s + self.post_event_s
