"""The paper's case files, the model's defaults and derived values, the JSON schema."""

import json

import pytest
from pydantic import ValidationError

from rlspaace.scenario import Scenario, load_scenario, parse_scenario, scenario_json_schema
from rlspaace.scenario.schema import GridFollowingControl, GridFormingControl, InverterSpec, multiple_of

from .conftest import SCENARIOS

CASES = ["case1", "case1b", "case2", "case3", "case4", "case5"]


@pytest.mark.parametrize("case", CASES)
def test_case_file_loads_and_keeps_provenance(case):
    path = SCENARIOS / f"{case}.yaml"
    s = load_scenario(path)
    assert s.name == case
    assert s.source_text == path.read_text()
    assert len(s.source_sha256) == 64
    assert "CALIBRATION" in s.source_text  # each case says how its plant is calibrated (or that it is pending)


def test_case_settings_match_design_table():
    c1, c1b, c2, c3, c4, c5 = (load_scenario(SCENARIOS / f"{c}.yaml") for c in CASES)
    assert [(e.t_s, e.value_pu) for e in c1.events] == [(0.2, 1.0), (0.25, 0.2)]
    assert c1.system.is_closed("S1") and c1.system.is_closed("S4")
    assert (c1.controllers.spaace.m, c1.controllers.spaace.t_pred_s) == (0.4, 4e-4)
    assert c1.simulation.comm_interval_s == 1e-4
    assert (c1b.controllers.spaace.m, c1b.controllers.spaace.t_pred_s, c1b.controllers.spaace.comm_interval_s) == (
        0.6,
        8e-4,
        1e-5,
    )
    assert [i.name for i in c2.supervised_inverters] == ["IBR2", "IBR3"] and c2.controllers.spaace is None
    assert c2.inverter("IBR3").grid_following.current_kp_pu == 0.18
    assert c3.events[0].p_mw == 10.0 and c3.events[0].bus == 5 and c3.simulation.comm_interval_s == 5e-5
    assert c3.inverter("IBR2").grid_following.i_d_pu == 1.0
    assert c4.events[0].resistance_ohm == 0.01 and c4.events[0].fault_type == "three_phase"
    inv = c5.inverter("IBR2")
    assert inv.mode == "grid_forming" and inv.tracked_variable == "v_q"
    assert not c5.system.is_closed("S4")
    assert c5.system.load_overrides[5].p_mw <= inv.rating_mva
    assert inv.grid_forming.v_d_pu == 0.1 and c5.events[0].value_pu == 0.9
    assert c5.controllers.spaace.comm_interval_s == 1e-5 and c5.simulation.comm_interval_s == 1e-4


def _with_inverter(**inv) -> Scenario:
    return Scenario.model_validate({"name": "t", "seed": 0, "simulation": {"t_end_s": 0.1}, "inverters": [inv]})


def test_inverter_defaults_from_the_network():
    for name, bus, rating, switch in (("IBR1", 1, 6.0, "S1"), ("IBR2", 5, 1.0, "S2"), ("IBR3", 6, 0.5, "S3")):
        (inv,) = _with_inverter(name=name).inverters
        assert (inv.bus, inv.rating_mva, inv.mode, inv.tracked_variable) == (bus, rating, "grid_following", "i_d")
        assert inv.switch == switch
        assert inv.filter.l1_pu == 0.08 and inv.filter.c_pu == 0.074 and inv.transformer.x_pu == 0.06
        assert inv.v_dc_kv == 1.2 and inv.v_lv_kv == 0.48
    assert _with_inverter(name="IBR2", bus=7, rating_mva=2.0).inverters[0].bus == 7


def test_integral_gain_forms():
    g = GridFollowingControl(current_kp_pu=0.1, current_ti_s=0.001)
    assert g.current_ki_pu_per_s == pytest.approx(100.0)
    g = GridFollowingControl(current_kp_pu=0.1, current_ki_pu_per_s=7.0)
    assert g.current_ki_pu_per_s == 7.0 and g.current_ti_s is None
    d = GridFollowingControl()  # the paper's kI read as a time constant
    assert d.current_ti_s == 0.001 and d.current_ki_pu_per_s == pytest.approx(100.0)
    f = GridFormingControl()
    assert f.voltage_ki_d_pu_per_s == pytest.approx(0.01 / 0.0005)
    assert f.voltage_ki_q_pu_per_s == pytest.approx(0.01 / 0.0003)
    assert f.current_ki_pu_per_s == pytest.approx(1.0 / 0.003)
    # round trip through the input names
    again = GridFollowingControl.model_validate(g.model_dump(by_alias=True))
    assert again == g


def test_defaults_match_paper():
    s = Scenario.model_validate(
        {
            "name": "t",
            "seed": 0,
            "simulation": {"t_end_s": 0.1},
            "inverters": [{"name": "IBR1"}],
            "system": {"switches": {"S1": "closed"}},
        }
    )
    rl = s.controllers.rl_spaace
    # gamma is not in the paper; 0.99 (see the schema description)
    assert (rl.n_e_bins, rl.n_de_bins, rl.penalty_lambda, rl.gamma) == (25, 100, 0.1, 0.99)
    assert (rl.epsilon_start, rl.epsilon_end, rl.limit_band) == (0.3, 0.1, 0.2)
    assert rl.paradigms.increase.actions_m == [0.0, 0.2375, 0.475, 0.7125, 0.95]
    assert rl.paradigms.decrease.actions_m[-1] == 1.75 and len(rl.paradigms.decrease.actions_m) == 5
    assert len(rl.paradigms.disturbance.actions_m) == 7 and rl.paradigms.disturbance.actions_m[0] == -0.8
    assert s.simulation.dt_s == 1e-5 and s.simulation.record_interval_effective_s == s.simulation.comm_interval_s
    assert (
        s.system.grid_voltage_pu is None and s.system.definition.grid.v_pu == 1.03
    )  # the network is the default's one source
    kinds = [d.kind for d in s.training.distributions]
    assert kinds == ["setpoint_increase", "setpoint_decrease"]
    assert s.training.distributions[0].to_max_pu == 1.1


def test_models_are_frozen_and_reject_extra():
    s = load_scenario(SCENARIOS / "case1.yaml")
    with pytest.raises(ValidationError):
        s.seed = 3
    with pytest.raises(ValidationError, match="extra"):
        InverterSpec(name="IBR1", bus=1, rating_mva=6.0, colour="red")


def test_multiple_of():
    assert multiple_of(1e-4, 1e-5) == 10
    assert multiple_of(3 * 1e-5, 1e-5) == 3
    assert multiple_of(1.5e-5, 1e-5) is None
    assert multiple_of(5e-6, 1e-5) is None


def test_json_schema_is_json_with_the_fields():
    schema = json.loads(json.dumps(scenario_json_schema()))
    assert set(schema["properties"]) >= {
        "name",
        "seed",
        "system",
        "simulation",
        "inverters",
        "events",
        "controllers",
        "training",
    }
    assert schema["additionalProperties"] is False
    gfl = schema["$defs"]["GridFollowingControl"]["properties"]
    assert "current_ki_pu_per_s" in gfl and "current_ti_s" in gfl  # input (alias) names
    assert all("description" in p for d in schema["$defs"].values() for p in d.get("properties", {}).values())
    assert "discriminator" in json.dumps(schema["properties"]["events"])


def test_every_field_has_a_description():
    from pydantic import BaseModel

    seen = set()

    def walk(model):
        if model in seen:
            return
        seen.add(model)
        for name, info in model.model_fields.items():
            assert info.description, f"{model.__name__}.{name} lacks a description"
            for t in _types(info.annotation):
                if isinstance(t, type) and issubclass(t, BaseModel):
                    walk(t)

    walk(Scenario)
    assert len(seen) > 15


def _types(ann):
    import typing

    yield ann
    for a in typing.get_args(ann):
        yield from _types(a)


def test_parse_scenario_round_trip_dump():
    s = load_scenario(SCENARIOS / "case5.yaml")
    again = Scenario.model_validate_json(s.model_dump_json(by_alias=True))
    assert again.model_dump() == s.model_dump()  # (== also compares the private source text)


def test_event_windows_run_to_the_next_event():
    c1 = load_scenario(SCENARIOS / "case1.yaml")
    (inc, w_inc), (dec, w_dec) = c1.event_windows()
    assert inc.label == "increase" and w_inc == pytest.approx(0.05)
    assert dec.label == "decrease" and w_dec == pytest.approx(0.05)
    c2 = load_scenario(SCENARIOS / "case2.yaml")  # simultaneous steps share the window
    assert [w for _, w in c2.event_windows()] == [pytest.approx(0.1)] * 2


def test_two_steps_of_one_set_point_at_one_time_rejected(case1_text):
    from rlspaace.errors import ScenarioError

    bad = case1_text.replace("t_s: 0.25, inverter: IBR1", "t_s: 0.2, inverter: IBR1")
    with pytest.raises(ScenarioError, match=r"events\[1\]: second change of IBR1.i_d"):
        parse_scenario(bad, "x.yaml")
