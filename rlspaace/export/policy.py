"""The greedy RL-SPAACE policy of a training file as plain data, and its Python reference.

A Policy holds, per inverter and paradigm, the decision matrix (greedy action per e bin x
de/dt bin, -1 never visited), the m values, the bin ranges and the default action (the
smallest |m|, lowest index on ties), plus the settle band inside which pass-in-band
forces the default action. `action_index` is the evaluation decision of
rlspaace.control.supplementary (greedy among tried actions, the default elsewhere) on the
binning of rlspaace.rl.discretise, which it calls.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rlspaace import store
from rlspaace.rl.discretise import state_index
from rlspaace.slots import PARADIGM_NAMES


@dataclass(frozen=True)
class ParadigmPolicy:
    paradigm: str
    matrix: np.ndarray  # int64[n_e, n_de]
    actions_m: np.ndarray
    e_range: tuple[float, float]
    de_dt_range_per_s: tuple[float, float]
    default_action: int
    action_reference: str


@dataclass(frozen=True)
class Policy:
    inverter: str
    paradigms: tuple[ParadigmPolicy, ...]  # in PARADIGM_NAMES order
    settle_band: float
    pass_in_band: bool

    def action_index(self, paradigm: int, e_norm: float, de_norm_per_s: float) -> int:
        pp = self.paradigms[paradigm]
        if self.pass_in_band and abs(e_norm) <= self.settle_band:
            return pp.default_action
        n_e, n_de = pp.matrix.shape
        s = state_index(
            float(e_norm),
            float(de_norm_per_s),
            pp.e_range[0],
            pp.e_range[1],
            pp.de_dt_range_per_s[0],
            pp.de_dt_range_per_s[1],
            n_e,
            n_de,
        )
        a = int(pp.matrix.reshape(-1)[s])
        return pp.default_action if a < 0 else a

    def m(self, paradigm: int, e_norm: float, de_norm_per_s: float) -> float:
        return float(self.paradigms[paradigm].actions_m[self.action_index(paradigm, e_norm, de_norm_per_s)])


def read_policies(path: str | Path) -> list[Policy]:
    """One Policy per inverter of a training file (rlspaace.store readers)."""
    p = Path(path)
    mats = store.read_decision_matrices(p, "training")
    if not mats:
        raise store.ResultFileError(p, "holds no agent tables (/agents is empty)")
    metas = {(m.inverter, m.paradigm): m for m in store.read_agent_metas(p)}
    rl = json.loads(store.read_hyperparameters(p, "training").get("rl_spaace", "{}") or "{}")
    out = []
    for inv in sorted({m.inverter for m in mats}):
        by = {m.paradigm: m for m in mats if m.inverter == inv}
        missing = [n for n in PARADIGM_NAMES if n not in by]
        if missing:
            raise store.ResultFileError(p, f"agent {inv} lacks the paradigm(s) {missing}")
        pps = []
        for n in PARADIGM_NAMES:
            d = by[n]
            if d.e_range is None or d.de_dt_range_per_s is None:
                raise store.ResultFileError(p, f"agent {inv}/{n} records no bin ranges")
            if metas[(inv, n)].onset_state:
                raise store.ResultFileError(p, f"agent {inv}/{n} has an onset state, which an exported policy lacks")
            m = np.asarray(d.actions_m, dtype=np.float64)
            pps.append(
                ParadigmPolicy(
                    n,
                    np.asarray(d.matrix, dtype=np.int64),
                    m,
                    d.e_range,
                    d.de_dt_range_per_s,
                    int(np.argmin(np.abs(m))),
                    metas[(inv, n)].action_reference or "setpoint",
                )
            )
        out.append(
            Policy(inv, tuple(pps), float(rl.get("settle_band", 0.02)), bool(rl.get("pass_through_in_band", True)))
        )
    return out
