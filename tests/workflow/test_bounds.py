"""The clairvoyant brake bound of Cases 3 and 4 holds against other x'_sp sequences."""

from pathlib import Path

import numpy as np
import pytest

from rlspaace.engine.simulate import SetpointEvent
from rlspaace.scenario.events import SetpointStep
from rlspaace.scenario.load import load_scenario
from rlspaace.sim import library as api
from rlspaace.studies.bounds import LOBE_THRESHOLD, brake_bounds, first_lobe_peak

SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"


def test_first_lobe_peak_by_hand():
    t = np.arange(8.0)
    x = np.array([1.0, 1.0, 1.001, 1.3, 1.2, 0.9, 1.5, 1.0])  # second lobe (1.5) is not counted
    assert first_lobe_peak(t, x, 1.0, 1.0, 1.0, 0.01) == pytest.approx(0.3)
    assert first_lobe_peak(t, 2.0 - x, 1.0, 1.0, -1.0, 0.01) == pytest.approx(0.3)
    assert first_lobe_peak(t, np.ones(8), 1.0, 1.0, 1.0, 0.01) == 0.0


def test_loop_response_to_its_set_point_is_monotone_over_the_lobe():
    """The bound's premise: a set point step moves i_d one way for longer than the lobe."""
    s = load_scenario(SCENARIOS / "case4.yaml")
    step = SetpointStep(kind="setpoint_step", t_s=0.25, inverter="IBR2", variable="i_d", value_pu=0.2)
    tr = api.run_scenario(s.model_copy(update={"events": [step]}), "baseline")
    w = (tr.t_s >= 0.25) & (tr.t_s <= 0.25 + 2e-3)  # fault and load lobes end within ~1 ms
    assert np.all(np.diff(tr.signal("IBR2", "x")[w]) <= 1e-12)


@pytest.mark.parametrize("case", ["case3", "case4"])
def test_no_sampled_action_sequence_beats_the_bound(case):
    s = load_scenario(SCENARIOS / f"{case}.yaml")
    (b,) = brake_bounds(s)
    assert b["bound_pct"] < b["baseline_first_peak_pct"]
    T = s.simulation.comm_interval_s
    m = np.asarray(s.controllers.rl_spaace.paradigms.disturbance.actions_m)
    rng = np.random.default_rng(7)
    ev = s.events[0]
    for _ in range(4):  # random sequences, clairvoyant from the event instant, within the action set
        seq = [SetpointEvent(round(ev.t_s + k * T, 9), "IBR2", "i_d", float(1 + rng.choice(m))) for k in range(30)]
        tr = api.run_scenario(s, "baseline", extra_actions=seq)
        peak = 100 * first_lobe_peak(tr.t_s, tr.signal("IBR2", "x"), 1.0, ev.t_s, 1.0, LOBE_THRESHOLD)
        assert peak >= b["bound_pct"] - 1e-9
    spaace = api.trace_metrics(s, api.run_scenario(s, "spaace"), "spaace")[0]
    assert spaace["peak_excursion_pct"] >= b["bound_pct"]
