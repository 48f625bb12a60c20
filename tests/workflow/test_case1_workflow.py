"""The paper workflow on the real EMT plant, with a tiny training budget (CleanRL-style smoke)."""

import json
from pathlib import Path

import h5py
import numpy as np
import pytest
from typer.testing import CliRunner

from rlspaace import store, workflows
from rlspaace.cli.commands import app
from rlspaace.scenario.load import load_scenario

ROOT = Path(__file__).resolve().parents[2]
CASE1 = ROOT / "scenarios" / "case1.yaml"


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    results = tmp_path_factory.mktemp("results")
    runner = CliRunner()
    r = runner.invoke(app, ["train", str(CASE1), "--results-dir", str(results), "--max-episodes", "40"])
    assert r.exit_code == 0, r.output
    return results


def test_train_evaluate_compare_with_no_further_arguments(trained):
    runner = CliRunner()
    r = runner.invoke(app, ["evaluate", "--results-dir", str(trained), "--json"])
    assert r.exit_code == 0, r.output
    r = runner.invoke(app, ["compare", "spaace", "baseline", "--results-dir", str(trained), "--json"])
    assert r.exit_code == 0, r.output
    rows = json.loads(r.output[r.output.index("[") :])
    got = {(x["controller"], x["event"]) for x in rows}
    assert got == {(c, e) for c in ("baseline", "spaace", "rl-spaace") for e in ("increase", "decrease")}
    for x in rows:
        assert np.isfinite(x["peak_excursion_pct"]) and x["s_e"] > 0
    base = {x["event"]: x for x in rows if x["controller"] == "baseline"}
    # the calibrated Case 1 baseline: within 25 % of the paper's 65.7 % / 265 %
    assert 0.75 * 65.7 <= base["increase"]["peak_excursion_pct"] <= 1.25 * 65.7
    assert 0.75 * 265.0 <= base["decrease"]["peak_excursion_pct"] <= 1.25 * 265.0


def test_training_file_holds_agents_curve_and_provenance(trained):
    path = trained / "case1" / "training.h5"
    with h5py.File(path, "r") as f:
        assert set(f["agents/IBR1"]) == {"increase", "decrease", "disturbance"}
        dm = f["agents/IBR1/increase/decision_matrix"][()]
        assert dm.shape == (25, 100) and (dm >= 0).any()
        assert len(f["training_curve/episode"][()]) == 40
        assert f.attrs["seed"] == 1 and len(f.attrs["scenario_sha256"]) == 64
        assert "agent_tables" not in f  # one format: the tables live in the agent records only


def test_same_seed_same_bits_on_the_emt_plant(tmp_path):
    s = load_scenario(CASE1)
    a = workflows.train(s, results_dir=tmp_path / "a", max_episodes=15)
    b = workflows.train(s, results_dir=tmp_path / "b", max_episodes=15)
    ta, tb = store.read_tables(a), store.read_tables(b)
    for k in ("q", "n_sa", "r_sum", "succ_state", "succ_count"):
        assert np.array_equal(getattr(ta, k), getattr(tb, k)), k


def test_evaluate_without_training_is_a_user_error(tmp_path):
    r = CliRunner().invoke(app, ["evaluate", str(CASE1), "--results-dir", str(tmp_path)])
    assert r.exit_code == 2
    assert "run `rlspaace train`" in r.output


def test_bench_of_a_scenario_prints_json_rows():
    r = CliRunner().invoke(app, ["bench", str(CASE1), "--json"])
    assert r.exit_code == 0, r.output
    rows = json.loads(r.output[r.output.index("[") :])
    assert rows[0]["name"] == "case1" and rows[0]["us_per_step"] > 0 and rows[0]["n_steps"] == 30000


def test_bench_only_refuses_an_unknown_group():
    r = CliRunner().invoke(app, ["bench", "--only", "engine", "--only", "speed"])
    assert r.exit_code == 2
    assert "--only speed: expected one of engine, scaling, training, env, parallel" in r.output


def test_plot_writes_decision_matrices_and_training_curve(trained, tmp_path):
    r = CliRunner().invoke(app, ["plot", str(trained / "case1" / "training.h5"), "--out", str(tmp_path)])
    assert r.exit_code == 0, r.output
    names = sorted(p.name for p in tmp_path.glob("*.png"))
    # Case 1 trains set point steps only: no disturbance matrix
    assert names == [
        "training_decision_IBR1_decrease.png",
        "training_decision_IBR1_increase.png",
        "training_training_curve.png",
    ]
    assert all(p.stat().st_size > 5000 for p in tmp_path.glob("*.png"))
