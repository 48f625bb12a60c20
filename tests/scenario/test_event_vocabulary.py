"""The event vocabulary: an exhaustive registry, one translation, one sampling path."""

import typing

import numpy as np
import pytest

from rlspaace.errors import ScenarioError
from rlspaace.scenario import events as E
from rlspaace.scenario import load_scenario, parse_scenario
from rlspaace.scenario.runs import EpisodeSampler

from .conftest import SCENARIOS

EXAMPLES = sorted((SCENARIOS / "examples").glob("*.yaml"))


def _members(union) -> dict[str, type]:
    inner = typing.get_args(union)[0]
    return {typing.get_args(m.model_fields["kind"].annotation)[0]: m for m in typing.get_args(inner)}


def test_event_registry_is_exactly_the_schema_union():
    assert _members(E.Event) == E.EVENT_MODELS


def test_distribution_registry_is_exactly_the_schema_union():
    assert _members(E.TrainingDistribution) == E.DISTRIBUTION_MODELS


@pytest.mark.parametrize("kind", sorted(E.EVENT_MODELS))
def test_every_event_kind_translates_and_names_itself(kind):
    model = E.EVENT_MODELS[kind]
    for name in ("translate", "paradigm", "display_name", "shunt_key", "targets"):
        assert hasattr(model, name), (kind, name)


@pytest.mark.parametrize("kind", sorted(E.EVENT_MODELS))
def test_every_shunt_event_builds_and_refreshes_its_shunt(kind):
    """A switched-shunt event (one with a plant structure) names its shunt; the runner's
    refresh of a cached plant then goes through the shunt, with no list of kinds anywhere."""
    model = E.EVENT_MODELS[kind]
    if issubclass(model, E._ShuntEvent):
        assert model.shunt is not E._ShuntEvent.shunt and model.shunt_key is not E._ShuntEvent.shunt_key, kind
    else:
        assert model.shunt_key is E._Event.shunt_key and model.refresh is E._Event.refresh, kind


@pytest.mark.parametrize("kind", sorted(E.DISTRIBUTION_MODELS))
def test_every_distribution_kind_samples(kind):
    assert callable(E.DISTRIBUTION_MODELS[kind].sample)


def test_unknown_event_kind_is_an_error_listing_the_kinds(case1_text):
    bad = case1_text.replace("kind: setpoint_step, label: increase", "kind: setpoint_jump, label: increase", 1)
    with pytest.raises(ScenarioError) as info:
        parse_scenario(bad, "x.yaml")
    msg = str(info.value)
    assert "setpoint_jump" in msg and all(k in msg for k in E.EVENT_MODELS)


def test_unknown_distribution_kind_is_an_error(case1_text):
    bad = case1_text.replace("- {kind: setpoint_decrease", "- {kind: setpoint_drop", 1)
    with pytest.raises(ScenarioError) as info:
        parse_scenario(bad, "x.yaml")
    assert "setpoint_drop" in str(info.value) and "setpoint_decrease" in str(info.value)


def test_sampled_training_faults_keep_their_phases_into_the_engine():
    # format 1 trained every single-line-to-ground fault on phase a whatever the event said;
    # a sampled fault now goes through the same translation as an evaluation fault
    s = load_scenario(SCENARIOS / "examples" / "slg_fault.yaml")
    sampler = EpisodeSampler(s)
    rng = np.random.default_rng(0)
    phases = set()
    for _ in range(30):
        run = sampler.sample(rng)
        (ev,) = run.events
        shunt = run.terms().shunts[0]
        assert ev.fault_type == "single_line_to_ground" and shunt.phases == ev.faulted_phases
        phases.add(ev.faulted_phases)
    assert phases == {"a", "b", "c"}


def test_fault_phases_must_fit_the_fault_type(case1_text):
    text = (SCENARIOS / "examples" / "ll_fault_cleared.yaml").read_text().replace("phases: bc", "phases: b")
    with pytest.raises(ScenarioError) as info:
        parse_scenario(text, "x.yaml")
    assert "phases" in str(info.value) and "'bc'" in str(info.value)


def test_ramp_translates_to_one_update_per_comm_interval_ending_on_target():
    s = load_scenario(SCENARIOS / "examples" / "setpoint_ramp.yaml")
    run = s.evaluation_run()
    ramp = run.events[0]
    acts = [a for a in ramp.translate(run, "event0").actions]
    comm = s.comm_interval_of("IBR1")
    assert len(acts) == round(ramp.duration_s / comm)
    assert acts[-1].value_pu == pytest.approx(1.0, abs=1e-15) and acts[-1].t_s == pytest.approx(0.205)
    steps = np.diff([0.0] + [a.value_pu for a in acts])
    assert np.allclose(steps, 1.0 / len(acts))
    assert np.allclose(np.diff([ramp.t_s] + [a.t_s for a in acts]), comm)
    # the later step sees the ramp's end value as its set point before
    assert run.setpoint_before("IBR1", "i_d", 0.25) == 1.0
    assert run.setpoint_before("IBR1", "i_d", 0.2025) == pytest.approx(0.5)


def test_pre_event_setpoint_has_one_source_and_an_event_at_zero_is_fine(case1_text):
    s = parse_scenario(case1_text.replace("t_s: 0.2,", "t_s: 0.0,", 1), "x.yaml")
    run = s.evaluation_run()
    assert run.setpoint_before("IBR1", "i_d", 0.0) == 0.0  # nothing happened before t = 0
    assert run.setpoint_before("IBR1", "i_d", 0.25) == 1.0
    assert run.events[0].paradigm(run, "IBR1", "i_d") == "increase"
    assert run.events[1].paradigm(run, "IBR1", "i_d") == "decrease"


def test_staircase_starts_are_drawn_and_the_default_stream_is_unchanged():
    s = load_scenario(SCENARIOS / "examples" / "setpoint_ramp.yaml")
    sampler = EpisodeSampler(s)
    rng = np.random.default_rng(5)
    starts = {
        dict(r.initial_pu)["IBR1"] for r in (sampler.sample(rng) for _ in range(40)) if r.label == "distribution1"
    }
    assert len(starts) > 5 and min(starts) >= 0.7 and max(starts) <= 1.0
    # a fixed start draws nothing: the generator stream of format-1 files is unchanged
    c1 = load_scenario(SCENARIOS / "case1.yaml")
    a, b = np.random.default_rng(3), np.random.default_rng(3)
    run = EpisodeSampler(c1).sample(a)
    j = int(b.choice(2, p=[0.5, 0.5]))
    d = c1.training.distributions[j]
    assert run.events[0].value_pu == float(b.uniform(d.to_min_pu, d.to_max_pu))


def test_pre_event_time_is_used_as_given_not_capped(case1_text):
    s = parse_scenario(case1_text.replace("pre_event_s: 0.001", "pre_event_s: 0.01"), "x.yaml")
    run = EpisodeSampler(s).sample(np.random.default_rng(0))
    assert run.events[0].t_s == 0.01 and run.t_end_s == pytest.approx(0.01 + s.training.post_event_s)


@pytest.mark.parametrize("path", EXAMPLES, ids=[p.stem for p in EXAMPLES])
def test_examples_validate(path):
    s = load_scenario(path)
    assert s.format_version == 2 and s.events and s.training.distributions
