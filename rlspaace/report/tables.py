"""Format metric rows (one per controller, inverter and event) as a table or as JSON.

A row is a mapping with at least ``controller``, ``inverter``, ``event``,
``peak_excursion_pct``, ``s_e`` and ``settling_time_s``; other keys of
:class:`rlspaace.analysis.metrics.EventMetrics` are shown when present. Every key and column header
is defined in docs/metrics.md. Rows are ordered by event time (``t_event_s``; rows without
it last), then inverter, event, and controller (the controller registry's order,
rlspaace.sim.controllers: baseline, spaace, rl-spaace, spaace-tuned, others).
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Mapping
from typing import Any

from rlspaace.sim.controllers import rank  # the display order of the controller registry

REQUIRED_KEYS = ("controller", "inverter", "event", "peak_excursion_pct", "s_e", "settling_time_s")
ROW_HEADERS = ("inverter", "event", "controller")

# blocks of (key, header, scale, format); a block is printed when one of its keys is in a row.
# The first block is the paper's view, the second the textbook's, the third the effort and limits.
BLOCKS = (
    (
        "",
        (
            ("t_event_s", "event s", 1.0, "{:.4g}"),
            ("peak_excursion_pct", "peak %", 1.0, "{:.1f}"),
            ("overshoot_pct", "over %", 1.0, "{:.1f}"),
            ("undershoot_pct", "under %", 1.0, "{:.1f}"),
            ("rebound_pct", "rebound %", 1.0, "{:.1f}"),
            ("s_e", "S_e", 1.0, "{:.3g}"),
            ("s_e_ratio", "S_e / baseline", 1.0, "{:.2f}"),
            ("s_e_per_s", "S_e L2 pu*s^0.5", 1.0, "{:.3g}"),
            ("settling_time_s", "settling ms", 1e3, "{:.2f}"),
        ),
    ),
    (
        "relative to the step, error integral, limit band",
        (
            ("peak_excursion_step_pct", "peak % of step", 1.0, "{:.1f}"),
            ("overshoot_step_pct", "over % of step", 1.0, "{:.1f}"),
            ("undershoot_step_pct", "under % of step", 1.0, "{:.1f}"),
            ("rebound_step_pct", "rebound % of step", 1.0, "{:.1f}"),
            ("rise_time_s", "rise ms", 1e3, "{:.3f}"),
            ("iae", "IAE pu*ms", 1e3, "{:.3g}"),
            ("limit_violation_count", "violations", 1.0, "{:d}"),
            ("limit_violation_time_s", "violation ms", 1e3, "{:.2f}"),
        ),
    ),
    (
        "actuator effort and operating limits",
        (
            ("actuator_moves", "moves", 1.0, "{:d}"),
            ("actuator_travel_pu", "travel pu", 1.0, "{:.3g}"),
            ("saturation_time_frac", "saturated %", 100.0, "{:.1f}"),
            ("max_current_pu", "I max pu", 1.0, "{:.3f}"),
            ("pcc_voltage_min_pu", "V pcc min pu", 1.0, "{:.3f}"),
            ("pcc_voltage_max_pu", "V pcc max pu", 1.0, "{:.3f}"),
        ),
    ),
)
COLUMNS = tuple(c for _, cols in BLOCKS for c in cols)
#: cells that are "not reached" for a step whose response never got to its target (no peak)
NOT_REACHED_KEYS = (
    "peak_excursion_pct",
    "overshoot_pct",
    "undershoot_pct",
    "rebound_pct",
    "peak_excursion_step_pct",
    "overshoot_step_pct",
    "undershoot_step_pct",
    "rebound_step_pct",
)
#: the paper-convention and step-convention % cells, marked "*" when their reference is the rating
PAPER_PCT_KEYS = ("peak_excursion_pct", "overshoot_pct", "undershoot_pct", "rebound_pct")
STEP_PCT_KEYS = ("peak_excursion_step_pct", "overshoot_step_pct", "undershoot_step_pct", "rebound_step_pct")
#: a % printed above this is flagged "!" with a note (a reference that should have been caught)
LARGE_PCT = 1e4


def _event_time(row: Mapping) -> float:
    v = row.get("t_event_s")
    return float(v) if _finite(v) else math.inf


def _order(row: Mapping) -> tuple:
    ctrl = str(row.get("controller", ""))
    return (_event_time(row), str(row.get("inverter", "")), str(row.get("event", "")), rank(ctrl), ctrl)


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
    if not _finite(value):
        return "n/a"
    if fmt == "{:d}":
        return str(int(value))
    return fmt.format(float(value) * scale)


def _row_cell(r: Mapping, key: str, scale: float, fmt: str) -> str:
    """A cell with the row's flags: "not reached", "*" (relative to the rating), "!" (above 1e4 %)."""
    if key in NOT_REACHED_KEYS and r.get("reached") == 0:
        return "not reached"
    text = _cell(r.get(key), scale, fmt)
    if key in PAPER_PCT_KEYS + STEP_PCT_KEYS and _finite(r.get(key)):
        ref = r.get("pct_reference") if key in PAPER_PCT_KEYS else r.get("step_pct_reference")
        if ref == "rating":
            text += "*"
        if abs(float(r[key])) > LARGE_PCT:
            text += "!"
    return text


def _block(rows: list[dict], cols) -> list[str]:
    headers = list(ROW_HEADERS) + [c[1] for c in cols]
    body = [[str(r[k]) for k in ROW_HEADERS] + [_row_cell(r, k, s, f) for k, _, s, f in cols] for r in rows]
    widths = [max(len(h), *(len(b[i]) for b in body)) for i, h in enumerate(headers)]
    align = ["<"] * len(ROW_HEADERS) + [">"] * len(cols)

    def line(cells):
        return "  ".join(f"{c:{a}{w}}" for c, a, w in zip(cells, align, widths)).rstrip()

    out = [line(headers), "  ".join("-" * w for w in widths)]
    prev = None
    for r, b in zip(rows, body):
        key = (_event_time(r), r["inverter"], r["event"])
        if prev is not None and key != prev:
            out.append("")
        prev = key
        out.append(line(b))
    return out


def _notes(rows: list[dict]) -> list[str]:
    def any_nan(key):
        return any(key in r and not _finite(r[key]) for r in rows)

    notes = []
    if any(r.get("reached") == 0 for r in rows):
        notes.append(
            "not reached: the response neither reached its target nor entered the settle band in the "
            "window; it has no peak"
        )
    if any(r.get("pct_reference") == "rating" or r.get("step_pct_reference") == "rating" for r in rows):
        notes.append(
            "* relative to the inverter's rating (1 pu): the reference |target|, |x_pre| or |step| is below 0.05 pu"
        )
    if any(_finite(r.get(k)) and abs(float(r[k])) > LARGE_PCT for r in rows for k in PAPER_PCT_KEYS + STEP_PCT_KEYS):
        notes.append(f"! above {LARGE_PCT:g} %: a very small reference; read the excursion in pu (peak_value)")
    if any_nan("settling_time_s"):
        notes.append("settling n/a: not within the 2 % band at the end of the window")
    if any_nan("rebound_pct"):
        notes.append("rebound n/a: never entered the settle band")
    if any(r.get("paradigm") == "disturbance" for r in rows) and any_nan("overshoot_step_pct"):
        notes.append("% of step n/a: a disturbance has no step")
    unrecorded = [h for k, h, _, _ in BLOCKS[2][1] if any_nan(k)]
    if unrecorded:
        notes.append(f"{', '.join(unrecorded)} n/a: the signal was not recorded")
    return notes


def format_table(rows: Iterable[Mapping]) -> str:
    """A fixed-width table a person reads, in up to three blocks; "n/a" marks undefined values."""
    rows = sorted(with_baseline_ratio(check_rows(rows)), key=_order)
    if not rows:
        return "(no results)"
    out = []
    for title, cols in BLOCKS:
        cols = [c for c in cols if any(c[0] in r for r in rows)]
        if not cols:
            continue
        if out:
            out += ["", f"-- {title} --"]
        out += _block(rows, cols)
    notes = _notes(rows)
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
