"""Sweep results: ``<out>/sweep.h5`` (kind "sweep").

/metrics       one row per point, seed, controller, inverter and event (columns `point`,
               `seed`, `param:<path>` per swept parameter, then the metric row)
/points/<i>    attribute `scenario_text`: the validated scenario of point i (seed 0's)
/sweep         attributes `params` (JSON: path -> values) and `finished` (JSON list of
               [point, seed] pairs whose rows are complete)
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from pathlib import Path

from rlspaace.store.h5 import atomic_h5, attr, open_result, require, write_attrs, write_provenance
from rlspaace.store.results import read_metrics_from, write_metrics


def write_sweep(
    path: str | Path,
    *,
    provenance: Mapping,
    params: Mapping,
    rows: Sequence[Mapping],
    point_texts: Mapping[int, str],
    finished: Sequence,
) -> Path:
    """The whole sweep file, atomically (rewritten after every finished point)."""
    path = Path(path)
    with atomic_h5(path) as f:
        write_provenance(f, provenance, "sweep")
        write_attrs(
            f.create_group("sweep"),
            {"params": json.dumps(params), "finished": json.dumps([list(map(int, k)) for k in finished])},
        )
        pts = f.create_group("points")
        for i, text in sorted(point_texts.items()):
            pts.create_group(str(i)).attrs["scenario_text"] = text
        write_metrics(f, rows)
    return path


def read_sweep(path: str | Path) -> dict:
    """{"params", "rows", "finished": set of (point, seed), "point_texts": {i: text}}."""
    p = Path(path)
    with open_result(p, "sweep") as f:
        g = require(p, f, "sweep")
        return {
            "params": json.loads(attr(g.attrs["params"])),
            "finished": {tuple(k) for k in json.loads(attr(g.attrs["finished"]))},
            "rows": read_metrics_from(f),
            "point_texts": {int(k): attr(v.attrs["scenario_text"]) for k, v in f["points"].items()},
        }
