"""A training episode and an evaluation run of the same concrete event are one code path."""

import math
from pathlib import Path

import numpy as np

from rlspaace.rl.tables import AgentTables
from rlspaace.scenario.load import load_scenario
from rlspaace.sim import library as api
from rlspaace.sim import runner as R
from rlspaace.sim.build import controller_rows

SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"


def _same(a: dict, b: dict):
    for k, v in a.items():
        if isinstance(v, float) and math.isnan(v):
            assert math.isnan(b[k]), k
        else:
            assert b[k] == v, (k, v, b[k])


def test_a_sampled_episode_scores_exactly_as_the_same_event_evaluated():
    s = load_scenario(SCENARIOS / "case3.yaml")
    episodes = R.TrainingEpisodes(s)
    run = episodes.sample(np.random.default_rng(11))
    (ev,) = run.events
    got = episodes.event_metrics(run, AgentTables.dummy(), controller_rows(s, "baseline"), "baseline")
    # the same concrete event as the scenario's evaluation event, over the same span
    as_eval = s.model_copy(
        update={"events": [ev], "simulation": s.simulation.model_copy(update={"t_end_s": run.t_end_s})}
    )
    want = api.trace_metrics(as_eval, api.run_scenario(as_eval, "baseline"), "baseline")
    assert len(got) == len(want) == 1
    row = dict(got[0])
    assert row.pop("peak") == row["peak_excursion_pct"]  # a disturbance: % of the pre-event value
    _same(want[0], row)


def test_plant_cache_is_bounded(monkeypatch):
    monkeypatch.setattr(R, "PLANT_CACHE_SIZE", 2)
    s = load_scenario(SCENARIOS / "examples" / "setpoint_ramp.yaml")
    episodes = R.TrainingEpisodes(s)
    rng = np.random.default_rng(2)
    for _ in range(12):
        episodes.plant(episodes.sample(rng))
    assert len(episodes._plants) == 2
