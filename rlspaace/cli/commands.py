"""Command line: parse, call, print. No logic lives here.

Exit codes: 0 success; 2 user error (bad file or value, missing trained agent; printed as
``error: <message>`` on stderr, no traceback); 130 interrupted (Ctrl-C or SIGTERM; the message
says what finished work was kept); 3 a Dask worker or scheduler lost; 1 anything else (a
bug: traceback shown).

Every command calls one function: of :mod:`rlspaace.workflows` (one scenario's train,
evaluate, compare, simulate, tune, plot, steady-state, migrate), of :mod:`rlspaace.studies`
(several runs: seeds, random-event evaluation, sweeps, reproduce, bench) or of
:mod:`rlspaace.export`; ``progress`` callables take one dict. Those are imported by plain
import statements inside the commands, so that `rlspaace --help` and `validate` do not
load numba, Dask and matplotlib (0.1 s instead of 4 s).
"""

from __future__ import annotations

import functools
import json
import os
import signal
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any, Optional

import typer

from rlspaace import runtime
from rlspaace.errors import ClusterError, DivergenceError, Interrupted, UserError

DEFAULT_RESULTS = os.environ.get("RLSPAACE_RESULTS", "results")
#: exit code of a command stopped by Ctrl-C or SIGTERM (128 + SIGINT, the shell convention)
EXIT_INTERRUPTED = 130
#: exit code of a run whose Dask worker or scheduler failed (finished rounds kept in a checkpoint)
EXIT_CLUSTER = 3


app = typer.Typer(
    name="rlspaace",
    help="RL-SPAACE: learn and compare supplementary controllers that shape inverter transients.",
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
)
tune_app = typer.Typer(help="Tune controller settings on a scenario.", no_args_is_help=True)
app.add_typer(tune_app, name="tune")


# --------------------------------------------------------------------------------------
# helpers
# --------------------------------------------------------------------------------------


def _handles_user_errors(fn: Callable) -> Callable:
    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        try:
            return fn(*args, **kwargs)
        except UserError as exc:
            typer.echo(f"error: {exc}", err=True)
            raise typer.Exit(2) from None
        except DivergenceError as exc:
            # the scenario's plant (gains, limits, time step) blew up: the user's to fix
            typer.echo(f"error: {exc}", err=True)
            raise typer.Exit(2) from None
        except Interrupted as exc:
            typer.echo(f"interrupted: {exc}", err=True)
            raise typer.Exit(EXIT_INTERRUPTED) from None
        except ClusterError as exc:
            # not the user's input and not a bug here: a worker or the scheduler went away
            typer.echo(f"error: {exc}", err=True)
            raise typer.Exit(EXIT_CLUSTER) from None
        except KeyboardInterrupt:
            typer.echo("interrupted: nothing finished was left to keep", err=True)
            raise typer.Exit(EXIT_INTERRUPTED) from None

    return wrapper


_NOTED: list[bool] = []


def _note_compiling() -> None:
    """Say once per process that the kernels compile now (a cold cache: ~30-60 s, once);
    called by the commands that run the numba kernels."""
    if not _NOTED and runtime.numba_cache_cold():
        _NOTED.append(True)
        typer.echo(
            f"compiling (once): the EMT kernels are not cached yet for this version of the sources; "
            f"cache {os.environ.get('NUMBA_CACHE_DIR')}",
            err=True,
        )


def _warn_start(s, training: bool = False) -> None:
    """The feasibility findings of the scenario's start and commanded operating points on
    stderr (the `steady-state --all-targets` verdict; `training`: with the distributions')."""
    from rlspaace import workflows

    _note_compiling()
    for line in workflows.start_warnings(s, training=training):
        typer.echo(line, err=True)


def parse_controller(name: str) -> str:
    """Canonical controller name (rlspaace.sim.controllers); a UserError with a suggestion
    for a misspelt one."""
    from rlspaace.sim.controllers import canonical

    return canonical(name)


def _load(path: Path):
    from rlspaace.scenario import load_scenario

    return load_scenario(path)


def _resolve_scenario(path: Optional[Path], results_dir: Path):
    """The named scenario, else the one recorded by the last `train` (said on stderr)."""
    from rlspaace import workflows

    scenario, note = workflows.resolve_scenario(path, results_dir)
    if note:
        typer.echo(note, err=True)
    return scenario


def _progress(info: dict) -> None:
    """One line per progress report on stderr."""
    from rlspaace.cli.progress import progress_line

    typer.echo(progress_line(info), err=True)


def _print_rows(rows: list[dict], as_json: bool) -> None:
    from rlspaace.report.tables import format_json, format_table

    typer.echo(format_json(rows) if as_json else format_table(rows))


ResultsDir = typer.Option(Path(DEFAULT_RESULTS), "--results-dir", help="directory of result files")
AllowStale = typer.Option(
    False,
    "--allow-stale",
    help="use a training file trained on another text of the "
    "scenario (another case or seed under the same name): a warning instead of exit 2",
)


def _warn(message: str) -> None:
    typer.echo(f"warning: {message}", err=True)


#: where every column of the metric tables is defined (shown in the commands' --help)
COLUMNS_HELP = (
    "Columns (docs/metrics.md): peak % is the paper's peak overshoot/undershoot; over/under % the "
    "worst excursion past the target after the first crossing; rebound % the worst excursion after "
    "first entering the settle band; "
    "S_e the paper's error sum; violations the separate excursions beyond the limit band past the "
    "target; t_peak_s (JSON) is counted from the event."
)


def _with_bar(label: str, verbose: bool, call: Callable):
    """`call(bar)` with a progress bar on stderr (every report as a line with -v)."""
    from rlspaace.cli.progress import ProgressBar

    with ProgressBar(label, verbose=verbose, echo=lambda text: typer.echo(text, err=True)) as bar:
        return call(bar)


def _after_training(s, out: Path, results_dir: Path, max_episodes, seeds, verbose: bool, scale: dict) -> None:
    """The training summary, and with --seeds K the other seeds (side by side on the
    cluster of `scale`'s --workers / --scheduler) and their spread."""
    from rlspaace.studies import seeds as R

    summary = R.training_summary(s, out)
    if summary is not None:
        typer.echo(R.format_training_summary(summary), err=True)
    if seeds is not None and seeds > 1:
        study = _with_bar(
            f"seeds {s.seed + 1}..{s.seed + seeds - 1}",
            verbose,
            lambda bar: R.seed_study(
                s,
                seeds,
                results_dir=results_dir,
                trained_file=out,
                max_episodes=max_episodes,
                progress=lambda seed, info: bar.episode({"seed": seed, **info}),
                workers=scale.get("workers"),
                scheduler=scale.get("scheduler"),
            ),
        )
        typer.echo(R.format_seed_spread(study["spread"]))


def _train_seeds_side_by_side(s, results_dir: Path, max_episodes, seeds: int, verbose: bool, scale: dict) -> None:
    """--seeds K on a cluster: every seed a task at once, then the summary and the spread."""
    from rlspaace.studies import seeds as R

    out, study = _with_bar(
        f"seeds {s.seed}..{s.seed + seeds - 1}",
        verbose,
        lambda bar: R.seeds_side_by_side(
            s,
            seeds,
            results_dir=results_dir,
            max_episodes=max_episodes,
            progress=lambda seed, info: bar.episode({"seed": seed, **info}),
            **scale,
        ),
    )
    typer.echo(f"trained: {out}")
    summary = R.training_summary(s, out)
    if summary is not None:
        typer.echo(R.format_training_summary(summary), err=True)
    typer.echo(R.format_seed_spread(study["spread"]))


def _scale_options(
    workers: Optional[int], scheduler: Optional[str], resume: bool = False, processes: bool = True
) -> dict:
    """The keyword arguments of --workers / --scheduler / --resume that were given, checked
    before any command writes. `processes`: the local workers will be Dask processes (each
    charged its memory, their fork server started now), else threads of this process."""
    from rlspaace.workflows.parallel import check_scale, start_worker_server

    if workers is not None and scheduler is not None:
        raise UserError("--workers and --scheduler exclude each other: a scheduler's cluster has its own workers")
    check_scale(workers, scheduler, processes=processes)
    if processes and scheduler is None and workers is not None and workers > 1:
        start_worker_server(from_here=True)  # a fork of this process: its imports are done
    out: dict[str, Any] = {}
    if workers is not None:
        out["workers"] = workers
    if scheduler is not None:
        out["scheduler"] = scheduler
    if resume:
        out["resume"] = True
    return out


# --------------------------------------------------------------------------------------
# commands
# --------------------------------------------------------------------------------------


@app.command()
@_handles_user_errors
def validate(
    scenario: Path = typer.Argument(..., help="scenario YAML file"),
    dump: bool = typer.Option(False, "--dump", help="print the validated scenario with all defaults as JSON"),
) -> None:
    """Check a scenario file and summarise it."""
    s = _load(scenario)
    if dump:
        typer.echo(s.model_dump_json(by_alias=True, indent=2))
        return
    sim = s.simulation
    invs = ", ".join(f"{i.name} ({i.mode}, bus {i.bus}, {i.rating_mva:g} MVA)" for i in s.inverters)
    typer.echo(f"ok: {scenario}  name {s.name}  sha256 {s.source_sha256[:12]}")
    typer.echo(f"  inverters: {invs}")
    typer.echo(
        f"  dt {sim.dt_s * 1e6:g} us, comm {sim.comm_interval_s * 1e6:g} us, t_end {sim.t_end_s:g} s, "
        f"{len(s.events)} event(s), {len(s.training.distributions)} training distribution(s)"
    )


@app.command()
@_handles_user_errors
def schema(
    output: Optional[Path] = typer.Option(None, "--output", "-o", help="write to this file instead of stdout"),
    markdown: bool = typer.Option(
        False, "--markdown", help="the Markdown reference of docs/scenario_format.md instead"
    ),
) -> None:
    """Print the JSON Schema of the scenario format (for editor completion), or its Markdown reference."""
    from rlspaace.scenario.load import scenario_json_schema_text
    from rlspaace.scenario.reference import markdown_reference

    text = markdown_reference().rstrip("\n") if markdown else scenario_json_schema_text()
    if output is None:
        typer.echo(text)
    else:
        from rlspaace.store import write_text

        write_text(output, text + "\n")
        typer.echo(f"wrote {output}", err=True)


@app.command()
@_handles_user_errors
def train(
    scenario: Path = typer.Argument(..., help="scenario YAML file"),
    results_dir: Path = ResultsDir,
    max_episodes: Optional[int] = typer.Option(None, "--max-episodes", min=1, help="override the episode budget"),
    seed: Optional[int] = typer.Option(
        None, "--seed", min=0, help="override the scenario's seed (recorded in the training file's provenance)"
    ),
    seeds: Optional[int] = typer.Option(
        None,
        "--seeds",
        min=1,
        help="train K seeds (seed, seed+1, ...) side by side "
        "under results/<name>/seeds/<seed>/ and report their spread and outliers",
    ),
    verbose: bool = typer.Option(False, "--verbose", "-v", help="one line per episode instead of a progress bar"),
    agent: str = typer.Option(
        "rl-spaace", "--agent", help="rl-spaace (tabular RTDP), or dqn / ppo / sac (the \\[deep] extra)"
    ),
    timesteps: Optional[int] = typer.Option(None, "--timesteps", min=1, help="dqn/ppo/sac: environment steps to train"),
    workers: Optional[int] = typer.Option(
        None,
        "--workers",
        min=1,
        help="play each round's episodes on this many threads of this process (with --processes, or for "
        "--seeds K, on this process and a local Dask cluster of the rest); same tables for any number",
    ),
    scheduler: Optional[str] = typer.Option(
        None,
        "--scheduler",
        help="address of a running Dask scheduler (tcp://host:8786) to use instead of a local cluster",
    ),
    resume: bool = typer.Option(False, "--resume", help="continue from the run's last checkpoint"),
    processes: bool = typer.Option(
        False,
        "--processes",
        help="with --workers N: a local Dask cluster's processes instead of threads (threads share one "
        "interpreter and gain at most ~2x whatever N; docs/scaling.md)",
    ),
) -> None:
    """Learn RL-SPAACE policies for the scenario's supervised inverters; ends with a summary."""
    from rlspaace import workflows
    from rlspaace.sim.library import with_seed
    from rlspaace.workflows.parallel import wants_cluster

    s = _load(scenario)
    if seed is not None:
        s = with_seed(s, seed)
    if agent.strip().lower() in workflows.DEEP_AGENTS:  # one line per report, no bar
        if seeds is not None:
            raise UserError(f"--seeds: an option of the tabular RL-SPAACE trainer, not of --agent {agent}")
        _warn_start(s, training=True)
        out = workflows.train(
            s,
            results_dir=results_dir,
            agent=agent,
            max_episodes=max_episodes,
            timesteps=timesteps,
            progress=_progress,
            workers=workers,
            scheduler=scheduler,
            resume=resume,
            processes=processes,
        )
        typer.echo(f"trained: {out}")
        return
    if seeds is not None:
        from rlspaace.studies.seeds import check_seed_count

        check_seed_count(s.seed, seeds)  # before the first episode, not at the last seed's table
    _warn_start(s, training=True)
    if processes and (workers is None or workers < 2):
        raise UserError("--processes: an option of --workers N with N > 1 (the kind of the local workers)")
    several = seeds is not None and seeds > 1  # seeds side by side run on a Dask cluster
    scale = _scale_options(workers, scheduler, resume, processes=processes or several)
    if several and not resume and wants_cluster(workers, scheduler):
        _train_seeds_side_by_side(s, results_dir, max_episodes, seeds, verbose, scale)
        return
    for line in workflows.parallel_notes(s, workers, processes):
        typer.echo(line, err=True)
    out = Path(
        _with_bar(
            "training",
            verbose,
            lambda bar: workflows.train(
                s,
                results_dir=results_dir,
                agent=agent,
                max_episodes=max_episodes,
                timesteps=timesteps,
                progress=bar.episode,
                processes=processes,
                **scale,
            ),
        )
    )
    typer.echo(f"trained: {out}")  # the library wrote results/last_scenario (rlspaace.workflows.training)
    _after_training(s, out, results_dir, max_episodes, seeds, verbose, scale)


@app.command(epilog=COLUMNS_HELP)
@_handles_user_errors
def evaluate(
    scenario: Optional[Path] = typer.Argument(None, help="scenario YAML file (default: the one trained last)"),
    results_dir: Path = ResultsDir,
    as_json: bool = typer.Option(False, "--json", help="print a JSON list instead of a table"),
    allow_stale: bool = AllowStale,
    random: Optional[int] = typer.Option(
        None,
        "--random",
        min=1,
        help="instead: every controller on N events drawn from the training distribution (mean, std, max, worst event)",
    ),
    events_seed: Optional[int] = typer.Option(
        None,
        "--events-seed",
        min=0,
        help="generator of the --random events (default: the training seed + 1000003; never the training seed)",
    ),
    old_seed: Optional[int] = typer.Option(
        None, "--seed", min=0, hidden=True, help="deprecated spelling of --events-seed"
    ),
    verbose: bool = typer.Option(False, "--verbose", "-v", help="one line per run instead of a progress bar"),
) -> None:
    """Run the learned RL-SPAACE policy on the scenario's events and report metrics."""
    from rlspaace import workflows
    from rlspaace.studies import seeds as R

    if old_seed is not None:  # `train --seed` is the training seed; here it never was
        if events_seed is not None:
            raise UserError("--seed is the old spelling of --events-seed; give one of them")
        typer.echo(
            "warning: evaluate --seed is deprecated: it is the --random events' generator, now "
            "--events-seed (train --seed stays the training seed)",
            err=True,
        )
        events_seed = old_seed
    random_seed = events_seed
    if random_seed is not None and random is None:
        raise UserError("--events-seed chooses the generator of --random events; give --random N too")
    s = _resolve_scenario(scenario, results_dir)
    _warn_start(s)
    if random is not None:
        res = _with_bar(
            "random events",
            verbose,
            lambda bar: R.evaluate_random(
                s, results_dir=results_dir, n=random, seed=random_seed, progress=bar.step, **_stale_kwargs(allow_stale)
            ),
        )
        typer.echo(json.dumps(res, indent=2, default=str) if as_json else R.format_random_evaluation(res))
        return
    rows = workflows.evaluate(
        s, results_dir=results_dir, controllers=["rl-spaace"], progress=_progress, **_stale_kwargs(allow_stale)
    )
    _print_rows(list(rows), as_json)


@app.command(epilog=COLUMNS_HELP)
@_handles_user_errors
def compare(
    controllers: list[str] = typer.Argument(
        ..., help="controllers besides rl-spaace: baseline, spaace, spaace-tuned (after `rlspaace tune spaace`)"
    ),
    scenario: Optional[Path] = typer.Option(None, "--scenario", "-s", help="scenario (default: trained last)"),
    only: bool = typer.Option(False, "--only", help="compare only the named controllers (no rl-spaace)"),
    results_dir: Path = ResultsDir,
    as_json: bool = typer.Option(False, "--json", help="print a JSON list instead of a table"),
    allow_stale: bool = AllowStale,
) -> None:
    """Compare RL-SPAACE with other controllers on the scenario's events."""
    from rlspaace import workflows

    names = [parse_controller(c) for c in controllers]  # a misspelt name before anything is loaded
    s = _resolve_scenario(scenario, results_dir)
    _warn_start(s)
    rows = workflows.compare(
        s, names, results_dir=results_dir, only=only, progress=_progress, **_stale_kwargs(allow_stale)
    )
    _print_rows(list(rows), as_json)


@app.command(epilog=COLUMNS_HELP)
@_handles_user_errors
def simulate(
    scenario: Path = typer.Argument(..., help="scenario YAML file"),
    controller: str = typer.Option("baseline", "--controller", "-c", help="baseline, spaace or rl-spaace"),
    output: Optional[Path] = typer.Option(None, "--output", "-o", help="result file (default under results/)"),
    results_dir: Path = ResultsDir,
    as_json: bool = typer.Option(False, "--json", help="print a JSON list instead of a table"),
    allow_stale: bool = AllowStale,
) -> None:
    """Simulate the scenario's events once with one controller, store the waveforms, print the metrics."""
    from rlspaace import workflows

    name = parse_controller(controller)
    s = _load(scenario)
    _warn_start(s)
    out, rows = workflows.simulate(
        s, controller=name, results_dir=results_dir, output=output, **_stale_kwargs(allow_stale)
    )
    _print_rows(list(rows), as_json)
    typer.echo(f"wrote {out}", err=True)


@app.command()
@_handles_user_errors
def plot(
    results_file: Optional[Path] = typer.Argument(
        None,
        help="HDF5 result file (default: last trained), or a "
        "directory: the learning curves of the deep-RL policies below it",
    ),
    out_dir: Optional[Path] = typer.Option(None, "--out", help="directory for the figures"),
    results_dir: Path = ResultsDir,
    fmt: str = typer.Option("png", "--format", help="png (300 dpi) or pdf (vector)"),
    span_ms: Optional[float] = typer.Option(
        None,
        "--span-ms",
        help="time shown after each event (default: until the last controller settles, plus a margin)",
    ),
) -> None:
    """Plot event responses (every controller overlaid), decision matrices and training curves."""
    from rlspaace import workflows

    if results_file is None:
        results_file = workflows.last_results_file(results_dir)
    if not results_file.exists():
        raise UserError(f"{results_file}: no such result file")
    default_out = results_file / "figures" if results_file.is_dir() else results_file.parent / "figures"
    for p in workflows.plot(
        results_file,
        out_dir=out_dir or default_out,
        fmt=fmt.lower(),
        span_s=None if span_ms is None else span_ms * 1e-3,
    ):
        typer.echo(str(p))


@app.command()
@_handles_user_errors
def bench(
    scenario: Optional[Path] = typer.Argument(None, help="scenario to time (default: the engine's own)"),
    n_steps: int = typer.Option(20000, "--steps", min=1, help="EMT steps to time"),
    as_json: bool = typer.Option(False, "--json", help="print JSON"),
    only: Optional[list[str]] = typer.Option(
        None, "--only", help="benchmark groups to run: engine, scaling, training, env, parallel (default: all)"
    ),
) -> None:
    """Time the EMT engine: us per step, real-time factor, decisions per second."""
    from rlspaace.studies import bench as benchmarks

    groups = tuple(only) if only else benchmarks.GROUPS
    bad = sorted(set(groups) - set(benchmarks.GROUPS))
    if bad:
        raise UserError(f"--only {', '.join(bad)}: expected one of {', '.join(benchmarks.GROUPS)}")
    s = _load(scenario) if scenario is not None else None
    _note_compiling()
    rows: list[dict[str, Any]] = list(benchmarks.bench(scenario=s, n_steps=n_steps, only=groups))
    if as_json:
        typer.echo(json.dumps(rows, indent=2, default=str))
    else:
        for row in rows:
            typer.echo("  ".join(f"{k} {v:.4g}" if isinstance(v, float) else f"{k} {v}" for k, v in row.items()))


@tune_app.command("spaace")
@_handles_user_errors
def tune_spaace(
    scenario: Path = typer.Argument(..., help="scenario YAML file"),
    results_dir: Path = ResultsDir,
    as_json: bool = typer.Option(False, "--json", help="print the result as JSON instead of a table"),
    verbose: bool = typer.Option(False, "--verbose", "-v", help="one line per grid point instead of a progress bar"),
) -> None:
    """Grid-search SPAACE's m and t_pred per paradigm on the training distribution, never the
    evaluation events; stores the best for `compare spaace-tuned`."""
    from rlspaace import workflows
    from rlspaace.workflows.tuning import format_summary

    s = _load(scenario)
    _note_compiling()
    best = _with_bar(
        "tuning SPAACE", verbose, lambda bar: workflows.tune_spaace(s, results_dir=results_dir, progress=bar.step)
    )
    typer.echo(json.dumps(best, indent=2, default=str) if as_json else format_summary(best["summary"]))
    typer.echo(f"wrote {best['file']}", err=True)


@tune_app.command("deep")
@_handles_user_errors
def tune_deep(
    scenario: Path = typer.Argument(..., help="scenario YAML file"),
    agent: str = typer.Option(..., "--agent", help="dqn or ppo"),
    trials: int = typer.Option(4, "--trials", min=1, help="optuna trials"),
    timesteps: int = typer.Option(10_000, "--timesteps", min=1, help="env steps per trial"),
    output: Optional[Path] = typer.Option(None, "--output", "-o", help="write the record (JSON) to this file"),
) -> None:
    """Search a deep agent's hyperparameters with optuna on runs drawn from the training
    distribution (never the evaluation events); prints every trial and the best."""
    from rlspaace import workflows

    s = _load(scenario)
    _note_compiling()
    rec = workflows.tune_deep(s, agent=agent.strip().lower(), n_trials=trials, timesteps=timesteps, progress=_progress)
    text = json.dumps(rec, indent=2, default=str)
    if output is not None:
        from rlspaace.store import write_text

        write_text(output, text + "\n")
        typer.echo(f"wrote {output}", err=True)
    else:
        typer.echo(text)


@app.command()
@_handles_user_errors
def reproduce(
    results_dir: Path = ResultsDir,
    scenarios_dir: Path = typer.Option(Path("scenarios"), "--scenarios", help="directory of the case files"),
    max_episodes: Optional[int] = typer.Option(None, "--max-episodes", min=1, help="override every episode budget"),
    extra_seeds: Optional[int] = typer.Option(
        None,
        "--extra-seeds",
        min=0,
        help="retrain RL-SPAACE with this many other seeds and report the spread "
        "(default 2, rlspaace.studies.reproduce.N_EXTRA_SEEDS)",
    ),
    workers: Optional[int] = typer.Option(
        None, "--workers", min=1, help="run the cases side by side on a local Dask cluster of this many processes"
    ),
    scheduler: Optional[str] = typer.Option(None, "--scheduler", help="address of a running Dask scheduler"),
    round_sizes: Optional[str] = typer.Option(
        None,
        "--round-sizes",
        help="also train every case at these training.round_episodes (e.g. 4,16,64) with --round-seeds seeds "
        "and report the spread per round size",
    ),
    round_seed: Optional[int] = typer.Option(
        None, "--round-seed", min=0, help="first seed of --round-sizes (default 101, rlspaace.studies.reproduce)"
    ),
    round_seeds: Optional[int] = typer.Option(None, "--round-seeds", min=1, help="seeds per round size (default 5)"),
) -> None:
    """Train, tune, evaluate and report all five case studies (results/report.md)."""
    from rlspaace.studies import reproduce as reproduction

    sizes = None
    if round_sizes is not None:
        try:
            sizes = [int(v) for v in round_sizes.split(",")]
        except ValueError:
            raise UserError(
                f"--round-sizes {round_sizes!r}: expected integers separated by commas, e.g. 4,16,64"
            ) from None
    out = reproduction.reproduce_all(
        scenarios_dir=scenarios_dir,
        results_dir=results_dir,
        max_episodes=max_episodes,
        progress=_progress,
        extra_seeds=extra_seeds,
        round_sizes=sizes,
        **{k: v for k, v in (("round_seed", round_seed), ("round_seeds", round_seeds)) if v is not None},
        **_scale_options(workers, scheduler),
    )
    typer.echo(f"report: {out}")


@app.command()
@_handles_user_errors
def sweep(
    scenario: Path = typer.Argument(..., help="scenario YAML file (the base of every point)"),
    param: list[str] = typer.Option(
        ...,
        "--param",
        help="PATH=V1,V2,...: a dotted path into the scenario "
        "(simulation.comm_interval_s, inverters.0.grid_following.current_kp_pu)",
    ),
    seeds: int = typer.Option(1, "--seeds", min=1, help="seeds per point: the scenario's seed, seed + 1, ..."),
    controllers: list[str] = typer.Option(
        ["baseline", "spaace", "rl-spaace"], "--controllers", "-c", help="controllers to evaluate at every point"
    ),
    out: Optional[Path] = typer.Option(None, "--out", help="sweep folder (default results/sweep-<name>)"),
    max_episodes: Optional[int] = typer.Option(None, "--max-episodes", min=1, help="override the episode budget"),
    metric: str = typer.Option("peak_excursion_pct", "--metric", help="metric column to plot"),
    workers: Optional[int] = typer.Option(
        None,
        "--workers",
        min=1,
        help="run the points on this many processes: this one and a local Dask cluster of the rest",
    ),
    scheduler: Optional[str] = typer.Option(None, "--scheduler", help="address of a running Dask scheduler"),
    resume: bool = typer.Option(False, "--resume", help="skip the points the sweep file lists as finished"),
    results_dir: Path = ResultsDir,
) -> None:
    """Train and evaluate a grid of scenario variants x seeds; one HDF5 table and a plot."""
    from rlspaace.studies import sweep as S

    s = _load(scenario)
    params = [S.parse_param(p) for p in param]
    names = list(dict.fromkeys(parse_controller(c) for c in controllers))
    res = S.sweep(
        s,
        params=params,
        out_dir=out or results_dir / f"sweep-{s.name}",
        controllers=names,
        seeds=seeds,
        max_episodes=max_episodes,
        metric=metric,
        progress=_progress,
        resume=resume,
        **_scale_options(workers, scheduler),
    )
    typer.echo(json.dumps(res, indent=2))


@app.command("steady-state")
@_handles_user_errors
def steady_state(
    scenario: Path = typer.Argument(..., help="scenario YAML file"),
    as_json: bool = typer.Option(False, "--json", help="print JSON instead of tables"),
    all_targets: bool = typer.Option(
        False,
        "--all-targets",
        help="also check every operating point the scenario commands: each event's set point "
        "and the training distributions' extremes",
    ),
) -> None:
    """Print the initial operating point (bus voltages, inverter P, Q, modulation, current) and its feasibility."""
    from rlspaace import workflows

    s = _load(scenario)
    _note_compiling()
    out = workflows.steady_state(s, all_targets=all_targets)
    typer.echo(json.dumps(out["dict"], indent=2) if as_json else out["text"])


@app.command()
@_handles_user_errors
def migrate(
    scenario: Path = typer.Argument(..., help="scenario YAML file of format 1"),
    in_place: bool = typer.Option(False, "--in-place", "-i", help="rewrite the file instead of printing"),
) -> None:
    """Rewrite a format-1 scenario as format 2 (comments kept); see docs/scenario_format.md."""
    from rlspaace import workflows

    text, notes = workflows.migrate(scenario, in_place=in_place)
    if not in_place:
        typer.echo(text, nl=False)
    for n in notes:
        typer.echo(f"migrated: {n}", err=True)
    if not notes:
        typer.echo(f"{scenario}: already format 2, nothing to do", err=True)


def _stale_kwargs(allow_stale: bool) -> dict:
    """The stale-results keywords of evaluate/simulate, only when given (stand-in workflows
    of the CLI tests take none)."""
    return {"allow_stale": True, "warn": _warn} if allow_stale else {}


def _sigterm_as_interrupt(signum, frame) -> None:
    # SIGTERM (kill, a batch system's time limit) takes the Ctrl-C path: the same message,
    # the same kept work, exit 130
    raise KeyboardInterrupt


@app.command("export")
@_handles_user_errors
def export_cmd(
    results_file: Path = typer.Argument(
        ..., help="result file: evaluation/simulation (comtrade) or training (c, json)"
    ),
    fmt: str = typer.Option(..., "--format", "-f", help="comtrade, c or json"),
    run: Optional[str] = typer.Option(
        None, "--run", help="comtrade: the run (controller) to export (default: the first)"
    ),
    out_dir: Optional[Path] = typer.Option(None, "--out", help="output directory (default: <file dir>/export)"),
    revision: str = typer.Option("1999", "--revision", help="comtrade: C37.111 revision, 1999 or 2013"),
    ascii_dat: bool = typer.Option(False, "--ascii", help="comtrade: ASCII .dat instead of binary"),
) -> None:
    """Export waveforms as COMTRADE, or a trained policy as a C99 header or JSON."""
    from rlspaace.export import export

    for p in export(results_file, fmt.lower(), out_dir=out_dir, run=run, revision=revision, binary=not ascii_dat):
        typer.echo(str(p))


def main() -> None:
    """Console entry point (pyproject: rlspaace = rlspaace.cli.commands:main)."""
    signal.signal(signal.SIGTERM, _sigterm_as_interrupt)
    app(prog_name="rlspaace")


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
