"""The workflows the CLI calls: train, evaluate, simulate, tune, bench, plot, reproduce,
steady-state, migrate (reproduce, which runs these for every case, is rlspaace.reproduce). Each takes a validated Scenario, calls the library (rlspaace.api,
rlspaace.runner) and writes results through rlspaace.store; the CLI only parses and prints.
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np

from rlspaace import api, preflight, provenance, store, streaming, table_fit
from rlspaace.build import CONTROLLERS, build_plant, controller_rows
from rlspaace.engine.simulate import SIGNAL_UNITS, SIGNALS
from rlspaace.errors import UserError
from rlspaace.rl.tables import AgentTables
from rlspaace.runner import Runner, TrainingEpisodes
from rlspaace.scenario.schema import Scenario


# -- training --------------------------------------------------------------------------------
def train(s: Scenario, *, results_dir: Path, max_episodes: int | None = None, progress=None) -> Path:
    """Algorithm 1 on the scenario's training distribution; writes the training file."""
    preflight.check_training(s, results_dir=results_dir, max_episodes=max_episodes)
    t0 = time.time()
    tables, result, settings = api.train_tables(s, max_episodes=max_episodes, progress=progress)
    tables.check_size()
    out = store.training_file(results_dir, s.name)
    prov = provenance.from_scenario(s, command="train", wall_time_start_s=t0,
                                    extra={"episodes": result.episodes, "converged": int(result.converged)})
    hyper = {"trainer": json.dumps(asdict(settings)), "rl_spaace": s.controllers.rl_spaace.model_dump_json(),
             "converged": int(result.converged), "episodes": result.episodes}
    with store.results_lock(out.parent, "rlspaace train"):
        store.write_training(out, provenance=prov, hyperparameters=hyper, tables=tables, agents=table_fit.scenario_agent_metas(s),
                             curve=result.curve)
    return out


# -- evaluation ------------------------------------------------------------------------------
def _run_record(name: str, trace) -> store.RunRecord:
    sig = {}
    for inv in trace.inverter_names:
        for nm, un in zip(SIGNALS, SIGNAL_UNITS):
            sig[f"{inv}/{nm}"] = store.Signal(trace.signal(inv, nm), un)
        sig[f"{inv}/error"] = store.Signal(trace.signal(inv, "x_sp") - trace.signal(inv, "x"), "pu", "x_sp - x")
    return store.RunRecord(name=name, time_s=trace.t_s, signals=sig, attrs={"wall_s": trace.wall_s})


@preflight.holding_results_lock("rlspaace evaluate")
def evaluate(s: Scenario, *, results_dir: Path, controllers: list[str], progress=None, allow_stale: bool = False,
             warn=None) -> list[dict]:
    """Run the scenario's events with each controller; write the evaluation file; metric rows.
    `allow_stale`/`warn`: the stale-results rule of api.load_tables."""
    t0 = time.time()
    rows, runs = [], []
    tables = (api.load_tables(s, results_dir, allow_stale=allow_stale, warn=warn)
              if "rl-spaace" in controllers else None)
    if streaming.needs_streaming(s):  # above the memory limit: the runs stream to the file
        return streaming.evaluate(s, controllers=controllers, tables=tables, t0=t0, progress=progress,
                                  out=store.evaluation_file(results_dir, s.name))
    runner = Runner(s)
    for c in [c for c in CONTROLLERS if c in controllers]:
        if c == "spaace" and s.controllers.spaace is None:
            continue
        trace = api.run_scenario(s, c, tables if c == "rl-spaace" else None, runner=runner)
        runs.append(_run_record(c, trace))
        rows.extend(runner.metrics(s.evaluation_run(), trace, c))
        if progress is not None:
            progress({"controller": c, "wall_s": round(trace.wall_s, 3)})
    out = store.evaluation_file(results_dir, s.name)
    store.save_results(out, provenance=provenance.from_scenario(s, command="evaluate", wall_time_start_s=t0),
                       kind="evaluation", runs=runs, metrics=rows)
    return rows


@preflight.holding_results_lock("rlspaace simulate")
def simulate(s: Scenario, *, controller: str, results_dir: Path, output: Path | None = None,
             allow_stale: bool = False, warn=None) -> tuple[Path, list[dict]]:
    """One run of the scenario's events with `controller`; (result file, metric rows)."""
    t0 = time.time()
    tables = (api.load_tables(s, results_dir, allow_stale=allow_stale, warn=warn)
              if controller == "rl-spaace" else None)
    if streaming.needs_streaming(s):  # above the memory limit: the run streams to the file
        out = Path(output) if output is not None else store.simulation_file(results_dir, s.name, controller)
        return out, streaming.simulate(s, controller=controller, tables=tables, out=out, t0=t0)
    trace = api.run_scenario(s, controller, tables)
    rows = api.trace_metrics(s, trace, controller)
    out = Path(output) if output is not None else store.simulation_file(results_dir, s.name, controller)
    store.save_results(out, provenance=provenance.from_scenario(s, command=f"simulate {controller}",
                                                                wall_time_start_s=t0),
                       kind="simulation", runs=[_run_record(controller, trace)], metrics=rows)
    return out, rows


# -- operating point ---------------------------------------------------------------------------
def steady_state(s: Scenario) -> dict:
    """The initial operating point of the scenario's plant and its feasibility findings:
    {"text": tables, "dict": JSON-ready, "findings": [...], "verdict": ok/warning/infeasible}."""
    from rlspaace import operating_point as op

    plant = build_plant(s)
    point = op.operating_point(plant)
    findings = op.feasibility(point, plant)
    return {"findings": findings, "verdict": op.verdict(findings), "dict": op.as_dict(point, findings),
            "text": op.format_text(point, findings)}


def start_warnings(s: Scenario) -> list[str]:
    """One line per feasibility finding of the scenario's start (train/evaluate/simulate print them)."""
    from rlspaace import operating_point as op

    return [f"{f.level}: {f.message}" for f in op.check_start(build_plant(s))]


# -- benchmarks, tuning, plots -----------------------------------------------------------------
def bench(*, scenario: Scenario | None = None, n_steps: int = 20000) -> list[dict]:
    """The engine benchmarks (rlspaace.bench), or with a scenario the timing of its own
    plant over its whole run (baseline, best of 3); one JSON object per benchmark."""
    from rlspaace import bench as B

    if scenario is None:
        return B.run_all(n_steps)
    runner = Runner(scenario)
    api.run_scenario(scenario, "baseline", runner=runner)  # compile / load from cache
    walls = [api.run_scenario(scenario, "baseline", runner=runner).wall_s for _ in range(3)]
    plant, _ = runner.plant(scenario.evaluation_run())
    n = scenario.simulation.n_steps
    best = min(walls)
    return [{"name": scenario.name, "us_per_step": best / n * 1e6, "rtf": scenario.simulation.t_end_s / best,
             "n_steps": n, "n_nodes": plant.net.n_nodes, "n_elements": len(plant.el.names)}]


# m stops at 0.8, the reach of RL-SPAACE's disturbance actions (x'_sp down to 0.2 x_sp)
SPAACE_GRID_M = (0.1, 0.2, 0.4, 0.6, 0.8)
SPAACE_GRID_T_PRED_S = (100e-6, 200e-6, 400e-6, 800e-6, 1600e-6, 3200e-6, 6400e-6, 12800e-6, 25600e-6,
                        51200e-6, 102400e-6)
#: the tuner's events come from a generator apart from training's (seed + this)
TUNE_SEED_OFFSET = 7919


@preflight.holding_results_lock("rlspaace tune spaace")
def tune_spaace(s: Scenario, *, results_dir: Path, progress=None, n_events: int = 8) -> dict:
    """Grid search of SPAACE's m and t_pred on the TRAINING distribution (never the
    evaluation events): the lowest mean peak excursion, S_e breaking ties."""
    if s.controllers.spaace is None:
        raise UserError(f"scenario {s.name!r} has no SPAACE settings (controllers.spaace is null)")
    episodes = TrainingEpisodes(s)
    rng = np.random.default_rng(s.seed + TUNE_SEED_OFFSET)
    runs = [episodes.sample(rng) for _ in range(n_events)]
    dummy = AgentTables.dummy()

    def score(rows) -> tuple[float, float]:
        got = [r for run in runs for r in episodes.event_metrics(run, dummy, rows)]
        return float(np.mean([r["peak"] for r in got])), float(np.mean([r["s_e"] for r in got]))

    # recorded for context: a long horizon brakes on the sign of dx/dt alone, and its S_e
    # tells whether a low peak came with a slow approach
    _, s_e_baseline = score(controller_rows(s, "baseline"))
    results = []
    for m in SPAACE_GRID_M:
        for tp in SPAACE_GRID_T_PRED_S:
            peak, s_e = score(controller_rows(s, "spaace", {"m": m, "t_pred_s": tp}))
            results.append({"m": m, "t_pred_s": tp, "mean_peak_pct": peak, "mean_s_e": s_e})
            if progress is not None:
                progress(results[-1])
    best = min(results, key=lambda r: (round(r["mean_peak_pct"], 6), r["mean_s_e"]))
    out = store.tuning_file(results_dir, s.name)
    out.parent.mkdir(parents=True, exist_ok=True)
    with store.atomic_path(out) as tmp:
        tmp.write_text(json.dumps({"best": best, "grid": results, "n_events": n_events,
                                   "baseline_mean_s_e": s_e_baseline}, indent=2))
    return {"best": best, "file": str(out), "scenario_setting": {"m": s.controllers.spaace.m,
                                                                  "t_pred_s": s.controllers.spaace.t_pred_s}}


def plot(results_file: Path, *, out_dir: Path) -> list[Path]:
    from rlspaace import plots

    return plots.plot_file(Path(results_file), Path(out_dir))


def migrate(path: Path, *, in_place: bool) -> tuple[str, list[str]]:
    """Format-2 text of a scenario file (rewritten in place if asked) and the changes made."""
    from rlspaace.scenario.migrate import migrate_file

    return migrate_file(Path(path), in_place=in_place)
