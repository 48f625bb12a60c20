"""`rlspaace steady-state`: the start's operating point and its verdict, through the CLI."""

import json
from pathlib import Path

from typer.testing import CliRunner

from rlspaace.cli.commands import app

ROOT = Path(__file__).resolve().parents[2]
CASE1 = ROOT / "scenarios" / "case1.yaml"


def _moved(tmp_path, v_dc_kv: float) -> Path:
    """Case 1 with IBR1 at the feeder end (bus 14) absorbing 1 pu reactive current (current
    limit 2 pu: i_d 1 pu beside i_q -1 pu is beyond the default 1.2 pu, refused at validation)."""
    text = (
        CASE1.read_text()
        .replace(
            "  - name: IBR1                   # bus 1, 6 MVA\n",
            f"  - name: IBR1\n    bus: 14\n    v_dc_kv: {v_dc_kv}\n",
        )
        .replace("      i_q_pu: 0.0", "      i_q_pu: -1.0")
    )
    text = text.replace("      i_d_pu: 0.0", "      i_d_pu: 0.0\n      current_limit_pu: 2.0")
    p = tmp_path / "moved.yaml"
    p.write_text(text)
    return p


def test_feasible_start_json_lists_every_bus_and_inverter():
    r = CliRunner().invoke(app, ["steady-state", str(CASE1), "--json"])
    assert r.exit_code == 0, r.output
    d = json.loads(r.stdout)
    assert d["verdict"] == "ok" and len(d["buses"]) == 15 and d["inverters"][0]["name"] == "IBR1"


def test_pcc_out_of_band_is_warned_in_steady_state_and_in_train(tmp_path):
    p = _moved(tmp_path, 1.2)
    r = CliRunner().invoke(app, ["steady-state", str(p)])
    assert r.exit_code == 0 and "warning" in r.stdout.lower() and "1.1" in r.stdout
    r = CliRunner().invoke(app, ["simulate", str(p), "--results-dir", str(tmp_path)])
    assert r.exit_code == 0, r.output
    assert "warning" in r.stderr and "PCC" in r.stderr


def test_modulation_saturated_start_is_infeasible_and_runs_refuse_with_the_same_words(tmp_path):
    p = _moved(tmp_path, 1.0)
    r = CliRunner().invoke(app, ["steady-state", str(p), "--json"])
    assert r.exit_code == 0
    d = json.loads(r.stdout)
    assert d["verdict"] == "infeasible"
    (f,) = [f for f in d["findings"] if f["level"] == "infeasible"]
    r = CliRunner().invoke(app, ["train", str(p), "--results-dir", str(tmp_path), "--max-episodes", "2"])
    assert r.exit_code == 2 and "Traceback" not in r.output
    assert f["message"] in r.stderr


# -- issue 21: every operating point the scenario commands, not the start alone ------------------
def _bus14(tmp_path, v_dc_kv: float | None = None) -> Path:
    """The issue's example: Case 1 with IBR1 moved to bus 14 (the feeder end), steps unchanged."""
    extra = "" if v_dc_kv is None else f"    v_dc_kv: {v_dc_kv}\n"
    text = CASE1.read_text().replace(
        "  - name: IBR1                   # bus 1, 6 MVA\n", f"  - name: IBR1\n    bus: 14\n{extra}"
    )
    assert "bus: 14" in text
    p = tmp_path / "bus14.yaml"
    p.write_text(text)
    return p


def test_all_targets_warns_about_the_step_that_the_start_check_passes(tmp_path):
    p = _bus14(tmp_path)
    r = CliRunner().invoke(app, ["steady-state", str(p)])
    assert r.exit_code == 0 and "Feasibility: ok" in r.stdout and "Commanded" not in r.stdout
    r = CliRunner().invoke(app, ["steady-state", str(p), "--all-targets"])
    assert r.exit_code == 0, r.output
    assert "Feasibility: ok" in r.stdout  # the start is fine ...
    # ... the step to 1 pu is not, in the start check's words
    assert (
        "WARNING: inverter IBR1: PCC voltage (bus 14) after event 'increase' (t = 0.2 s) 1.160 pu, "
        "above the 0.9-1.1 pu band" in r.stdout
    )
    assert "after event 'decrease' (t = 0.25 s): IBR1 i_d = 0.2: ok" in r.stdout
    assert "at training.distributions[0].to_max_pu = 1.1 (setpoint_increase): IBR1 i_d = 1.1: warning" in r.stdout
    assert "training.distributions[0].from_pu" not in r.stdout  # 0 pu is the start itself
    assert r.stdout.rstrip().endswith("Feasibility of the commanded points: warning")
    d = json.loads(CliRunner().invoke(app, ["steady-state", str(p), "--all-targets", "--json"]).stdout)
    assert d["verdict"] == "ok" and d["targets_verdict"] == "warning"
    (inc,) = [t for t in d["targets"] if "'increase'" in t["where"]]
    assert inc["setpoints"] == [{"inverter": "IBR1", "variable": "i_d", "value_pu": 1.0}]
    assert [f["quantity"] for f in inc["findings"]] == ["pcc_voltage"] and abs(
        inc["findings"][0]["value"] - 1.16
    ) < 5e-3


def test_a_step_into_modulation_saturation_is_infeasible_and_simulate_and_train_warn_first(tmp_path):
    # a lower dc voltage: m 0.87 at the start (ok), 1.01 after the step to 1 pu (over the limit)
    p = _bus14(tmp_path, v_dc_kv=0.92)
    r = CliRunner().invoke(app, ["steady-state", str(p), "--all-targets", "--json"])
    d = json.loads(r.stdout)
    assert d["verdict"] == "ok" and d["targets_verdict"] == "infeasible"  # the start is fine
    assert [f["level"] for f in d["findings"] if "at the start" in f["message"]] == []
    (inc,) = [t for t in d["targets"] if "'increase'" in t["where"]]
    (f,) = [f for f in inc["findings"] if f["level"] == "infeasible"]
    assert f["quantity"] == "modulation" and f["value"] > f["limit"] == 1.0
    assert (
        "modulation index |e_conv|/(v_dc/2) after event 'increase' (t = 0.2 s) 1.013, above its limit" in f["message"]
    )
    r = CliRunner().invoke(app, ["simulate", str(p), "--results-dir", str(tmp_path / "r")])
    assert r.exit_code == 0, r.output
    assert f"infeasible: {f['message']}" in r.stderr
    assert "training.distributions" not in r.stderr  # simulate runs the events only
    from rlspaace import workflows
    from rlspaace.scenario.load import load_scenario

    lines = workflows.start_warnings(load_scenario(p), training=True)
    assert f"infeasible: {f['message']}" in lines
    assert any("at training.distributions[0].to_max_pu = 1.1" in x and x.startswith("infeasible:") for x in lines)


def test_the_shipped_cases_command_no_infeasible_point():
    from rlspaace.scenario.load import load_scenario
    from rlspaace.sim import targets

    for f in sorted((ROOT / "scenarios").rglob("*.yaml")):
        points = targets.check_targets(load_scenario(f))
        assert [p.where for p in points if p.verdict == "infeasible"] == [], f


def test_a_training_distribution_that_starts_beyond_a_limit_is_refused_before_the_first_episode(tmp_path):
    # the decrease distribution starts at i_d = 1 pu, where the modulation is 1.013 (limit 1):
    # the plant refuses every such episode, and training stopped at the first one, naming no field
    p = _bus14(tmp_path, v_dc_kv=0.92)
    results = tmp_path / "r"
    r = CliRunner().invoke(app, ["train", str(p), "--results-dir", str(results), "--max-episodes", "30"])
    assert r.exit_code == 2 and "Traceback" not in r.output, r.output
    assert (
        "error: inverter IBR1: modulation index |e_conv|/(v_dc/2) at training.distributions[1].from_pu = 1 "
        "(setpoint_decrease) 1.013, above its limit 1.000" in r.stderr
    )
    assert "every training episode of that distribution starts there" in r.stderr
    assert not [f for f in results.rglob("*.h5")]
    # starts within the limits train; a target beyond them (to_max_pu 1.1: m 1.007) is warned, not refused
    ok = _bus14(tmp_path, v_dc_kv=0.937)
    r = CliRunner().invoke(app, ["train", str(ok), "--results-dir", str(results), "--max-episodes", "2"])
    assert r.exit_code == 0, r.output
    assert (
        "infeasible: inverter IBR1: modulation index |e_conv|/(v_dc/2) at training.distributions[0].to_max_pu"
        in r.stderr
    )
    assert "training.distributions[1].from_pu = 1 (setpoint_decrease) 0.994, 0.6 % below its limit" in r.stderr
