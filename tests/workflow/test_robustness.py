"""Robustness as flags: --seed, --seeds K (side by side, spread, outliers by name),
evaluate --random N [--events-seed S], the training summary, and tuned SPAACE as a controller.
Tiny budgets: these check the plumbing and the arithmetic, not the learning."""

import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from rlspaace import store, workflows
from rlspaace.cli.commands import app
from rlspaace.scenario.load import load_scenario
from rlspaace.studies import seeds as R

ROOT = Path(__file__).resolve().parents[2]
CASE1 = ROOT / "scenarios" / "case1.yaml"
EXAMPLE = ROOT / "scenarios" / "examples" / "setpoint_ramp.yaml"  # not a shipped case


def _row(seed, peak, rebound, inv="IBR1", event="increase"):
    return {
        "seed": seed,
        "controller": "rl-spaace",
        "inverter": inv,
        "event": event,
        "t_event_s": 0.2,
        "peak_excursion_pct": peak,
        "rebound_pct": rebound,
        "s_e": 1.0,
    }


def test_outlier_seeds_by_hand():
    s = load_scenario(CASE1)  # limit band 0.2: a rebound beyond 20 % of the target is flagged
    rows = [_row(1, 10.0, 5.0), _row(2, 12.0, 25.0), _row(3, 30.0, 5.0), _row(4, 11.0, float("nan"))]
    spread = R.seed_spread(s, rows, baseline={})
    (e,) = spread["events"]
    assert e["seeds"] == [1, 2, 3, 4] and e["median_peak_pct"] == 11.5
    assert e["mean_peak_pct"] == pytest.approx(15.75) and e["std_peak_pct"] == pytest.approx(np.std([10, 12, 30, 11]))
    flags = {f["seed"]: f["reasons"] for f in e["outliers"]}
    assert set(flags) == {2, 3, 4}  # 30 > 2 x 11.5; rebound 25 % > 20 %; never settled
    assert "2 x median 11.5" in flags[3][0] and "rebound 25.0 %" in flags[2][0] and "never" in flags[4][0]
    assert spread["outlier_seeds"] == [2, 3, 4]
    assert "OUTLIER seed 3" in R.format_seed_spread(spread)


def test_a_seed_worse_than_no_supplementary_control_is_an_outlier():
    """Case 4's reproduce seeds 4 / 5 / 6 (33.3 / 32.7 / 46.7 %, the baseline 40.5 %): seed 6
    is worse than no supplementary control, yet within 2 x the median, and was not flagged."""
    s = load_scenario(ROOT / "scenarios" / "case4.yaml")
    none = R.baseline_peaks(s)
    ((inv, ev, t), pct) = next(iter(none.items()))
    assert (inv, ev) == ("IBR2", "fault") and 40.0 < pct < 41.0
    rows = [{**_row(k, p, 0.0, inv, ev), "t_event_s": t} for k, p in ((4, 33.3), (5, 32.7), (6, 46.7))]
    spread = R.seed_spread(s, rows)
    (e,) = spread["events"]
    assert spread["outlier_seeds"] == [6] and "above the baseline's 40.5 %" in e["outliers"][0]["reasons"][0]
    assert R.seed_spread(s, rows, baseline={})["outlier_seeds"] == []  # what the median rule alone said


@pytest.mark.parametrize("path", [CASE1, EXAMPLE], ids=["case1", "example"])
def test_seeds_3_and_random_20_through_the_cli(path, tmp_path):
    s = load_scenario(path)
    runner = CliRunner()
    r = runner.invoke(
        app, ["train", str(path), "--results-dir", str(tmp_path), "--max-episodes", "2", "--seeds", "3", "--seed", "40"]
    )
    assert r.exit_code == 0, r.output
    for seed in (40, 41, 42):  # side by side, each with its own seed in its provenance
        tf = store.seed_training_file(tmp_path, s.name, seed)
        assert store.read_provenance(tf)["seed"] == seed
        rows = store.read_metrics(store.seed_evaluation_file(tmp_path, s.name, seed))
        assert rows and {x["seed"] for x in rows} == {seed}
        assert f"seed {seed} " in r.output
    assert store.read_provenance(store.training_file(tmp_path, s.name))["seed"] == 40
    assert "outlier seeds:" in r.output and "training summary (seed 40): 2 episodes" in r.output
    r = runner.invoke(app, ["evaluate", str(path), "--results-dir", str(tmp_path), "--random", "20", "--json"])
    assert r.exit_code == 0, r.output
    res = json.loads(r.stdout[r.stdout.index("{") :])
    assert res["n_events"] == 20 and res["seed"] == 40 + R.RANDOM_SEED_OFFSET  # apart from the seed trained
    want = {"baseline", "rl-spaace"} | ({"spaace"} if s.controllers.spaace is not None else set())
    assert set(res["controllers"]) == want
    for g in res["controllers"].values():
        assert g["n"] >= 20 and g["max"] >= g["mean"] >= 0 and g["std"] >= 0
        assert g["worst"]["peak_pct"] == g["max"] and g["worst"]["events"]  # the worst event's parameters


def test_random_evaluation_is_reproducible_and_apart_from_training(tmp_path):
    s = load_scenario(EXAMPLE)
    a = R.random_evaluation(s, n=3, seed=5, controllers=("baseline",))
    b = R.random_evaluation(s, n=3, seed=5, controllers=("baseline",))
    c = R.random_evaluation(s, n=3, seed=6, controllers=("baseline",))
    assert a == b and a != c
    r = CliRunner().invoke(app, ["train", str(EXAMPLE), "--results-dir", str(tmp_path), "--max-episodes", "1"])
    assert r.exit_code == 0, r.output
    r = CliRunner().invoke(
        app, ["evaluate", str(EXAMPLE), "--results-dir", str(tmp_path), "--random", "2", "--events-seed", str(s.seed)]
    )
    assert r.exit_code == 2 and "training seed" in r.output and "Traceback" not in r.output
    # the old spelling still works, with a deprecation warning; both at once is refused
    r = CliRunner().invoke(
        app, ["evaluate", str(EXAMPLE), "--results-dir", str(tmp_path), "--random", "2", "--seed", str(s.seed)]
    )
    assert r.exit_code == 2 and "training seed" in r.output and "--seed is deprecated" in r.stderr
    r = CliRunner().invoke(
        app,
        [
            "evaluate",
            str(EXAMPLE),
            "--results-dir",
            str(tmp_path),
            "--random",
            "2",
            "--seed",
            "7",
            "--events-seed",
            "7",
        ],
    )
    assert r.exit_code == 2 and "give one of them" in r.stderr


def test_training_summary_from_the_file_and_verbose_lines(tmp_path):
    r = CliRunner().invoke(app, ["train", str(EXAMPLE), "--results-dir", str(tmp_path), "--max-episodes", "3", "-v"])
    assert r.exit_code == 0, r.output
    assert "episode 1  of 3" in r.output and "episode 3  of 3" in r.output  # -v keeps the lines
    s = load_scenario(EXAMPLE)
    tf = store.training_file(tmp_path, s.name)
    d = R.training_summary(s, tf, n_events=2)
    dm = store.read_training_curve(tf)["dm_changes"]
    assert d["episodes"] == 3 and d["drift_episodes"] == 1 and d["drift_mean_states"] == dm[-1]
    assert d["converged"] is False and d["wall_time_s"] > 0 and np.isfinite(d["train_dist_mean_peak_pct"])
    r = CliRunner().invoke(app, ["train", str(EXAMPLE), "--results-dir", str(tmp_path / "b"), "--max-episodes", "2"])
    assert r.exit_code == 0 and "episode 1  of" not in r.output  # a bar (not drawn without a terminal)


def test_spaace_tuned_per_paradigm_and_not_tuned_says_how(tmp_path):
    runner = CliRunner()
    s = load_scenario(CASE1)
    r = runner.invoke(app, ["compare", "spaace-tuned", "--only", "-s", str(CASE1), "--results-dir", str(tmp_path)])
    assert r.exit_code == 2 and "rlspaace tune spaace SCENARIO" in r.output and "Traceback" not in r.output
    rec = workflows.tune_spaace(s, results_dir=tmp_path, n_events=2)
    assert set(rec["best_by_paradigm"]) == {"increase", "decrease"}  # case 1 trains steps both ways
    r = runner.invoke(app, ["compare", "tuned", "--only", "-s", str(CASE1), "--results-dir", str(tmp_path), "--json"])
    assert r.exit_code == 0, r.output
    rows = json.loads(r.stdout[r.stdout.index("[") :])
    assert {x["event"] for x in rows} == {"increase", "decrease"}
    for x in rows:  # each event ran with its own paradigm's tuned setting
        best = rec["best_by_paradigm"][x["paradigm"]]
        assert x["controller"] == "spaace-tuned"
        assert (x["spaace_m"], x["spaace_t_pred_s"]) == (best["m"], best["t_pred_s"])
    bad = store.tuning_file(tmp_path, s.name)
    bad.write_text(json.dumps({"best": {"m": 0.4, "t_pred_s": 1e-4}}))  # an older record, no per-paradigm best
    r = runner.invoke(app, ["compare", "spaace-tuned", "--only", "-s", str(CASE1), "--results-dir", str(tmp_path)])
    assert r.exit_code == 2 and "per paradigm" in r.output


def test_compiling_once_is_said_on_a_cold_cache(tmp_path, monkeypatch):
    from rlspaace import runtime
    from rlspaace.cli import commands as cli

    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "cold"))
    assert runtime.numba_cache_cold()
    (tmp_path / "cold" / "x").mkdir(parents=True)
    (tmp_path / "cold" / "x" / "k.nbi").write_bytes(b"")
    assert not runtime.numba_cache_cold()
    (tmp_path / "cold" / "x" / "k.nbi").unlink()
    monkeypatch.setattr(cli, "_NOTED", [])
    r = CliRunner().invoke(app, ["steady-state", str(EXAMPLE)])
    assert r.exit_code == 0 and r.output.count("compiling (once)") == 1
    r = CliRunner().invoke(app, ["steady-state", str(EXAMPLE)])
    assert "compiling (once)" not in r.output  # once per process


def _decrease_row(seed, undershoot_pu, late_pu=0.0):
    """Metric row of a 1.0 -> 0.2 pu decrease at 100 us sampling that falls through the settle
    band to 0.2 - undershoot_pu within 4 ms, recovers within 2 ms, stays 3 ms in the band and
    then (late_pu > 0) leaves it again by late_pu."""
    from rlspaace.analysis.metrics import event_metrics

    t = np.arange(0.0, 0.03, 1e-4)
    x_sp = np.where(t >= 0.01 - 1e-12, 0.2, 1.0)
    tau = t - 0.01
    x = np.where(tau < 0, 1.0, 0.2)
    fall = (tau >= 0) & (tau < 4e-3)
    x = np.where(fall, 1.0 - (0.8 + undershoot_pu) * tau / 4e-3, x)
    back = (tau >= 4e-3) & (tau < 6e-3)
    x = np.where(back, 0.2 - undershoot_pu * (1 - (tau - 4e-3) / 2e-3), x)
    bump = (tau >= 9e-3) & (tau < 11e-3)
    x = np.where(bump, 0.2 - late_pu, x)
    m = event_metrics(t, x, x_sp, t_event_s=0.01, window_s=0.02, paradigm="decrease", comm_interval_s=1e-4)
    return {
        "seed": seed,
        "controller": "rl-spaace",
        "inverter": "IBR1",
        "event": "decrease",
        "t_event_s": 0.01,
        **m.as_dict(),
    }


def test_outlier_rule_flags_a_real_failure_and_not_a_pass_through_the_band():
    """Issue 18: train --seeds 5 on Case 1 flagged all five seeds, because a decrease's first
    undershoot (30 % of the 0.2 pu target, reached on the way through the settle band) counted
    as a rebound beyond the 20 % limit band. A rebound counts only after the response has
    settled (stayed 1 ms in the band); seed 104's real failure (274 %) is still flagged."""
    s = load_scenario(CASE1)
    good = [_decrease_row(k, 0.06) for k in (101, 102, 103, 105)]  # 30 % undershoot, then settled
    bad = _decrease_row(104, 0.548)  # 274 % undershoot
    late = _decrease_row(106, 0.06, late_pu=0.05)  # settled, then 25 % out again
    assert all(r["rebound_pct"] > 20 for r in good)  # what the old rule read as a rebound
    assert all(r["late_rebound_pct"] == 0.0 for r in good) and late["late_rebound_pct"] == pytest.approx(25.0)
    spread = R.seed_spread(s, good + [bad, late])
    assert spread["outlier_seeds"] == [104, 106]
    (e,) = spread["events"]
    flags = {f["seed"]: f["reasons"] for f in e["outliers"]}
    assert "x median" in flags[104][0] and "after settling" in flags[106][0]


def test_a_step_that_never_reached_its_target_is_counted_not_averaged():
    """A not-reached event (NaN peak) made every statistic of the random evaluation NaN: the
    reproduce report printed "rl-spaace | nan | nan | nan | nan" for Case 2. It is counted apart."""
    from rlspaace.studies.seeds import format_random_evaluation, peak_stats

    got = peak_stats([10.0, float("nan"), 20.0])
    assert (got["mean"], got["max"], got["median"], got["n"], got["not_reached"]) == (15.0, 20.0, 15.0, 3, 1)
    none = peak_stats([float("nan")])
    assert none["not_reached"] == 1 and np.isnan(none["mean"])
    worst = {"event_index": 1, "inverter": "IBR2", "paradigm": "increase", "distribution": "d0", "initial_pu": {}}
    res = {"n_events": 3, "seed": 7, "controllers": {"rl-spaace": {**got, "worst": {**worst, "events": []}}}}
    line = format_random_evaluation(res).splitlines()[-1]
    assert "nan" not in line and line.split()[1:7] == ["15.0", "5.0", "15.0", "20.0", "3", "1"]
