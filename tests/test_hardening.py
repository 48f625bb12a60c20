"""Issue 13 items outside the CLI corpus: the engine's error flags, the pre-flight, the memory
estimate, the divergence message of training, and Ctrl-C / SIGTERM on a real subprocess."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from rlspaace import store, workflows
from rlspaace.engine.simulate import ControllerError, K, MemoryLimitError, record_bytes
from rlspaace.errors import DivergenceError
from rlspaace.rl.tables import AgentTables
from rlspaace.rl.trainer import play_episode
from rlspaace.scenario import load_scenario
from rlspaace.sim import library as api
from rlspaace.sim import table_fit
from rlspaace.sim.build import new_tables
from rlspaace.sim.runner import Runner, TrainingEpisodes
from rlspaace.workflows import preflight

ROOT = Path(__file__).resolve().parents[1]
CASE1 = ROOT / "scenarios" / "case1.yaml"


@pytest.fixture(scope="module")
def case1():
    return load_scenario(CASE1)


def _variant(tmp_path: Path, old: str, new: str, name: str = "v.yaml"):
    text = CASE1.read_text()
    assert old in text
    f = tmp_path / name
    f.write_text(text.replace(old, new, 1))
    return f


# -- engine error flags --------------------------------------------------------------------------
def test_table_shape_flag_is_raised_not_ignored(case1):
    # tables of another bin count: the engine used to pass the set points through (the
    # baseline's numbers labelled rl-spaace) at exit 0
    wrong = AgentTables.allocate(1, 7 * 100, 5)
    with pytest.raises(ControllerError, match="do not fit its RL-SPAACE settings"):
        api.run_scenario(case1, "rl-spaace", wrong)


def test_fitting_tables_run_without_a_flag(case1):
    trace = api.run_scenario(case1, "rl-spaace", new_tables(case1))
    assert trace.t_s.size > 2


def test_table_fit_expects_what_train_writes(case1, tmp_path):
    path = workflows.train(case1, results_dir=tmp_path, max_episodes=2)
    assert store.read_agent_metas(path) == table_fit.scenario_agent_metas(case1)


# -- pre-flight -----------------------------------------------------------------------------------
def test_dense_estimate_equals_the_allocated_tables(case1):
    t = new_tables(case1)
    dense = sum(getattr(t, f).nbytes for f in ("q", "n_sa", "r_sum", "head")) // t.n_agents
    assert preflight.estimate_training(case1).dense_bytes == dense


def test_preflight_refuses_a_folder_without_space(case1, tmp_path, monkeypatch):
    # a full file system cannot be made here; the rule is exercised with a reported free space
    import shutil

    monkeypatch.setattr(shutil, "disk_usage", lambda p: shutil._ntuple_diskusage(10**9, 10**9 - 4096, 4096))
    with pytest.raises(preflight.PreflightError, match="MiB free"):
        preflight.check_training(case1, results_dir=tmp_path)


@pytest.mark.skipif(hasattr(os, "geteuid") and os.geteuid() == 0, reason="chmod does not stop root")
def test_preflight_refuses_a_read_only_folder(case1, tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        with pytest.raises(preflight.PreflightError, match="cannot be written"):
            preflight.check_training(case1, results_dir=ro)
    finally:
        ro.chmod(0o700)


def test_preflight_refuses_a_seed_that_skipped_validation(case1, tmp_path):
    bad = case1.model_copy(update={"seed": 2**64})
    with pytest.raises(preflight.PreflightError, match="seed"):
        preflight.check_training(bad, results_dir=tmp_path)


def test_preflight_estimates_a_long_training_episode(tmp_path, monkeypatch):
    s = load_scenario(_variant(tmp_path, "post_event_s: 0.06", "post_event_s: 10.0"))
    monkeypatch.setenv("RLSPAACE_MEMORY_LIMIT_GB", "0.001")
    # 10 s at 100 us: 100 001 samples x (1 + 17) x 8 bytes = 14.4 MB > 1 MiB
    with pytest.raises(MemoryLimitError, match="100011 samples"):
        preflight.check_training(s, results_dir=tmp_path)
    assert record_bytes(100_001, 1, 0) == 8 * 100_001 * (1 + K.N_REC)


def test_memory_limit_refuses_before_the_run(case1, monkeypatch):
    monkeypatch.setenv("RLSPAACE_MEMORY_LIMIT_GB", "0.0001")  # 105 kB; case1 records 3001 x 18 x 8 = 432 kB
    with pytest.raises(MemoryLimitError, match="3001 samples"):
        api.run_scenario(case1, "baseline")
    monkeypatch.setenv("RLSPAACE_MEMORY_LIMIT_GB", "0.001")
    assert api.run_scenario(case1, "baseline").t_s.size == 3000  # 3001 allocated, one slot spare


# -- divergence in training ----------------------------------------------------------------------
def test_training_divergence_names_the_episode_and_its_event(case1, monkeypatch):
    episodes = TrainingEpisodes(case1)
    run = episodes.sample(np.random.default_rng(0))

    def diverge(self, *a, **k):
        raise DivergenceError("simulation diverged at t = 0.004000 s: inverter IBR1 current 1e9 pu")

    monkeypatch.setattr(Runner, "run", diverge)
    with pytest.raises(DivergenceError) as info:
        episodes.run_episode(new_tables(case1), run, np.random.default_rng(0), 0.1, True)
    assert run.events[0].display_name in str(info.value) and "t = 0.004000 s" in str(info.value)
    # the trainer names the episode by its index in the curve, the same on any worker
    tables = new_tables(case1)
    with pytest.raises(DivergenceError) as info:
        play_episode(tables, episodes.run_episode, episodes.sample, 1, 17, 0.1, 100)
    msg = str(info.value)
    assert msg.startswith("training episode 17 (") and "t = 0.004000 s" in msg


# -- Ctrl-C and SIGTERM on a real process ---------------------------------------------------------
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_long_simulate_is_interruptible(case1, tmp_path, sig):
    # compiled here first: the child then loads the kernels from the numba cache, so the
    # signal reaches it inside the run, not inside a compilation
    api.run_scenario(case1, "baseline")
    f = _variant(tmp_path, "t_end_s: 0.3", "t_end_s: 200.0", "long.yaml")
    out = tmp_path / "out" / "sim.h5"
    env = dict(os.environ)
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
    time.sleep(6.0)  # past start-up: imports, plant, steady state, kernels from the cache
    assert proc.poll() is None, proc.communicate()
    t0 = time.monotonic()
    proc.send_signal(sig)
    stdout, stderr = proc.communicate(timeout=30)
    assert time.monotonic() - t0 < 10.0  # one chunk of ~0.1 s (plus exit), not the 200 s run
    assert proc.returncode == 130, stderr
    assert "interrupted" in stderr and "Traceback" not in stderr + stdout
    assert not out.exists()
    assert not any(out.parent.glob("*.tmp")) if out.parent.exists() else True
