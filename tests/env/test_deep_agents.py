"""`rlspaace train --agent dqn|ppo` (the [deep] extra): a seeded smoke training, the saved
policy and its provenance, the policy in `compare` beside RL-SPAACE; without the extra a
clean exit 2."""

import json
import sys

import pytest
from typer.testing import CliRunner

from rlspaace.cli.commands import app
from tests.env.test_setpoint_env import CASE1


def test_without_the_extra_train_agent_is_a_clean_user_error(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "stable_baselines3", None)  # import fails as if not installed
    out = CliRunner().invoke(app, ["train", CASE1, "--agent", "dqn", "--timesteps", "10", "--results-dir", str(tmp_path)])
    assert out.exit_code == 2 and "pip install -e '.[deep]'" in out.output
    assert not (tmp_path / "case1").exists() or not list((tmp_path / "case1").glob("policy-*"))
    out = CliRunner().invoke(app, ["train", CASE1, "--agent", "sac", "--results-dir", str(tmp_path)])
    assert out.exit_code == 2 and "unknown agent 'sac'" in out.output


def test_dqn_smoke_training_is_seeded_and_compares_beside_rl_spaace(tmp_path):
    pytest.importorskip("stable_baselines3")
    import torch
    from stable_baselines3 import DQN

    r = CliRunner()
    params = []
    for d in ("a", "b"):
        out = r.invoke(app, ["train", CASE1, "--agent", "dqn", "--timesteps", "400", "--results-dir", str(tmp_path / d)])
        assert out.exit_code == 0, out.output
        zp = tmp_path / d / "case1" / "policy-dqn.zip"
        prov = json.loads(zp.with_suffix(".json").read_text())
        assert prov["seed"] == "1" or prov["seed"] == 1
        assert int(prov["timesteps"]) == 400 and prov["agent"] == "dqn" and "scenario_text" in prov
        params.append(DQN.load(str(zp), device="cpu").policy.state_dict())
    assert all(torch.equal(params[0][k], params[1][k]) for k in params[0])
    out = r.invoke(app, ["train", CASE1, "--max-episodes", "5", "--results-dir", str(tmp_path / "a")])
    assert out.exit_code == 0, out.output
    out = r.invoke(app, ["compare", "baseline", "--scenario", CASE1, "--results-dir", str(tmp_path / "a"), "--json"])
    assert out.exit_code == 0, out.output
    rows = json.loads(out.stdout)
    by = {(row["controller"], row["event"]) for row in rows}
    assert {("dqn", "increase"), ("dqn", "decrease"), ("rl-spaace", "increase"), ("baseline", "decrease")} <= by
    dqn = [row for row in rows if row["controller"] == "dqn"]
    assert all(row["s_e"] > 0 for row in dqn)
