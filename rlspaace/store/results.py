"""Runs (/runs) and the metric table (/metrics) of evaluation and simulation files."""

from __future__ import annotations

import json
from collections.abc import Iterable, Mapping
from pathlib import Path

import h5py
import numpy as np

from rlspaace.analysis.metrics import FIELD_UNITS
from rlspaace.store.errors import ResultFileError
from rlspaace.store.h5 import (
    atomic_h5,
    attr,
    attrs_dict,
    open_result,
    read_array,
    text_array,
    write_attrs,
    write_dataset,
    write_provenance,
)
from rlspaace.store.records import AgentRecord, RunRecord, Signal


# -- writing ---------------------------------------------------------------------------------
def write_run(f: h5py.File, run: RunRecord) -> h5py.Group:
    g = f.require_group("runs").create_group(run.name)
    t = np.asarray(run.time_s, dtype=np.float64)
    write_dataset(g, "time_s", t, units="s")
    for name, sig in run.signals.items():
        data = np.asarray(sig.data)
        if data.shape[0] != t.shape[0]:
            raise ValueError(f"signal {name!r} has {data.shape[0]} samples, time_s has {t.shape[0]}")
        if not sig.units:
            raise ValueError(f"signal {name!r} has no units")
        ds = write_dataset(g, name, data, units=sig.units)
        if sig.description:
            ds.attrs["description"] = sig.description
    write_attrs(g, run.attrs)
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
    columns = {}
    for k in keys:
        vals = [row.get(k) for row in rows]
        if kinds[k] == "s":
            columns[k] = text_array("" if v is None else v for v in vals)
        elif kinds[k] == "i":
            columns[k] = np.array([0 if v is None else int(v) for v in vals], dtype=np.int64)
        else:
            columns[k] = np.array([np.nan if v is None else float(v) for v in vals], dtype=np.float64)
    table = np.zeros(len(rows), dtype=[(k, columns[k].dtype) for k in keys])
    for k in keys:
        table[k] = columns[k]
    return table


def write_metrics(f: h5py.File, rows: Iterable[Mapping]) -> None:
    """Write (replacing) the file's metric table: one row per controller, inverter and event,
    with the unit of every column that has one (analysis.metrics.FIELD_UNITS) as JSON."""
    rows = list(rows)
    if "metrics" in f:
        del f["metrics"]
    if not rows:
        return
    table = _metrics_table(rows)
    ds = write_dataset(f, "metrics", table)
    units = {k: FIELD_UNITS[k] for k in table.dtype.names if FIELD_UNITS.get(k)}
    ds.attrs["units"] = json.dumps(units, sort_keys=True)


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
    """Write a complete result file atomically (replacing any previous one).

    Training files are written with :func:`rlspaace.store.write_training` instead, which
    keeps the tables that evaluation reloads.
    """
    from rlspaace.store.training import write_agent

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
    from rlspaace.store.training import write_agent

    path = Path(path)
    old_rows = read_metrics(path)  # also checks the file is a readable result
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


# -- reading ---------------------------------------------------------------------------------
def read_metrics_from(f: h5py.File) -> list[dict]:
    if "metrics" not in f:
        return []
    table = f["metrics"][()]
    return [{name: attr(rec[name]) for name in table.dtype.names} for rec in table]


def read_metrics(path: str | Path, kind=None) -> list[dict]:
    with open_result(path, kind) as f:
        return read_metrics_from(f)


def list_runs(path: str | Path, kind=None) -> list[str]:
    with open_result(path, kind) as f:
        return sorted(f["runs"]) if "runs" in f else []


def _read_run(p: Path, f: h5py.File, name: str) -> RunRecord:
    if "runs" not in f or name not in f["runs"]:
        have = sorted(f["runs"]) if "runs" in f else []
        raise ResultFileError(p, f"has no run {name!r} (runs: {have})")
    g = f["runs"][name]
    signals: dict[str, Signal] = {}

    def visit(key, obj):
        if isinstance(obj, h5py.Dataset) and key != "time_s":
            if "units" not in obj.attrs:
                raise ResultFileError(p, f"dataset {obj.name} has no `units` attribute")
            signals[key] = Signal(obj[()], attr(obj.attrs["units"]), attr(obj.attrs.get("description", "")))

    g.visititems(visit)
    return RunRecord(name, read_array(p, g, "time_s"), signals, attrs_dict(g))


def read_run(path: str | Path, name: str, kind=None) -> RunRecord:
    p = Path(path)
    with open_result(p, kind) as f:
        return _read_run(p, f, name)


def read_runs(path: str | Path, kind=None) -> list[RunRecord]:
    """Every run of the file, in name order."""
    p = Path(path)
    with open_result(p, kind) as f:
        return [_read_run(p, f, name) for name in (sorted(f["runs"]) if "runs" in f else [])]
