"""Agent tables in result files: the one format, /agents/<inverter>/<paradigm>.

A training file stores each (agent, paradigm) once, as an AgentRecord group, and
:func:`read_tables` rebuilds rlspaace.rl.tables.AgentTables from those groups exactly:
the same q, n_sa, r_sum and the same successor pool, list order included, so a
reloaded table decides and keeps learning bit for bit like the one that was saved.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import h5py
import numpy as np

from rlspaace.rl.model import successor_lists
from rlspaace.rl.tables import AgentTables
from rlspaace.slots import PARADIGM_NAMES
from rlspaace.store.errors import ResultFileError
from rlspaace.store.h5 import (
    atomic_h5,
    attr,
    attrs_dict,
    open_result,
    read_array,
    require,
    text,
    text_array,
    write_attrs,
    write_columns,
    write_dataset,
    write_provenance,
)
from rlspaace.store.records import AgentMeta, AgentRecord, SparseTransitions

_RETRAIN = "run `rlspaace train` on the scenario again"


# -- AgentTables -> records ------------------------------------------------------------------
def _check_name(name: str, what: str) -> None:
    if not name or name in (".", "..") or "/" in name or "\0" in name:
        raise ValueError(f"{what} {name!r} cannot name an HDF5 group (empty, '.', '..' or contains '/')")


def _check_cover(tables: AgentTables, agents: Sequence[AgentMeta]) -> None:
    got = {(m.agent_index, m.paradigm) for m in agents}
    want = {(g, p) for g in range(tables.n_agents) for p in PARADIGM_NAMES}
    if len(got) != len(agents) or got != want:
        extra = sorted(got - want)
        raise ValueError(
            f"agents must name each (agent row, paradigm) of the tables once: tables have "
            f"{tables.n_agents} agent(s) x {PARADIGM_NAMES}; missing {sorted(want - got)}, "
            f"unknown {extra}, {len(agents)} given"
        )
    names: dict[int, str] = {}
    for m in agents:
        _check_name(m.inverter, "inverter name")
        if names.setdefault(m.agent_index, m.inverter) != m.inverter:
            raise ValueError(f"agent row {m.agent_index} is named both {names[m.agent_index]!r} and {m.inverter!r}")
    if len(set(names.values())) != len(names):
        raise ValueError(f"two agent rows share an inverter name: {names}")


def agent_records(tables: AgentTables, agents: Sequence[AgentMeta]) -> list[AgentRecord]:
    """The stored form of every (agent, paradigm) of ``tables``; ``agents`` names each once.

    Raises ValueError if a table cannot be stored exactly (entries beyond a paradigm's
    action count, a non-zero terminal row, NaN or inf).
    """
    tables.validate()
    _check_cover(tables, agents)
    s_all = tables.n_states
    succ_state, succ_count, succ_next = tables.succ_state, tables.succ_count, tables.succ_next
    out = []
    for m in agents:
        g, p, n_a = m.agent_index, PARADIGM_NAMES.index(m.paradigm), len(m.actions_m)
        where = f"agent {m.inverter} / {m.paradigm}"
        n_grid = m.n_e * m.n_de
        if n_grid + m.onset_state != s_all:
            raise ValueError(
                f"{where}: n_e * n_de = {n_grid} (onset state: {m.onset_state}), the tables have {s_all} states"
            )
        if not 1 <= n_a <= tables.n_actions:
            raise ValueError(f"{where}: {n_a} actions, the tables are {tables.n_actions} wide")
        q, dm = tables.q[g, p], tables.decision_matrix(g, p)
        rest = (q[:, n_a:], tables.n_sa[g, p, :, n_a:], tables.r_sum[g, p, :, n_a:], tables.head[g, p, :, n_a:] + 1)
        if any(np.any(r != 0) for r in rest) or np.any(q[s_all] != 0):
            raise ValueError(
                f"{where}: entries beyond its {n_a} actions or in the terminal row are set; "
                "the stored form would lose them"
            )
        for name, arr in (("q", q), ("r_sum", tables.r_sum[g, p])):
            if not np.all(np.isfinite(arr)):
                raise ValueError(f"{where}: {name} holds NaN or inf; refusing to store a broken policy")
        ss, aa, kk = successor_lists(tables.head, succ_next, g, p, n_a)
        nn, cc = succ_state[g, kk], succ_count[g, kk]
        out.append(
            AgentRecord(
                inverter=m.inverter,
                paradigm=m.paradigm,
                q=q[:s_all, :n_a].copy(),
                actions_m=np.asarray(m.actions_m, dtype=np.float64),
                visits=tables.n_sa[g, p, :, :n_a].copy(),
                reward_sum=tables.r_sum[g, p, :, :n_a].copy(),
                transitions=SparseTransitions(ss, aa, nn, cc, kk),
                decision_matrix=dm[:n_grid].reshape(m.n_e, m.n_de),
                attrs={
                    "agent_index": g,
                    "paradigm_index": p,
                    "n_e_bins": m.n_e,
                    "n_de_bins": m.n_de,
                    "e_range": [float(v) for v in m.e_range],
                    "de_dt_range_per_s": [float(v) for v in m.de_dt_range_per_s],
                    "normalise_by": m.normalise_by,
                    "action_reference": m.action_reference,
                    # greedy action of the onset state (-1 never visited); absent: no onset state
                    **({"onset_action": int(dm[n_grid])} if m.onset_state else {}),
                },
            )
        )
    return out


# -- writing ---------------------------------------------------------------------------------
def write_agent(f: h5py.File, agent: AgentRecord) -> h5py.Group:
    """One AgentRecord under /agents/<inverter>/<paradigm>."""
    _check_name(agent.inverter, "inverter name")
    _check_name(agent.paradigm, "paradigm name")
    g = f.require_group("agents").require_group(agent.inverter).create_group(agent.paradigm)
    q = np.asarray(agent.q, dtype=np.float64)
    n_s, n_a = q.shape
    for name, data, dtype in (
        ("q", q, np.float64),
        ("visits", agent.visits, np.int64),
        ("reward_sum", agent.reward_sum, np.float64),
    ):
        arr = np.asarray(data, dtype=dtype)
        if arr.shape != (n_s, n_a):
            raise ValueError(
                f"agent {agent.inverter}/{agent.paradigm}: {name} has shape {arr.shape}, expected {(n_s, n_a)}"
            )
        write_dataset(g, name, arr)
    actions = np.asarray(agent.actions_m, dtype=np.float64)
    if actions.shape != (n_a,):
        raise ValueError(f"actions_m has shape {actions.shape}, expected ({n_a},)")
    write_dataset(g, "actions_m", actions, units="1")
    tr = g.create_group("transitions")
    tr.attrs["n_states"] = n_s
    tr.attrs["n_actions"] = n_a
    tr.attrs["format"] = "coo: N(s, a, s_next) = count; s_next = n_states is the terminal state"
    names = ("s", "a", "s_next", "count") + (("pool_index",) if agent.transitions.pool_index is not None else ())
    for name in names:
        write_dataset(tr, name, getattr(agent.transitions, name))
    write_dataset(g, "decision_matrix", np.asarray(agent.decision_matrix, dtype=np.int16))
    if agent.decision_history:
        write_columns(g.create_group("decision_history"), agent.decision_history)
    if agent.training_curve:
        write_columns(g.create_group("training_curve"), agent.training_curve)
    write_attrs(g, agent.attrs)
    return g


def write_training(
    path: str | Path,
    *,
    provenance: Mapping,
    hyperparameters: Mapping,
    tables: AgentTables,
    agents: Sequence[AgentMeta],
    curve: Mapping[str, Sequence],
    checkpoint: Mapping | None = None,
) -> Path:
    """The training file, atomically: provenance, /hyperparameters, /agents (the tables, once)
    and /training_curve (one entry per episode); `checkpoint` attributes go to /checkpoint
    (a training checkpoint, rlspaace.store.checkpoint)."""
    records = agent_records(tables, agents)
    path = Path(path)
    with atomic_h5(path) as f:
        write_provenance(f, provenance, "training")
        write_attrs(f.create_group("hyperparameters"), hyperparameters)
        top = f.create_group("agents")
        top.attrs["n_agents"] = tables.n_agents
        top.attrs["n_states"] = tables.n_states
        top.attrs["table_width"] = tables.n_actions
        top.attrs["paradigm_names"] = text_array(PARADIGM_NAMES)
        for rec in records:
            write_agent(f, rec)
            inv = top[rec.inverter]
            inv.attrs["agent_index"] = rec.attrs["agent_index"]
            inv.attrs["pool_used"] = int(tables.pool_used[rec.attrs["agent_index"]])
        write_columns(f.create_group("training_curve"), {k: np.asarray(v) for k, v in curve.items()})
        if checkpoint is not None:
            write_attrs(f.create_group("checkpoint"), checkpoint)
    return path


# -- reading ---------------------------------------------------------------------------------
def _int_attr(p: Path, obj: h5py.HLObject, key: str) -> int:
    if key not in obj.attrs:
        raise ResultFileError(p, f"`{obj.name}` lacks the attribute `{key}`", _RETRAIN)
    return int(attr(obj.attrs[key]))


def _fill_paradigm(p: Path, g: h5py.Group, t: AgentTables, a_row: int, par: int, used: int, owner: np.ndarray) -> None:
    """Copy one stored (agent, paradigm) into the tables; `owner` marks taken pool entries."""
    where = g.name
    s_all, width = t.n_states, t.n_actions
    q = read_array(p, g, "q", finite=True)
    n_a = q.shape[1] if q.ndim == 2 else -1
    if q.shape[0] != s_all or not 1 <= n_a <= width:
        raise ResultFileError(p, f"`{where}/q` has shape {q.shape}, expected ({s_all}, <= {width})", _RETRAIN)
    visits = read_array(p, g, "visits")
    r_sum = read_array(p, g, "reward_sum", finite=True)
    for name, arr in (("visits", visits), ("reward_sum", r_sum)):
        if arr.shape != q.shape:
            raise ResultFileError(p, f"`{where}/{name}` has shape {arr.shape}, q has {q.shape}", _RETRAIN)
    if np.any(visits < 0):
        raise ResultFileError(p, f"`{where}/visits` holds negative counts", _RETRAIN)
    tr = require(p, g.file, f"{where.lstrip('/')}/transitions")
    if "pool_index" not in tr:
        raise ResultFileError(p, f"`{where}/transitions` lacks `pool_index` (older layout)", _RETRAIN)
    s, a, s_next, count, k = (
        read_array(p, tr, n).astype(np.int64) for n in ("s", "a", "s_next", "count", "pool_index")
    )
    if not (s.shape == a.shape == s_next.shape == count.shape == k.shape) or s.ndim != 1:
        raise ResultFileError(p, f"`{where}/transitions` columns differ in length", _RETRAIN)
    if s.size and (
        s.min() < 0
        or s.max() >= s_all
        or a.min() < 0
        or a.max() >= n_a
        or s_next.min() < 0
        or s_next.max() > s_all
        or count.min() < 1
        or k.min() < 0
        or k.max() >= used
    ):
        raise ResultFileError(p, f"`{where}/transitions` holds indices or counts out of range", _RETRAIN)
    if np.any(owner[k]) or np.unique(k).size != k.size:
        raise ResultFileError(p, f"`{where}/transitions/pool_index` reuses pool entries", _RETRAIN)
    owner[k] = True
    per_pair = np.zeros(q.shape, dtype=np.int64)
    np.add.at(per_pair, (s, a), count)
    if not np.array_equal(per_pair, visits):
        raise ResultFileError(p, f"`{where}`: successor counts do not add up to the visits N(s, a)", _RETRAIN)
    t.q[a_row, par, :s_all, :n_a] = q
    t.n_sa[a_row, par, :, :n_a] = visits
    t.r_sum[a_row, par, :, :n_a] = r_sum
    t.succ_state[a_row, k] = s_next
    t.succ_count[a_row, k] = count
    # lists were built by prepending, so each runs from its newest (highest) entry down
    order = np.lexsort((-k, a, s))
    s, a, k = s[order], a[order], k[order]
    first = np.ones(k.size, dtype=bool)
    first[1:] = (s[1:] != s[:-1]) | (a[1:] != a[:-1])
    t.head[a_row, par, s[first], a[first]] = k[first]
    nxt = np.full(k.size, -1, dtype=np.int64)
    nxt[:-1] = np.where(first[1:], -1, k[1:])
    t.succ_next[a_row, k] = nxt
    dm = read_array(p, g, "decision_matrix").ravel()
    if "onset_action" in g.attrs:  # the onset state follows the grid (AgentMeta.onset_state)
        dm = np.append(dm, int(attr(g.attrs["onset_action"])))
    if dm.size != s_all or not np.array_equal(dm, t.decision_matrix(a_row, par)):
        raise ResultFileError(p, f"`{where}/decision_matrix` disagrees with its q and visits", _RETRAIN)


def read_tables(path: str | Path, *, extra_capacity: int = 4096) -> AgentTables:
    """AgentTables rebuilt exactly from a training file's /agents, with ``extra_capacity``
    free successor-pool entries per agent for further training."""
    p = Path(path)
    with open_result(p, "training") as f:
        if attr(f.attrs["format_version"]) < 2:
            raise ResultFileError(
                p, "was written by an older rlspaace (layout 1) whose tables cannot be rebuilt exactly", _RETRAIN
            )
        top = require(p, f, "agents")
        n_agents, s_all, width = (_int_attr(p, top, k) for k in ("n_agents", "n_states", "table_width"))
        stored = text(top.attrs.get("paradigm_names", np.array([], dtype="S1")))
        if tuple(stored) != PARADIGM_NAMES:
            raise ResultFileError(
                p,
                f"/agents lists paradigms {stored}, this rlspaace expects {list(PARADIGM_NAMES)} in that order",
                _RETRAIN,
            )
        rows: dict[int, tuple[str, int]] = {}
        for inv in top:
            rows[_int_attr(p, top[inv], "agent_index")] = (inv, _int_attr(p, top[inv], "pool_used"))
        if sorted(rows) != list(range(n_agents)):
            raise ResultFileError(p, f"/agents holds agent rows {sorted(rows)}, expected 0..{n_agents - 1}", _RETRAIN)
        cap = max([u for _, u in rows.values()] + [1])
        t = AgentTables.allocate(n_agents, s_all, width, pool_capacity=cap)
        for row, (inv, used) in rows.items():
            owner = np.zeros(cap, dtype=bool)
            for par, name in enumerate(PARADIGM_NAMES):
                _fill_paradigm(p, require(p, f, f"agents/{inv}/{name}"), t, row, par, used, owner)
            if not owner[:used].all():
                raise ResultFileError(p, f"/agents/{inv}: pool entries in use ({used}) are not all listed", _RETRAIN)
            t.pool_used[row] = used
    try:
        t.validate()
    except ValueError as exc:
        raise ResultFileError(p, f"agent tables are inconsistent ({exc})", _RETRAIN) from None
    t.ensure_capacity(extra_capacity)
    return t


def list_agents(path: str | Path, kind=None) -> list[tuple[str, str]]:
    with open_result(path, kind) as f:
        if "agents" not in f:
            return []
        return sorted((inv, par) for inv in f["agents"] for par in f["agents"][inv])


def read_agent(path: str | Path, inverter: str, paradigm: str, kind=None) -> AgentRecord:
    """One stored (agent, paradigm) as an AgentRecord."""
    p = Path(path)
    with open_result(p, kind) as f:
        g = f.get(f"agents/{inverter}/{paradigm}")
        if not isinstance(g, h5py.Group):
            raise ResultFileError(
                p, f"holds no trained agent for {inverter} / {paradigm}", "run `rlspaace train` first"
            )
        tr = require(p, f, f"agents/{inverter}/{paradigm}/transitions")
        cols = {n: read_array(p, tr, n) for n in ("s", "a", "s_next", "count")}
        return AgentRecord(
            inverter=inverter,
            paradigm=paradigm,
            q=read_array(p, g, "q", finite=True),
            actions_m=read_array(p, g, "actions_m"),
            visits=read_array(p, g, "visits"),
            reward_sum=read_array(p, g, "reward_sum", finite=True),
            transitions=SparseTransitions(**cols, pool_index=tr["pool_index"][()] if "pool_index" in tr else None),
            decision_matrix=read_array(p, g, "decision_matrix"),
            decision_history={k: v[()] for k, v in g["decision_history"].items()} if "decision_history" in g else {},
            training_curve={k: v[()] for k, v in g["training_curve"].items()} if "training_curve" in g else {},
            attrs=attrs_dict(g),
        )


def read_agent_metas(path: str | Path) -> list[AgentMeta]:
    """The AgentMeta of every (agent, paradigm) of a training file (for exporters)."""
    p = Path(path)
    out = []
    with open_result(p, "training") as f:
        top = require(p, f, "agents")
        for inv in top:
            for name in top[inv]:
                g = top[inv][name]
                a = attrs_dict(g)
                out.append(
                    AgentMeta(
                        inverter=inv,
                        paradigm=name,
                        agent_index=_int_attr(p, g, "agent_index"),
                        actions_m=tuple(float(v) for v in read_array(p, g, "actions_m")),
                        n_e=_int_attr(p, g, "n_e_bins"),
                        n_de=_int_attr(p, g, "n_de_bins"),
                        e_range=tuple(float(v) for v in a.get("e_range", (np.nan, np.nan))),
                        de_dt_range_per_s=tuple(float(v) for v in a.get("de_dt_range_per_s", (np.nan, np.nan))),
                        normalise_by=str(a.get("normalise_by", "")),
                        action_reference=str(a.get("action_reference", "")),
                        onset_state="onset_action" in a,
                    )
                )
    return sorted(
        out, key=lambda m: (m.agent_index, PARADIGM_NAMES.index(m.paradigm) if m.paradigm in PARADIGM_NAMES else 99)
    )


def read_training_curve(path: str | Path, *, missing_ok: bool = False) -> dict[str, np.ndarray]:
    """/training_curve of a training file: column name -> one value per episode
    (``missing_ok``: {} if the file has none)."""
    p = Path(path)
    with open_result(p, "training") as f:
        if missing_ok and "training_curve" not in f:
            return {}
        c = require(p, f, "training_curve")
        return {k: read_array(p, c, k) for k in c}


@dataclass
class DecisionMatrix:
    """Greedy action index per (e bin, de/dt bin), -1 never visited; ranges None if unknown."""

    inverter: str
    paradigm: str
    matrix: np.ndarray
    actions_m: np.ndarray
    e_range: tuple[float, float] | None
    de_dt_range_per_s: tuple[float, float] | None


def _legacy_ranges(f: h5py.File) -> dict[str, dict]:
    """Bin ranges per paradigm from /hyperparameters `rl_spaace` (layout-1 files kept them only there)."""
    import json

    h = f.get("hyperparameters")
    if h is None or "rl_spaace" not in h.attrs:
        return {}
    try:
        paradigms = json.loads(attr(h.attrs["rl_spaace"])).get("paradigms", {})
        return {k: {r: v[r] for r in ("e_range", "de_dt_range_per_s")} for k, v in paradigms.items()}
    except (ValueError, TypeError, KeyError, AttributeError):
        return {}


def read_decision_matrices(path: str | Path, kind=None) -> list[DecisionMatrix]:
    """Every stored decision matrix of a file with /agents (training or appended evaluation)."""
    p = Path(path)
    out = []
    with open_result(p, kind) as f:
        if "agents" not in f:
            return out
        legacy = _legacy_ranges(f)
        for inv in sorted(f["agents"]):
            for name in sorted(f["agents"][inv]):
                g = f["agents"][inv][name]
                a = {**legacy.get(name, {}), **attrs_dict(g)}
                ranges = [tuple(float(v) for v in a[k]) if k in a else None for k in ("e_range", "de_dt_range_per_s")]
                out.append(
                    DecisionMatrix(
                        inv, name, read_array(p, g, "decision_matrix"), read_array(p, g, "actions_m"), *ranges
                    )
                )
    return out


def read_hyperparameters(path: str | Path, kind=None) -> dict:
    """The /hyperparameters attributes of a result file ({} if it has none)."""
    with open_result(path, kind) as f:
        return attrs_dict(f["hyperparameters"]) if "hyperparameters" in f else {}
