"""Does a training file fit the scenario it is about to control? (issue 13, item 1)

Two rules, checked before any run uses stored tables:

* **fit**: the file's agents must be the scenario's: the same supervised inverters (agent
  rows), paradigms, bin counts, bin ranges, action lists and action readings. A table that
  does not fit would index states or actions that mean something else (or make the engine
  pass set points through unchanged with ERR_TABLE_SHAPE), so it is refused: TableMismatch.
* **stale**: tables that fit but were trained on another scenario text (another case under
  the same name, another seed, changed settings) are refused unless the caller allows stale
  results; then they are reported through `warn`.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from pathlib import Path

from rlspaace import store
from rlspaace.errors import UserError
from rlspaace.scenario.schema import PARADIGMS, Scenario

#: AgentMeta fields compared, with the words a message uses for them
_FIELDS = (
    ("agent_index", "agent row"),
    ("n_e", "e bins"),
    ("n_de", "de/dt bins"),
    ("actions_m", "actions"),
    ("e_range", "e range"),
    ("de_dt_range_per_s", "de/dt range (1/s)"),
    ("normalise_by", "normalise_by"),
    ("action_reference", "action_reference"),
    ("onset_state", "onset state"),
)


class TableMismatch(UserError):
    """The training file's agents are not the scenario's (exit 2)."""


class StaleTraining(UserError):
    """The training file fits but was trained on another scenario text (exit 2 unless allowed)."""


def scenario_agent_metas(s: Scenario) -> list[store.AgentMeta]:
    """What a training file of `s` must hold: one AgentMeta per supervised inverter and paradigm
    (the same records rlspaace.workflows writes)."""
    out = []
    for g, inv in enumerate(s.supervised_inverters):
        rl = s.rl_spaace_of(inv.name)
        for name in PARADIGMS:
            p = getattr(rl.paradigms, name)
            out.append(
                store.AgentMeta(
                    inverter=inv.name,
                    paradigm=name,
                    agent_index=g,
                    actions_m=tuple(float(a) for a in p.actions_m),
                    n_e=rl.n_e_bins,
                    n_de=rl.n_de_bins,
                    e_range=tuple(float(v) for v in p.e_range),
                    de_dt_range_per_s=tuple(float(v) for v in p.de_dt_range_per_s),
                    normalise_by=p.normalise_by,
                    action_reference=p.action_reference,
                    onset_state=rl.onset_state,
                )
            )
    return out


def mismatches(stored: list[store.AgentMeta], wanted: list[store.AgentMeta]) -> list[str]:
    """One line per difference between the file's agents and the scenario's (empty: they fit)."""
    have = {(m.inverter, m.paradigm): m for m in stored}
    want = {(m.inverter, m.paradigm): m for m in wanted}
    out = []
    missing = sorted(set(want) - set(have))
    extra = sorted(set(have) - set(want))
    if missing:
        out.append("no agent for " + ", ".join(f"{i} / {p}" for i, p in missing))
    if extra:
        out.append("agents the scenario does not supervise: " + ", ".join(f"{i} / {p}" for i, p in extra))
    for key in sorted(set(have) & set(want)):
        h, w = have[key], want[key]
        for field, words in _FIELDS:
            a, b = getattr(h, field), getattr(w, field)
            if isinstance(a, tuple):
                a, b = tuple(float(v) for v in a), tuple(float(v) for v in b)
            if a != b:
                out.append(f"{key[0]} / {key[1]}: {words} {_show(a)} in the file, {_show(b)} in the scenario")
    return out


def _show(v) -> str:
    if isinstance(v, tuple):
        return "[" + ", ".join(f"{x:g}" for x in v) + "]"
    return repr(v) if isinstance(v, str) else str(v)


def check_fit(s: Scenario, path: Path) -> None:
    """Raise TableMismatch naming both files and every difference if `path` does not fit `s`."""
    diffs = mismatches(store.read_agent_metas(path), scenario_agent_metas(s))
    if diffs:
        src = s.source_path or f"scenario {s.name!r}"
        raise TableMismatch(
            f"{path} does not fit {src}: "
            + "; ".join(diffs)
            + f" (retrain: `rlspaace train {s.source_path or 'SCENARIO'}`)"
        )


def stale_message(s: Scenario, path: Path, trained_sha256: str) -> str:
    src = s.source_path or f"scenario {s.name!r}"
    return (
        f"{path} was trained on another scenario text than {src} (sha256 {trained_sha256[:12]} in the file, "
        f"{(s.source_sha256 or '?')[:12]} now): another case or seed under the same name, or changed settings"
    )


def check_stale(s: Scenario, path: Path, *, allow_stale: bool, warn: Callable[[str], None] | None = None) -> None:
    """The stale-results rule: refuse (StaleTraining) or, with `allow_stale`, report through `warn`."""
    if s.source_sha256 is None:
        return  # a scenario built in code has no text to compare
    trained = str(store.read_provenance(path, "training").get("scenario_sha256", ""))
    if trained == s.source_sha256:
        return
    msg = stale_message(s, path, trained)
    if not allow_stale:
        raise StaleTraining(msg + "; retrain, or pass --allow-stale to use it anyway")
    text = msg + " (used anyway: --allow-stale)"
    if warn is None:
        warnings.warn(text, stacklevel=2)
    else:
        warn(text)
