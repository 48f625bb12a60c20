"""Provenance: what produced a result file. Stored as attributes on every HDF5 root."""

from __future__ import annotations

import hashlib
import json
import platform
import sys
import time
from datetime import UTC, datetime
from importlib import metadata


def _version(dist: str) -> str:
    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return "not installed"


def package_versions() -> dict[str, str]:
    from rlspaace.runtime import __version__

    return {
        "rlspaace_version": __version__,
        "numpy_version": _version("numpy"),
        "numba_version": _version("numba"),
        "h5py_version": _version("h5py"),
        "pydantic_version": _version("pydantic"),
        "python_version": sys.version.split()[0],
        "platform": platform.platform(),
    }


def sha256_text(text: str) -> str:
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def sha256_file(path) -> str:
    """sha256 of a file's bytes, read in 1 MiB chunks."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _git_commit() -> str:
    """Commit of the rlspaace checkout, or 'unknown' (no git, not a checkout)."""
    import subprocess
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]  # the checkout: rlspaace/store/provenance.py
    try:
        out = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True, text=True, timeout=5)
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return out.stdout.strip() if out.returncode == 0 else "unknown"


def collect(
    *,
    scenario_text: str,
    seed: int,
    command: str,
    scenario_sha256: str | None = None,
    scenario_path: str | None = None,
    wall_time_start_s: float | None = None,
    wall_time_end_s: float | None = None,
    extra: dict | None = None,
) -> dict[str, str | int | float]:
    """Provenance attributes for a result file.

    ``wall_time_*_s`` are ``time.time()`` values; the end defaults to now. ``extra`` holds
    further scalar attributes (e.g. hyperparameters as a JSON string).
    """
    end = time.time() if wall_time_end_s is None else wall_time_end_s
    start = end if wall_time_start_s is None else wall_time_start_s
    attrs: dict[str, str | int | float] = {
        "scenario_text": scenario_text,
        "scenario_sha256": scenario_sha256 or sha256_text(scenario_text),
        "scenario_path": scenario_path or "",
        "seed": int(seed),
        "command": command,
        "git_commit": _git_commit(),
        "wall_time_start_utc": datetime.fromtimestamp(start, UTC).isoformat(),
        "wall_time_end_utc": datetime.fromtimestamp(end, UTC).isoformat(),
        "wall_time_s": float(end - start),
        **package_versions(),
    }
    for key, value in (extra or {}).items():
        attrs[key] = value if isinstance(value, (str, int, float)) else json.dumps(value, sort_keys=True)
    return attrs


def from_scenario(scenario, *, command: str, **kwargs) -> dict[str, str | int | float]:
    """Provenance of a run of a loaded :class:`rlspaace.scenario.Scenario`."""
    text = scenario.source_text
    if text is None:
        text = scenario.model_dump_json(by_alias=True, indent=2)
    return collect(
        scenario_text=text,
        scenario_sha256=scenario.source_sha256,
        scenario_path=scenario.source_path,
        seed=scenario.seed,
        command=command,
        **kwargs,
    )


REQUIRED_ATTRS = (
    "scenario_text",
    "scenario_sha256",
    "seed",
    "command",
    "rlspaace_version",
    "numpy_version",
    "numba_version",
    "h5py_version",
    "python_version",
    "platform",
    "wall_time_s",
)
