"""The calibrated plants keep the baseline near the paper's "none" column (../shared/DESIGN.md 6)."""

from pathlib import Path

import numpy as np
import pytest

from rlspaace.emt.inverter_control import S_VD, S_VFF_D
from rlspaace.scenario.load import load_scenario, parse_scenario
from rlspaace.sim import library as api

SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"

# paper's "none" peak % per case and event: the baseline must land within 25 % (issue 5)
PAPER_NONE = {
    ("case1", "increase"): 65.7,
    ("case1", "decrease"): 265.0,
    ("case3", "load"): 27.0,
    ("case4", "fault"): 48.3,
}


@pytest.mark.parametrize("case", ["case3", "case4"])
def test_disturbance_baselines_within_25_percent_of_the_paper(case):
    s = load_scenario(SCENARIOS / f"{case}.yaml")
    rows = api.trace_metrics(s, api.run_scenario(s, "baseline"), "baseline")
    for r in rows:
        target = PAPER_NONE[(case, r["event"])]
        assert 0.75 * target <= r["peak_excursion_pct"] <= 1.25 * target, (r["event"], r["peak_excursion_pct"])


def test_unfiltered_feedforward_cancels_the_load_step():
    """Why Cases 3 and 4 need the feed-forward filter: without it i_d hardly moves."""
    text = (SCENARIOS / "case3.yaml").read_text()
    assert "feedforward_filter_tau_s: 1.5e-4" in text
    s0 = parse_scenario(text.replace("feedforward_filter_tau_s: 1.5e-4", "feedforward_filter_tau_s: 0.0"))
    s1 = parse_scenario(text)
    p0 = api.trace_metrics(s0, api.run_scenario(s0, "baseline"), "baseline")[0]["peak_excursion_pct"]
    p1 = api.trace_metrics(s1, api.run_scenario(s1, "baseline"), "baseline")[0]["peak_excursion_pct"]
    assert p0 < 5.0 < 20.0 < p1  # measured 2.3 % and 27.8 %


def test_filtered_feedforward_starts_in_steady_state():
    s = load_scenario(SCENARIOS / "case3.yaml")
    from rlspaace.engine.simulate import Simulation
    from rlspaace.sim.build import build_plant

    plant = build_plant(s)
    sim = Simulation(plant, [], record_interval_s=1e-4, record_nodes=False)
    tr = sim.run(0.05)
    assert np.abs(tr.signal("IBR2", "i_d") - 1.0).max() < 1e-9
    assert abs(sim.state.inv_st[0, S_VFF_D] - sim.state.inv_st[0, S_VD]) < 1e-9
