"""Supplementary controller settings: SPAACE (paper eq. 4) and RL-SPAACE (eq. 1-3).

These models are the one source of every controller default; rlspaace.sim.build turns them
into the slot rows of rlspaace.slots.
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field, StrictInt, model_validator

from rlspaace.scenario.base import Model, linspace, nested_error
from rlspaace.slots import MAX_ACTIONS

PARADIGMS = ("increase", "decrease", "disturbance")


class SpaaceSettings(Model):
    """SPAACE with a linear predictor (paper eq. 4). Defaults are Case 1."""

    m: float = Field(0.4, ge=0, le=2.0, description="set point scaling factor")
    t_pred_s: float = Field(400e-6, ge=0, description="prediction horizon of the linear predictor, s")
    x_min_pu: float = Field(0.8, description="lower limit: x' = x_sp(1+m) when the prediction is below it, pu")
    x_max_pu: float = Field(1.2, description="upper limit: x' = x_sp(1-m) when the prediction is above it, pu")
    limits_relative: bool = Field(
        False, description="if true, x_min_pu/x_max_pu are multiples of the current x_sp instead of absolute pu"
    )
    comm_interval_s: float | None = Field(
        None, gt=0, description="SPAACE's own communication interval, s (default simulation.comm_interval_s)"
    )

    @model_validator(mode="after")
    def _limits(self) -> SpaaceSettings:
        if self.x_min_pu >= self.x_max_pu:
            raise nested_error(
                [("x_min_pu", f"x_min_pu = {self.x_min_pu!r} must be below x_max_pu = {self.x_max_pu!r}")]
            )
        return self


class ParadigmSettings(Model):
    """Action set and state discretisation of one paradigm's Q-table."""

    actions_m: list[float] = Field(
        min_length=1,
        max_length=MAX_ACTIONS,
        description=f"discrete values of m (eq. 1), 1 to {MAX_ACTIONS} (the controller's slots per paradigm)",
    )
    e_range: tuple[float, float] = Field(
        strict=False, description="range of the (normalised) error covered by the e bins"
    )
    de_dt_range_per_s: tuple[float, float] = Field(
        strict=False, description="range of the (normalised) error rate covered by the de/dt bins, 1/s"
    )
    normalise_by: Literal["step_size", "setpoint", "none"] = Field(
        description="divide e and de/dt by |step size|, by |x_sp|, or not at all"
    )
    action_reference: Literal["setpoint", "scale"] = Field(
        "setpoint",
        description="setpoint: x' = (1 -/+ m) x_sp (eq. 1); scale: x' = x_sp -/+ m * scale, m in units of "
        "the normalisation scale (the step size for set point steps), so one table serves every target",
    )

    @model_validator(mode="after")
    def _ranges(self) -> ParadigmSettings:
        issues = []
        for name in ("e_range", "de_dt_range_per_s"):
            lo, hi = getattr(self, name)
            if not lo < hi:
                issues.append((name, f"{name} must be increasing, received ({lo!r}, {hi!r})"))
        if issues:
            raise nested_error(issues)
        return self


class Paradigms(Model):
    """Defaults: ../shared/DESIGN.md section 2 (increase pulls x_sp back, decrease and disturbance push)."""

    increase: ParadigmSettings = Field(
        default_factory=lambda: ParadigmSettings(
            actions_m=linspace(0.0, 0.95, 5),
            e_range=(-0.3, 1.05),
            de_dt_range_per_s=(-5000.0, 5000.0),
            normalise_by="step_size",
        ),
        description="set point increase: x' = (1 - m) x_sp",
    )
    decrease: ParadigmSettings = Field(
        default_factory=lambda: ParadigmSettings(
            actions_m=linspace(0.0, 1.75, 5),
            e_range=(-1.05, 0.3),
            de_dt_range_per_s=(-5000.0, 5000.0),
            normalise_by="step_size",
        ),
        description="set point decrease: x' = (1 + m) x_sp",
    )
    disturbance: ParadigmSettings = Field(
        default_factory=lambda: ParadigmSettings(
            actions_m=linspace(-0.8, 0.8, 7),
            e_range=(-0.3, 0.3),
            de_dt_range_per_s=(-2000.0, 2000.0),
            normalise_by="setpoint",
        ),
        description="external disturbance (x_sp unchanged): x' = (1 + m) x_sp",
    )


class RlSpaaceSettings(Model):
    paradigms: Paradigms = Field(default_factory=Paradigms, description="per paradigm actions and state ranges")
    n_e_bins: StrictInt = Field(25, ge=2, description="number of error bins")
    n_de_bins: StrictInt = Field(100, ge=2, description="number of error-rate bins")
    penalty_lambda: float = Field(0.1, ge=0, description="penalty on |delta m| in the reward (eq. 2, lambda)")
    gamma: float = Field(
        0.99,
        ge=0,
        lt=1,
        description="discount factor (eq. 3); near 1 so a held offset (-|e| forever) costs more than settling",
    )
    epsilon_start: float = Field(0.3, ge=0, le=1, description="exploration rate at the first episode")
    epsilon_end: float = Field(0.1, ge=0, le=1, description="exploration rate after the decay")
    epsilon_decay_episodes: StrictInt = Field(200, ge=1, description="episodes over which epsilon decays linearly")
    settle_band: float = Field(
        0.02, gt=0, lt=1, description="|e| below this fraction (of |step| or |x_sp|) counts as settled"
    )
    trigger_band: float = Field(
        0.05,
        gt=0,
        lt=1,
        description="a disturbance transient starts when |e| exceeds this fraction of |x_sp| (above settle_band)",
    )
    trigger_t_pred_s: float = Field(
        0.0,
        ge=0,
        le=0.1,
        description=(
            "disturbances only: the agent's state, its settle-band pass-through and the trigger (once the "
            "response has been quiet for settle_hold_decisions) use the predicted error e + t_pred de/dt "
            "(SPAACE's linear predictor, eq. 4), so a fast disturbance is met in its first sample; the "
            "reward and the settle rule keep the measured e. 0: the measured e everywhere"
        ),
    )
    onset_state: bool = Field(
        False,
        description=(
            "disturbances only: the decision at which the trigger fires (every disturbance transient's first, "
            "a ring-down's re-trigger too) gets a state of its own (one more state per agent, index n_e_bins * "
            "n_de_bins), so an onset does not share its (e, de/dt) bin with a ring-down passing the same values. "
            "false: the paper's (e, de/dt) state. No shipped case uses it (Case 4: docs/results.md)"
        ),
    )
    settle_hold_decisions: StrictInt = Field(
        10, ge=1, description="decisions inside the band before the transient ends"
    )
    limit_band: float = Field(0.2, gt=0, description="overshoot/undershoot limit beyond the target, fraction of |x_sp|")
    pass_through_in_band: bool = Field(
        True,
        description=(
            "inside the settle band issue x_sp unchanged (eq. 1 'otherwise'); false: the agent acts until settled"
        ),
    )
    limit_reference: Literal["setpoint", "setpoint_or_step"] = Field(
        "setpoint",
        description="the limit band is a fraction of |x_sp| (paper) or, for set point steps, of max(|x_sp|, |step|)",
    )
    violation_reward: float = Field(-1000.0, lt=0, description="reward for a decision beyond the limit band")
    violation_terminal: bool = Field(
        True,
        description="a limit violation ends the training transient (paper); false: it is only penalised",
    )

    @model_validator(mode="after")
    def _eps(self) -> RlSpaaceSettings:
        if self.trigger_band <= self.settle_band:
            raise nested_error(
                [
                    (
                        "trigger_band",
                        f"trigger_band = {self.trigger_band!r} must exceed settle_band = {self.settle_band!r}",
                    )
                ]
            )
        if self.epsilon_end > self.epsilon_start:
            raise nested_error(
                [("epsilon_end", f"epsilon_end = {self.epsilon_end!r} exceeds epsilon_start = {self.epsilon_start!r}")]
            )
        return self


class ControllerSettings(Model):
    spaace: SpaaceSettings | None = Field(
        default_factory=SpaaceSettings, description="SPAACE settings (null: SPAACE not evaluated in this case)"
    )
    rl_spaace: RlSpaaceSettings = Field(default_factory=RlSpaaceSettings, description="RL-SPAACE settings")
