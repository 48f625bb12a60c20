"""HDF5 result files (layout in docs/results_layout.md) and the ``results/last_scenario`` pointer.

Every write is atomic: the file is written to a temporary name in the destination
directory and moved over the destination with :func:`os.replace` only once it is complete.
An exception (or a kill) mid-write leaves any previous file untouched.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import tempfile
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Iterable, Iterator, Mapping

import h5py
import numpy as np

from rlspaace.errors import UserError
from rlspaace.provenance import REQUIRED_ATTRS

FORMAT_VERSION = 1
LAST_SCENARIO_FILE = "last_scenario"
_STR = h5py.string_dtype("utf-8")


# --------------------------------------------------------------------------------------
# Records
# --------------------------------------------------------------------------------------


@dataclass
class Signal:
    """One recorded waveform; ``units`` is mandatory ("pu", "s", "A", "1" for dimensionless)."""

    data: np.ndarray
    units: str
    description: str = ""


@dataclass
class RunRecord:
    """One simulated run: a shared time axis and named signals.

    Signal names may contain ``/`` to group them, by convention ``<inverter>/<signal>``
    with at least ``x``, ``x_sp``, ``x_sp_issued``, ``error`` per supervised inverter.
    """

    name: str
    time_s: np.ndarray
    signals: dict[str, Signal]
    attrs: dict = field(default_factory=dict)


@dataclass
class SparseTransitions:
    """Transition counts ``N(s, a, s')`` as COO triplets (entries with count > 0)."""

    s: np.ndarray
    a: np.ndarray
    s_next: np.ndarray
    count: np.ndarray

    def __post_init__(self):
        self.s = np.asarray(self.s, dtype=np.int32)
        self.a = np.asarray(self.a, dtype=np.int32)
        self.s_next = np.asarray(self.s_next, dtype=np.int32)
        self.count = np.asarray(self.count, dtype=np.int64)
        n = self.s.size
        if not (self.a.size == self.s_next.size == self.count.size == n and self.s.ndim == 1):
            raise ValueError("SparseTransitions arrays must be 1-D of equal length")

    @classmethod
    def from_dict(cls, counts: Mapping[tuple[int, int, int], int]) -> "SparseTransitions":
        keys = sorted(counts)
        arr = np.array(keys, dtype=np.int64).reshape(-1, 3)
        return cls(arr[:, 0], arr[:, 1], arr[:, 2], np.array([counts[k] for k in keys], dtype=np.int64))

    def to_dense(self, n_states: int, n_actions: int) -> np.ndarray:
        dense = np.zeros((n_states, n_actions, n_states), dtype=np.int64)
        np.add.at(dense, (self.s, self.a, self.s_next), self.count)
        return dense


@dataclass
class AgentRecord:
    """One agent's (inverter's) table for one paradigm.

    ``decision_matrix`` is the greedy action index per state, shape ``(n_e_bins, n_de_bins)``,
    -1 where the state was never visited. ``decision_history`` and ``training_curve`` are
    column dicts of equal-length 1-D arrays (e.g. ``episode``, ``n_changed`` /
    ``episode``, ``return``, ``epsilon``, ``steps``).
    """

    inverter: str
    paradigm: str
    q: np.ndarray
    actions_m: np.ndarray
    visits: np.ndarray
    reward_sum: np.ndarray
    transitions: SparseTransitions
    decision_matrix: np.ndarray
    decision_history: dict[str, np.ndarray] = field(default_factory=dict)
    training_curve: dict[str, np.ndarray] = field(default_factory=dict)
    attrs: dict = field(default_factory=dict)


# --------------------------------------------------------------------------------------
# Atomic writing
# --------------------------------------------------------------------------------------


@contextlib.contextmanager
def atomic_path(path: str | Path, suffix: str = ".tmp") -> Iterator[Path]:
    """Yield a temporary path next to ``path``; on normal exit move it over ``path``."""
    dest = Path(path)
    dest.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp_name = tempfile.mkstemp(dir=dest.parent, prefix=f".{dest.name}.", suffix=suffix)
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        yield tmp
        with open(tmp, "rb") as fh:
            os.fsync(fh.fileno())
        os.replace(tmp, dest)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
        raise


@contextlib.contextmanager
def atomic_h5(path: str | Path, *, start_from_existing: bool = False) -> Iterator[h5py.File]:
    """An h5py.File opened on a temporary copy; replaces ``path`` only on success.

    ``start_from_existing``: begin with a copy of the current file (to add to it).
    """
    with atomic_path(path) as tmp:
        dest = Path(path)
        if start_from_existing and dest.exists():
            shutil.copyfile(dest, tmp)
            mode = "r+"
        else:
            mode = "w"
        with h5py.File(tmp, mode) as f:
            yield f


# --------------------------------------------------------------------------------------
# Writing
# --------------------------------------------------------------------------------------


def write_attrs(obj: h5py.HLObject, attrs: Mapping) -> None:
    for key, value in attrs.items():
        if value is None:
            value = ""
        if isinstance(value, (dict, list, tuple)) and not (
            isinstance(value, (list, tuple)) and value and all(isinstance(v, (int, float)) for v in value)
        ):
            value = json.dumps(value, sort_keys=True)
        obj.attrs[key] = value


def write_provenance(f: h5py.File, provenance: Mapping, kind: str) -> None:
    missing = [k for k in REQUIRED_ATTRS if k not in provenance]
    if missing:
        raise ValueError(f"provenance lacks {missing}")
    write_attrs(f, provenance)
    f.attrs["format_version"] = FORMAT_VERSION
    f.attrs["kind"] = kind


def _write_columns(group: h5py.Group, columns: Mapping[str, np.ndarray]) -> None:
    lengths = {k: np.asarray(v).shape[0] if np.ndim(v) else 1 for k, v in columns.items()}
    if len(set(lengths.values())) > 1:
        raise ValueError(f"columns of {group.name} differ in length: {lengths}")
    for key, value in columns.items():
        group.create_dataset(key, data=np.asarray(value))


def write_run(f: h5py.File, run: RunRecord) -> h5py.Group:
    g = f.require_group("runs").create_group(run.name)
    t = np.asarray(run.time_s, dtype=np.float64)
    ds = g.create_dataset("time_s", data=t, compression="gzip", shuffle=True)
    ds.attrs["units"] = "s"
    for name, sig in run.signals.items():
        data = np.asarray(sig.data)
        if data.shape[0] != t.shape[0]:
            raise ValueError(f"signal {name!r} has {data.shape[0]} samples, time_s has {t.shape[0]}")
        if not sig.units:
            raise ValueError(f"signal {name!r} has no units")
        ds = g.create_dataset(name, data=data, compression="gzip", shuffle=True)
        ds.attrs["units"] = sig.units
        if sig.description:
            ds.attrs["description"] = sig.description
    write_attrs(g, run.attrs)
    return g


def write_agent(f: h5py.File, agent: AgentRecord) -> h5py.Group:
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
            raise ValueError(f"agent {agent.inverter}/{agent.paradigm}: {name} has shape {arr.shape}, expected {(n_s, n_a)}")
        g.create_dataset(name, data=arr, compression="gzip", shuffle=True)
    actions = np.asarray(agent.actions_m, dtype=np.float64)
    if actions.shape != (n_a,):
        raise ValueError(f"actions_m has shape {actions.shape}, expected ({n_a},)")
    g.create_dataset("actions_m", data=actions)
    tr = g.create_group("transitions")
    tr.attrs["n_states"] = n_s
    tr.attrs["n_actions"] = n_a
    tr.attrs["format"] = "coo: N(s, a, s_next) = count"
    for name in ("s", "a", "s_next", "count"):
        tr.create_dataset(name, data=getattr(agent.transitions, name), compression="gzip", shuffle=True)
    g.create_dataset("decision_matrix", data=np.asarray(agent.decision_matrix, dtype=np.int16))
    _write_columns(g.create_group("decision_history"), agent.decision_history)
    _write_columns(g.create_group("training_curve"), agent.training_curve)
    write_attrs(g, agent.attrs)
    return g


def _metrics_table(rows: list[Mapping]) -> np.ndarray:
    keys: list[str] = []
    kinds: dict[str, str] = {}
    for row in rows:
        for k, v in row.items():
            if k not in kinds:
                keys.append(k)
            prev = kinds.get(k)
            if isinstance(v, str) or v is None and prev == "s":
                kinds[k] = "s" if prev in (None, "s") else "mixed"
            elif isinstance(v, (bool, np.bool_, int, np.integer)) and prev in (None, "i"):
                kinds[k] = "i"
            elif v is None:
                kinds.setdefault(k, "f")
            else:
                kinds[k] = "f" if prev in (None, "i", "f") else "mixed"
    bad = [k for k, kind in kinds.items() if kind == "mixed"]
    if bad:
        raise ValueError(f"metric columns mix text and numbers: {bad}")
    dtype = [(k, _STR if kinds[k] == "s" else np.int64 if kinds[k] == "i" else np.float64) for k in keys]
    table = np.zeros(len(rows), dtype=dtype)
    for i, row in enumerate(rows):
        for k in keys:
            v = row.get(k)
            if kinds[k] == "s":
                table[k][i] = "" if v is None else v
            elif kinds[k] == "i":
                table[k][i] = 0 if v is None else int(v)
            else:
                table[k][i] = np.nan if v is None else float(v)
    return table


def write_metrics(f: h5py.File, rows: Iterable[Mapping], units: Mapping[str, str] | None = None) -> None:
    """Write (replacing) the file's metric table: one row per controller, inverter and event."""
    rows = list(rows)
    if "metrics" in f:
        del f["metrics"]
    if not rows:
        return
    ds = f.create_dataset("metrics", data=_metrics_table(rows))
    ds.attrs["units"] = json.dumps(dict(units or DEFAULT_METRIC_UNITS), sort_keys=True)


DEFAULT_METRIC_UNITS = {
    "peak_excursion_pct": "%", "peak_excursion_step_pct": "%", "s_e": "pu", "settling_time_s": "s",
    "rise_time_s": "s", "iae": "pu*s", "limit_violation_count": "1", "limit_violation_time_s": "s",
    "peak_value": "pu", "t_peak_s": "s", "target": "pu", "step": "pu", "x_pre": "pu",
}


def save_results(
    path: str | Path,
    *,
    provenance: Mapping,
    kind: str,
    runs: Iterable[RunRecord] = (),
    agents: Iterable[AgentRecord] = (),
    metrics: Iterable[Mapping] = (),
    hyperparameters: Mapping | None = None,
) -> Path:
    """Write a complete result file atomically (replacing any previous one)."""
    path = Path(path)
    with atomic_h5(path) as f:
        write_provenance(f, provenance, kind)
        if hyperparameters is not None:
            write_attrs(f.create_group("hyperparameters"), hyperparameters)
        for run in runs:
            write_run(f, run)
        for agent in agents:
            write_agent(f, agent)
        write_metrics(f, metrics)
    return path


def append_results(
    path: str | Path,
    *,
    runs: Iterable[RunRecord] = (),
    agents: Iterable[AgentRecord] = (),
    metrics: Iterable[Mapping] = (),
    replace: bool = True,
) -> Path:
    """Add runs/agents/metric rows to an existing file, atomically (copy, modify, rename).

    With ``replace``, a run or agent table of the same name is overwritten; metric rows
    are appended to the existing table.
    """
    path = Path(path)
    if not path.exists():
        raise UserError(f"{path}: no such result file")
    old_rows = read_metrics(path)
    with atomic_h5(path, start_from_existing=True) as f:
        for run in runs:
            if replace and "runs" in f and run.name in f["runs"]:
                del f["runs"][run.name]
            write_run(f, run)
        for agent in agents:
            grp = f.get(f"agents/{agent.inverter}")
            if replace and grp is not None and agent.paradigm in grp:
                del grp[agent.paradigm]
            write_agent(f, agent)
        new_rows = list(metrics)
        if new_rows:
            write_metrics(f, old_rows + new_rows)
    return path


# --------------------------------------------------------------------------------------
# Reading
# --------------------------------------------------------------------------------------


def _open(path: str | Path) -> h5py.File:
    p = Path(path)
    if not p.exists():
        raise UserError(f"{p}: no such result file")
    try:
        return h5py.File(p, "r")
    except OSError as exc:
        raise UserError(f"{p}: not a readable HDF5 result file ({exc})") from None


def _attr(value):
    if isinstance(value, bytes):
        return value.decode("utf-8")
    if isinstance(value, np.generic):
        return value.item()
    return value


def read_provenance(path: str | Path) -> dict:
    with _open(path) as f:
        return {k: _attr(v) for k, v in f.attrs.items()}


def read_metrics_from(f: h5py.File) -> list[dict]:
    if "metrics" not in f:
        return []
    table = f["metrics"][()]
    out = []
    for rec in table:
        row = {}
        for name in table.dtype.names:
            row[name] = _attr(rec[name])
        out.append(row)
    return out


def read_metrics(path: str | Path) -> list[dict]:
    with _open(path) as f:
        return read_metrics_from(f)


def list_runs(path: str | Path) -> list[str]:
    with _open(path) as f:
        return sorted(f["runs"]) if "runs" in f else []


def read_run(path: str | Path, name: str) -> RunRecord:
    with _open(path) as f:
        if "runs" not in f or name not in f["runs"]:
            raise UserError(f"{path}: no run {name!r} (runs: {sorted(f['runs']) if 'runs' in f else []})")
        g = f["runs"][name]
        signals: dict[str, Signal] = {}

        def visit(key, obj):
            if isinstance(obj, h5py.Dataset) and key != "time_s":
                signals[key] = Signal(obj[()], _attr(obj.attrs["units"]), _attr(obj.attrs.get("description", "")))

        g.visititems(visit)
        return RunRecord(name, g["time_s"][()], signals, {k: _attr(v) for k, v in g.attrs.items()})


def list_agents(path: str | Path) -> list[tuple[str, str]]:
    with _open(path) as f:
        if "agents" not in f:
            return []
        return sorted((inv, par) for inv in f["agents"] for par in f["agents"][inv])


def read_agent(path: str | Path, inverter: str, paradigm: str) -> AgentRecord:
    with _open(path) as f:
        g = f.get(f"agents/{inverter}/{paradigm}")
        if g is None:
            raise UserError(f"{path}: no trained agent for {inverter} / {paradigm}; run `rlspaace train` first")
        tr = g["transitions"]
        return AgentRecord(
            inverter=inverter,
            paradigm=paradigm,
            q=g["q"][()],
            actions_m=g["actions_m"][()],
            visits=g["visits"][()],
            reward_sum=g["reward_sum"][()],
            transitions=SparseTransitions(tr["s"][()], tr["a"][()], tr["s_next"][()], tr["count"][()]),
            decision_matrix=g["decision_matrix"][()],
            decision_history={k: v[()] for k, v in g["decision_history"].items()},
            training_curve={k: v[()] for k, v in g["training_curve"].items()},
            attrs={k: _attr(v) for k, v in g.attrs.items()},
        )


# --------------------------------------------------------------------------------------
# Result paths and the last-scenario pointer
# --------------------------------------------------------------------------------------


def scenario_dir(results_dir: str | Path, scenario_name: str) -> Path:
    """``results/<scenario name>/``: ``training.h5``, ``evaluation.h5``, ``simulate-<controller>.h5``."""
    return Path(results_dir) / scenario_name


def training_file(results_dir: str | Path, scenario_name: str) -> Path:
    return scenario_dir(results_dir, scenario_name) / "training.h5"


def evaluation_file(results_dir: str | Path, scenario_name: str) -> Path:
    return scenario_dir(results_dir, scenario_name) / "evaluation.h5"


def simulation_file(results_dir: str | Path, scenario_name: str, controller: str) -> Path:
    return scenario_dir(results_dir, scenario_name) / f"simulate-{controller}.h5"


@dataclass(frozen=True)
class LastScenario:
    scenario_path: str
    scenario_name: str
    scenario_sha256: str
    results_file: str
    written_utc: str


def write_last_scenario(
    results_dir: str | Path, *, scenario_path: str | Path, scenario_name: str, scenario_sha256: str,
    results_file: str | Path,
) -> Path:
    """Record the scenario trained last, so ``evaluate`` / ``compare`` need no argument."""
    record = {
        "scenario_path": str(Path(scenario_path).resolve()),
        "scenario_name": scenario_name,
        "scenario_sha256": scenario_sha256,
        "results_file": str(Path(results_file).resolve()),
        "written_utc": datetime.now(timezone.utc).isoformat(),
    }
    dest = Path(results_dir) / LAST_SCENARIO_FILE
    with atomic_path(dest) as tmp:
        tmp.write_text(json.dumps(record, indent=2) + "\n", encoding="utf-8")
    return dest


def read_last_scenario(results_dir: str | Path) -> LastScenario:
    src = Path(results_dir) / LAST_SCENARIO_FILE
    if not src.exists():
        raise UserError(
            f"no scenario has been trained yet ({src} does not exist); "
            "run `rlspaace train SCENARIO` first or name the scenario explicitly"
        )
    try:
        record = json.loads(src.read_text(encoding="utf-8"))
        return LastScenario(**{k: str(record[k]) for k in LastScenario.__dataclass_fields__})
    except (json.JSONDecodeError, KeyError, TypeError) as exc:
        raise UserError(f"{src}: unreadable last-scenario record ({exc}); run `rlspaace train SCENARIO` again") from None
