"""Issue 21: Ctrl-C during `train --workers 2` (threads, and `--processes`: a Dask cluster),
sent to the whole process group as a terminal sends it, is exit 130 with a checkpoint, as
without workers (under Dask it was "the Dask cluster failed", exit 3, with the workers'
KeyboardInterrupt tracebacks), and --resume finishes with the tables of a run that never
stopped."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from rlspaace import store
from rlspaace.scenario.load import load_scenario
from rlspaace.sim import library as api
from rlspaace.workflows import training as training_run

ROOT = Path(__file__).resolve().parents[2]
N_EPISODES = 40


@pytest.mark.parametrize("kind", [[], ["--processes"]], ids=["threads", "dask-processes"])
def test_ctrl_c_of_the_process_group_with_workers_is_exit_130_with_a_checkpoint(tmp_path, kind):
    if kind:
        pytest.importorskip("distributed")
    text = (ROOT / "scenarios" / "case1.yaml").read_text()
    old = "  patience_episodes: 50\n"
    case = tmp_path / "case1.yaml"
    case.write_text(text.replace(old, old + "  round_episodes: 4\n  checkpoint_every_episodes: 4\n"))
    results = tmp_path / "results"
    args = ["train", case, "--results-dir", results, "--max-episodes", N_EPISODES, "--workers", 2, "-v", *kind]
    proc = subprocess.Popen(
        [sys.executable, "-m", "rlspaace.cli.commands", *map(str, args)],
        env={**os.environ, "PYTHONPATH": str(ROOT)},
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,  # its own process group: the signal reaches the workers too
    )
    try:
        seen = []
        for line in proc.stderr:
            seen.append(line)
            if line.startswith("episode ") and int(line.split()[1]) >= 8:
                break
        assert seen and seen[-1].startswith("episode "), "".join(seen)
        os.killpg(proc.pid, signal.SIGINT)  # what a terminal's Ctrl-C does
        out, err = proc.communicate(timeout=180)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    err = "".join(seen) + err
    assert proc.returncode == 130, err[-3000:]
    assert "interrupted: SIGINT" in err and "--resume" in err
    assert "Dask cluster failed" not in err and "Traceback" not in err and "KeyboardInterrupt" not in err
    ckpt = store.checkpoint_file(results, "case1")
    assert store.verify(ckpt, "training") > 0 and 8 <= store.read_checkpoint(ckpt).next_episode < N_EPISODES
    assert not store.training_file(results, "case1").exists()
    s = load_scenario(case)
    out_file = training_run.train(s, results_dir=results, max_episodes=N_EPISODES, resume=True)
    tables, result, _ = api.train_tables(s, max_episodes=N_EPISODES)
    got, want = store.read_tables(out_file).to_dict(), tables.to_dict()
    assert got.keys() == want.keys() and all(np.array_equal(got[k], want[k]) for k in got)
    np.testing.assert_array_equal(store.read_training_curve(out_file)["ret"], result.curve["ret"])
