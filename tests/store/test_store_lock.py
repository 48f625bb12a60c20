"""The per-scenario results lock, against a real second process."""

import errno
import json
import os
import signal
import subprocess
import sys
import textwrap

import pytest
from store_helpers import ROOT

from rlspaace import store
from rlspaace.store import paths
from rlspaace.store.atomic import host_tag

HOLDER = textwrap.dedent("""
    import sys
    sys.path.insert(0, {root!r})
    from rlspaace import store
    try:
        with store.results_lock({folder!r}, "rlspaace train case1.yaml"):
            print("held", flush=True)
            sys.stdin.readline()
    except store.ResultsLocked as exc:
        print("refused:", exc, flush=True)
        sys.exit(2)
""")


def _holder(folder):
    return subprocess.Popen(
        [sys.executable, "-c", HOLDER.format(root=ROOT, folder=str(folder))],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    )


def test_a_second_writer_is_refused_and_a_dead_holder_is_taken_over(tmp_path):
    folder = tmp_path / "case1"
    proc = _holder(folder)
    try:
        assert proc.stdout.readline().strip() == "held"
        rec = store.lock_holder(folder)
        assert rec["pid"] == proc.pid and rec["host"] == host_tag() and rec["command"] == "rlspaace train case1.yaml"
        assert rec["start_utc"]
        with pytest.raises(store.ResultsLocked, match=rf"pid {proc.pid} on host .* `rlspaace train case1.yaml`"):
            with store.results_lock(folder, "rlspaace evaluate"):
                pass
    finally:
        proc.send_signal(signal.SIGKILL)  # dies holding it: the file stays, naming a dead pid
        proc.wait()
    assert store.lock_holder(folder)["pid"] == proc.pid
    with store.results_lock(folder, "rlspaace evaluate") as lock:
        assert json.loads(lock.read_text())["pid"] == os.getpid()
        with store.results_lock(folder, "nested"):  # re-entrant within one process
            pass
        assert lock.exists()
    assert not (folder / store.LOCK_FILE).exists()  # released cleanly: removed


def test_the_other_process_is_refused_while_we_hold_it(tmp_path):
    folder = tmp_path / "case1"
    with store.results_lock(folder, "rlspaace reproduce"):
        proc = _holder(folder)
        out, _ = proc.communicate("\n", timeout=60)
        assert proc.returncode == 2
        assert f"pid {os.getpid()}" in out and "`rlspaace reproduce`" in out and "wait for it to finish" in out
    proc = _holder(folder)  # free again
    try:
        assert proc.stdout.readline().strip() == "held"
    finally:
        proc.communicate("\n", timeout=60)
    assert proc.returncode == 0


def test_without_flock_the_pid_rule_decides(tmp_path, monkeypatch):
    def no_flock(fd, op):
        raise OSError(errno.ENOLCK, "No locks available")

    monkeypatch.setattr(paths.fcntl, "flock", no_flock)
    folder = tmp_path / "case1"
    folder.mkdir()
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    lock = folder / store.LOCK_FILE
    lock.write_text(json.dumps({"pid": dead.pid, "host": host_tag(), "start_utc": "x", "command": "old"}))
    with store.results_lock(folder, "new"):  # stale: its pid is gone on this host
        assert store.lock_holder(folder)["command"] == "new"
    alive = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(30)"])
    try:
        lock.write_text(json.dumps({"pid": alive.pid, "host": host_tag(), "start_utc": "x", "command": "busy"}))
        with pytest.raises(store.ResultsLocked, match=f"pid {alive.pid}.*`busy`"):
            with store.results_lock(folder, "new"):
                pass
        lock.write_text(json.dumps({"pid": dead.pid, "host": "otherhost", "start_utc": "x", "command": "remote"}))
        with pytest.raises(store.ResultsLocked, match="otherhost"):  # another host's pid cannot be checked
            with store.results_lock(folder, "new"):
                pass
    finally:
        alive.kill()
        alive.wait()


def test_a_directory_at_the_lock_path_is_named(tmp_path):
    (tmp_path / "case1" / store.LOCK_FILE).mkdir(parents=True)
    with pytest.raises(store.ResultFileError, match="is a directory"):
        with store.results_lock(tmp_path / "case1", "x"):
            pass
