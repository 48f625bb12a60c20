"""Write safety: the umask, stale temporary files of killed writers, the commit point."""

import os
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest
from store_helpers import ROOT, prov

from rlspaace import store
from rlspaace.store.atomic import host_tag


@pytest.fixture
def umask():
    old = os.umask(0o022)
    yield lambda m: os.umask(m)
    os.umask(old)


@pytest.mark.parametrize("mask", [0o022, 0o027, 0o002, 0o077])
def test_result_files_honour_the_umask(tmp_path, umask, mask):
    umask(mask)
    h5 = store.save_results(tmp_path / "e.h5", provenance=prov(), kind="evaluation")
    with store.atomic_path(tmp_path / "report.md") as tmp:
        tmp.write_text("x")
    training = store.save_results(store.training_file(tmp_path, "c"), provenance=prov(), kind="training")
    ptr = store.write_last_scenario(
        tmp_path, scenario_path=tmp_path / "c.yaml", scenario_name="c", scenario_sha256="0" * 64, results_file=training
    )
    for p in (h5, tmp_path / "report.md", training, ptr):
        assert os.stat(p).st_mode & 0o777 == 0o666 & ~mask, p


def _dead_pid() -> int:
    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    return p.pid


def test_stale_temporary_files_are_removed_at_the_next_write(tmp_path):
    host, old_s = host_tag(), time.time() - store.STALE_TMP_AGE_S - 60
    names = {
        f".training.h5.{_dead_pid()}@{host}.0a1b2c3d.tmp": False,  # writer gone: removed
        f".training.h5.{os.getpid()}@{host}.0a1b2c3e.tmp": True,  # writer alive (us): kept
        ".training.h5.12345@otherhost.0a1b2c3f.tmp": True,  # another host, fresh: kept
        ".evaluation.h5.12345@otherhost.0a1b2c40.tmp": False,  # another host, old: removed
        ".evaluation.h5.abcd_123.tmp": False,  # mkstemp name of older versions, old: removed
        ".evaluation.h5.abcd_124.tmp": True,  # ... fresh: kept
        ".notes.tmp": True,  # not ours
        "keep.tmp": True,
    }
    for name in names:
        (tmp_path / name).write_bytes(b"half")
    for name in (".evaluation.h5.12345@otherhost.0a1b2c40.tmp", ".evaluation.h5.abcd_123.tmp", ".notes.tmp"):
        os.utime(tmp_path / name, (old_s, old_s))
    store.save_results(tmp_path / "evaluation.h5", provenance=prov(), kind="evaluation")
    left = set(os.listdir(tmp_path))
    assert left == {n for n, keep in names.items() if keep} | {"evaluation.h5"}


WRITER = textwrap.dedent("""
    import sys, time
    import numpy as np
    sys.path.insert(0, {root!r})
    from rlspaace import store
    with store.atomic_h5({path!r}) as f:
        store.write_dataset(f, "big", np.zeros(200_000))
        f.flush()
        print("writing", flush=True)
        time.sleep(60)
""")


def test_a_killed_writer_leaves_the_old_file_and_its_temporary_is_cleaned(tmp_path):
    path = tmp_path / "evaluation.h5"
    store.save_results(path, provenance=prov(), kind="evaluation", metrics=[{"controller": "baseline", "s_e": 1.0}])
    before = path.read_bytes()
    proc = subprocess.Popen(
        [sys.executable, "-c", WRITER.format(root=ROOT, path=str(path))], stdout=subprocess.PIPE, text=True
    )
    try:
        assert proc.stdout.readline().strip() == "writing"
        tmps = [p for p in tmp_path.iterdir() if p.name.endswith(".tmp")]
        assert len(tmps) == 1 and f".{proc.pid}@" in tmps[0].name
        store.remove_stale_tmp(tmp_path)  # its writer is alive: kept
        assert tmps[0].exists()
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    assert path.read_bytes() == before and tmps[0].exists()
    assert store.read_metrics(path)[0]["s_e"] == 1.0
    store.save_results(tmp_path / "other.h5", provenance=prov(), kind="simulation")  # any write here cleans
    assert not tmps[0].exists()


def test_the_pointer_is_the_commit_point(tmp_path):
    """A training write that dies leaves last_scenario naming the previous, complete file."""
    training = store.training_file(tmp_path, "c")
    store.save_results(training, provenance=prov(), kind="training")
    store.write_last_scenario(
        tmp_path, scenario_path=tmp_path / "c.yaml", scenario_name="c", scenario_sha256="0" * 64, results_file=training
    )
    with pytest.raises(RuntimeError):
        with store.atomic_h5(training) as f:
            store.write_dataset(f, "half", np.arange(5))
            raise RuntimeError("killed")
    last = store.read_last_scenario(tmp_path)
    assert store.read_provenance(last.results_file, "training")["kind"] == "training"
    half = tmp_path / "c" / "half.h5"
    half.write_bytes(b"\x89HDF\r\n\x1a\n")
    with pytest.raises(store.ResultFileError):  # the pointer never names an incomplete file
        store.write_last_scenario(
            tmp_path, scenario_path=tmp_path / "c.yaml", scenario_name="c", scenario_sha256="0" * 64, results_file=half
        )
    assert store.read_last_scenario(tmp_path).results_file == last.results_file
