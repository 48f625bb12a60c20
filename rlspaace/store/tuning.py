"""The SPAACE tuning record, ``results/<scenario>/spaace_tuning.json`` (``rlspaace tune spaace``).

JSON, not HDF5: a handful of numbers a person reads. Written atomically; read back with
its shape checked, so ``compare spaace-tuned`` never runs on a half-written or foreign file.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

from rlspaace.errors import UserError
from rlspaace.store.atomic import atomic_path
from rlspaace.store.errors import ResultFileError
from rlspaace.store.paths import tuning_file


#: the keys of one tuned setting
class NotTuned(UserError):
    """``spaace-tuned`` was asked for, but the scenario has no tuning record."""


def write_tuning(results_dir: str | Path, scenario_name: str, record: dict) -> Path:
    """Write the tuning record (``best``, ``best_by_paradigm``, ``grid``, ...) atomically."""
    for key in ("best", "best_by_paradigm"):
        if key not in record:
            raise ValueError(f"tuning record lacks {key!r}")
    out = tuning_file(results_dir, scenario_name)
    out.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(out) as tmp:
        tmp.write_text(json.dumps(record, indent=2) + "\n", encoding="utf-8")
    return out


def _setting(path: Path, where: str, value) -> dict:
    if not isinstance(value, dict) or any(k not in value for k in ("m", "t_pred_s")):
        raise ResultFileError(
            path, f"`{where}` is not a tuned setting with m and t_pred_s", "run `rlspaace tune spaace SCENARIO` again"
        )
    m, tp = value["m"], value["t_pred_s"]
    if not all(isinstance(v, (int, float)) and math.isfinite(v) for v in (m, tp)) or not 0 <= m <= 1 or tp <= 0:
        raise ResultFileError(
            path,
            f"`{where}` holds m = {m!r}, t_pred_s = {tp!r}; expected 0 <= m <= 1 and t_pred_s > 0",
            "run `rlspaace tune spaace SCENARIO` again",
        )
    return dict(value)


def read_tuning(results_dir: str | Path, scenario_name: str) -> dict:
    """The tuning record of a scenario; NotTuned (exit 2, saying how to tune) if there is none."""
    path = tuning_file(results_dir, scenario_name)
    if not path.exists():
        raise NotTuned(
            f"scenario {scenario_name!r} has no tuned SPAACE ({path} does not exist); run "
            f"`rlspaace tune spaace SCENARIO` first"
        )
    try:
        record = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ResultFileError(
            path, f"unreadable tuning record ({exc})", "run `rlspaace tune spaace SCENARIO` again"
        ) from None
    if not isinstance(record, dict):
        raise ResultFileError(
            path, "is not a tuning record (a JSON object)", "run `rlspaace tune spaace SCENARIO` again"
        )
    if "best_by_paradigm" not in record:
        raise ResultFileError(
            path,
            "was written by an older rlspaace (one best setting, none per paradigm)",
            "run `rlspaace tune spaace SCENARIO` again",
        )
    record["best"] = _setting(path, "best", record.get("best"))
    by = record["best_by_paradigm"]
    if not isinstance(by, dict):
        raise ResultFileError(path, "`best_by_paradigm` is not an object", "run `rlspaace tune spaace SCENARIO` again")
    record["best_by_paradigm"] = {k: _setting(path, f"best_by_paradigm.{k}", v) for k, v in by.items()}
    return record
