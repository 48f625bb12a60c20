"""Runs above the memory limit stream to the result file (issue 13, item 5): the same bits
as the in-memory path, bounded memory, nothing left at the result path after Ctrl-C, and
the CLI's `simulate` of such a run exits 0 with its metric table."""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import time
import tracemalloc
from pathlib import Path

import h5py
import numpy as np
import pytest
from typer.testing import CliRunner

from rlspaace import store, workflows
from rlspaace.cli import commands as cli
from rlspaace.engine.simulate import MEMORY_LIMIT_ENV, MemoryLimitError
from rlspaace.scenario import load_scenario
from rlspaace.sim import library as api
from rlspaace.sim.runner import Runner
from rlspaace.workflows import streaming

ROOT = Path(__file__).resolve().parents[1]
CASE1 = ROOT / "scenarios" / "case1.yaml"
#: 214 kB: Case 1 records 3001 x 18 x 8 = 432 kB (streams), its 50 ms windows ~150 kB (fit)
TINY_LIMIT_GB = "0.0002"


def _variant(tmp_path: Path, name: str, *pairs) -> Path:
    text = CASE1.read_text()
    for old, new in pairs:
        assert old in text, old
        text = text.replace(old, new, 1)
    f = tmp_path / name
    f.write_text(text)
    return f


def _same(a, b) -> bool:
    """Equal bit for bit, NaN included."""
    if isinstance(a, float) and isinstance(b, float):
        return np.float64(a).tobytes() == np.float64(b).tobytes()
    return type(a) is type(b) and a == b


def _rows_equal(r1: list[dict], r2: list[dict]) -> None:
    assert len(r1) == len(r2) > 0
    for x, y in zip(r1, r2):
        assert x.keys() == y.keys()
        bad = [k for k in x if not _same(x[k], y[k])]
        assert not bad, bad


def _streamed(path: Path) -> bool:
    """True if the file's run datasets were appended (resizable), i.e. written by RunWriter."""
    found = []
    with h5py.File(path, "r") as f:
        f["runs"].visititems(lambda n, o: found.append(o.maxshape) if isinstance(o, h5py.Dataset) else None)
    return bool(found) and all(m == (None,) for m in found)


def _runs_equal(p1: Path, p2: Path) -> None:
    a_runs, b_runs = store.read_runs(p1), store.read_runs(p2)
    assert [r.name for r in a_runs] == [r.name for r in b_runs]
    for a, b in zip(a_runs, b_runs):
        assert a.time_s.tobytes() == b.time_s.tobytes() and a.time_s.size > 1000
        assert sorted(a.signals) == sorted(b.signals)
        for k in a.signals:
            sa, sb = a.signals[k], b.signals[k]
            assert sa.data.dtype == sb.data.dtype and sa.data.tobytes() == sb.data.tobytes(), k
            assert (sa.units, sa.description) == (sb.units, sb.description), k
        assert a.attrs.keys() == b.attrs.keys()


def test_streamed_simulate_and_evaluate_equal_the_in_memory_path_bit_for_bit(tmp_path, monkeypatch):
    s = load_scenario(CASE1)
    monkeypatch.delenv(MEMORY_LIMIT_ENV, raising=False)
    assert not streaming.needs_streaming(s)
    mem, rows_mem = workflows.simulate(s, controller="spaace", results_dir=tmp_path / "a", output=tmp_path / "mem.h5")
    ev_mem = workflows.evaluate(s, results_dir=tmp_path / "a", controllers=["baseline", "spaace"])
    monkeypatch.setenv(MEMORY_LIMIT_ENV, TINY_LIMIT_GB)
    assert streaming.needs_streaming(s)
    with pytest.raises(Exception, match="memory limit|above the limit"):
        api.run_scenario(s, "baseline")  # the in-memory recorder still refuses
    st, rows_st = workflows.simulate(s, controller="spaace", results_dir=tmp_path / "b", output=tmp_path / "st.h5")
    ev_st = workflows.evaluate(s, results_dir=tmp_path / "b", controllers=["baseline", "spaace"])
    assert not _streamed(mem) and _streamed(st)
    _rows_equal(rows_mem, rows_st)
    _rows_equal(ev_mem, ev_st)
    _rows_equal(store.read_metrics(mem), store.read_metrics(st))
    _runs_equal(mem, st)
    e_mem, e_st = store.evaluation_file(tmp_path / "a", "case1"), store.evaluation_file(tmp_path / "b", "case1")
    assert _streamed(e_st)
    _runs_equal(e_mem, e_st)
    _rows_equal(store.read_metrics(e_mem), store.read_metrics(e_st))
    # same filters as every dataset, digest and checksums verify
    assert store.verify(st, "simulation") == store.verify(mem, "simulation")
    with h5py.File(st, "r") as f:
        ds = f["runs/spaace/IBR1/x"]
        assert ds.fletcher32 and ds.shuffle and ds.compression == "gzip"


def test_streamed_run_memory_stays_bounded(tmp_path, monkeypatch):
    # 20 s at dt 50 us recorded every 100 us: 200 001 samples x 18 x 8 B = 27.5 MiB in memory
    f = _variant(
        tmp_path,
        "long.yaml",
        ("dt_s: 1.0e-5", "dt_s: 5.0e-5"),
        ("t_end_s: 0.3", "t_end_s: 20.0\n  metric_window_s: 0.05"),
    )
    s = load_scenario(f)
    monkeypatch.setenv(MEMORY_LIMIT_ENV, "0.01")
    need = streaming.record_estimate_bytes(s)
    assert need > 25 * 2**20 and streaming.needs_streaming(s)
    runner = Runner(s)
    runner.plant(s.evaluation_run())  # the plant's own arrays are not the recording's
    out = tmp_path / "long.h5"
    tracemalloc.start()
    try:
        with store.atomic_h5(out) as h5:
            window = streaming.stream_run(h5, out, runner, s, "baseline", None)
            rows = streaming.window_metrics(s, runner, window, "baseline")
            n = len(window)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert n == 200_000 and len(rows) == 2 and all(math.isfinite(r["peak_excursion_pct"]) for r in rows)
    assert peak < 4 * 2**20, peak  # the 2 MiB recorder buffer and one chunk's copies
    assert need > 6 * peak


def test_ctrl_c_during_a_streamed_simulate_leaves_no_result_file(tmp_path):
    s = load_scenario(CASE1)
    api.run_scenario(s, "baseline")  # kernels compiled here, loaded from the cache by the child
    f = _variant(tmp_path, "long.yaml", ("t_end_s: 0.3", "t_end_s: 200.0\n  metric_window_s: 0.05"))
    out = tmp_path / "out" / "sim.h5"
    env = dict(os.environ, **{MEMORY_LIMIT_ENV: "0.01"})
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "rlspaace.cli.commands",
            "simulate",
            str(f),
            "-o",
            str(out),
            "--results-dir",
            str(tmp_path / "results"),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )
    deadline = time.monotonic() + 60.0
    while not list(out.parent.glob(".sim.h5.*.tmp")) and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.2)
    assert proc.poll() is None, proc.communicate()
    assert list(out.parent.glob(".sim.h5.*.tmp")), "the run did not start streaming"
    time.sleep(1.0)  # inside the streamed run
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=30)
    assert proc.returncode == 130, stderr
    assert "interrupted" in stderr and "Traceback" not in stderr + stdout
    assert not out.exists()
    assert not list(out.parent.glob("*.tmp")) and not list(out.parent.glob(".*.tmp"))


def test_cli_simulate_above_the_memory_limit_streams_and_prints_the_metrics(tmp_path):
    f = _variant(tmp_path, "case1.yaml")
    r = CliRunner().invoke(
        cli.app, ["simulate", str(f), "--results-dir", str(tmp_path / "results")], env={MEMORY_LIMIT_ENV: TINY_LIMIT_GB}
    )
    assert r.exit_code == 0, r.output
    assert "Traceback" not in r.output and "peak" in r.output.lower()
    out = store.simulation_file(tmp_path / "results", "case1", "baseline")
    assert _streamed(out) and len(store.read_metrics(out)) == 2


def test_streamed_run_refused_when_the_disk_cannot_hold_it(tmp_path, monkeypatch):
    f = _variant(tmp_path, "case1.yaml")
    monkeypatch.setattr(streaming, "_free_bytes", lambda path: 2**20)  # 1 MiB free
    r = CliRunner().invoke(
        cli.app, ["simulate", str(f), "--results-dir", str(tmp_path / "results")], env={MEMORY_LIMIT_ENV: TINY_LIMIT_GB}
    )
    assert r.exit_code == 2, r.output
    assert "free" in r.output and "GiB" in r.output and "Traceback" not in r.output
    assert not list((tmp_path / "results").rglob("*.h5"))
    assert not list((tmp_path / "results").rglob(".*.tmp"))


def test_streamed_run_refused_when_a_metric_window_cannot_be_read_back(tmp_path, monkeypatch):
    # Case 1's last window runs to the end: 10 s at 100 us is ~29 MB to read back at once
    f = _variant(tmp_path, "long.yaml", ("t_end_s: 0.3", "t_end_s: 10.0"))
    monkeypatch.setenv(MEMORY_LIMIT_ENV, "0.01")
    r = CliRunner().invoke(cli.app, ["simulate", str(f), "--results-dir", str(tmp_path / "results")])
    assert r.exit_code == 2, r.output
    assert "metric_window_s" in r.output and "Traceback" not in r.output


def test_a_write_failure_while_streaming_is_exit_2_and_leaves_nothing(tmp_path, monkeypatch):
    f = _variant(tmp_path, "case1.yaml")
    calls = []
    real = streaming._chunk_columns

    def full_disk(names, inv):
        calls.append(1)
        if len(calls) > 1:
            raise OSError(28, "No space left on device")
        return real(names, inv)

    monkeypatch.setattr(streaming, "_chunk_columns", full_disk)
    out = tmp_path / "out" / "sim.h5"
    r = CliRunner().invoke(
        cli.app,
        ["simulate", str(f), "-o", str(out), "--results-dir", str(tmp_path / "results")],
        env={MEMORY_LIMIT_ENV: TINY_LIMIT_GB},
    )
    assert r.exit_code == 2, r.output
    assert "No space left" in r.output and str(out) in r.output.replace("\n", "") and "Traceback" not in r.output
    assert len(calls) == 2 and not out.exists() and not list(out.parent.glob(".*.tmp"))


def test_a_controller_that_cannot_stream_is_refused_before_the_run(tmp_path, monkeypatch):
    s = load_scenario(CASE1)
    monkeypatch.setenv(MEMORY_LIMIT_ENV, TINY_LIMIT_GB)
    with pytest.raises(MemoryLimitError, match="do not support"):
        streaming.check_streaming(s, tmp_path / "x.h5", 1, ["baseline", "not-a-single-run"])
    streaming.check_streaming(s, tmp_path / "x.h5", 3, list(streaming.STREAMED_CONTROLLERS))
