"""The validation set covers every training distribution by weight, and a one-distribution
scenario draws the very runs it drew before stratification."""

from pathlib import Path

import numpy as np
import pytest

from rlspaace.scenario.load import load_scenario
from rlspaace.scenario.runs import EpisodeSampler
from rlspaace.sim.runner import VALIDATION_SEED_OFFSET, TrainingEpisodes, validation_runs

SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"


def _with_weights(s, weights):
    dists = [d.model_copy(update={"weight": w}) for d, w in zip(s.training.distributions, weights)]
    return s.model_copy(update={"training": s.training.model_copy(update={"distributions": dists})})


@pytest.mark.parametrize(
    "weights, n, counts", [((1, 1), 8, [4, 4]), ((3, 1), 8, [6, 2]), ((1, 1), 5, [3, 2]), ((1, 9), 3, [0, 3])]
)
def test_strata_give_each_distribution_its_weight_share(weights, n, counts):
    s = _with_weights(load_scenario(SCENARIOS / "case1.yaml"), weights)
    strata = EpisodeSampler(s).strata(n)
    assert len(strata) == n and np.bincount(strata, minlength=2).tolist() == counts


def test_every_validation_set_of_case1_holds_increases_and_decreases():
    ep = TrainingEpisodes(load_scenario(SCENARIOS / "case1.yaml"))
    for seed in range(101, 111):
        labels = [r.label for r in validation_runs(ep, seed, 8)]
        assert labels.count("distribution0") == labels.count("distribution1") == 4


def test_a_one_distribution_scenario_draws_the_runs_of_unstratified_sampling():
    ep = TrainingEpisodes(load_scenario(SCENARIOS / "case3.yaml"))
    rng = np.random.default_rng(101 + VALIDATION_SEED_OFFSET)
    before = [ep.sample(rng) for _ in range(8)]
    after = validation_runs(ep, 101, 8)
    assert [r.events for r in after] == [r.events for r in before]


def test_strata_none_draws_each_distribution_by_weight_as_before():
    s = load_scenario(SCENARIOS / "case1.yaml")
    s = s.model_copy(update={"training": s.training.model_copy(update={"validation_strata": "none"})})
    ep = TrainingEpisodes(s)
    rng = np.random.default_rng(105 + VALIDATION_SEED_OFFSET)
    before = [ep.sample(rng) for _ in range(8)]
    after = validation_runs(ep, 105, 8)
    assert [r.events for r in after] == [r.events for r in before]
    assert [r.label for r in after] != [
        r.label for r in validation_runs(TrainingEpisodes(load_scenario(SCENARIOS / "case1.yaml")), 105, 8)
    ]
