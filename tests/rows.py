"""Controller rows for tests, from the scenario schema's default models (the one source of
defaults): `row(kind, **overrides)` = make_par with RlSpaaceSettings() / SpaaceSettings()
values, the schema's default communication interval and an ideal channel (delay 0)."""

from __future__ import annotations

import numpy as np

from rlspaace import slots as L
from rlspaace.scenario.schema import RlSpaaceSettings, SimulationSpec, SpaaceSettings
from rlspaace.sim.controllers import rl_spaace_keywords, spaace_keywords


def schema_keywords() -> dict:
    """make_par keywords of the schema's default RL-SPAACE and SPAACE settings (the scenario ->
    make_par mapping is rlspaace.sim.controllers', written once)."""
    return dict(
        comm_interval_s=SimulationSpec.model_fields["comm_interval_s"].default,
        delay_intervals=0,
        **spaace_keywords(SpaaceSettings()),
        **rl_spaace_keywords(RlSpaaceSettings()),
    )


def row(kind, **overrides) -> np.ndarray:
    """One `par` row of `kind` with the schema defaults, `overrides` in make_par's names."""
    kw = schema_keywords()
    unknown = set(overrides) - set(kw) - {"agent", "sp_change_tol", "scale_floor"}
    if unknown:
        raise TypeError(f"unknown make_par keywords {sorted(unknown)}")
    kw.update(overrides)
    return L.make_par(kind, **kw)
