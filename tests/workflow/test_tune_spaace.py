"""SPAACE tuning: grid search on training-distribution events, lowest mean peak wins."""

import json
from pathlib import Path

from rlspaace import workflows
from rlspaace.scenario.load import load_scenario
from rlspaace.workflows import tuning

SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"


def test_tuning_picks_the_grid_minimum_and_beats_the_case_file_setting(tmp_path):
    s = load_scenario(SCENARIOS / "case3.yaml")
    out = workflows.tune_spaace(s, results_dir=tmp_path, n_events=2)
    saved = json.loads(Path(out["file"]).read_text())
    grid = saved["grid"]
    assert len(grid) == len(tuning.GRID_M) * len(tuning.GRID_T_PRED_S)
    best = min(grid, key=lambda r: (round(r["mean_peak_pct"], 6), r["mean_s_e"]))
    assert out["best"] == saved["best"] == {k: v for k, v in best.items() if k != "by_paradigm"}
    # per paradigm present in the training distribution (case 3: load steps only)
    assert set(saved["best_by_paradigm"]) == {"disturbance"}
    for p, chosen in saved["best_by_paradigm"].items():
        mine = min(
            grid, key=lambda r: (round(r["by_paradigm"][p]["mean_peak_pct"], 6), r["by_paradigm"][p]["mean_s_e"])
        )
        assert (chosen["m"], chosen["t_pred_s"]) == (mine["m"], mine["t_pred_s"])
        assert chosen["mean_peak_pct"] == mine["by_paradigm"][p]["mean_peak_pct"]
    case_file = [r for r in grid if (r["m"], r["t_pred_s"]) == (0.6, 1.0e-4)]
    assert len(case_file) == 1 and out["best"]["mean_peak_pct"] < case_file[0]["mean_peak_pct"]
    assert saved["baseline_mean_s_e"] > 0
    # SPAACE with the strongest brake and a longer horizon lowers a load step's peak
    assert out["best"]["m"] >= 0.4 and out["best"]["t_pred_s"] > 1.0e-4
