"""Controller rows for tests, from the scenario schema's default models (the one source of
defaults): `row(kind, **overrides)` = make_par with RlSpaaceSettings() / SpaaceSettings()
values, the schema's default communication interval and an ideal channel (delay 0)."""

from __future__ import annotations

import numpy as np

from rlspaace import slots as L
from rlspaace.scenario.schema import PARADIGMS, RlSpaaceSettings, SimulationSpec, SpaaceSettings


def schema_keywords() -> dict:
    """make_par keywords of the schema's default RL-SPAACE and SPAACE settings."""
    rl, sp = RlSpaaceSettings(), SpaaceSettings()
    pars = [getattr(rl.paradigms, p) for p in PARADIGMS]
    return dict(
        comm_interval_s=SimulationSpec.model_fields["comm_interval_s"].default, delay_intervals=0,
        spaace_m=sp.m, spaace_t_pred_s=sp.t_pred_s, spaace_relative=sp.limits_relative,
        spaace_x_min=sp.x_min_pu, spaace_x_max=sp.x_max_pu,
        trigger_band=rl.trigger_band, settle_band=rl.settle_band, settle_count=rl.settle_hold_decisions,
        limit_band=rl.limit_band, limit_of_step=rl.limit_reference == "setpoint_or_step",
        pass_in_band=rl.pass_through_in_band, violation_terminal=rl.violation_terminal,
        dist_scale_mode=L.DIST_SCALE_SETPOINT if rl.paradigms.disturbance.normalise_by == "setpoint"
        else L.DIST_SCALE_FIXED,
        lam=rl.penalty_lambda, gamma=rl.gamma, violation_reward=rl.violation_reward,
        n_e=rl.n_e_bins, n_de=rl.n_de_bins,
        e_range=tuple(tuple(p.e_range) for p in pars),
        de_range_per_s=tuple(tuple(p.de_dt_range_per_s) for p in pars),
        m_values=tuple(tuple(p.actions_m) for p in pars),
        action_of_scale=tuple(p.action_reference == "scale" for p in pars),
    )


def row(kind, **overrides) -> np.ndarray:
    """One `par` row of `kind` with the schema defaults, `overrides` in make_par's names."""
    kw = schema_keywords()
    unknown = set(overrides) - set(kw) - {"agent", "sp_change_tol", "scale_floor"}
    if unknown:
        raise TypeError(f"unknown make_par keywords {sorted(unknown)}")
    kw.update(overrides)
    return L.make_par(kind, **kw)
