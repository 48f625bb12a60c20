"""Issue 21: the disk filling during `train`. The checkpoint write that finds the disk full
is exit 2 with a message naming the file, the reason and --resume; the checkpoint before it
stays whole; after space is freed, `train --resume` ends with the uninterrupted tables.

Two ways to fill the disk: a real one (a small tmpfs, filled when the third checkpoint is
written; needs root) and a simulated one (the third checkpoint's HDF5 write raises
OSError(ENOSPC) inside the store's write layer; runs anywhere)."""

from __future__ import annotations

import errno
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from rlspaace import store
from rlspaace.cli import commands as cli
from rlspaace.scenario.load import load_scenario
from rlspaace.sim import library as api
from rlspaace.store import training as store_training

ROOT = Path(__file__).resolve().parents[2]
N_EPISODES = 24
FULL_AT_CHECKPOINT = 3  # checkpoints after episodes 4, 8, 12, ...: the disk fills at the third


def tiny_case(folder: Path) -> Path:
    """Case 1 with rounds of 4 and a checkpoint every 4 episodes (same physics)."""
    text = (ROOT / "scenarios" / "case1.yaml").read_text()
    old = "  patience_episodes: 50\n"
    assert old in text
    p = folder / "case1.yaml"
    p.write_text(text.replace(old, old + "  round_episodes: 4\n  checkpoint_every_episodes: 4\n"))
    return p


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    s = load_scenario(tiny_case(tmp_path_factory.mktemp("ref")))
    tables, result, _ = api.train_tables(s, max_episodes=N_EPISODES)
    return tables.to_dict(), np.asarray(result.curve["ret"])


@pytest.fixture
def tmpfs(tmp_path):
    mnt = tmp_path / "disk"
    mnt.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=48m", "tmpfs", str(mnt)], capture_output=True).returncode:
        pytest.skip("cannot mount a small tmpfs here (needs root)")
    try:
        yield mnt
    finally:
        subprocess.run(["umount", "-l", str(mnt)], capture_output=True)


def _fill(folder: Path) -> Path:
    """Write zeros into `folder` until its file system is full; the filler's path."""
    filler = folder / "filler"
    with open(filler, "wb") as fh:
        try:
            while True:
                fh.write(b"\0" * (1 << 20))
                fh.flush()
        except OSError as exc:
            assert exc.errno == errno.ENOSPC
    return filler


@pytest.mark.parametrize("workers", [[], ["--workers", "2"]], ids=["one-process", "two-threads"])
@pytest.mark.parametrize("how", ["simulated", "tmpfs"])
def test_the_disk_filling_during_train_is_exit_2_and_resume_finishes_it(
    tmp_path, request, monkeypatch, reference, how, workers
):
    disk = request.getfixturevalue("tmpfs") if how == "tmpfs" else tmp_path / "disk"
    case = tiny_case(tmp_path)
    results = disk / "results"
    ckpt = store.checkpoint_file(results, "case1")
    real_write = store_training.write_training
    seen = {"checkpoints": 0, "filler": None}

    def write_training(path, **kw):
        if Path(path) == ckpt:
            seen["checkpoints"] += 1
            if seen["checkpoints"] == FULL_AT_CHECKPOINT:
                if how == "tmpfs":
                    seen["filler"] = _fill(disk)
                else:  # what HDF5 raises on a full disk, a few datasets into the file
                    real_dataset, calls = store_training.write_dataset, []

                    def full(*a, **k):
                        calls.append(1)
                        if len(calls) > 2:
                            raise OSError(None, "Can't synchronously write data (file write failed: errno = 28)")
                        return real_dataset(*a, **k)

                    store_training.write_dataset = full
                    try:
                        return real_write(path, **kw)
                    finally:
                        store_training.write_dataset = real_dataset
        return real_write(path, **kw)

    monkeypatch.setattr(store_training, "write_training", write_training)
    monkeypatch.setattr(store, "write_training", write_training)
    args = ["train", str(case), "--results-dir", str(results), "--max-episodes", str(N_EPISODES), *workers]
    r = CliRunner().invoke(cli.app, args)
    assert r.exit_code == 2, r.output
    assert "Traceback" not in r.output and (r.exception is None or isinstance(r.exception, SystemExit))
    for words in (str(ckpt), "the disk is full", "after episode 8", "--resume"):
        assert words in r.output, f"{words!r} not in:\n{r.output}"
    assert seen["checkpoints"] == FULL_AT_CHECKPOINT
    # the checkpoint before the full disk is whole, and nothing half-written is left
    assert store.verify(ckpt, "training") > 0 and store.read_checkpoint(ckpt).next_episode == 8
    assert not store.training_file(results, "case1").exists()
    assert not [p for p in disk.rglob("*.tmp")] and not [p for p in disk.rglob(".*.tmp")]
    # space freed: --resume finishes with the tables of a run that never stopped
    if seen["filler"] is not None:
        seen["filler"].unlink()
    monkeypatch.setattr(store_training, "write_training", real_write)
    monkeypatch.setattr(store, "write_training", real_write)
    r = CliRunner().invoke(cli.app, [*args, "--resume"])
    assert r.exit_code == 0, r.output
    out = store.training_file(results, "case1")
    tables, ret = reference
    got = store.read_tables(out).to_dict()
    assert got.keys() == tables.keys() and all(np.array_equal(got[k], tables[k]) for k in got)
    np.testing.assert_array_equal(store.read_training_curve(out)["ret"], ret)
    assert not ckpt.exists()
    shutil.rmtree(results)
