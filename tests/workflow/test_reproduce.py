"""`reproduce` end to end on one disturbance case with a small episode budget."""

from pathlib import Path

from rlspaace.studies.reproduce import reproduce

SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"


def test_reproduce_writes_report_with_paper_figures_bound_and_figures(tmp_path):
    report = reproduce(SCENARIOS, tmp_path, cases=("case3",), max_episodes=30, n_extra_seeds=1)
    text = report.read_text()
    assert "| IBR2 | load | rl-spaace |" in text and "| 13.9 |" in text  # ours beside the paper's
    assert "Bound (IBR2, load)" in text and "is below this bound" in text
    assert "Training: 30 episodes" in text and "states per episode" in text
    assert text.count("| rl-spaace |") == 2  # evaluation row and generalisation row
    assert "| inverter | event | seed 3 | seed 4 | mean peak % | std |" in text
    assert (tmp_path / "case3" / "seeds" / "4" / "training.h5").exists()  # as `train --seeds`
    figures = sorted(p.name for p in (tmp_path / "figures" / "case3").glob("*.png"))
    assert any(f.startswith("evaluation_response_IBR2_") for f in figures) and "training_training_curve.png" in figures
    assert any(f.startswith("training_decision_IBR2_") for f in figures)


def test_the_cluster_start_order_names_every_case_once():
    from rlspaace.studies.reproduce import CASES, LONGEST_FIRST

    assert sorted(LONGEST_FIRST) == sorted(CASES) and len(set(LONGEST_FIRST)) == len(CASES)
