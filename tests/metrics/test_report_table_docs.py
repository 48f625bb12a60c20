"""report_table: order of the rows, the blocks, and every key and header documented in docs/metrics.md."""

import dataclasses
import json
import random
import re
from pathlib import Path

import numpy as np
import pytest

from rlspaace.analysis.metrics import FIELD_UNITS, EventMetrics, event_metrics
from rlspaace.report.tables import COLUMNS, ROW_HEADERS, format_json, format_table

DOC = Path(__file__).resolve().parents[2] / "docs" / "metrics.md"


def _doc_summary():
    """{key: (header or None, unit)} from the summary table of docs/metrics.md."""
    text = DOC.read_text()
    section = text.split("## Summary", 1)[1].split("\n## ", 1)[0]
    out = {}
    for line in section.splitlines():
        m = re.match(r"^\| `([^`]+)` \| (`([^`]+)`|-) \| ([^|]+) \|", line)
        if m:
            assert m.group(1) not in out, f"{m.group(1)} listed twice"
            out[m.group(1)] = (m.group(3), m.group(4).strip())
    assert len(out) > 20, "the summary table was not found"
    return out


def _row(controller, inverter, event, t_event_s, *, paradigm="increase", signals=True):
    t = np.arange(0.0, 0.02, 1e-4)
    x_sp = np.where(t >= 0.01 - 1e-12, 1.0, 0.0)
    x = np.clip((t - 0.01) / 2e-3, 0.0, 1.0) * 1.1
    n = t.size
    kw = dict(x_sp_issued=x_sp, saturation=np.zeros(n), i_max_pu=np.ones(n), v_pcc_pu=np.ones(n)) if signals else {}
    if paradigm == "disturbance":
        x_sp = np.ones(n)
    m = event_metrics(t, x, x_sp, t_event_s=0.01, window_s=0.01, paradigm=paradigm, comm_interval_s=1e-4, **kw)
    return {"controller": controller, "inverter": inverter, "event": event, "t_event_s": t_event_s, **m.as_dict()}


def _printed_headers(text):
    lines = text.splitlines()
    heads = []
    for a, b in zip(lines, lines[1:]):
        if b and set(b) <= {"-", " "}:  # the dashes under a header line
            heads += re.split(r"\s{2,}", a.strip())
    return heads


def test_every_field_key_and_header_is_documented():
    doc = _doc_summary()
    rows = [_row("baseline", "IBR1", "step", 0.2), _row("rl-spaace", "IBR1", "step", 0.2)]
    headers = _printed_headers(format_table(rows))
    assert "moves" in headers and "over %" in headers and "S_e / baseline" in headers  # all blocks printed
    documented_headers = {h for h, _ in doc.values() if h}
    assert set(headers) <= documented_headers, set(headers) - documented_headers
    assert {h for _, h, _, _ in COLUMNS} | set(ROW_HEADERS) <= documented_headers
    for key, header, _, _ in COLUMNS:  # the header is documented for its own key
        assert doc[key][0] == header, key
    for r in json.loads(format_json(rows)):
        assert set(r) <= set(doc), set(r) - set(doc)
    fields = {f.name for f in dataclasses.fields(EventMetrics)}
    assert fields <= set(doc) and set(FIELD_UNITS) == fields
    for name, unit in FIELD_UNITS.items():  # "s (ms in the table)" starts with the unit
        assert doc[name][1].split(" ")[0] == (unit or "-"), name


def test_rows_by_event_time_then_inverter_then_controller():
    want = [
        ("baseline", "IBR2", 0.2),
        ("spaace", "IBR2", 0.2),
        ("rl-spaace", "IBR2", 0.2),
        ("other", "IBR2", 0.2),
        ("baseline", "IBR3", 0.2),
        ("rl-spaace", "IBR3", 0.2),
        ("baseline", "IBR2", 0.25),
        ("rl-spaace", "IBR2", 0.25),
        ("baseline", "IBR1", None),
    ]  # a row without an event time comes last
    rows = [_row(c, inv, f"ev{t}", t) for c, inv, t in want]
    for r in rows:
        if r["t_event_s"] is None:
            del r["t_event_s"]
    shuffled = rows[:]
    random.Random(3).shuffle(shuffled)
    got = [(r["controller"], r["inverter"], r.get("t_event_s")) for r in json.loads(format_json(shuffled))]
    assert got == want
    body = [l.split()[:3] for l in format_table(shuffled).splitlines()[2:] if l.startswith("IBR")]
    assert [(b[2], b[0]) for b in body[: len(want)]] == [(c, inv) for c, inv, _ in want]


def test_unrecorded_signals_print_na_and_say_so():
    rows = [_row("baseline", "IBR1", "fault", 0.25, paradigm="disturbance", signals=False)]
    text = format_table(rows)
    effort = text.split("-- actuator effort and operating limits --", 1)[1]
    line = next(l for l in effort.splitlines() if l.startswith("IBR1"))
    assert line.split()[3:] == ["n/a"] * 6  # moves (an integer column) too
    assert "moves, travel pu, saturated %, I max pu, V pcc min pu, V pcc max pu n/a" in text
    assert "% of step n/a: a disturbance has no step" in text
    assert json.loads(format_json(rows))[0]["actuator_moves"] is None


def test_recorded_effort_prints_numbers():
    rows = [_row("rl-spaace", "IBR1", "step", 0.2)]
    effort = format_table(rows).split("-- actuator effort and operating limits --", 1)[1]
    line = next(l for l in effort.splitlines() if l.startswith("IBR1"))
    assert line.split()[3:] == ["0", "0", "0.0", "1.000", "1.000", "1.000"]


@pytest.mark.parametrize("name", ["overshoot_pct", "rebound_pct", "s_e_per_s", "actuator_moves"])
def test_doc_defines_each_new_field_in_the_definitions(name):
    definitions = DOC.read_text().split("## Definitions", 1)[1]
    assert f"`{name}`" in definitions
