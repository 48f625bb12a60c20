"""Where result files go, the ``last_scenario`` pointer and the per-scenario write lock.

Every path built here lies inside the results folder: names are single path components
(no ``/``, ``\\``, ``.`` or ``..``) and the resolved path is checked to be below the
resolved results folder, so a scenario name cannot send files elsewhere even if it got
past validation (or a symlink points out).

Commit point: ``last_scenario`` is written last, by ``rlspaace train``, after the training
file has been atomically renamed into place and re-opened as a valid training file. A run
killed at any moment before leaves the previous pointer, which still names a complete file.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import json
import numbers
import os
from collections.abc import Iterator
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path

from rlspaace.errors import UserError
from rlspaace.store.atomic import atomic_path, host_tag, make_folder, pid_alive, write_refusal
from rlspaace.store.errors import ResultFileError, ResultsLocked
from rlspaace.store.h5 import open_result

LAST_SCENARIO_FILE = "last_scenario"
LOCK_FILE = ".lock"


# -- paths -----------------------------------------------------------------------------------
def _component(name: str, what: str) -> str:
    bad = not name or name in (".", "..") or any(c in name for c in "/\\\0")
    if bad:
        raise UserError(
            f"{what} {name!r} cannot name a folder or file of the results folder "
            "(empty, '.', '..' or containing '/', '\\'); choose a plain name like 'case1'"
        )
    return name


def results_path(results_dir: str | Path, *parts: str) -> Path:
    """``results_dir/part/...``, refused unless each part is a plain name and the resolved
    path lies inside the resolved results folder."""
    root = Path(results_dir)
    path = root.joinpath(*(_component(p, "path component") for p in parts))
    top, target = root.resolve(), path.resolve()
    if target != top and top not in target.parents:
        raise ResultFileError(
            path, f"resolves to {target}, outside the results folder {top}", "a symbolic link leads out of it"
        )
    return path


def scenario_dir(results_dir: str | Path, scenario_name: str) -> Path:
    """``results/<scenario name>/``: ``training.h5``, ``evaluation.h5``, ``simulate-<controller>.h5``."""
    _component(scenario_name, "scenario name")
    return results_path(results_dir, scenario_name)


def training_file(results_dir: str | Path, scenario_name: str) -> Path:
    return scenario_dir(results_dir, scenario_name) / "training.h5"


def evaluation_file(results_dir: str | Path, scenario_name: str) -> Path:
    return scenario_dir(results_dir, scenario_name) / "evaluation.h5"


def simulation_file(results_dir: str | Path, scenario_name: str, controller: str) -> Path:
    _component(controller, "controller name")
    return scenario_dir(results_dir, scenario_name) / f"simulate-{controller}.h5"


#: the deep-RL agents `rlspaace train --agent` knows (rlspaace.workflows.deep)
DEEP_AGENTS = ("dqn", "ppo", "sac")


def deep_policy_file(results_dir: str | Path, scenario_name: str, agent: str) -> Path:
    """``results/<scenario>/policy-<agent>.zip`` (a stable-baselines3 model, beside training.h5)."""
    if agent not in DEEP_AGENTS:
        raise ValueError(f"unknown deep agent {agent!r} (agents: {DEEP_AGENTS})")
    return scenario_dir(results_dir, scenario_name) / f"policy-{agent}.zip"


def deep_provenance_file(results_dir: str | Path, scenario_name: str, agent: str) -> Path:
    """``results/<scenario>/policy-<agent>.json``: provenance and training figures of that policy."""
    return deep_policy_file(results_dir, scenario_name, agent).with_suffix(".json")


def deep_normaliser_file(results_dir: str | Path, scenario_name: str, agent: str) -> Path:
    """``results/<scenario>/policy-<agent>-vecnormalize.pkl``: the policy's observation statistics."""
    p = deep_policy_file(results_dir, scenario_name, agent)
    return p.with_name(f"{p.stem}-vecnormalize.pkl")


def read_deep_runs(root: str | Path) -> list[dict]:
    """The provenance of every deep-RL policy below `root` (``**/policy-<agent>.json``), each
    with its learning curve as a list and its file as ``path``; sorted by path."""
    import json

    out = []
    for p in sorted(Path(root).rglob("policy-*.json")):
        try:
            d = json.loads(p.read_text())
        except ValueError as exc:
            raise ValueError(f"{p}: not a policy provenance file ({exc})") from None
        if "agent" not in d:
            continue
        curve = d.get("curve", [])
        d["curve"] = json.loads(curve) if isinstance(curve, str) else curve
        d["path"] = str(p)
        out.append(d)
    return out


def tuning_file(results_dir: str | Path, scenario_name: str) -> Path:
    """``results/<scenario>/spaace_tuning.json`` (``rlspaace tune spaace``)."""
    return scenario_dir(results_dir, scenario_name) / "spaace_tuning.json"


def seed_dir(results_dir: str | Path, scenario_name: str, seed: int) -> Path:
    """``results/<scenario>/seeds/<seed>/``: one training seed of ``train --seeds K``."""
    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral) or seed < 0:
        raise UserError(f"seed {seed!r} cannot name a results folder; expected an integer >= 0")
    return scenario_dir(results_dir, scenario_name) / "seeds" / str(int(seed))


def seed_training_file(results_dir: str | Path, scenario_name: str, seed: int) -> Path:
    """``results/<scenario>/seeds/<seed>/training.h5``."""
    return seed_dir(results_dir, scenario_name, seed) / "training.h5"


def seed_evaluation_file(results_dir: str | Path, scenario_name: str, seed: int) -> Path:
    """``results/<scenario>/seeds/<seed>/evaluation.h5`` (that seed's RL-SPAACE on the events)."""
    return seed_dir(results_dir, scenario_name, seed) / "evaluation.h5"


def figures_dir(results_dir: str | Path, scenario_name: str) -> Path:
    """``results/<scenario>/figures/`` (``rlspaace plot`` default)."""
    return scenario_dir(results_dir, scenario_name) / "figures"


# -- the last-scenario pointer ------------------------------------------------------------------
@dataclass(frozen=True)
class LastScenario:
    scenario_path: str
    scenario_name: str
    scenario_sha256: str
    results_file: str
    written_utc: str


def _pointer(results_dir: str | Path) -> Path:
    src = Path(results_dir) / LAST_SCENARIO_FILE
    if src.is_dir():
        raise ResultFileError(
            src,
            "is a directory, but `last_scenario` must be a file (the record of the scenario trained last)",
            "remove or rename that directory",
        )
    return src


def write_last_scenario(
    results_dir: str | Path,
    *,
    scenario_path: str | Path,
    scenario_name: str,
    scenario_sha256: str,
    results_file: str | Path,
) -> Path:
    """Record the scenario trained last (the commit point of ``train``: write it last).

    ``results_file`` must already be a complete training file; it is opened to check.
    """
    dest = _pointer(results_dir)
    with open_result(results_file, "training"):
        pass
    record = {
        "scenario_path": str(Path(scenario_path).resolve()),
        "scenario_name": scenario_name,
        "scenario_sha256": scenario_sha256,
        "results_file": str(Path(results_file).resolve()),
        "written_utc": datetime.now(UTC).isoformat(),
    }
    with atomic_path(dest) as tmp:
        tmp.write_text(json.dumps(record, indent=2) + "\n", encoding="utf-8")
    return dest


def read_last_scenario(results_dir: str | Path) -> LastScenario:
    src = _pointer(results_dir)
    if not src.exists():
        raise UserError(
            f"no scenario has been trained yet ({src} does not exist); "
            "run `rlspaace train SCENARIO` first or name the scenario explicitly"
        )
    try:
        record = json.loads(src.read_text(encoding="utf-8"))
        return LastScenario(**{k: str(record[k]) for k in LastScenario.__dataclass_fields__})
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, KeyError, TypeError) as exc:
        raise ResultFileError(
            src, f"unreadable last-scenario record ({exc})", "run `rlspaace train SCENARIO` again"
        ) from None


# -- the per-scenario write lock -----------------------------------------------------------------
_HELD: dict[str, list] = {}  # resolved lock path -> [fd, depth]: re-entry from the same process
_NO_FLOCK = {errno.ENOLCK, errno.EOPNOTSUPP, errno.ENOSYS, errno.EINVAL}


def _holder_text(record: dict | None) -> str:
    if not record:
        return "holder unknown (the lock file names no holder yet)"
    pid, host = record.get("pid"), record.get("host")
    gone = host == host_tag() and isinstance(pid, int) and not pid_alive(pid)
    return f"pid {pid} on host {host} since {record.get('start_utc')}, command `{record.get('command')}`" + (
        " (that pid has exited; a process it started still holds the lock)" if gone else ""
    )


def _read_record(path: Path) -> dict | None:
    with contextlib.suppress(OSError, ValueError):
        record = json.loads(path.read_text(encoding="utf-8"))
        return record if isinstance(record, dict) else None
    return None


def _record(command: str) -> bytes:
    return (
        json.dumps(
            {"pid": os.getpid(), "host": host_tag(), "start_utc": datetime.now(UTC).isoformat(), "command": command}
        )
        + "\n"
    ).encode()


def _refuse(folder: Path, lock: Path, record: dict | None) -> ResultsLocked:
    return ResultsLocked(
        f"{folder}: another rlspaace process is writing results here ({_holder_text(record)}); "
        f"wait for it to finish. If no such process runs any more, remove {lock}"
    )


def _acquire_flock(folder: Path, lock: Path, command: str) -> int | None:
    """fd holding the kernel lock, or None if the file system has no flock."""
    for _ in range(50):
        fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            raise _refuse(folder, lock, _read_record(lock)) from None
        except OSError as exc:
            os.close(fd)
            if exc.errno in _NO_FLOCK:
                return None
            raise
        try:
            same = os.stat(lock).st_ino == os.fstat(fd).st_ino
        except FileNotFoundError:
            same = False
        if not same:  # the previous holder removed the file while we opened it: start again
            os.close(fd)
            continue
        try:
            os.ftruncate(fd, 0)  # a record left by a dead holder (the kernel dropped its lock)
            os.pwrite(fd, _record(command), 0)
            os.fsync(fd)
        except OSError:
            os.close(fd)  # a full disk: release the lock just taken
            raise
        return fd
    raise ResultsLocked(f"{folder}: could not take {lock} (it keeps being replaced)")


def _acquire_exclusive(folder: Path, lock: Path, command: str) -> int:
    """Without flock: O_EXCL creation; a record whose pid is dead on this host is stale."""
    for _ in range(2):
        try:
            fd = os.open(lock, os.O_RDWR | os.O_CREAT | os.O_EXCL, 0o666)
        except FileExistsError:
            record = _read_record(lock)
            if record and record.get("host") == host_tag() and not pid_alive(int(record.get("pid", 0))):
                with contextlib.suppress(FileNotFoundError):
                    lock.unlink()
                continue
            raise _refuse(folder, lock, record) from None
        os.write(fd, _record(command))
        os.fsync(fd)
        return fd
    raise _refuse(folder, lock, _read_record(lock))


@contextlib.contextmanager
def results_lock(scenario_dir: str | Path, command: str) -> Iterator[Path]:
    """Hold ``<scenario_dir>/.lock`` while writing there; ResultsLocked if another process does.

    The file names the holder (pid, host, start time, command). Stale rule: a lock whose
    holder is gone is taken over: on this host the kernel drops the flock with its process
    (file systems without flock: the recorded pid is not alive). Re-entrant in one process.
    """
    folder = make_folder(scenario_dir)
    lock = folder / LOCK_FILE
    if lock.is_dir():
        raise ResultFileError(
            lock, "is a directory, but the results lock must be a file", "remove or rename that directory"
        )
    key = str(lock.resolve())
    if key in _HELD:
        _HELD[key][1] += 1
        try:
            yield lock
        finally:
            _HELD[key][1] -= 1
        return
    try:
        fd = _acquire_flock(folder, lock, command)
        if fd is None:
            fd = _acquire_exclusive(folder, lock, command)
    except OSError as exc:  # read-only, immutable or full: the folder cannot take results
        raise write_refusal(lock, exc) from None
    _HELD[key] = [fd, 1]
    try:
        yield lock
    finally:
        del _HELD[key]
        with contextlib.suppress(FileNotFoundError):
            lock.unlink()  # while still holding it, so no one locks a file about to vanish
        os.close(fd)


def lock_holder(scenario_dir: str | Path) -> dict | None:
    """The record in ``<scenario_dir>/.lock`` (None if there is none or it is unreadable)."""
    return _read_record(Path(scenario_dir) / LOCK_FILE)


@contextlib.contextmanager
def scratch_results() -> Iterator[Path]:
    """A throwaway results folder, removed on exit (benchmarks' trainings)."""
    import tempfile

    with tempfile.TemporaryDirectory(prefix="rlspaace-scratch-") as tmp:
        yield Path(tmp)
