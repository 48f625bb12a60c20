"""SPAACE's (m, t_pred) tuned on the training distribution, per paradigm, and the
``spaace-tuned`` controller that runs each evaluation event with its paradigm's setting.

The grid search scores every grid point on the same events drawn from the scenario's
training distribution (never the evaluation events), with a generator apart from
training's; within each paradigm present (increase, decrease, disturbance) the lowest
mean comparable peak wins, the mean S_e breaking ties.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from rlspaace import store
from rlspaace.errors import UserError
from rlspaace.rl.tables import AgentTables
from rlspaace.scenario.schema import Scenario
from rlspaace.sim import library as api
from rlspaace.sim.build import controller_rows
from rlspaace.sim.runner import TrainingEpisodes

# m stops at 0.8, the reach of RL-SPAACE's disturbance actions (x'_sp down to 0.2 x_sp)
GRID_M = (0.1, 0.2, 0.4, 0.6, 0.8)
GRID_T_PRED_S = (100e-6, 200e-6, 400e-6, 800e-6, 1600e-6, 3200e-6, 6400e-6, 12800e-6, 25600e-6, 51200e-6, 102400e-6)
#: the tuner's events come from a generator apart from training's (seed + this)
SEED_OFFSET = 7919
TUNED = "spaace-tuned"


def _best(results: list[dict]) -> dict:
    return dict(min(results, key=lambda r: (round(r["mean_peak_pct"], 6), r["mean_s_e"])))


def grid_search(s: Scenario, *, n_events: int = 8, progress: Callable[[int, int], None] | None = None) -> dict:
    """The tuning record: ``best`` over all events, ``best_by_paradigm`` and the ``grid``
    (one entry per (m, t_pred) with its overall and per-paradigm means). `progress(done, total)`."""
    if s.controllers.spaace is None:
        raise UserError(f"scenario {s.name!r} has no SPAACE settings (controllers.spaace is null)")
    episodes = TrainingEpisodes(s)
    rng = np.random.default_rng(s.seed + SEED_OFFSET)
    runs = [episodes.sample(rng) for _ in range(n_events)]
    dummy = AgentTables.dummy()

    def score(rows) -> tuple[float, float, dict]:
        got = [r for run in runs for r in episodes.event_metrics(run, dummy, rows)]
        by = {}
        for p in dict.fromkeys(r["paradigm"] for r in got):
            mine = [r for r in got if r["paradigm"] == p]
            by[p] = {
                "mean_peak_pct": float(np.mean([r["peak"] for r in mine])),
                "mean_s_e": float(np.mean([r["s_e"] for r in mine])),
                "n": len(mine),
            }
        return float(np.mean([r["peak"] for r in got])), float(np.mean([r["s_e"] for r in got])), by

    # recorded for context: a long horizon brakes on the sign of dx/dt alone, and its S_e
    # tells whether a low peak came with a slow approach
    _, s_e_baseline, _ = score(controller_rows(s, "baseline"))
    total = len(GRID_M) * len(GRID_T_PRED_S)
    results = []
    for m in GRID_M:
        for tp in GRID_T_PRED_S:
            peak, s_e, by = score(controller_rows(s, "spaace", {"m": m, "t_pred_s": tp}))
            results.append({"m": m, "t_pred_s": tp, "mean_peak_pct": peak, "mean_s_e": s_e, "by_paradigm": by})
            if progress is not None:
                progress(len(results), total)
    best = {k: v for k, v in _best(results).items() if k != "by_paradigm"}
    by_paradigm = {}
    for p in results[0]["by_paradigm"]:
        flat = [{"m": r["m"], "t_pred_s": r["t_pred_s"], **r["by_paradigm"][p]} for r in results]
        by_paradigm[p] = _best(flat)
    return {
        "best": best,
        "best_by_paradigm": by_paradigm,
        "grid": results,
        "n_events": n_events,
        "seed": s.seed + SEED_OFFSET,
        "scenario_sha256": s.source_sha256,
        "baseline_mean_s_e": s_e_baseline,
    }


def summary_rows(record: dict, s: Scenario) -> list[dict]:
    """One row per paradigm (and ``all``): the tuned setting beside the case file's."""
    sp = s.controllers.spaace
    rows = [{"paradigm": p, **b} for p, b in record["best_by_paradigm"].items()]
    rows.append({"paradigm": "all", **record["best"]})
    for r in rows:
        r["scenario_m"], r["scenario_t_pred_s"] = sp.m, sp.t_pred_s
    return rows


def format_summary(rows: list[dict]) -> str:
    """The tuner's short table: per paradigm the best m, t_pred and its mean peak."""
    head = f"{'paradigm':<12} {'m':>5} {'t_pred us':>10} {'mean peak %':>12} {'mean S_e':>9} {'events':>7}"
    lines = [head, "-" * len(head)]
    for r in rows:
        n = r.get("n", "")
        lines.append(
            f"{r['paradigm']:<12} {r['m']:>5g} {r['t_pred_s'] * 1e6:>10.0f} {r['mean_peak_pct']:>12.2f} "
            f"{r['mean_s_e']:>9.3g} {n:>7}"
        )
    sp = rows[0]
    lines.append(
        f"(case file: m = {sp['scenario_m']:g}, t_pred = {sp['scenario_t_pred_s'] * 1e6:.0f} us; peak in % "
        "of the step for set point changes, of the pre-event value for disturbances)"
    )
    return "\n".join(lines)


def tuned_setting(record: dict, paradigm: str | None) -> dict:
    """The (m, t_pred_s) for an event of `paradigm`: its own, else the overall best (a
    paradigm absent from the training distribution was never tuned)."""
    chosen = record["best_by_paradigm"].get(paradigm) or record["best"]
    return {"m": float(chosen["m"]), "t_pred_s": float(chosen["t_pred_s"])}


def tuned_rows(s: Scenario, results_dir, runner=None) -> tuple[list[dict], list]:
    """``spaace-tuned`` on the evaluation events: (metric rows, [(run name, Trace, setting)]).

    SPAACE has one (m, t_pred) per run, so the scenario runs once per distinct tuned
    setting its events need, and each event's row comes from the run with its paradigm's
    setting. NotTuned (exit 2, saying how) if the scenario was never tuned."""
    if s.controllers.spaace is None:
        raise UserError(f"scenario {s.name!r} has no SPAACE settings (controllers.spaace is null)")
    record = store.read_tuning(results_dir, s.name)
    run = s.evaluation_run()
    paradigms = {
        (inv.name, ev.display_name, ev.t_s): ev.paradigm(run, inv.name, inv.tracked_variable)
        for inv in s.supervised_inverters
        for ev, _ in run.windows()
    }
    settings = {}
    for p in paradigms.values():
        if p is not None:
            st = tuned_setting(record, p)
            settings.setdefault((st["m"], st["t_pred_s"]), st)
    rows, traces = [], []
    for k, st in enumerate(settings.values()):
        trace = api.run_scenario(s, "spaace", spaace_override=st, runner=runner)
        traces.append((TUNED if len(settings) == 1 else f"{TUNED}-{k + 1}", trace, st))
        for r in api.trace_metrics(s, trace, TUNED):
            p = paradigms.get((r["inverter"], r["event"], r["t_event_s"]))
            if tuned_setting(record, p) == st:
                rows.append({**r, "spaace_m": st["m"], "spaace_t_pred_s": st["t_pred_s"]})
    return rows, traces
