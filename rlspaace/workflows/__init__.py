"""The workflows the CLI calls, one per command of one scenario: train, evaluate, compare,
simulate, tune spaace, plot, steady-state, migrate. Each takes a validated Scenario, calls
the library (rlspaace.sim) and writes results through rlspaace.store; the CLI only parses
and prints. Commands of several runs (seeds, sweeps, reproduce, bench) are rlspaace.studies.
"""

from __future__ import annotations

import time
from pathlib import Path

from rlspaace import store
from rlspaace.engine.simulate import SIGNAL_UNITS, SIGNALS
from rlspaace.errors import UserError
from rlspaace.scenario.load import load_scenario
from rlspaace.scenario.schema import Scenario
from rlspaace.sim import library as api
from rlspaace.sim.build import build_plant
from rlspaace.sim.controllers import CONTROLLERS, canonical
from rlspaace.sim.controllers import controller as entry_of
from rlspaace.sim.runner import Runner
from rlspaace.store import provenance
from rlspaace.workflows import preflight, streaming, training


# -- scenario ------------------------------------------------------------------------------
def resolve_scenario(path: Path | None, results_dir: Path) -> tuple[Scenario, str | None]:
    """The named scenario, else the one recorded by the last `train`; (scenario, a note
    naming the file when it came from the record)."""
    if path is not None:
        return load_scenario(path), None
    last = store.read_last_scenario(results_dir)
    # a file changed since training is the stale-results rule, which loading the training
    # file applies (rlspaace.sim.table_fit.check_stale): one rule, one message
    return load_scenario(Path(last.scenario_path)), f"scenario: {last.scenario_path} (trained last)"


def last_results_file(results_dir: Path) -> Path:
    """The result file of the last `train` (results/last_scenario)."""
    return Path(store.read_last_scenario(results_dir).results_file)


# -- training --------------------------------------------------------------------------------
#: agents of `rlspaace train --agent`: the tabular trainer, or a deep-RL baseline ([deep])
DEEP_AGENTS = tuple(store.DEEP_AGENTS)
AGENTS = ("rl-spaace",) + DEEP_AGENTS


def train(
    s: Scenario,
    *,
    results_dir: Path,
    agent: str = "rl-spaace",
    max_episodes: int | None = None,
    timesteps: int | None = None,
    progress=None,
    workers: int | None = None,
    scheduler: str | None = None,
    resume: bool = False,
    processes: bool = False,
) -> Path:
    """`rlspaace train`: RL-SPAACE's Algorithm 1 with checkpoints, --resume and rounds spread
    over `workers` threads, or Dask processes with `processes` or a `scheduler`
    (rlspaace.workflows.training), or with `agent` dqn / ppo / sac an SB3 agent on
    rlspaace/Setpoint-v0 (rlspaace.workflows.deep); the training file."""
    agent = agent.strip().lower()
    if agent in DEEP_AGENTS:
        given = [
            o
            for o, v in (
                ("--max-episodes", max_episodes),
                ("--workers", workers),
                ("--scheduler", scheduler),
                ("--resume", resume or None),
                ("--processes", processes or None),
            )
            if v is not None
        ]
        if given:
            raise UserError(
                f"{', '.join(given)}: options of the tabular RL-SPAACE trainer, not of --agent {agent} "
                "(it takes --timesteps and --seed)"
            )
        from rlspaace.workflows import deep  # SB3 and torch only for this agent

        return deep.train_agent(s, agent, results_dir=results_dir, timesteps=timesteps, progress=progress)
    if agent != "rl-spaace" and agent not in entry_of("rl-spaace").aliases:
        raise UserError(f"unknown agent {agent!r} (agents: {', '.join(AGENTS)})")
    if timesteps is not None:
        raise UserError("--timesteps is an option of --agent dqn|ppo|sac; RL-SPAACE trains --max-episodes episodes")
    return training.train(
        s,
        results_dir=results_dir,
        max_episodes=max_episodes,
        progress=progress,
        workers=workers,
        scheduler=scheduler,
        resume=resume,
        processes=processes,
    )


# -- evaluation ------------------------------------------------------------------------------
def run_record(name: str, trace) -> store.RunRecord:
    """The stored record of a run: every recorded signal of every inverter, and its error x_sp - x."""
    sig = {}
    for inv in trace.inverter_names:
        for nm, un in zip(SIGNALS, SIGNAL_UNITS):
            sig[f"{inv}/{nm}"] = store.Signal(trace.signal(inv, nm), un)
        sig[f"{inv}/error"] = store.Signal(trace.signal(inv, "x_sp") - trace.signal(inv, "x"), "pu", "x_sp - x")
    return store.RunRecord(name=name, time_s=trace.t_s, signals=sig, attrs={"wall_s": trace.wall_s})


@preflight.holding_results_lock("rlspaace evaluate")
def evaluate(
    s: Scenario, *, results_dir: Path, controllers: list[str], progress=None, allow_stale: bool = False, warn=None
) -> list[dict]:
    """Run the scenario's events with each controller; write the evaluation file; metric rows.
    `allow_stale`/`warn`: the stale-results rule of api.load_tables."""
    t0 = time.time()
    rows, runs = [], []
    tables = (
        api.load_tables(s, results_dir, allow_stale=allow_stale, warn=warn)
        if any(entry_of(c).needs_tables for c in controllers)
        else None
    )
    if streaming.needs_streaming(s):  # above the memory limit: the runs stream to the file
        return streaming.evaluate(
            s,
            controllers=controllers,
            tables=tables,
            t0=t0,
            progress=progress,
            out=store.evaluation_file(results_dir, s.name),
        )
    runner = Runner(s)
    for c in [c for c in CONTROLLERS if c in controllers]:
        entry = entry_of(c)
        if not entry.available(s):
            continue
        if entry.needs_tuning:  # one run per tuned setting its events need (rlspaace.workflows.tuning)
            from rlspaace.workflows.tuning import tuned_rows

            tuned, traces = tuned_rows(s, results_dir, runner=runner)
            rows.extend(tuned)
            for name, trace, setting in traces:  # the setting tells plots which events a run is for
                runs.append(run_record(name, trace))
                runs[-1].attrs.update({"spaace_m": setting["m"], "spaace_t_pred_s": setting["t_pred_s"]})
            continue
        trace = api.run_scenario(s, c, tables if entry.needs_tables else None, runner=runner)
        runs.append(run_record(c, trace))
        rows.extend(runner.metrics(s.evaluation_run(), trace, c))
        if progress is not None:
            progress({"controller": c, "wall_s": round(trace.wall_s, 3)})
    if "rl-spaace" in controllers:  # trained deep-RL agents sit beside RL-SPAACE (issue 12)
        for c, trace in _deep_traces(s, results_dir, runner, progress):
            runs.append(run_record(c, trace))
            rows.extend(runner.metrics(s.evaluation_run(), trace, c))
    out = store.evaluation_file(results_dir, s.name)
    store.save_results(
        out,
        provenance=provenance.from_scenario(s, command="evaluate", wall_time_start_s=t0),
        kind="evaluation",
        runs=runs,
        metrics=rows,
    )
    return rows


def compare(
    s: Scenario,
    names: list[str],
    *,
    results_dir: Path,
    only: bool = False,
    progress=None,
    allow_stale: bool = False,
    warn=None,
) -> list[dict]:
    """`rlspaace compare`: RL-SPAACE (unless `only`) and the named controllers (any spelling
    of rlspaace.sim.controllers) on the scenario's events; refused before any run when the
    scenario lacks a controller's settings or spaace-tuned has no tuning record."""
    names = [canonical(n) for n in names]
    if not only and "rl-spaace" not in names:
        names = ["rl-spaace"] + names
    names = list(dict.fromkeys(names))
    for n in names:
        entry = entry_of(n)
        if not entry.available(s):
            raise UserError(
                f"scenario {s.name!r} has no {entry.display_name} settings (controllers.{entry.settings} is null)"
            )
        if entry.needs_tuning:  # before any run: NotTuned says how to tune
            store.read_tuning(results_dir, s.name)
    return evaluate(
        s, results_dir=results_dir, controllers=names, progress=progress, allow_stale=allow_stale, warn=warn
    )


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


@preflight.holding_results_lock("rlspaace simulate")
def simulate(
    s: Scenario, *, controller: str, results_dir: Path, output: Path | None = None, allow_stale: bool = False, warn=None
) -> tuple[Path, list[dict]]:
    """One run of the scenario's events with `controller`; (result file, metric rows)."""
    entry = entry_of(controller)
    if entry.needs_tuning:  # one setting per paradigm: several runs, not one
        raise UserError(
            f"simulate runs one controller setting; {entry.name} has one per paradigm: "
            f"use `rlspaace compare {entry.name}`"
        )
    t0 = time.time()
    tables = api.load_tables(s, results_dir, allow_stale=allow_stale, warn=warn) if entry.needs_tables else None
    if streaming.needs_streaming(s):  # above the memory limit: the run streams to the file
        out = Path(output) if output is not None else store.simulation_file(results_dir, s.name, controller)
        return out, streaming.simulate(s, controller=controller, tables=tables, out=out, t0=t0)
    trace = api.run_scenario(s, controller, tables)
    rows = api.trace_metrics(s, trace, controller)
    out = Path(output) if output is not None else store.simulation_file(results_dir, s.name, controller)
    store.save_results(
        out,
        provenance=provenance.from_scenario(s, command=f"simulate {controller}", wall_time_start_s=t0),
        kind="simulation",
        runs=[run_record(controller, trace)],
        metrics=rows,
    )
    return out, rows


# -- operating point ---------------------------------------------------------------------------
def steady_state(s: Scenario, all_targets: bool = False) -> dict:
    """The initial operating point of the scenario's plant and its feasibility findings:
    {"text": tables, "dict": JSON-ready, "findings": [...], "verdict": ok/warning/infeasible};
    with `all_targets` also every operating point the scenario commands (rlspaace.sim.targets):
    its findings join "findings" and "verdict", the points are "dict"["targets"]."""
    from rlspaace.analysis import operating_point as op
    from rlspaace.sim import targets

    plant = build_plant(s)
    point = op.operating_point(plant)
    findings = op.feasibility(point, plant)
    out = {"dict": op.as_dict(point, findings), "text": op.format_text(point, findings)}
    if all_targets:
        points = targets.check_targets(s)
        findings = findings + [f for p in points for f in p.findings]
        out["dict"]["targets"] = targets.targets_as_dict(points)
        out["dict"]["targets_verdict"] = op.verdict([f for p in points for f in p.findings])
        out["text"] += "\n\n" + targets.format_targets(points)
    return {"findings": findings, "verdict": op.verdict(findings), **out}


def start_warnings(s: Scenario, training: bool = False) -> list[str]:
    """One line per feasibility finding of the scenario's start and of the operating points
    its events command (with `training`, also its training distributions' extremes); train,
    evaluate and simulate print them before any work."""
    from rlspaace.analysis import operating_point as op
    from rlspaace.sim import targets

    found = op.check_start(build_plant(s)) + targets.target_findings(s, distributions=training)
    return [f"{f.level}: {f.message}" for f in found]


def parallel_notes(s: Scenario, workers: int | None, processes: bool = True) -> list[str]:
    """Notes on parallel training with `workers` local workers, processes or threads (train
    prints them). Threads exchange nothing per round: even rounds of 4 gain on 2 threads
    (docs/scaling.md), so they get no round-size note."""
    from rlspaace.workflows import parallel

    note = parallel.round_size_note(s.training.round_episodes, workers) if processes else None
    return [note] if note else []


# -- benchmarks, tuning, plots -----------------------------------------------------------------
@preflight.holding_results_lock("rlspaace tune spaace")
def tune_spaace(s: Scenario, *, results_dir: Path, progress=None, n_events: int = 8) -> dict:
    """Grid search of SPAACE's m and t_pred on the TRAINING distribution (never the
    evaluation events), per paradigm present; stores the record for `compare spaace-tuned`.
    `progress(done, total)` after each grid point."""
    from rlspaace.workflows.tuning import grid_search, summary_rows

    record = grid_search(s, n_events=n_events, progress=progress)
    out = store.write_tuning(results_dir, s.name, record)
    return {
        "best": record["best"],
        "best_by_paradigm": record["best_by_paradigm"],
        "file": str(out),
        "summary": summary_rows(record, s),
        "scenario_setting": {"m": s.controllers.spaace.m, "t_pred_s": s.controllers.spaace.t_pred_s},
    }


def plot(results_file: Path, *, out_dir: Path, fmt: str = "png", span_s: float | None = None) -> list[Path]:
    """Every figure of a result file (rlspaace.report.plots), as PNG at 300 dpi or PDF; for a
    directory, the learning curves of the deep-RL policies below it."""
    from rlspaace.report import plots

    if Path(results_file).is_dir():
        return plots.plot_deep_curves(Path(results_file), Path(out_dir), fmt=fmt)
    return plots.plot_file(Path(results_file), Path(out_dir), fmt=fmt, span_s=span_s)


def migrate(path: Path, *, in_place: bool) -> tuple[str, list[str]]:
    """Format-2 text of a scenario file (rewritten in place if asked) and the changes made."""
    from rlspaace.scenario.migrate import migrate_file

    new, notes = migrate_file(Path(path))
    if in_place and notes:
        store.write_text(path, new)  # atomic: an immutable or full location is exit 2, the file intact
        load_scenario(path)
    return new, notes


def tune_deep(s: Scenario, *, agent: str, n_trials: int, timesteps: int, progress=None) -> dict:
    """`rlspaace tune deep`: optuna over a deep agent's hyperparameters (rlspaace.workflows.deep)."""
    from rlspaace.workflows import deep

    deep._model_class(agent)
    return deep.tune_agent(s, agent, n_trials=n_trials, timesteps=timesteps, progress=progress)
