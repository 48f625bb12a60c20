"""Format metric rows (one per controller, inverter and event) as a table or as JSON.

A row is a mapping with at least ``controller``, ``inverter``, ``event``,
``peak_excursion_pct``, ``s_e`` and ``settling_time_s``; other keys of
:class:`rlspaace.metrics.EventMetrics` are shown when present.
"""

from __future__ import annotations

import json
import math
from typing import Any, Iterable, Mapping

CONTROLLERS = ("rl-spaace", "spaace", "baseline")
REQUIRED_KEYS = ("controller", "inverter", "event", "peak_excursion_pct", "s_e", "settling_time_s")

# (key, header, scale, format)
_COLUMNS = (
    ("peak_excursion_pct", "peak %", 1.0, "{:.1f}"),
    ("peak_excursion_step_pct", "peak % of step", 1.0, "{:.1f}"),
    ("s_e", "S_e", 1.0, "{:.3g}"),
    ("s_e_ratio", "S_e / baseline", 1.0, "{:.2f}"),
    ("settling_time_s", "settling ms", 1e3, "{:.2f}"),
    ("rise_time_s", "rise ms", 1e3, "{:.3f}"),
    ("iae", "IAE pu*ms", 1e3, "{:.3g}"),
    ("limit_violation_count", "violations", 1.0, "{:d}"),
)


def _order(row: Mapping) -> tuple:
    ctrl = str(row.get("controller", ""))
    rank = CONTROLLERS.index(ctrl) if ctrl in CONTROLLERS else len(CONTROLLERS)
    return (str(row.get("inverter", "")), str(row.get("event", "")), rank, ctrl)


def check_rows(rows: Iterable[Mapping]) -> list[dict]:
    out = []
    for i, row in enumerate(rows):
        missing = [k for k in REQUIRED_KEYS if k not in row]
        if missing:
            raise ValueError(f"metric row {i} lacks {missing}")
        out.append(dict(row))
    return out


def with_baseline_ratio(rows: Iterable[Mapping]) -> list[dict]:
    """Add ``s_e_ratio`` (S_e over the baseline's for the same inverter and event)."""
    rows = [dict(r) for r in rows]
    base = {(r["inverter"], r["event"]): r.get("s_e") for r in rows if r.get("controller") == "baseline"}
    for r in rows:
        b = base.get((r["inverter"], r["event"]))
        s = r.get("s_e")
        if b is not None and s is not None and _finite(b) and b != 0 and _finite(s):
            r["s_e_ratio"] = float(s) / float(b)
    return rows


def _finite(v: Any) -> bool:
    try:
        return math.isfinite(float(v))
    except (TypeError, ValueError):
        return False


def _cell(value: Any, scale: float, fmt: str) -> str:
    if value is None:
        return "-"
    if fmt == "{:d}":
        try:
            return str(int(value))
        except (TypeError, ValueError):
            return "-"
    if not _finite(value):
        return "n/a"
    return fmt.format(float(value) * scale)


def format_table(rows: Iterable[Mapping]) -> str:
    """A fixed-width table a person reads; "n/a" marks undefined values (e.g. not settled)."""
    rows = sorted(with_baseline_ratio(check_rows(rows)), key=_order)
    if not rows:
        return "(no results)"
    cols = [c for c in _COLUMNS if any(c[0] in r for r in rows)]
    headers = ["inverter", "event", "controller"] + [c[1] for c in cols]
    body = [
        [str(r["inverter"]), str(r["event"]), str(r["controller"])] + [_cell(r.get(k), s, f) for k, _, s, f in cols]
        for r in rows
    ]
    widths = [max(len(h), *(len(b[i]) for b in body)) for i, h in enumerate(headers)]
    align = ["<", "<", "<"] + [">"] * len(cols)

    def line(cells):
        return "  ".join(f"{c:{a}{w}}" for c, a, w in zip(cells, align, widths)).rstrip()

    out = [line(headers), "  ".join("-" * w for w in widths)]
    prev = None
    for r, b in zip(rows, body):
        key = (r["inverter"], r["event"])
        if prev is not None and key != prev:
            out.append("")
        prev = key
        out.append(line(b))
    notes = []
    if any(not _finite(r.get("settling_time_s")) for r in rows):
        notes.append("settling n/a: not within the 2 % band at the end of the window")
    if notes:
        out += [""] + notes
    return "\n".join(out)


def _jsonable(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if hasattr(value, "item"):  # numpy scalar
        return _jsonable(value.item())
    if isinstance(value, bytes):
        return value.decode("utf-8")
    return value


def format_json(rows: Iterable[Mapping]) -> str:
    """JSON list, one object per controller, inverter and event; NaN becomes null."""
    rows = sorted(check_rows(rows), key=_order)
    return json.dumps([{k: _jsonable(v) for k, v in r.items()} for r in rows], indent=2)
