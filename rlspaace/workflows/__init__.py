"""The workflows the CLI calls: train, evaluate, simulate, tune, bench, plot, reproduce,
steady-state, migrate (reproduce, which runs these for every case, is rlspaace.studies.reproduce). Each takes a validated Scenario, calls the library (rlspaace.sim.library,
rlspaace.sim.runner) and writes results through rlspaace.store; the CLI only parses and prints.
"""

from __future__ import annotations

import time
from pathlib import Path

from rlspaace import store
from rlspaace.sim import library as api
from rlspaace.workflows import preflight
from rlspaace.store import provenance
from rlspaace.workflows import streaming
from rlspaace.sim.build import CONTROLLERS, build_plant
from rlspaace.engine.simulate import SIGNAL_UNITS, SIGNALS
from rlspaace.errors import UserError
from rlspaace.sim.runner import Runner
from rlspaace.scenario.schema import Scenario


# -- training --------------------------------------------------------------------------------
def train(s: Scenario, *, results_dir: Path, max_episodes: int | None = None, progress=None,
          workers: int | None = None, scheduler: str | None = None, resume: bool = False) -> Path:
    """Algorithm 1 on the scenario's training distribution; writes the training file.

    Checks before the first episode: rlspaace.workflows.preflight. Checkpoints, --resume, Ctrl-C /
    SIGTERM, the results lock and the last_scenario pointer: rlspaace.workflows.training.
    `workers` > 1 or `scheduler`: rounds on Dask."""
    from rlspaace.workflows import training as training_run

    preflight.check_training(s, results_dir=results_dir, max_episodes=max_episodes)
    return training_run.train(s, results_dir=results_dir, max_episodes=max_episodes, progress=progress,
                              workers=workers, scheduler=scheduler, resume=resume)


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
        if c == "spaace-tuned":  # one run per tuned setting its events need (rlspaace.workflows.tuning)
            from rlspaace.workflows.tuning import tuned_rows

            tuned, traces = tuned_rows(s, results_dir, runner=runner)
            rows.extend(tuned)
            for name, trace, setting in traces:  # the setting tells plots which events a run is for
                runs.append(_run_record(name, trace))
                runs[-1].attrs.update({"spaace_m": setting["m"], "spaace_t_pred_s": setting["t_pred_s"]})
            continue
        trace = api.run_scenario(s, c, tables if c == "rl-spaace" else None, runner=runner)
        runs.append(_run_record(c, trace))
        rows.extend(runner.metrics(s.evaluation_run(), trace, c))
        if progress is not None:
            progress({"controller": c, "wall_s": round(trace.wall_s, 3)})
    if "rl-spaace" in controllers:  # trained deep-RL agents sit beside RL-SPAACE (issue 12)
        for c, trace in _deep_traces(s, results_dir, runner, progress):
            runs.append(_run_record(c, trace))
            rows.extend(runner.metrics(s.evaluation_run(), trace, c))
    out = store.evaluation_file(results_dir, s.name)
    store.save_results(out, provenance=provenance.from_scenario(s, command="evaluate", wall_time_start_s=t0),
                       kind="evaluation", runs=runs, metrics=rows)
    return rows


def _deep_traces(s: Scenario, results_dir: Path, runner, progress):
    """(agent, Trace) of every saved deep-RL policy of the scenario (rlspaace.workflows.deep); a saved
    policy without the [deep] extra installed is reported and skipped."""
    paths = {a: store.deep_policy_file(results_dir, s.name, a) for a in store.DEEP_AGENTS}
    present = [a for a, p in paths.items() if p.exists()]
    if not present:
        return
    try:
        from rlspaace.workflows import deep
        deep._sb3()
    except UserError as exc:
        if progress is not None:
            progress({"skipped": ",".join(present), "reason": str(exc)})
        return
    for a in present:
        trace = deep.evaluation_trace(s, a, results_dir, runner=runner)
        if progress is not None:
            progress({"controller": a, "wall_s": round(trace.wall_s, 3)})
        yield a, trace


def train_deep(s: Scenario, *, agent: str, results_dir: Path, timesteps: int | None = None, progress=None) -> Path:
    """`rlspaace train --agent dqn|ppo`: an SB3 agent on rlspaace/Setpoint-v0 (rlspaace.workflows.deep)."""
    from rlspaace.workflows import deep

    return deep.train_agent(s, agent, results_dir=results_dir, timesteps=timesteps, progress=progress)


@preflight.holding_results_lock("rlspaace simulate")
def simulate(s: Scenario, *, controller: str, results_dir: Path, output: Path | None = None,
             allow_stale: bool = False, warn=None) -> tuple[Path, list[dict]]:
    """One run of the scenario's events with `controller`; (result file, metric rows)."""
    if controller == "spaace-tuned":  # one setting per paradigm: several runs, not one
        raise UserError("simulate runs one controller setting; spaace-tuned has one per paradigm: "
                        "use `rlspaace compare spaace-tuned`")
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
    from rlspaace.analysis import operating_point as op

    plant = build_plant(s)
    point = op.operating_point(plant)
    findings = op.feasibility(point, plant)
    return {"findings": findings, "verdict": op.verdict(findings), "dict": op.as_dict(point, findings),
            "text": op.format_text(point, findings)}


def start_warnings(s: Scenario) -> list[str]:
    """One line per feasibility finding of the scenario's start (train/evaluate/simulate print them)."""
    from rlspaace.analysis import operating_point as op

    return [f"{f.level}: {f.message}" for f in op.check_start(build_plant(s))]


def parallel_notes(s: Scenario, workers: int | None) -> list[str]:
    """Notes on parallel training with `workers` local workers (train prints them)."""
    from rlspaace.workflows import parallel

    note = parallel.round_size_note(s.training.round_episodes, workers)
    return [note] if note else []


# -- benchmarks, tuning, plots -----------------------------------------------------------------
# the grid lives with the tuner (rlspaace.workflows.tuning); these names are kept for callers
from rlspaace.workflows.tuning import GRID_M as SPAACE_GRID_M  # noqa: E402
from rlspaace.workflows.tuning import GRID_T_PRED_S as SPAACE_GRID_T_PRED_S  # noqa: E402


@preflight.holding_results_lock("rlspaace tune spaace")
def tune_spaace(s: Scenario, *, results_dir: Path, progress=None, n_events: int = 8) -> dict:
    """Grid search of SPAACE's m and t_pred on the TRAINING distribution (never the
    evaluation events), per paradigm present; stores the record for `compare spaace-tuned`.
    `progress(done, total)` after each grid point."""
    from rlspaace.workflows.tuning import grid_search, summary_rows

    record = grid_search(s, n_events=n_events, progress=progress)
    out = store.write_tuning(results_dir, s.name, record)
    return {"best": record["best"], "best_by_paradigm": record["best_by_paradigm"], "file": str(out),
            "summary": summary_rows(record, s),
            "scenario_setting": {"m": s.controllers.spaace.m, "t_pred_s": s.controllers.spaace.t_pred_s}}


def plot(results_file: Path, *, out_dir: Path, fmt: str = "png", span_s: float | None = None) -> list[Path]:
    """Every figure of a result file (rlspaace.report.plots), as PNG at 300 dpi or PDF."""
    from rlspaace.report import plots

    return plots.plot_file(Path(results_file), Path(out_dir), fmt=fmt, span_s=span_s)


def migrate(path: Path, *, in_place: bool) -> tuple[str, list[str]]:
    """Format-2 text of a scenario file (rewritten in place if asked) and the changes made."""
    from rlspaace.scenario.migrate import migrate_file

    return migrate_file(Path(path), in_place=in_place)
