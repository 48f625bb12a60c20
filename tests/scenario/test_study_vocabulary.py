"""Names validated against the chosen network; inverters, grid and loads as data."""

import pytest

from rlspaace.errors import ScenarioError
from rlspaace.scenario import load_scenario, parse_scenario

from .conftest import SCENARIOS


def _err(text: str) -> str:
    with pytest.raises(ScenarioError) as info:
        parse_scenario(text, "x.yaml")
    return str(info.value)


def test_unknown_network_lists_the_registered_ones(case1_text):
    msg = _err(case1_text.replace("network: cigre_mv_na", "network: cigre_mv_nz"))
    assert "cigre_mv_nz" in msg and "cigre_mv_na" in msg and "cigre_mv_eu" in msg


def test_inverter_bus_must_be_an_mv_bus_of_the_network(case1_text):
    msg = _err(case1_text.replace("  - name: IBR1                   # bus 1, 6 MVA", "  - name: IBR1\n    bus: 22"))
    assert "inverters[0].bus" in msg and "22" in msg and "MV bus" in msg


def test_unknown_switch_is_named(case1_text):
    msg = _err(case1_text.replace("S3: open", "S7: open"))
    assert "system.switches['S7']" in msg and "S4" in msg


def test_event_bus_is_checked_against_the_network():
    text = (SCENARIOS / "case3.yaml").read_text().replace("bus: 5, p_mw: 10.0", "bus: 15, p_mw: 10.0")
    msg = _err(text)
    assert "events[0].bus" in msg and "15" in msg


def test_any_inverter_name_needs_bus_and_rating(case1_text):
    msg = _err(case1_text.replace("  - name: IBR1                   # bus 1, 6 MVA", "  - name: PV7"))
    assert "bus is required" in msg or "rating_mva is required" in msg


def test_new_inverters_take_their_own_switch_closed():
    s = load_scenario(SCENARIOS / "examples" / "two_agents_bus5_bus10.yaml")
    assert [(i.name, i.bus, i.rating_mva, i.switch) for i in s.inverters] == [
        ("PV5", 5, 1.0, "S_PV5"),
        ("BESS10", 10, 2.0, "S_BESS10"),
    ]
    assert all(s.system.is_closed(i.switch) for i in s.inverters) and not s.system.islanded


def test_grid_strength_and_delay_are_data():
    weak = load_scenario(SCENARIOS / "examples" / "weak_grid.yaml")
    assert (weak.system.grid_sc_mva, weak.system.grid_x_over_r) == (100.0, 10.0)
    d = load_scenario(SCENARIOS / "examples" / "comm_200us_delay.yaml")
    assert d.inverter("IBR1").delay_intervals == 1 and d.comm_interval_of("IBR1") == 2e-4


def test_bool_is_not_a_number(case1_text):
    msg = _err(case1_text.replace("seed: 1", "seed: true"))
    assert "seed" in msg
    msg = _err(case1_text.replace("t_end_s: 0.3", "t_end_s: yes"))
    assert "t_end_s" in msg


@pytest.mark.parametrize("bad", ["..", ".hidden", "a/b", "last_scenario", "x" * 65])
def test_names_that_would_break_the_results_tree_are_refused(case1_text, bad):
    msg = _err(case1_text.replace("name: case1", f"name: '{bad}'"))
    assert "name" in msg


def test_seed_beyond_int64_is_refused(case1_text):
    msg = _err(case1_text.replace("seed: 1", f"seed: {2**64}"))
    assert "seed" in msg


def test_comm_interval_longer_than_the_run_is_refused(case1_text):
    msg = _err(
        case1_text.replace("comm_interval_s: 1.0e-4        # RL-SPAACE and SPAACE, 100 us", "comm_interval_s: 1.0")
    )
    assert "comm_interval_s" in msg


def test_metric_window_too_short_for_two_samples_is_refused(case1_text):
    msg = _err(case1_text.replace("comm_interval_s: 1.0e-4", "metric_window_s: 1.0e-9\n  comm_interval_s: 1.0e-4"))
    assert "metric window" in msg


def test_supervised_inverters_must_share_bin_counts():
    text = (SCENARIOS / "examples" / "two_agents_bus5_bus10.yaml").read_text()
    bins = text.replace("    rating_mva: 2.0\n", "    rating_mva: 2.0\n    rl_spaace: {n_e_bins: 10}\n")
    assert "bin counts" in _err(bins)
    onset = text.replace("    rating_mva: 2.0\n", "    rating_mva: 2.0\n    rl_spaace: {onset_state: true}\n")
    assert "onset_state" in _err(onset)  # one table shape for every agent


def test_an_inverter_needs_its_own_switch():
    text = (SCENARIOS / "examples" / "two_agents_bus5_bus10.yaml").read_text()
    shared = text.replace("    rating_mva: 2.0\n", "    rating_mva: 2.0\n    switch: S_PV5\n")
    assert "already connects another inverter" in _err(shared)
    grid = text.replace("    rating_mva: 2.0\n", "    rating_mva: 2.0\n    switch: S4\n")
    assert "already connects the grid" in _err(grid)


def test_empty_choice_lists_are_refused():
    text = (SCENARIOS / "examples" / "ll_fault_cleared.yaml").read_text()
    assert "bus" in _err(
        text.replace(
            "- {kind: fault, bus: 5, fault_type: [line_to_line, double_line_to_ground]",
            "- {kind: fault, bus: [], fault_type: [line_to_line, double_line_to_ground]",
        )
    )
    assert "fault_type" in _err(text.replace("fault_type: [line_to_line, double_line_to_ground]", "fault_type: []"))


def test_fixed_load_override_q_cannot_be_capacitive():
    text = (SCENARIOS / "case5.yaml").read_text().replace("{p_mw: 0.025, q_mvar: 0.0}", "{p_mw: 0.025, q_mvar: -0.01}")
    assert "q_mvar" in _err(text)
