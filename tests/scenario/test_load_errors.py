"""Each user-facing scenario error message: what it names and suggests."""

import re

import pytest

from rlspaace.errors import ScenarioError
from rlspaace.scenario import load_scenario, parse_scenario

from .conftest import SCENARIOS


def _err(text: str, where: str = "x.yaml") -> str:
    with pytest.raises(ScenarioError) as info:
        parse_scenario(text, where)
    return str(info.value)


def _sub(text: str, old: str, new: str) -> str:
    assert old in text, old
    return text.replace(old, new, 1)


def test_yaml_syntax_error_names_file_line_and_column(case1_text):
    bad = _sub(case1_text, "seed: 1", "seed: [1")
    line = bad.splitlines().index("seed: [1") + 1
    msg = _err(bad, "scenarios/bad.yaml")
    assert msg.startswith("scenarios/bad.yaml:")
    m = re.search(r"line (\d+), column (\d+)", msg)
    assert m, msg
    # the parser notices the problem on the following line, where the mapping continues
    assert int(m.group(1)) in (line, line + 1)
    assert "YAML syntax error" in msg


def test_tab_indentation_is_a_syntax_error_with_position():
    msg = _err("name: a\nseed: 1\nsimulation:\n\tt_end_s: 0.1\n")
    assert "line 4" in msg and "column" in msg


def test_duplicate_key_is_reported_not_silently_overwritten(case1_text):
    msg = _err(_sub(case1_text, "seed: 1", "seed: 1\nseed: 2"))
    assert "duplicate key 'seed'" in msg


def test_unknown_key_suggests_nearest(case1_text):
    msg = _err(_sub(case1_text, "  load_scale: 1.0", "  load_scal: 1.0"))
    assert "system.load_scal" in msg
    assert "did you mean 'load_scale'" in msg
    assert "grid_voltage_pu" in msg  # valid keys listed


def test_unknown_key_inside_event_uses_index_path(case1_text):
    msg = _err(_sub(case1_text, "label: decrease,", "labl: decrease,"))
    assert "events[1].labl" in msg and "did you mean 'label'" in msg


def test_misspelt_controller_block_suggests_name(case1_text):
    msg = _err(_sub(case1_text, "  rl_spaace:", "  rl_spaac:"))
    assert "controllers.rl_spaac" in msg and "did you mean 'rl_spaace'" in msg


def test_misspelt_enum_value_suggests(case1_text):
    msg = _err(_sub(case1_text, "S2: open", "S2: opne"))
    assert "system.switches['S2']" in msg and "'closed' or 'open'" in msg
    assert "received 'opne'" in msg and "did you mean 'open'" in msg


def test_yaml_boolean_switch_gets_a_hint(case1_text):
    msg = _err(_sub(case1_text, "S2: open", "S2: off"))
    assert "received False" in msg and "quote" in msg


def test_misspelt_event_kind_suggests(case1_text):
    msg = _err(_sub(case1_text, "kind: setpoint_step, label: increase", "kind: setpoint_stp, label: increase"))
    assert "events[0].kind" in msg and "did you mean 'setpoint_step'" in msg


def test_wrong_type_names_expected_and_received(case1_text):
    msg = _err(_sub(case1_text, "t_end_s: 0.3", "t_end_s: abc"))
    assert "simulation.t_end_s" in msg
    assert "valid number" in msg and "received 'abc'" in msg


def test_error_names_the_line_of_the_value(case1_text):
    bad = _sub(case1_text, "t_end_s: 0.3", "t_end_s: abc")
    line = next(i for i, l in enumerate(bad.splitlines(), 1) if "t_end_s: abc" in l)
    assert f"x.yaml:{line}:" in _err(bad)


def test_comm_interval_not_multiple_of_dt_names_both(case1_text):
    msg = _err(_sub(case1_text, "comm_interval_s: 1.0e-4 ", "comm_interval_s: 1.5e-5 "))
    assert "simulation.comm_interval_s" in msg
    assert "1.5e-05" in msg and "1e-05" in msg and "multiple" in msg


def test_comm_interval_multiple_within_rounding_is_accepted(case1_text):
    # 3 * 1e-5 is 3.0000000000000004e-05 in floating point
    parse_scenario(_sub(case1_text, "comm_interval_s: 1.0e-4 ", f"comm_interval_s: {3 * 1e-5!r} "))


def test_spaace_comm_interval_must_be_multiple(case1_text):
    msg = _err(_sub(case1_text, "limits_relative: true}", "limits_relative: false, comm_interval_s: 2.5e-5}"))
    assert "controllers.spaace.comm_interval_s" in msg


def test_dt_upper_bound(case1_text):
    msg = _err(_sub(case1_text, "dt_s: 1.0e-5", "dt_s: 1.0e-3"))
    assert "simulation.dt_s" in msg and "0.0001" in msg


def test_event_after_end(case1_text):
    msg = _err(_sub(case1_text, "t_s: 0.25,", "t_s: 0.35,"))
    assert "events[1].t_s" in msg and "t_end_s = 0.3" in msg


def test_nonexistent_bus(case1_text):
    msg = _err(_sub(case1_text, "  - name: IBR1                   # bus 1, 6 MVA", "  - name: IBR1\n    bus: 15"))
    assert "inverters[0].bus" in msg and "14" in msg and "received 15" in msg


def test_nonexistent_bus_in_event_and_load_override():
    text = (SCENARIOS / "case3.yaml").read_text()
    msg = _err(text.replace("bus: 5, p_mw: 10.0", "bus: 21, p_mw: 10.0"))
    assert "events[0].bus" in msg
    msg = _err(text.replace("  switches:", "  load_overrides: {40: {p_mw: 1.0}}\n  switches:"))
    assert "system.load_overrides[40]" in msg


def test_negative_impedance_and_resistance(case1_text):
    msg = _err(
        _sub(case1_text, "    tracked_variable: i_d", "    transformer: {x_pu: -0.06}\n    tracked_variable: i_d")
    )
    assert "inverters[0].transformer.x_pu" in msg and "greater than 0" in msg
    c4 = (SCENARIOS / "case4.yaml").read_text()
    msg = _err(c4.replace("resistance_ohm: 0.01", "resistance_ohm: -1"))
    assert "events[0].resistance_ohm" in msg


def test_mode_mismatch_tracked_variable(case1_text):
    msg = _err(_sub(case1_text, "tracked_variable: i_d", "tracked_variable: v_q"))
    assert "inverters[0].tracked_variable" in msg and "grid_following" in msg and "'i_d'" in msg


def test_mode_mismatch_event_variable(case1_text):
    msg = _err(_sub(case1_text, "variable: i_d, value_pu: 0.2", "variable: v_d, value_pu: 0.2"))
    assert "events[1].variable" in msg and "grid_following" in msg


def test_event_inverter_not_in_study(case1_text):
    msg = _err(
        _sub(case1_text, "inverter: IBR1, variable: i_d, value_pu: 0.2", "inverter: IBR2, variable: i_d, value_pu: 0.2")
    )
    assert "events[1].inverter" in msg and "did you mean 'IBR1'" in msg


def test_inverter_with_open_switch(case1_text):
    msg = _err(_sub(case1_text, "S1: closed", "S1: open"))
    assert "inverters[0].name" in msg and "S1 is open" in msg


def test_islanded_needs_grid_former(case1_text):
    msg = _err(_sub(case1_text, "S4: closed", "S4: open"))
    assert "system.switches.S4" in msg and "grid_forming" in msg


def test_both_integral_forms_rejected(case1_text):
    msg = _err(_sub(case1_text, "current_ti_s: 1.0e-3", "current_ti_s: 1.0e-3\n      current_ki_pu_per_s: 3"))
    assert "inverters[0].grid_following" in msg and "exactly one" in msg


def test_several_problems_listed_together(case1_text):
    bad = _sub(_sub(case1_text, "seed: 1", "seed: -1"), "  load_scale: 1.0", "  load_scal: 1.0")
    msg = _err(bad)
    assert "2 problems" in msg and "seed" in msg and "load_scal" in msg


def test_missing_file_and_not_a_mapping(tmp_path):
    with pytest.raises(ScenarioError, match="no such scenario file"):
        load_scenario(tmp_path / "nope.yaml")
    p = tmp_path / "list.yaml"
    p.write_text("- 1\n- 2\n")
    with pytest.raises(ScenarioError, match=r"list.yaml: a scenario must be a YAML mapping"):
        load_scenario(p)
    p.write_bytes(b"name: \xff\xfe\n")
    with pytest.raises(ScenarioError, match="UTF-8"):
        load_scenario(p)


def test_messages_name_the_file(tmp_path, case1_text):
    p = tmp_path / "mine.yaml"
    p.write_text(case1_text.replace("t_end_s: 0.3", "t_end_s: -1"))
    with pytest.raises(ScenarioError, match=re.escape(str(p))):
        load_scenario(p)
