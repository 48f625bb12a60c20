"""The deep-RL policy files beside training.h5: the stable-baselines3 policy zip, its
VecNormalize pickle and the provenance JSON, written last, that records both files' sha256.

The reader verifies both checksums before anything is loaded: a pickle runs code when it is
loaded, so only the bytes this tool wrote are unpickled, and a corrupt policy is refused
(exit 2) instead of evaluated.
"""

from __future__ import annotations

import hashlib
import json
import os
import pickle
import stat
from pathlib import Path

from rlspaace.store.atomic import write_bytes
from rlspaace.store.errors import ResultFileError
from rlspaace.store.paths import deep_normaliser_file, deep_policy_file, deep_provenance_file

#: the provenance keys of the two checksums
POLICY_SHA_KEY = "policy_sha256"
NORMALISER_SHA_KEY = "normaliser_sha256"
#: a provenance JSON is read whole; it holds a learning curve, never this much
_PROVENANCE_MAX_BYTES = 64 << 20


def _read(path: Path, what: str, hint: str, max_bytes: int | None = None) -> bytes:
    """The bytes of a regular file (ResultFileError naming it if missing, not a file or unreadable)."""
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    except FileNotFoundError:
        raise ResultFileError(path, f"does not exist: {what}", hint) from None
    except OSError as exc:
        raise ResultFileError(path, f"cannot be read ({exc.strerror or exc})", hint) from None
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise ResultFileError(path, f"is not a regular file: {what}", hint)
        if max_bytes is not None and st.st_size > max_bytes:
            raise ResultFileError(path, f"{st.st_size} bytes, above the {max_bytes} bytes a {what} can take", hint)
        chunks = []
        while chunk := os.read(fd, 1 << 20):
            chunks.append(chunk)
        return b"".join(chunks)
    except OSError as exc:
        raise ResultFileError(path, f"cannot be read ({exc.strerror or exc})", hint) from None
    finally:
        os.close(fd)


def file_sha256(path: str | Path) -> str:
    """The sha256 (hex) of a file's bytes."""
    return hashlib.sha256(_read(Path(path), "a result file", "")).hexdigest()


def write_deep_normaliser(results_dir: str | Path, scenario_name: str, agent: str, normaliser) -> str:
    """Pickle `normaliser` (VecNormalize without its plants) beside the policy, atomically; its sha256."""
    data = pickle.dumps(normaliser)
    write_bytes(deep_normaliser_file(results_dir, scenario_name, agent), data)
    return hashlib.sha256(data).hexdigest()


def read_deep_provenance(results_dir: str | Path, scenario_name: str, agent: str) -> dict:
    """The provenance JSON of the saved `agent` (ResultFileError if missing or not one)."""
    path = deep_provenance_file(results_dir, scenario_name, agent)
    hint = f"retrain it with `rlspaace train --agent {agent}`"
    raw = _read(path, f"the provenance of the {agent} policy", hint, _PROVENANCE_MAX_BYTES)
    try:
        d = json.loads(raw.decode("utf-8"))
    except (UnicodeDecodeError, ValueError) as exc:
        raise ResultFileError(path, f"not a policy provenance file ({exc})", hint) from None
    if not isinstance(d, dict) or d.get("agent") != agent:
        raise ResultFileError(path, f"not the provenance of a {agent} policy", hint)
    return d


def read_deep_policy(results_dir: str | Path, scenario_name: str, agent: str) -> tuple[Path, object]:
    """(the verified policy zip's path, the unpickled normaliser) of the saved `agent`.

    Both files must match the sha256 their provenance records (ResultFileError otherwise);
    the zip is then the caller's to load (stable-baselines3 reads it by path)."""
    path = deep_policy_file(results_dir, scenario_name, agent)
    norm = deep_normaliser_file(results_dir, scenario_name, agent)
    retrain = f"retrain it with `rlspaace train --agent {agent}`"
    if not path.exists():
        raise ResultFileError(
            path,
            f"does not exist: no {agent} policy for scenario {scenario_name!r}",
            f"run `rlspaace train --agent {agent}` on the scenario first",
        )
    if not norm.exists():
        raise ResultFileError(
            norm,
            f"does not exist: the {agent} policy {path.name} was trained on normalised observations "
            "and cannot be evaluated without its statistics",
            retrain,
        )
    prov = read_deep_provenance(results_dir, scenario_name, agent)
    for f, key in ((path, POLICY_SHA_KEY), (norm, NORMALISER_SHA_KEY)):
        if not isinstance(prov.get(key), str):
            raise ResultFileError(
                f,
                f"cannot be verified: its provenance {deep_provenance_file(results_dir, scenario_name, agent).name} "
                f"records no {key}",
                retrain,
            )
    if file_sha256(path) != prov[POLICY_SHA_KEY]:
        raise ResultFileError(path, "fails its checksum (the policy was changed or damaged since training)", retrain)
    data = _read(norm, "the policy's observation statistics", retrain)
    if hashlib.sha256(data).hexdigest() != prov[NORMALISER_SHA_KEY]:
        raise ResultFileError(norm, "fails its checksum (changed or damaged since training); not loaded", retrain)
    try:
        normaliser = pickle.loads(data)
    except Exception as exc:  # verified bytes that still do not load: another library version
        raise ResultFileError(norm, f"cannot be loaded ({type(exc).__name__}: {exc})", retrain) from None
    return path, normaliser
