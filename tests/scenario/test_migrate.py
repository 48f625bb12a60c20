"""`rlspaace migrate`: format 1 -> 2 with comments kept and the same meaning."""

import pytest
from typer.testing import CliRunner

from rlspaace.cli.commands import app
from rlspaace.errors import ScenarioError
from rlspaace.scenario import load_scenario, parse_scenario
from rlspaace.scenario.migrate import migrate_text

from .conftest import SCENARIOS

FORMAT1 = """\
# a comment that must survive
name: old
seed: 3
system:
  switches: {S2: closed, S4: closed}
simulation: {dt_s: 1.0e-5, t_end_s: 0.4, comm_interval_s: 5.0e-5}
inverters:
  - name: IBR2
events:
  - {kind: load_energisation, t_s: 0.25, bus: 5, p_mw: 2.0, t_off_s: 0.3}
  - {kind: fault, t_s: 0.31, bus: 5, fault_type: single_line_to_ground, phase: c, resistance_ohm: 1.0,
     clear_t_s: 0.35}
training:
  distributions:
    - {kind: load_energisation, bus: 5}
  settle_time_s: 0.2      # format 1 capped this at 1 ms
  episode_length_s: 0.05
"""


def test_format1_keys_are_refused_with_the_migrate_hint():
    with pytest.raises(ScenarioError) as info:
        parse_scenario(FORMAT1, "old.yaml")
    assert "rlspaace migrate" in str(info.value)


def test_migrate_keeps_comments_and_meaning():
    new, notes = migrate_text(FORMAT1)
    assert "# a comment that must survive" in new and "# format 1 capped this at 1 ms" in new
    s = parse_scenario(new, "new.yaml")
    load, fault = s.events
    assert load.off_after_s == pytest.approx(0.05) and fault.clear_after_s == pytest.approx(0.04)
    assert fault.phases == "c"
    # the event time format 1 really used: min(settle_time_s, 1 ms)
    assert s.training.pre_event_s == 0.001 and s.training.post_event_s == 0.05
    assert migrate_text(new) == (new, [])  # idempotent
    assert len(notes) >= 5


@pytest.mark.parametrize("case", ["case1", "case1b", "case2", "case3", "case4", "case5"])
def test_shipped_cases_are_format2(case):
    assert load_scenario(SCENARIOS / f"{case}.yaml").format_version == 2


def test_cli_migrate_in_place(tmp_path):
    p = tmp_path / "old.yaml"
    p.write_text(FORMAT1)
    r = CliRunner().invoke(app, ["migrate", str(p), "--in-place"])
    assert r.exit_code == 0, r.output
    assert load_scenario(p).training.pre_event_s == 0.001
    r = CliRunner().invoke(app, ["migrate", str(p)])
    assert r.exit_code == 0 and "already format 2" in r.output
