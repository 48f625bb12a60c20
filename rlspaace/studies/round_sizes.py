"""Learning quality per round size (issue 18): seeds x `training.round_episodes` of a case,
trained and evaluated through the sweep (rlspaace.studies.sweep), and summarised per
evaluation event against the earlier sequential trainer's 3-seed means.

`rlspaace reproduce --round-sizes 4,16,64` adds these tables to results/report.md.
"""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path

import numpy as np

from rlspaace import store
from rlspaace.scenario.load import load_scenario
from rlspaace.studies.sweep import Param, sweep

#: the earlier sequential trainer's RL-SPAACE 3-seed means, peak % (docs/results.md, "Results,
#: measured before issue 18"): what every seed must stay near at any round size
SEQUENTIAL_MEAN_PCT = {
    ("case1", "IBR1", "increase"): 10.1,
    ("case1", "IBR1", "decrease"): 31.9,
    ("case2", "IBR2", "increase"): 9.6,
    ("case2", "IBR3", "increase"): 4.5,
    ("case3", "IBR2", "load"): 22.0,
    ("case4", "IBR2", "fault"): 33.5,
    ("case5", "IBR2", "increase"): 4.9,
}
#: largest spread of the seeds' peaks, points (the Case 1 decrease is allowed more)
STD_LIMIT_PCT = {("case1", "IBR1", "decrease"): 3.0}
STD_LIMIT_DEFAULT_PCT = 2.0


def band_pct(target_pct: float) -> float:
    """How far above the sequential mean a seed may land: max(3 points, 15 %)."""
    return max(3.0, 0.15 * target_pct)


def run(
    scenario_path: Path,
    results_dir: Path,
    round_sizes: list[int],
    first_seed: int,
    n_seeds: int,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    max_episodes: int | None = None,
) -> Path:
    """Train and evaluate RL-SPAACE for every round size x seed (first_seed, first_seed + 1,
    ...) under results/round-sizes/<name>/ (a sweep; an interrupted one resumes); its file."""
    base = load_scenario(scenario_path)
    out = Path(results_dir) / "round-sizes" / base.name
    sweep(
        base,
        params=[Param("training.round_episodes", tuple(round_sizes)), Param("seed", (int(first_seed),))],
        out_dir=out,
        controllers=["rl-spaace"],
        seeds=n_seeds,
        max_episodes=max_episodes,
        workers=workers,
        scheduler=scheduler,
        resume=(out / "sweep.h5").exists(),
    )
    return out / "sweep.h5"


def summarise(case: str, rows: list[dict]) -> list[dict]:
    """Per round size and evaluation event: the seeds' peaks, mean, std, worst, and whether
    every seed is within the band above the sequential mean and the std within its limit."""
    groups = defaultdict(list)
    for r in rows:
        if r.get("controller", "rl-spaace") != "rl-spaace":
            continue
        groups[(int(r["param:training.round_episodes"]), r["inverter"], r["event"])].append(
            (int(r["seed"]), float(r["peak_excursion_pct"]), float(r["s_e"]))
        )
    out = []
    for (rounds, inv, event), got in sorted(groups.items()):
        got.sort()
        peaks = np.array([p for _, p, _ in got])
        target = SEQUENTIAL_MEAN_PCT.get((case, inv, event))
        std_limit = STD_LIMIT_PCT.get((case, inv, event), STD_LIMIT_DEFAULT_PCT)
        finite = np.isfinite(peaks)
        out.append(
            {
                "case": case,
                "rounds": rounds,
                "inverter": inv,
                "event": event,
                "seeds": [k for k, _, _ in got],
                "peaks_pct": peaks.tolist(),
                "s_e": [e for _, _, e in got],
                "mean_pct": float(np.mean(peaks)),
                "std_pct": float(np.std(peaks)),
                "worst_pct": float(np.max(peaks)),
                "target_pct": target,
                "within": None if target is None else bool(finite.all() and peaks.max() <= target + band_pct(target)),
                "std_ok": bool(np.std(peaks) <= std_limit),
                "std_limit_pct": std_limit,
            }
        )
    return out


def summarise_file(case: str, sweep_file: Path) -> list[dict]:
    return summarise(case, store.read_sweep(sweep_file)["rows"])


def markdown(summary: list[dict]) -> list[str]:
    """The summary as a Markdown table (one row per case, event and round size)."""
    lines = [
        "| case, event | rounds | seeds | peak % per seed | mean | std | worst | sequential mean | every seed "
        "<= mean + max(3, 15 %) | std <= limit | S_e per seed |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in summary:
        seeds = f"{r['seeds'][0]}-{r['seeds'][-1]}" if len(r["seeds"]) > 1 else str(r["seeds"][0])
        target = "" if r["target_pct"] is None else f"{r['target_pct']:.1f}"
        within = "" if r["within"] is None else ("yes" if r["within"] else "**no**")
        lines.append(
            f"| {r['case']} {r['inverter']}/{r['event']} | {r['rounds']} | {seeds} | "
            + ", ".join(f"{p:.1f}" for p in r["peaks_pct"])
            + f" | {r['mean_pct']:.1f} | {r['std_pct']:.1f} | {r['worst_pct']:.1f} | {target} | {within} | "
            + ("yes" if r["std_ok"] else f"**no** (> {r['std_limit_pct']:.0f})")
            + " | "
            + ", ".join(f"{e:.2f}" for e in r["s_e"])
            + " |"
        )
    return lines
