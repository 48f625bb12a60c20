"""Training checkpoints: ``results/<scenario>/training.checkpoint.h5``.

A checkpoint is a complete training file (same layout, read by :func:`read_tables`, so
its tables are usable even if the run never finishes) with a /checkpoint group: the
episode to continue from, the convergence counter and the key that a resumed run must
match (scenario digest, trainer settings). Written atomically, so a kill at any moment
leaves the previous checkpoint whole.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from rlspaace.rl.tables import AgentTables
from rlspaace.store.errors import ResultFileError
from rlspaace.store.h5 import attr, attrs_dict, open_result, require
from rlspaace.store.paths import scenario_dir
from rlspaace.store.training import read_tables, read_training_curve

CHECKPOINT_FILE = "training.checkpoint.h5"
_KEYS = ("next_episode", "unchanged_episodes", "converged", "resume_key")


def checkpoint_file(results_dir: str | Path, scenario_name: str) -> Path:
    return scenario_dir(results_dir, scenario_name) / CHECKPOINT_FILE


@dataclass
class Checkpoint:
    tables: AgentTables
    curve: dict  # column -> list, one entry per finished episode
    next_episode: int
    unchanged_episodes: int
    converged: bool
    resume_key: dict
    extra: dict = None  # the /checkpoint attributes beyond the required ones (text values as str)


def read_checkpoint(path: str | Path) -> Checkpoint:
    """The checkpoint's tables (exact), curve and counters; ResultFileError if unusable."""
    p = Path(path)
    with open_result(p, "training") as f:
        g = require(p, f, "checkpoint")
        a = attrs_dict(g)
        missing = [k for k in _KEYS if k not in a]
        if missing:
            raise ResultFileError(p, f"/checkpoint lacks {missing}", "start the training again without --resume")
        try:
            key = json.loads(attr(a["resume_key"]))
        except ValueError:
            raise ResultFileError(p, "/checkpoint resume_key is not JSON") from None
    curve = {k: list(v) for k, v in read_training_curve(p).items()}
    n = int(a["next_episode"])
    if any(len(v) != n for v in curve.values()):
        raise ResultFileError(p, f"training curve length differs from next_episode {n}")
    return Checkpoint(
        tables=read_tables(p),
        curve=curve,
        next_episode=n,
        unchanged_episodes=int(a["unchanged_episodes"]),
        converged=bool(int(a["converged"])),
        resume_key=key,
        extra={k: attr(v) for k, v in a.items() if k not in _KEYS},
    )
