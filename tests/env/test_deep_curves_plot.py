"""`rlspaace plot DIR`: the deep-RL learning curves of the policy provenance files below DIR,
one figure per scenario; a directory without any is a clean exit 2."""

import json

from typer.testing import CliRunner

from rlspaace.cli.commands import app
from rlspaace.report.plots import deep_curve_figures


def _prov(path, agent, seed, peaks):
    curve = [
        {
            "env_steps": 25_000 * (i + 1),
            "train_wall_s": 20.0 * (i + 1),
            "events": [{"event": "increase", "inverter": "IBR1", "peak_excursion_pct": p, "s_e": 4.0}],
        }
        for i, p in enumerate(peaks)
    ]
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps({"agent": agent, "seed": seed, "curve": json.dumps(curve)}))


def test_plot_of_a_directory_draws_the_curves_of_every_seed(tmp_path):
    for seed, peaks in ((1, [50.0, 30.0]), (2, [60.0, 20.0]), (3, [40.0, 10.0, 5.0])):
        _prov(tmp_path / f"seed{seed}" / "case1" / "policy-ppo.json", "ppo", seed, peaks)
    _prov(tmp_path / "seed1" / "case3" / "policy-dqn.json", "dqn", 1, [25.0])
    out = CliRunner().invoke(app, ["plot", str(tmp_path), "--out", str(tmp_path / "fig")])
    assert out.exit_code == 0, out.output
    assert sorted(p.name for p in (tmp_path / "fig").iterdir()) == ["case1_deep_curves.png", "case3_deep_curves.png"]
    from rlspaace.store import read_deep_runs

    figs = dict(deep_curve_figures(read_deep_runs(tmp_path), {("case1", "increase"): {"spaace": 34.0}}))
    ax = figs["case1_deep_curves"].axes[0]
    labels = [line.get_label() for line in ax.get_lines()]
    assert "PPO (3 seeds, mean)" in labels and "spaace (34.0 %)" in labels
    mean = next(line for line in ax.get_lines() if line.get_label() == "PPO (3 seeds, mean)")
    # the mean only where every seed was scored (seed 3's longer run adds a point at 75k)
    assert list(mean.get_xdata()) == [25_000, 50_000] and list(mean.get_ydata()) == [50.0, 20.0]


def test_plot_of_a_directory_without_policies_is_a_user_error(tmp_path):
    out = CliRunner().invoke(app, ["plot", str(tmp_path)])
    assert out.exit_code == 2 and "no deep-RL policy" in out.output
