"""Robustness as flags, on any scenario: a seed override, several training seeds side by
side, random-event evaluation and the end-of-training summary.

``train --seed N`` / ``--seeds K``, ``evaluate --random N [--seed S]`` and `reproduce` all
call these functions. Random events come from the scenario's training distribution
(rlspaace.scenario.runs.EpisodeSampler) with a generator apart from training's.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import asdict
from pathlib import Path

import numpy as np

from rlspaace import store
from rlspaace.errors import ClusterError, UserError
from rlspaace.scenario.schema import MAX_SEED, Scenario
from rlspaace.sim import library as api
from rlspaace.sim import table_fit
from rlspaace.sim.build import controller_rows
from rlspaace.sim.controllers import CONTROLLERS, controller
from rlspaace.sim.runner import TrainingEpisodes, comparable_peak
from rlspaace.store import provenance
from rlspaace.workflows.training import validation_attrs

#: generator of `evaluate --random` by default: training seed + this (training uses the seed itself)
RANDOM_SEED_OFFSET = 1_000_003
#: generator of the end-of-training summary's events: training seed + this
SUMMARY_SEED_OFFSET = 2_000_003
#: events of the training summary's mean peak
SUMMARY_EVENTS = 10
#: an outlier seed's peak exceeds this multiple of the median seed's peak on the same event
OUTLIER_PEAK_FACTOR = 2.0


# -- seeds ------------------------------------------------------------------------------------
def check_seed_count(base_seed: int, k: int, option: str = "--seeds") -> None:
    """Refuse (UserError) `k` seeds base_seed .. base_seed + k - 1 that do not all fit the
    seed range [0, 2**63 - 1] (the int64 seed columns of the result files)."""
    most = MAX_SEED - base_seed + 1
    if isinstance(k, bool) or not isinstance(k, int) or not 1 <= k <= most:
        raise UserError(
            f"{option} {k!r} with seed {base_seed}: expected {option} in 1..{most} "
            f"(the seeds {base_seed}.. must not pass the largest seed, 2**63 - 1 = {MAX_SEED})"
        )


def train_to(s: Scenario, out: Path, *, max_episodes: int | None = None, progress=None) -> Path:
    """Train the scenario (its own seed) and write the training file `out` (a store path)."""
    t0 = time.time()
    tables, result, settings = api.train_tables(s, max_episodes=max_episodes, progress=progress)
    tables.check_size()
    prov = provenance.from_scenario(
        s,
        command=f"train --seed {s.seed}",
        wall_time_start_s=t0,
        extra={"episodes": result.episodes, "converged": int(result.converged), "stop_rule": result.stop_rule},
    )
    hyper = {
        "trainer": json.dumps(asdict(settings)),
        "rl_spaace": s.controllers.rl_spaace.model_dump_json(),
        "converged": int(result.converged),
        "episodes": result.episodes,
        **validation_attrs(result.stop_rule, result.kept_episode, result.validations, result.floor_failures),
    }
    with store.results_lock(out.parent, f"rlspaace train --seed {s.seed}"):
        store.write_training(
            out,
            provenance=prov,
            hyperparameters=hyper,
            tables=tables,
            agents=table_fit.scenario_agent_metas(s),
            curve=result.curve,
        )
    return out


def seed_rows(s: Scenario, training_file: Path, out: Path | None = None) -> list[dict]:
    """RL-SPAACE of one training file on the scenario's evaluation events: metric rows with
    their ``seed``; with `out`, also the evaluation file of that seed."""
    from rlspaace.workflows import run_record

    t0 = time.time()
    tables = store.read_tables(training_file)
    trace = api.run_scenario(s, "rl-spaace", tables)
    rows = [{"seed": s.seed, **r} for r in api.trace_metrics(s, trace, "rl-spaace")]
    if out is not None:
        store.save_results(
            out,
            provenance=provenance.from_scenario(s, command=f"evaluate --seed {s.seed}", wall_time_start_s=t0),
            kind="evaluation",
            runs=[run_record("rl-spaace", trace)],
            metrics=rows,
        )
    return rows


def train_seed(
    s: Scenario, seed: int, *, results_dir: Path, max_episodes: int | None = None, progress: Callable | None = None
) -> list[dict]:
    """Train one seed into results/<name>/seeds/<seed>/training.h5, evaluate it there; its
    metric rows (key ``seed``). A Dask task of train_seeds, too."""
    sk = api.with_seed(s, seed)
    tf = train_to(sk, store.seed_training_file(results_dir, s.name, seed), max_episodes=max_episodes, progress=progress)
    return seed_rows(sk, tf, store.seed_evaluation_file(results_dir, s.name, seed))


def train_seeds(
    s: Scenario,
    seeds: list[int],
    *,
    results_dir: Path,
    max_episodes: int | None = None,
    progress: Callable | None = None,
    client=None,
) -> list[dict]:
    """train_seed for each seed, the rows in seed order. With a Dask `client` the seeds
    train side by side, one task each (independent runs: the same files as in one
    process); `progress(seed, info)` then counts finished seeds ("episode" of "of"), else
    reports every episode."""
    if client is None:
        return [
            r
            for seed in seeds
            for r in train_seed(
                s,
                seed,
                results_dir=results_dir,
                max_episodes=max_episodes,
                progress=(lambda info, _k=seed: progress(_k, info)) if progress is not None else None,
            )
        ]
    futures = [
        client.submit(train_seed, s, seed, results_dir=results_dir, max_episodes=max_episodes, pure=False)
        for seed in seeds
    ]
    return [r for got in _gathered(seeds, futures, progress) for r in got]


def _gathered(seeds: list[int], futures: list, progress: Callable | None) -> list:
    """The seeds' task results in seed order (they run side by side); a lost cluster is a
    ClusterError naming the seeds finished before it (their files are whole on disk), the
    seed's own error (bad input, divergence, a bug) comes back as itself."""
    from rlspaace.workflows import parallel

    out = []
    for i, (seed, fut) in enumerate(zip(seeds, futures)):
        try:
            out.append(fut.result())
        except Exception as exc:
            if not parallel.lost_cluster(exc):
                raise
            raise ClusterError(
                f"seed {seed}: the Dask cluster failed ({type(exc).__name__}: {exc}); seeds "
                f"{seeds[:i] or 'none'} finished (their files under seeds/<seed>/ are whole)"
            ) from exc
        if progress is not None:
            progress(seed, {"episode": i + 1, "of": len(seeds), "seeds_trained": i + 1})
    return out


def baseline_peaks(s: Scenario, rows: list[dict] | None = None) -> dict:
    """{(inverter, event, t_event_s): peak %} of the baseline (no supplementary control) on
    the scenario's evaluation events: its rows among metric `rows`, or run here if None."""
    if rows is None:
        rows = api.trace_metrics(s, api.run_scenario(s, "baseline"), "baseline")
    return {
        (r["inverter"], r["event"], r["t_event_s"]): r["peak_excursion_pct"]
        for r in rows
        if r.get("controller", "baseline") == "baseline"
    }


def seed_spread(s: Scenario, rows: list[dict], baseline: dict | None = None) -> dict:
    """Per evaluation event (inverter, event): each seed's peak, rebound and S_e, their mean,
    std and median, and the outlier seeds with the reason (a peak above the baseline's, that
    is worse than no supplementary control; a peak above OUTLIER_PEAK_FACTOR x the median
    seed's; a rebound beyond the limit band after having settled, `late_rebound_pct`; never
    settled). `baseline`: baseline_peaks(s) (computed if None)."""
    baseline = baseline_peaks(s) if baseline is None else baseline
    events = list(dict.fromkeys((r["inverter"], r["event"], r["t_event_s"]) for r in rows))
    out = []
    for inv, ev, t in events:
        mine = sorted(
            (r for r in rows if (r["inverter"], r["event"], r["t_event_s"]) == (inv, ev, t)), key=lambda r: r["seed"]
        )
        peaks = np.array([r["peak_excursion_pct"] for r in mine], dtype=float)
        median = float(np.median(peaks))
        limit_pct = 100.0 * s.rl_spaace_of(inv).limit_band
        flags = []
        none_pct = baseline.get((inv, ev, t))
        for r in mine:
            reasons = []
            if none_pct is not None and r["peak_excursion_pct"] > none_pct:
                reasons.append(
                    f"peak {r['peak_excursion_pct']:.1f} % above the baseline's {none_pct:.1f} % "
                    "(worse than no supplementary control)"
                )
            if median > 0 and r["peak_excursion_pct"] > OUTLIER_PEAK_FACTOR * median:
                reasons.append(
                    f"peak {r['peak_excursion_pct']:.1f} % > {OUTLIER_PEAK_FACTOR:g} x median {median:.1f} %"
                )
            # a rebound counts only after the response settled (metrics.REBOUND_HOLD_S in the
            # band): a decrease passes through the band on its way to the first undershoot
            rb = r.get("late_rebound_pct", r.get("rebound_pct"))
            if rb is not None and np.isfinite(rb) and rb > limit_pct:
                reasons.append(f"rebound {rb:.1f} % after settling (beyond the limit band, {limit_pct:g} %)")
            elif rb is not None and not np.isfinite(rb):
                reasons.append("never settled in the settle band")
            if reasons:
                flags.append({"seed": r["seed"], "reasons": reasons})
        out.append(
            {
                "inverter": inv,
                "event": ev,
                "t_event_s": t,
                "seeds": [r["seed"] for r in mine],
                "peak_pct": peaks.tolist(),
                "s_e": [r["s_e"] for r in mine],
                "rebound_pct": [r.get("late_rebound_pct", r.get("rebound_pct")) for r in mine],
                "mean_peak_pct": float(peaks.mean()),
                "std_peak_pct": float(peaks.std()),
                "median_peak_pct": median,
                "outliers": flags,
            }
        )
    return {"events": out, "outlier_seeds": sorted({f["seed"] for e in out for f in e["outliers"]})}


def format_seed_spread(spread: dict) -> str:
    lines = []
    for e in spread["events"]:
        lines.append(f"{e['inverter']} {e['event']} (event at {e['t_event_s']:.4g} s): RL-SPAACE peak % per seed")
        for seed, p, se, rb in zip(e["seeds"], e["peak_pct"], e["s_e"], e["rebound_pct"]):
            rbs = "n/a" if rb is None or not np.isfinite(rb) else f"{rb:.1f}"
            lines.append(f"  seed {seed:<6} peak {p:8.1f} %  rebound {rbs:>6} %  S_e {se:.3g}")
        lines.append(
            f"  mean {e['mean_peak_pct']:.1f} %  std {e['std_peak_pct']:.1f} %  median {e['median_peak_pct']:.1f} %"
        )
        for f in e["outliers"]:
            lines.append(f"  OUTLIER seed {f['seed']}: " + "; ".join(f["reasons"]))
    bad = spread["outlier_seeds"]
    lines.append("outlier seeds: " + (", ".join(str(k) for k in bad) if bad else "none"))
    return "\n".join(lines)


# -- random events ------------------------------------------------------------------------------
def _describe(run) -> dict:
    """The parameters of a sampled run: its distribution, initial set points and events."""
    return {
        "distribution": run.label,
        "initial_pu": dict(run.initial_pu),
        "events": [ev.model_dump(mode="json") for ev in run.events],
    }


def random_evaluation(
    s: Scenario,
    *,
    n: int,
    seed: int | None = None,
    tables=None,
    tuning: dict | None = None,
    controllers=CONTROLLERS,
    progress: Callable[[int, int], None] | None = None,
    spaace_override: dict | None = None,
    training_seed: int | None = None,
) -> dict:
    """Every controller on `n` events drawn from the training distribution with generator
    `seed` (default the training seed + RANDOM_SEED_OFFSET; the training seed itself is
    refused). Per controller: mean, std, median and max of the comparable peak (% of the
    step for set point changes, of the pre-event value for disturbances) and the worst
    event's parameters. rl-spaace needs `tables`, spaace-tuned the `tuning` record;
    `spaace_override` replaces the case file's (m, t_pred_s) of ``spaace``; `training_seed`
    is the seed the tables were trained with (default the scenario's)."""
    from rlspaace.workflows.tuning import tuned_setting

    if n < 1:
        raise UserError(f"--random {n}: expected at least 1 event")
    trained = s.seed if training_seed is None else int(training_seed)
    seed = trained + RANDOM_SEED_OFFSET if seed is None else int(seed)
    if seed == trained:
        raise UserError(
            f"--events-seed {seed} is the training seed; random evaluation events need a generator "
            "apart from training's (choose another seed or leave --events-seed out)"
        )
    ep = TrainingEpisodes(s)
    rng = np.random.default_rng(seed)
    runs = [ep.sample(rng) for _ in range(n)]
    names = [
        c
        for c in controllers
        if controller(c).available(s)
        and not (controller(c).needs_tables and tables is None)
        and not (controller(c).needs_tuning and tuning is None)
    ]
    out = {"n_events": n, "seed": seed, "controllers": {}}
    done, total = 0, len(names) * n
    for c in names:
        got = []
        for k, run in enumerate(runs):
            if controller(c).needs_tuning:
                rows = _tuned_run_rows(s, ep, run, tuning, tuned_setting)
            else:
                rows = ep.event_metrics(
                    run,
                    tables if controller(c).needs_tables else None,
                    controller_rows(s, c, spaace_override if c == "spaace" else None),
                    c,
                )
            got += [(k, r) for r in rows]
            done += 1
            if progress is not None:
                progress(done, total)
        peaks = np.array([comparable_peak(r) for _, r in got], dtype=float)
        stats = peak_stats(peaks)
        # a step that never reached its target is the worst event, whatever the others' peaks
        worst_k, worst = got[int(np.argmin(np.isfinite(peaks)) if stats["not_reached"] else np.nanargmax(peaks))]
        out["controllers"][c] = {
            **stats,
            "worst": {
                "event_index": worst_k,
                "inverter": worst["inverter"],
                "event": worst["event"],
                "paradigm": worst["paradigm"],
                "peak_pct": comparable_peak(worst),
                **_describe(runs[worst_k]),
            },
        }
    return out


def peak_stats(peaks) -> dict:
    """Mean, std, median and max of the peaks of the events that reached their target, and
    how many did not (a NaN peak: the response never reached the target, docs/metrics.md);
    the statistics are NaN when none did. A not-reached event is counted, never averaged."""
    p = np.asarray(peaks, dtype=float)
    ok = p[np.isfinite(p)]
    nan = float("nan")
    return {
        "mean": float(ok.mean()) if ok.size else nan,
        "std": float(ok.std()) if ok.size else nan,
        "median": float(np.median(ok)) if ok.size else nan,
        "max": float(ok.max()) if ok.size else nan,
        "n": int(p.size),
        "not_reached": int(p.size - ok.size),
    }


def _tuned_run_rows(s, ep, run, tuning, tuned_setting) -> list[dict]:
    """spaace-tuned on one sampled run: each event's row from the run with its paradigm's setting."""
    paradigms = {
        (inv.name, ev.t_s): ev.paradigm(run, inv.name, inv.tracked_variable)
        for inv in s.supervised_inverters
        for ev in run.events
    }
    rows = []
    for st in {
        tuple(tuned_setting(tuning, p).values()): tuned_setting(tuning, p) for p in paradigms.values() if p is not None
    }.values():
        for r in ep.event_metrics(run, None, controller_rows(s, "spaace-tuned", st), "spaace-tuned"):
            if tuned_setting(tuning, paradigms.get((r["inverter"], r["t_event_s"]))) == st:
                rows.append(r)
    return rows


def format_random_evaluation(res: dict) -> str:
    head = (
        f"{'controller':<13} {'mean %':>8} {'std %':>8} {'median %':>9} {'max %':>8} {'rows':>5} "
        f"{'not reached':>11}  worst event"
    )
    lines = [
        f"{res['n_events']} random events from the training distribution (generator seed {res['seed']}); "
        "peak in % of the step (set point changes) or of the pre-event value (disturbances)",
        head,
        "-" * len(head),
    ]
    for c, g in res["controllers"].items():
        w = g["worst"]
        evs = "; ".join(
            ", ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}" for k, v in ev.items() if v is not None)
            for ev in w["events"]
        )
        init = ", ".join(f"{k}={v:g}" for k, v in w["initial_pu"].items())
        lines.append(
            f"{c:<13} {pct_text(g['mean']):>8} {pct_text(g['std']):>8} {pct_text(g['median']):>9} "
            f"{pct_text(g['max']):>8} "
            f"{g['n']:>5} {g.get('not_reached', 0):>11}  "
            f"#{w['event_index']} {w['inverter']} {w['paradigm']} ({w['distribution']}"
            + (f"; initial {init}" if init else "")
            + f"): {evs}"
        )
    return "\n".join(lines)


def pct_text(v: float) -> str:
    """A statistic of peaks for a table: one decimal, or "-" when no event reached its target."""
    return f"{v:.1f}" if np.isfinite(v) else "-"


# -- the end of training ----------------------------------------------------------------------------
def training_summary(s: Scenario, training_file: Path, *, n_events: int = SUMMARY_EVENTS) -> dict | None:
    """Wall time, episodes, converged, the decision-matrix drift over the last 10 % of the
    episodes (curve ``dm_changes``) and the greedy policy's mean peak over `n_events`
    training-distribution events (generator: training seed + SUMMARY_SEED_OFFSET).
    None for a training file without episodes (nothing to summarise); `s` is only read
    when n_events > 0."""
    prov = store.read_provenance(training_file)
    changes = np.asarray(store.read_training_curve(training_file, missing_ok=True).get("dm_changes", []))
    if changes.size == 0:
        return None
    tail = changes[-max(1, changes.size // 10) :]
    tables = store.read_tables(training_file)
    visited = int(np.count_nonzero(tables.n_sa.sum(axis=-1)))
    hyper = store.read_hyperparameters(training_file)
    out = {
        "file": str(training_file),
        "seed": int(prov["seed"]),
        "wall_time_s": float(prov["wall_time_s"]),
        "episodes": int(changes.size),
        "converged": bool(int(prov.get("converged", 0))),
        "stop_rule": str(prov.get("stop_rule", "episode budget")),
        "kept_episode": int(hyper.get("kept_episode", -1)),
        "validations": json.loads(hyper.get("validation", "[]")),
        "floor_failures": json.loads(hyper.get("floor_failures", "[]")),
        "drift_episodes": int(tail.size),
        "drift_mean_states": float(tail.mean()),
        "drift_max_states": int(tail.max()),
        "visited_states": visited,
    }
    if n_events > 0:
        ep = TrainingEpisodes(s)
        rng = np.random.default_rng(s.seed + SUMMARY_SEED_OFFSET)
        rows = controller_rows(s, "rl-spaace")
        peaks = [r["peak"] for _ in range(n_events) for r in ep.event_metrics(ep.sample(rng), tables, rows)]
        stats = peak_stats(peaks)
        out["train_dist_mean_peak_pct"] = stats["mean"]
        out["train_dist_not_reached"] = stats["not_reached"]
        out["train_dist_events"] = n_events
    return out


def format_training_summary(d: dict) -> str:
    rule = d.get("stop_rule", "episode budget")
    if d["converged"]:
        verdict = f"converged ({rule})"
    elif d.get("floor_failures"):
        verdict = f"NOT converged: the kept policy is worse than the baseline on validation events (stopped by {rule})"
    else:
        verdict = "NOT converged (episode budget reached)"
    lines = [f"training summary (seed {d['seed']}): {d['episodes']} episodes in {d['wall_time_s']:.1f} s, " + verdict]
    vals = d.get("validations") or []
    if vals and d.get("kept_episode", -1) >= 0:
        kept = next((v for v in vals if v["episodes"] == d["kept_episode"] and v["kept"]), vals[-1])
        lines.append(
            f"  kept the policy after {d['kept_episode']} episodes: mean validation peak "
            f"{kept['mean_peak_pct']:.1f} % (worst {kept['worst_peak_pct']:.1f} %), best of {len(vals)} "
            "validations on the fixed validation set"
        )
    for name in d.get("floor_failures") or []:
        lines.append(f"  WARNING: the kept policy is worse than the baseline on {name}")
    lines.append(
        f"  decision-matrix drift over the last {d['drift_episodes']} episodes: {d['drift_mean_states']:.1f} "
        f"states per episode (max {d['drift_max_states']}) of {d['visited_states']} visited"
    )
    if "train_dist_mean_peak_pct" in d:
        missed = d.get("train_dist_not_reached", 0)
        lines.append(
            f"  greedy policy on {d['train_dist_events']} training-distribution events: mean peak "
            f"{pct_text(d['train_dist_mean_peak_pct'])} % (of the step; of the pre-event value for disturbances)"
            + (f"; WARNING: {missed} event row(s) never reached the target" if missed else "")
        )
    return "\n".join(lines)


# -- what the CLI calls ---------------------------------------------------------------------------
def seed_study(
    s: Scenario,
    k: int,
    *,
    results_dir: Path,
    trained_file: Path,
    max_episodes: int | None = None,
    progress: Callable | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
) -> dict:
    """``train --seeds K``: the seed just trained (`trained_file`, copied to seeds/<seed>/)
    and seeds + 1 .. + K - 1 trained beside it (on a Dask cluster with `workers` > 1 or
    `scheduler`); every seed evaluated on the scenario's events. {"rows", "spread"}."""
    from rlspaace.workflows import parallel

    check_seed_count(s.seed, k)
    base = store.copy_result(trained_file, store.seed_training_file(results_dir, s.name, s.seed), "training")
    rows = seed_rows(s, base, store.seed_evaluation_file(results_dir, s.name, s.seed))
    others = [s.seed + j for j in range(1, k)]
    if others and parallel.wants_cluster(workers, scheduler):
        with parallel.cluster(workers=workers, scheduler=scheduler) as client:
            rows += train_seeds(
                s, others, results_dir=results_dir, max_episodes=max_episodes, progress=progress, client=client
            )
    else:
        rows += train_seeds(s, others, results_dir=results_dir, max_episodes=max_episodes, progress=progress)
    return {"rows": rows, "spread": seed_spread(s, rows)}


def _train_own_seed(s: Scenario, results_dir: Path, max_episodes: int | None) -> tuple[Path, list[dict]]:
    """Dask task of seeds_side_by_side: the scenario's own seed into the run's training file
    (rlspaace.workflows.training.train: pre-flight, lock, checkpoints, the same bits as in
    one process), copied to seeds/<seed>/ and evaluated there."""
    from rlspaace.workflows.training import train as train_run

    out = train_run(s, results_dir=results_dir, max_episodes=max_episodes)
    base = store.copy_result(out, store.seed_training_file(results_dir, s.name, s.seed), "training")
    return out, seed_rows(s, base, store.seed_evaluation_file(results_dir, s.name, s.seed))


def seeds_side_by_side(
    s: Scenario,
    k: int,
    *,
    results_dir: Path,
    max_episodes: int | None = None,
    progress: Callable | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
) -> tuple[Path, dict]:
    """``train --seeds K --workers W`` (or ``--scheduler``): the K seeds as K independent
    runs at once, the scenario's own seed among them, so the trainings fill every worker
    from the start (training the own seed first, its rounds spread over the workers, then
    the others, left the workers to wait on the rounds' merges and a second cluster start).
    Locally this process trains every W-th seed, the own seed first, beside a cluster of
    W - 1 (parallel.task_pool). The same files as seed_study after a one-process training.
    (the run's training file, {"rows", "spread"})."""
    from rlspaace.sim.build import trainer_settings
    from rlspaace.workflows import parallel, preflight

    if k < 2:
        raise UserError(f"--seeds {k}: side by side needs at least 2 seeds")
    # refused here, before a cluster starts (the task checks again where it writes)
    preflight.check_training(
        s, results_dir=results_dir, max_episodes=max_episodes, settings=trainer_settings(s, max_episodes)
    )
    others = [s.seed + j for j in range(1, k)]
    with parallel.task_pool(workers=workers, scheduler=scheduler, soon=True) as (client, share):
        calls = [(_train_own_seed, (s, results_dir, max_episodes), {})]
        calls += [
            (train_seed, (s, seed), {"results_dir": results_dir, "max_episodes": max_episodes}) for seed in others
        ]
        futures = parallel.side_by_side(client, calls, share)
        (out, rows), *rest_rows = _gathered([s.seed, *others], futures, progress)
    rows = rows + [r for got in rest_rows for r in got]
    return Path(out), {"rows": rows, "spread": seed_spread(s, rows)}


def evaluate_random(
    s: Scenario,
    *,
    results_dir: Path,
    n: int,
    seed: int | None = None,
    progress: Callable[[int, int], None] | None = None,
    allow_stale: bool = False,
    warn=None,
) -> dict:
    """``evaluate --random N``: every controller the scenario has (rl-spaace from its
    training file, spaace-tuned if it was tuned) on N random training-distribution events."""
    tables = api.load_tables(s, results_dir, allow_stale=allow_stale, warn=warn)
    training_seed = int(store.read_provenance(store.training_file(results_dir, s.name))["seed"])
    try:
        tuning = store.read_tuning(results_dir, s.name) if s.controllers.spaace is not None else None
    except store.NotTuned:
        tuning = None
    return random_evaluation(
        s, n=n, seed=seed, tables=tables, tuning=tuning, progress=progress, training_seed=training_seed
    )
