"""`rlspaace train --agent dqn|ppo|sac` (the [deep] extra): a seeded smoke training, the saved
policy, its normalisation statistics and provenance (with the learning curve), the policy in
`compare` beside RL-SPAACE, SB3's own env checker on the env and the batched VecEnv; without
the extra a clean exit 2."""

import json
import sys

import pytest
from typer.testing import CliRunner

from rlspaace.cli.commands import app
from tests.env.test_setpoint_env import CASE1


def test_without_the_extra_train_agent_is_a_clean_user_error(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "stable_baselines3", None)  # import fails as if not installed
    out = CliRunner().invoke(
        app, ["train", CASE1, "--agent", "dqn", "--timesteps", "10", "--results-dir", str(tmp_path)]
    )
    assert out.exit_code == 2 and "pip install -e '.[deep]'" in out.output
    assert not (tmp_path / "case1").exists() or not list((tmp_path / "case1").glob("policy-*"))
    out = CliRunner().invoke(app, ["train", CASE1, "--agent", "a2c", "--results-dir", str(tmp_path)])
    assert out.exit_code == 2 and "unknown agent 'a2c'" in out.output


def test_dqn_smoke_training_is_seeded_and_compares_beside_rl_spaace(tmp_path):
    pytest.importorskip("stable_baselines3")
    import torch
    from stable_baselines3 import DQN

    r = CliRunner()
    params = []
    for d in ("a", "b"):
        out = r.invoke(
            app, ["train", CASE1, "--agent", "dqn", "--timesteps", "400", "--results-dir", str(tmp_path / d)]
        )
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


@pytest.mark.parametrize("action", ["discrete", "continuous"])
def test_sb3_env_checker_passes(action):
    pytest.importorskip("stable_baselines3")
    from stable_baselines3.common.env_checker import check_env

    from rlspaace.env.setpoint import SetpointEnv

    check_env(SetpointEnv(CASE1, action=action), warn=True)


def test_batched_sb3_vec_env_matches_the_batched_env_and_reports_terminal_observations():
    pytest.importorskip("stable_baselines3")
    import numpy as np

    from rlspaace.env.batch import SetpointBatchEnv
    from rlspaace.scenario.load import load_scenario
    from rlspaace.workflows.deep import sb3_vec_env

    s = load_scenario(__import__("pathlib").Path(CASE1))
    venv = sb3_vec_env(s, "ppo", 2)
    ref = SetpointBatchEnv(s, num_envs=2, autoreset_mode="same_step")
    venv.seed(5)
    np.testing.assert_array_equal(venv.reset(), ref.reset(seed=5)[0])
    rng, dones = np.random.default_rng(0), 0
    for _ in range(1500):
        a = rng.integers(0, 5, 2)
        obs, r, done, infos = venv.step(a)
        o2, r2, te, tr, i2 = ref.step(a)
        np.testing.assert_array_equal(obs, o2)
        np.testing.assert_array_equal(done, te | tr)
        for i in np.flatnonzero(done):
            np.testing.assert_array_equal(infos[i]["terminal_observation"], i2["final_obs"][i])
            assert infos[i]["TimeLimit.truncated"] == bool(tr[i] and not te[i])
            dones += 1
    assert dones >= 2


def test_ppo_and_sac_save_their_normalisation_and_curve_and_evaluate_with_it(tmp_path):
    pytest.importorskip("stable_baselines3")
    import pickle

    r = CliRunner()
    for agent in ("ppo", "sac"):
        out = r.invoke(app, ["train", CASE1, "--agent", agent, "--timesteps", "600", "--results-dir", str(tmp_path)])
        assert out.exit_code == 0, out.output
        d = tmp_path / "case1"
        prov = json.loads((d / f"policy-{agent}.json").read_text())
        curve = prov["curve"] if isinstance(prov["curve"], list) else json.loads(prov["curve"])
        assert curve and int(curve[-1]["env_steps"]) >= 600
        assert {e["event"] for e in curve[-1]["events"]} == {"increase", "decrease"}
        norm = pickle.loads((d / f"policy-{agent}-vecnormalize.pkl").read_bytes())
        assert norm.obs_rms.count > 600 and not norm.training
        assert float(abs(norm.obs_rms.mean).max()) > 0.0
    (d / "policy-sac-vecnormalize.pkl").unlink()
    from rlspaace.errors import UserError
    from rlspaace.scenario.load import load_scenario
    from rlspaace.workflows import deep

    with pytest.raises(UserError, match="statistics"):
        deep.evaluation_trace(load_scenario(__import__("pathlib").Path(CASE1)), "sac", tmp_path)


def test_tune_deep_records_its_search_space_trials_and_best(tmp_path):
    pytest.importorskip("stable_baselines3")
    pytest.importorskip("optuna")
    out_file = tmp_path / "tune.json"
    out = CliRunner().invoke(
        app, ["tune", "deep", CASE1, "--agent", "ppo", "--trials", "2", "--timesteps", "300", "--output", str(out_file)]
    )
    assert out.exit_code == 0, out.output
    rec = json.loads(out_file.read_text())
    assert rec["n_trials"] == 2 and len(rec["trials"]) == 2 and rec["timesteps_per_trial"] == 300
    assert set(rec["search_space"]) >= {"learning_rate", "n_steps", "gamma"}
    assert rec["best"]["validation_return"] == max(t["validation_return"] for t in rec["trials"])
    out = CliRunner().invoke(app, ["tune", "deep", CASE1, "--agent", "sac"])
    assert out.exit_code == 2 and "no search space" in out.output
