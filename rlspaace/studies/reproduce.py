"""`rlspaace reproduce`: every case of the paper trained, tuned, evaluated and reported.

Writes results/report.md (our figures beside the paper's, generalisation over random
events drawn with a seed not used in training) and PNG figures per case.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from rlspaace import store
from rlspaace import workflows as W
from rlspaace.errors import UserError
from rlspaace.report import plots
from rlspaace.rl.tables import AgentTables
from rlspaace.scenario.load import load_scenario
from rlspaace.sim import library as api
from rlspaace.studies import round_sizes as round_size_study
from rlspaace.studies import seeds as R
from rlspaace.studies.bounds import brake_bounds
from rlspaace.workflows.tuning import GRID_M, GRID_T_PRED_S, tuned_rows

#: The paper's tables (peak overshoot/undershoot %, S_e): case -> event label -> controller.
PAPER = {
    "case1": {
        "increase": {"rl-spaace": (12, 8.19), "spaace": (44.3, 6.86), "baseline": (65.7, 9.01)},
        "decrease": {"rl-spaace": (37, 6.10), "spaace": (248, 7.23), "baseline": (265, 7.21)},
    },
    "case1b": {"increase": {"spaace": (20.3, 5.19)}},
    "case2": {"IBR2": {"rl-spaace": (7.7, 6.75)}, "IBR3": {"rl-spaace": (12.5, 6.89)}},
    "case3": {"*": {"rl-spaace": (13.9, 1.46), "spaace": (21.3, 1.87), "baseline": (27.0, 2.34)}},
    "case4": {"*": {"rl-spaace": (28.7, 2.48), "spaace": (34.9, 2.49), "baseline": (48.3, 4.84)}},
    "case5": {"*": {"rl-spaace": (24.4, None), "spaace": (37.7, None), "baseline": (42.2, None)}},
}
CASES = ("case1", "case1b", "case2", "case3", "case4", "case5")
#: the cases longest first, the order a cluster starts them in (one process, 2026-12-17:
#: case5 119 s, case2 57 s, case4 42 s, case1 30 s, case3 21 s, case1b 7 s). Started in
#: report order, case5 began only when a worker came free, ~100 s in, and bounded the run.
LONGEST_FIRST = ("case5", "case2", "case4", "case1", "case3", "case1b")
N_GENERALISATION = 50
ROUND_SIZES_FIRST_SEED, ROUND_SIZES_SEEDS = 101, 5  # --round-sizes: seeds nobody tuned for (issue 18)
N_EXTRA_SEEDS = 2  # RL-SPAACE retrained with seed + 1 and seed + 2: the spread one seed hides


def _paper(case: str, inverter: str, event: str, controller: str):
    table = PAPER.get(case, {})
    for key in (event, inverter, "*"):
        if key in table and controller in table[key]:
            return table[key][controller]
    return None


def generalisation(s, tables: AgentTables | None, spaace_override: dict | None, n: int, seed: int) -> dict:
    """Mean and spread of the peak excursion over `n` random training-distribution events
    (rlspaace.studies.seeds.random_evaluation, as `evaluate --random`)."""
    res = R.random_evaluation(
        s,
        n=n,
        seed=seed,
        tables=tables,
        controllers=("baseline", "spaace", "rl-spaace"),
        spaace_override=spaace_override,
    )
    return res["controllers"]


def reproduce_all(
    *,
    scenarios_dir: Path,
    results_dir: Path,
    max_episodes: int | None = None,
    progress=None,
    extra_seeds: int | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    round_sizes: list[int] | None = None,
    round_seed: int = ROUND_SIZES_FIRST_SEED,
    round_seeds: int = ROUND_SIZES_SEEDS,
) -> Path:
    """Every case file of the paper in `scenarios_dir` (the CLI's `rlspaace reproduce`);
    with `workers` > 1 or a `scheduler` the cases run in parallel on Dask. With
    `round_sizes`, each case is also trained with `round_seeds` seeds from `round_seed` at
    every round size (rlspaace.studies.round_sizes) and the report gets their tables."""
    missing = [c for c in CASES if not (Path(scenarios_dir) / f"{c}.yaml").exists()]
    if missing:
        raise UserError(f"{scenarios_dir}: missing case files {missing}")
    if round_sizes is not None and (not round_sizes or min(round_sizes) < 1 or round_seeds < 1 or round_seed < 0):
        raise UserError(
            f"--round-sizes {round_sizes} with {round_seeds} seeds from {round_seed}: expected round sizes >= 1, "
            "at least one seed and a first seed >= 0"
        )
    appendix = []
    if round_sizes:
        t0 = time.time()
        summary = []
        for case in sorted({c for c, _, _ in round_size_study.SEQUENTIAL_MEAN_PCT}):
            if progress:
                progress({"case": case, "step": f"round sizes {list(round_sizes)}"})
            f = round_size_study.run(
                Path(scenarios_dir) / f"{case}.yaml",
                Path(results_dir),
                list(round_sizes),
                round_seed,
                round_seeds,
                workers=workers,
                scheduler=scheduler,
                max_episodes=max_episodes,
            )
            summary += round_size_study.summarise_file(case, f)
        appendix = [
            "",
            f"## Learning per round size (seeds {round_seed}-{round_seed + round_seeds - 1})",
            "",
            "RL-SPAACE peak % on each evaluation event at every `training.round_episodes`, against the "
            "earlier sequential trainer's 3-seed mean (rlspaace.studies.round_sizes; the sweeps are under "
            f"round-sizes/). Wall time of this part {time.time() - t0:.0f} s.",
            "",
            *round_size_study.markdown(summary),
        ]
    return reproduce(
        Path(scenarios_dir),
        Path(results_dir),
        progress,
        max_episodes=max_episodes,
        n_extra_seeds=N_EXTRA_SEEDS if extra_seeds is None else extra_seeds,
        workers=workers,
        scheduler=scheduler,
        appendix=appendix,
    )


def reproduce(
    scenarios_dir: Path,
    results_dir: Path,
    progress=None,
    cases=CASES,
    max_episodes: int | None = None,
    n_extra_seeds: int = N_EXTRA_SEEDS,
    workers: int | None = None,
    scheduler: str | None = None,
    appendix: list[str] = (),
) -> Path:
    """The report of `cases` (reproduce_all), `appendix` lines at its end."""
    from rlspaace.workflows import parallel

    t_start = time.time()
    if parallel.wants_cluster(workers, scheduler):
        with parallel.cluster(workers=workers, scheduler=scheduler) as client:
            # higher priority starts first: the longest cases, so the short ones fill in beside them
            rank = {c: len(LONGEST_FIRST) - i for i, c in enumerate(LONGEST_FIRST)}
            futures = [
                client.submit(
                    run_case,
                    scenarios_dir,
                    results_dir,
                    case,
                    None,
                    max_episodes,
                    n_extra_seeds,
                    pure=False,
                    priority=rank.get(case, 0),
                )
                for case in cases
            ]
            done = []
            for case, fut in zip(cases, futures):  # gathered in case order; they run side by side
                done.append(fut.result())
                if progress:
                    progress({"case": case, "step": "done", "wall_s": round(done[-1][1], 1)})
    else:
        done = [run_case(scenarios_dir, results_dir, case, progress, max_episodes, n_extra_seeds) for case in cases]
    sections = [sec for sec, _ in done]
    summary = [(case, wall) for case, (_, wall) in zip(cases, done)]
    return _write_report(results_dir, t_start, [*sections, *appendix], summary)


def run_case(
    scenarios_dir: Path, results_dir: Path, case: str, progress, max_episodes: int | None, n_extra_seeds: int
) -> tuple[str, float]:
    """Train, tune, evaluate and plot one case; (its report section, wall time s)."""
    path = scenarios_dir / f"{case}.yaml"
    s = load_scenario(path)
    t0 = time.time()
    say = (lambda msg: progress({"case": case, "step": msg})) if progress else (lambda msg: None)
    rl = case != "case1b"  # Table II compares SPAACE only
    tables = None
    train_info = ""
    if rl:
        say("train")
        out = W.train(s, results_dir=results_dir, max_episodes=max_episodes)
        tables = api.load_tables(s, results_dir)
        prov = store.read_provenance(out)
        train_info = (
            f"{prov.get('episodes')} episodes, converged {bool(prov.get('converged'))} (stopped by: "
            f"{prov.get('stop_rule', 'episode budget')}); " + _decision_matrix_drift(out)
        )
    tuned = None
    if s.controllers.spaace is not None and case != "case1b":
        say("tune spaace")
        tuned = W.tune_spaace(s, results_dir=results_dir)["best"]
    spread = []
    if rl and n_extra_seeds > 0:
        say("train other seeds")
        spread = seed_spread(s, results_dir, n_extra_seeds, max_episodes)
    say("evaluate")
    controllers = ["baseline", "spaace"] + (["rl-spaace"] if rl else [])
    rows = W.evaluate(s, results_dir=results_dir, controllers=controllers)
    if tuned is not None:  # each event with its paradigm's tuned setting
        rows += tuned_rows(s, results_dir)[0]
    say("generalisation")
    gen = generalisation(
        s,
        tables,
        {"m": tuned["m"], "t_pred_s": tuned["t_pred_s"]} if tuned else None,
        N_GENERALISATION,
        s.seed + 1_000_003,
    )
    bounds = (
        brake_bounds(s)
        if any(
            ev.paradigm(s.evaluation_run(), inv.name, inv.tracked_variable) == "disturbance"
            for ev in s.events
            for inv in s.supervised_inverters
        )
        else []
    )
    figs = plots.plot_file(store.evaluation_file(results_dir, s.name), results_dir / "figures" / case)
    if rl:
        figs += plots.plot_file(store.training_file(results_dir, s.name), results_dir / "figures" / case)
    wall = time.time() - t0
    return _section(case, s, rows, tuned, gen, bounds, spread, figs, results_dir, train_info, wall), wall


def _write_report(results_dir: Path, t_start: float, sections: list, summary: list) -> Path:
    report = results_dir / "report.md"
    head = [
        "# rlspaace: reproduction of the RL-SPAACE paper",
        "",
        f"Wall time {time.time() - t_start:.0f} s in all (" + ", ".join(f"{c} {w:.0f} s" for c, w in summary) + ").",
        "Peak % is the paper's convention (overshoot or undershoot relative to |x_sp|; for a disturbance the "
        "largest excursion from the pre-event value relative to it). S_e is sampled at each case's "
        "communication interval, so compare ratios, not absolute values, with the paper.",
        "",
    ]
    store.write_text(report, "\n".join(head + sections) + "\n")
    return report


def seed_spread(s, results_dir: Path, n_extra: int, max_episodes: int | None) -> list[dict]:
    """RL-SPAACE metric rows on the evaluation events, retrained with seeds s.seed + 1 ..
    s.seed + n_extra (rlspaace.studies.seeds.train_seeds, as `train --seeds`: training files
    under results/<name>/seeds/<seed>/, apart from the case's own)."""
    return R.train_seeds(
        s, [s.seed + k for k in range(1, n_extra + 1)], results_dir=results_dir, max_episodes=max_episodes
    )


def _decision_matrix_drift(training_file: Path) -> str:
    """How far from converged: decision-matrix changes per episode over the last 10 %
    (rlspaace.studies.seeds.training_summary, as `train` prints it)."""
    d = R.training_summary(None, training_file, n_events=0)
    return (
        f"over the last {d['drift_episodes']} episodes the decision matrices changed in "
        f"{d['drift_mean_states']:.1f} states per episode (max {d['drift_max_states']}) of "
        f"{d['visited_states']} visited states"
    )


def _section(case, s, rows, tuned, gen, bounds, spread, figs, results_dir, train_info, wall) -> str:
    lines = [f"## {case}: {s.description}", ""]
    header = [ln[2:] for ln in (s.source_text or "").splitlines() if ln.startswith("# ")]
    if header:
        lines += ["Calibration and assumptions (from the case file):", "", "> " + "\n> ".join(header), ""]
    lines += [
        "| inverter | event | controller | peak % | paper peak % | S_e | paper S_e | settling ms |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        p = _paper(case, r["inverter"], r["event"], r["controller"].replace("-tuned", ""))
        st = r["settling_time_s"]
        lines.append(
            f"| {r['inverter']} | {r['event']} | {r['controller']} | {r['peak_excursion_pct']:.1f} | "
            f"{'' if p is None else p[0]} | {r['s_e']:.2f} | {'' if p is None or p[1] is None else p[1]} | "
            f"{'n/a' if st is None or not np.isfinite(st) else f'{1e3 * st:.1f}'} |"
        )
    lines.append("")
    if tuned is not None:
        lines += [
            f"SPAACE tuned on the training distribution (never the evaluation events): m = {tuned['m']}, "
            f"t_pred = {tuned['t_pred_s'] * 1e6:.0f} us (case file: m = {s.controllers.spaace.m}, "
            f"t_pred = {s.controllers.spaace.t_pred_s * 1e6:.0f} us); `spaace` rows use the case file's "
            "settings, `spaace-tuned` the tuned ones."
            + (
                f" The optimum lies on the grid's edge in t_pred (the grid ends at {GRID_T_PRED_S[-1] * 1e6:.0f} us)."
                if tuned["t_pred_s"] == GRID_T_PRED_S[-1]
                else ""
            )
            + (
                f" m is at the grid's top, {GRID_M[-1]:g}, the reach of RL-SPAACE's disturbance actions."
                if tuned["m"] == GRID_M[-1]
                else ""
            ),
            "",
        ]
    for b in bounds:
        paper = _paper(case, b["inverter"], b["event"], "rl-spaace")
        verdict = ""
        if paper is not None:
            verdict = (
                f" The paper's RL-SPAACE figure, {paper[0]} %, is "
                + ("below" if paper[0] < b["bound_pct"] else "above")
                + " this bound on this plant."
            )
        lines += [
            f"Bound ({b['inverter']}, {b['event']}): holding the strongest brake, x'_sp = "
            f"{b['x_sp_brake_pu']:.2f} pu (m = {b['m']:g}), from the event instant itself, before any "
            f"measurement can show the disturbance, the first peak is {b['bound_pct']:.1f} % "
            f"(none: {b['baseline_first_peak_pct']:.1f} %). While the loop's response to its set point "
            "still rises over that lobe (tests/workflow/test_bounds.py), no controller with this action set "
            "gets the first peak lower." + verdict,
            "",
        ]
    if train_info:
        lines += [f"Training: {train_info}.", ""]
    if spread:
        lines += _spread_table(s, rows, spread)
    lines += [
        f"Generalisation over {N_GENERALISATION} random training-distribution events (seed not used in "
        "training; SPAACE with the tuned m and t_pred where tuned), peak excursion % of the step (set point "
        "paradigms) or of the pre-event value "
        "(disturbances):",
        "",
        "| controller | mean | std | median | max | not reached (of the rows) |",
        "|---|---|---|---|---|---|",
    ]
    for c, g in gen.items():
        stats = " | ".join(R.pct_text(g[k]) for k in ("mean", "std", "median", "max"))
        lines.append(f"| {c} | {stats} | {g.get('not_reached', 0)} of {g['n']} |")
    lines += [
        "",
        "Figures: " + ", ".join(f"[{Path(f).name}]({Path(f).relative_to(results_dir)})" for f in figs),
        "",
        f"Case wall time {wall:.0f} s.",
        "",
    ]
    return "\n".join(lines)


def _spread_table(s, rows, spread) -> list[str]:
    """RL-SPAACE's peak % on each evaluation event per training seed, mean and std."""
    seeds = [s.seed] + sorted({r["seed"] for r in spread})
    by = {(r["inverter"], r["event"], s.seed): r for r in rows if r["controller"] == "rl-spaace"}
    by.update({(r["inverter"], r["event"], r["seed"]): r for r in spread})
    keys = list(dict.fromkeys((r["inverter"], r["event"]) for r in rows if r["controller"] == "rl-spaace"))
    lines = [
        f"RL-SPAACE retrained with other seeds (same evaluation events; seed {s.seed} is the one above), peak % / S_e:",
        "",
        "| inverter | event | " + " | ".join(f"seed {k}" for k in seeds) + " | mean peak % | std |",
        "|---|---|" + "---|" * len(seeds) + "---|---|",
    ]
    for inv, ev in keys:
        got = [by[(inv, ev, k)] for k in seeds if (inv, ev, k) in by]
        peaks = np.array([g["peak_excursion_pct"] for g in got])
        cells = " | ".join(f"{g['peak_excursion_pct']:.1f} / {g['s_e']:.2f}" for g in got)
        lines.append(f"| {inv} | {ev} | {cells} | {peaks.mean():.1f} | {peaks.std():.1f} |")
    none = R.baseline_peaks(s, rows)
    flagged = R.seed_spread(s, [{"seed": s.seed, **r} for r in rows if r["controller"] == "rl-spaace"] + spread, none)
    notes = [
        f"* outlier seed {f['seed']} ({e['inverter']}, {e['event']}): " + "; ".join(f["reasons"])
        for e in flagged["events"]
        for f in e["outliers"]
    ]
    return lines + ([""] + notes if notes else []) + [""]
