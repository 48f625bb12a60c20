"""Command line: parse, call, print. No logic lives here.

Exit codes: 0 success; 2 user error (bad file or value, missing trained agent; printed as
``error: <message>`` on stderr, no traceback); 130 interrupted (Ctrl-C or SIGTERM; the message
says what finished work was kept); 1 anything else (a bug: traceback shown).

The work is done by :mod:`rlspaace.workflows`, imported lazily per command. Functions
this module expects there (see ``WORKFLOWS``):

    train(scenario, *, results_dir: Path, max_episodes: int | None, progress) -> Path
    evaluate(scenario, *, results_dir: Path, controllers: list[str], progress) -> list[dict]
    simulate(scenario, *, controller: str, results_dir: Path, output: Path | None) -> (Path, list[dict])
    plot(results_file: Path, *, out_dir: Path) -> list[Path]
    bench(*, scenario, n_steps: int) -> list[dict]
    tune_spaace(scenario, *, results_dir: Path, progress) -> dict
    steady_state(scenario) -> dict (text, dict, findings)
    start_warnings(scenario) -> list[str]
    migrate(path, *, in_place: bool) -> (text, notes)

``scenario`` is a loaded :class:`rlspaace.scenario.Scenario` (its ``source_text`` and
``source_sha256`` carry the provenance); ``progress`` is a callable taking one dict.
"""

from __future__ import annotations

import difflib
import functools
import importlib
import json
import os
import sys
from pathlib import Path
from typing import Any, Callable, Optional

import typer

from rlspaace.errors import DivergenceError, Interrupted, UserError

WORKFLOWS = ("train", "evaluate", "simulate", "plot", "bench", "tune_spaace", "steady_state", "start_warnings",
             "migrate")
CONTROLLERS = ("baseline", "spaace", "rl-spaace")
_ALIASES = {"rl_spaace": "rl-spaace", "rlspaace": "rl-spaace", "rl": "rl-spaace", "none": "baseline"}
DEFAULT_RESULTS = os.environ.get("RLSPAACE_RESULTS", "results")
#: exit code of a command stopped by Ctrl-C or SIGTERM (128 + SIGINT, the shell convention)
EXIT_INTERRUPTED = 130


class FeatureUnavailable(UserError):
    """The command needs a piece of rlspaace.workflows that is not implemented yet."""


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
        except KeyboardInterrupt:
            typer.echo("interrupted: nothing finished was left to keep", err=True)
            raise typer.Exit(EXIT_INTERRUPTED) from None

    return wrapper


def _workflow(name: str) -> Callable:
    """``rlspaace.workflows.<name>``, or a clean FeatureUnavailable."""
    try:
        # import_module, not `import a.b as c`: the latter prefers the package attribute,
        # so a stand-in put in sys.modules (the CLI tests do) would be ignored
        workflows = importlib.import_module("rlspaace.workflows")
    except ModuleNotFoundError as exc:
        if exc.name != "rlspaace.workflows":
            raise  # a missing dependency inside workflows.py is a bug, not absent work
        raise FeatureUnavailable(
            f"this command needs rlspaace.workflows.{name}(), and rlspaace/workflows.py does not exist yet"
        ) from None
    fn = getattr(workflows, name, None)
    if fn is None:
        raise FeatureUnavailable(f"this command needs rlspaace.workflows.{name}(), which is not implemented yet")
    return fn


def _warn_start(s) -> None:
    """The scenario's start-feasibility findings on stderr (the `steady-state` verdict)."""
    for line in _workflow("start_warnings")(s):
        typer.echo(line, err=True)


def parse_controller(name: str) -> str:
    """Canonical controller name; a UserError with a suggestion for a misspelt one."""
    key = name.strip().lower()
    if key in CONTROLLERS:
        return key
    if key in _ALIASES:
        return _ALIASES[key]
    close = difflib.get_close_matches(key, list(CONTROLLERS) + list(_ALIASES), n=1, cutoff=0.4)
    hint = f"; did you mean {_ALIASES.get(close[0], close[0])!r}?" if close else ""
    raise UserError(f"unknown controller {name!r}{hint} (controllers: {', '.join(CONTROLLERS)})")


def _load(path: Path):
    from rlspaace.scenario import load_scenario

    return load_scenario(path)


def _resolve_scenario(path: Optional[Path], results_dir: Path):
    """The named scenario, else the one recorded by the last `train`."""
    if path is not None:
        return _load(path)
    from rlspaace.store import read_last_scenario

    last = read_last_scenario(results_dir)
    scenario = _load(Path(last.scenario_path))
    if scenario.source_sha256 != last.scenario_sha256:
        typer.echo(
            f"warning: {last.scenario_path} has changed since it was trained "
            f"(sha256 {last.scenario_sha256[:12]} -> {scenario.source_sha256[:12]})",
            err=True,
        )
    typer.echo(f"scenario: {last.scenario_path} (trained last)", err=True)
    return scenario


def _progress(info: dict) -> None:
    """One line per progress report on stderr: `key value` pairs, floats shortened."""
    parts = []
    for key, value in info.items():
        if isinstance(value, float):
            value = f"{value:.4g}"
        parts.append(f"{key} {value}")
    typer.echo("  ".join(parts), err=True)


def _print_rows(rows: list[dict], as_json: bool) -> None:
    from rlspaace.report_table import format_json, format_table

    typer.echo(format_json(rows) if as_json else format_table(rows))


ResultsDir = typer.Option(Path(DEFAULT_RESULTS), "--results-dir", help="directory of result files")


def _scale_options(workers: Optional[int], scheduler: Optional[str], resume: bool = False) -> dict:
    """The keyword arguments of --workers / --scheduler / --resume that were given."""
    if workers is not None and scheduler is not None:
        raise UserError("--workers and --scheduler exclude each other: a scheduler's cluster has its own workers")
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
    markdown: bool = typer.Option(False, "--markdown", help="the Markdown reference of docs/scenario_format.md instead"),
) -> None:
    """Print the JSON Schema of the scenario format (for editor completion), or its Markdown reference."""
    from rlspaace.scenario.load import scenario_json_schema_text
    from rlspaace.scenario.reference import markdown_reference

    text = markdown_reference().rstrip("\n") if markdown else scenario_json_schema_text()
    if output is None:
        typer.echo(text)
    else:
        output.write_text(text + "\n", encoding="utf-8")
        typer.echo(f"wrote {output}", err=True)


@app.command()
@_handles_user_errors
def train(
    scenario: Path = typer.Argument(..., help="scenario YAML file"),
    results_dir: Path = ResultsDir,
    max_episodes: Optional[int] = typer.Option(None, "--max-episodes", min=1, help="override the episode budget"),
    workers: Optional[int] = typer.Option(None, "--workers", min=1, help="play each round's episodes on a local "
                                          "Dask cluster of this many processes (same tables for any number)"),
    scheduler: Optional[str] = typer.Option(None, "--scheduler", help="address of a running Dask scheduler "
                                            "(tcp://host:8786) to use instead of a local cluster"),
    resume: bool = typer.Option(False, "--resume", help="continue from the run's last checkpoint"),
) -> None:
    """Learn RL-SPAACE policies for the scenario's supervised inverters."""
    from rlspaace.store import write_last_scenario

    s = _load(scenario)
    fn = _workflow("train")
    _warn_start(s)
    scale = _scale_options(workers, scheduler, resume)
    out = Path(fn(s, results_dir=results_dir, max_episodes=max_episodes, progress=_progress, **scale))
    write_last_scenario(
        results_dir, scenario_path=scenario, scenario_name=s.name, scenario_sha256=s.source_sha256, results_file=out
    )
    typer.echo(f"trained: {out}")


@app.command()
@_handles_user_errors
def evaluate(
    scenario: Optional[Path] = typer.Argument(None, help="scenario YAML file (default: the one trained last)"),
    results_dir: Path = ResultsDir,
    as_json: bool = typer.Option(False, "--json", help="print a JSON list instead of a table"),
) -> None:
    """Run the learned RL-SPAACE policy on the scenario's events and report metrics."""
    s = _resolve_scenario(scenario, results_dir)
    fn = _workflow("evaluate")
    _warn_start(s)
    rows = fn(s, results_dir=results_dir, controllers=["rl-spaace"], progress=_progress)
    _print_rows(list(rows), as_json)


@app.command()
@_handles_user_errors
def compare(
    controllers: list[str] = typer.Argument(..., help="controllers besides rl-spaace: baseline, spaace"),
    scenario: Optional[Path] = typer.Option(None, "--scenario", "-s", help="scenario (default: trained last)"),
    only: bool = typer.Option(False, "--only", help="compare only the named controllers (no rl-spaace)"),
    results_dir: Path = ResultsDir,
    as_json: bool = typer.Option(False, "--json", help="print a JSON list instead of a table"),
) -> None:
    """Compare RL-SPAACE with other controllers on the scenario's events."""
    names = [parse_controller(c) for c in controllers]
    if not only and "rl-spaace" not in names:
        names = ["rl-spaace"] + names
    names = list(dict.fromkeys(names))
    s = _resolve_scenario(scenario, results_dir)
    if "spaace" in names and s.controllers.spaace is None:
        raise UserError(f"scenario {s.name!r} has no SPAACE settings (controllers.spaace is null)")
    fn = _workflow("evaluate")
    _warn_start(s)
    rows = fn(s, results_dir=results_dir, controllers=names, progress=_progress)
    _print_rows(list(rows), as_json)


@app.command()
@_handles_user_errors
def simulate(
    scenario: Path = typer.Argument(..., help="scenario YAML file"),
    controller: str = typer.Option("baseline", "--controller", "-c", help="baseline, spaace or rl-spaace"),
    output: Optional[Path] = typer.Option(None, "--output", "-o", help="result file (default under results/)"),
    results_dir: Path = ResultsDir,
    as_json: bool = typer.Option(False, "--json", help="print a JSON list instead of a table"),
) -> None:
    """Simulate the scenario's events once with one controller, store the waveforms, print the metrics."""
    name = parse_controller(controller)
    s = _load(scenario)
    fn = _workflow("simulate")
    _warn_start(s)
    out, rows = fn(s, controller=name, results_dir=results_dir, output=output)
    _print_rows(list(rows), as_json)
    typer.echo(f"wrote {out}", err=True)


@app.command()
@_handles_user_errors
def plot(
    results_file: Optional[Path] = typer.Argument(None, help="HDF5 result file (default: last trained)"),
    out_dir: Optional[Path] = typer.Option(None, "--out", help="directory for the figures"),
    results_dir: Path = ResultsDir,
) -> None:
    """Plot waveforms and decision matrices from a result file."""
    if results_file is None:
        from rlspaace.store import read_last_scenario

        results_file = Path(read_last_scenario(results_dir).results_file)
    if not results_file.exists():
        raise UserError(f"{results_file}: no such result file")
    fn = _workflow("plot")
    for p in fn(results_file, out_dir=out_dir or results_file.parent / "figures"):
        typer.echo(str(p))


@app.command()
@_handles_user_errors
def bench(
    scenario: Optional[Path] = typer.Argument(None, help="scenario to time (default: the engine's own)"),
    n_steps: int = typer.Option(20000, "--steps", min=1, help="EMT steps to time"),
    as_json: bool = typer.Option(False, "--json", help="print JSON"),
) -> None:
    """Time the EMT engine: us per step, real-time factor, decisions per second."""
    s = _load(scenario) if scenario is not None else None
    fn = _workflow("bench")
    rows: list[dict[str, Any]] = list(fn(scenario=s, n_steps=n_steps))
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
) -> None:
    """Grid-search SPAACE's m and t_pred on the training distribution, never the evaluation events."""
    s = _load(scenario)
    fn = _workflow("tune_spaace")
    best = fn(s, results_dir=results_dir, progress=_progress)
    typer.echo(json.dumps(best, indent=2, default=str))


@app.command()
@_handles_user_errors
def reproduce(
    results_dir: Path = ResultsDir,
    scenarios_dir: Path = typer.Option(Path("scenarios"), "--scenarios", help="directory of the case files"),
    max_episodes: Optional[int] = typer.Option(None, "--max-episodes", min=1, help="override every episode budget"),
    extra_seeds: Optional[int] = typer.Option(
        None, "--extra-seeds", min=0, help="retrain RL-SPAACE with this many other seeds and report the spread "
        "(default 2, rlspaace.reproduce.N_EXTRA_SEEDS)"),
    workers: Optional[int] = typer.Option(None, "--workers", min=1, help="run the cases side by side on a local "
                                          "Dask cluster of this many processes"),
    scheduler: Optional[str] = typer.Option(None, "--scheduler", help="address of a running Dask scheduler"),
) -> None:
    """Train, tune, evaluate and report all five case studies (results/report.md)."""
    from rlspaace.reproduce import reproduce_all

    out = reproduce_all(scenarios_dir=scenarios_dir, results_dir=results_dir, max_episodes=max_episodes, progress=_progress,
             extra_seeds=extra_seeds, **_scale_options(workers, scheduler))
    typer.echo(f"report: {out}")


@app.command()
@_handles_user_errors
def sweep(
    scenario: Path = typer.Argument(..., help="scenario YAML file (the base of every point)"),
    param: list[str] = typer.Option(..., "--param", help="PATH=V1,V2,...: a dotted path into the scenario "
                                    "(simulation.comm_interval_s, inverters.0.grid_following.current_kp_pu)"),
    seeds: int = typer.Option(1, "--seeds", min=1, help="seeds per point: the scenario's seed, seed + 1, ..."),
    controllers: list[str] = typer.Option(["baseline", "spaace", "rl-spaace"], "--controllers", "-c",
                                          help="controllers to evaluate at every point"),
    out: Optional[Path] = typer.Option(None, "--out", help="sweep folder (default results/sweep-<name>)"),
    max_episodes: Optional[int] = typer.Option(None, "--max-episodes", min=1, help="override the episode budget"),
    metric: str = typer.Option("peak_excursion_pct", "--metric", help="metric column to plot"),
    workers: Optional[int] = typer.Option(None, "--workers", min=1, help="local Dask cluster of this many processes"),
    scheduler: Optional[str] = typer.Option(None, "--scheduler", help="address of a running Dask scheduler"),
    resume: bool = typer.Option(False, "--resume", help="skip the points the sweep file lists as finished"),
    results_dir: Path = ResultsDir,
) -> None:
    """Train and evaluate a grid of scenario variants x seeds; one HDF5 table and a plot."""
    from rlspaace import sweep as S

    s = _load(scenario)
    params = [S.parse_param(p) for p in param]
    names = list(dict.fromkeys(parse_controller(c) for c in controllers))
    res = S.sweep(s, params=params, out_dir=out or results_dir / f"sweep-{s.name}", controllers=names, seeds=seeds,
                  max_episodes=max_episodes, metric=metric, progress=_progress, resume=resume,
                  **_scale_options(workers, scheduler))
    typer.echo(json.dumps(res, indent=2))


@app.command("steady-state")
@_handles_user_errors
def steady_state(
    scenario: Path = typer.Argument(..., help="scenario YAML file"),
    as_json: bool = typer.Option(False, "--json", help="print JSON instead of tables"),
) -> None:
    """Print the initial operating point (bus voltages, inverter P, Q, modulation, current) and its feasibility."""
    s = _load(scenario)
    out = _workflow("steady_state")(s)
    typer.echo(json.dumps(out["dict"], indent=2) if as_json else out["text"])


@app.command()
@_handles_user_errors
def migrate(
    scenario: Path = typer.Argument(..., help="scenario YAML file of format 1"),
    in_place: bool = typer.Option(False, "--in-place", "-i", help="rewrite the file instead of printing"),
) -> None:
    """Rewrite a format-1 scenario as format 2 (comments kept); see docs/scenario_format.md."""
    text, notes = _workflow("migrate")(scenario, in_place=in_place)
    if not in_place:
        typer.echo(text, nl=False)
    for n in notes:
        typer.echo(f"migrated: {n}", err=True)
    if not notes:
        typer.echo(f"{scenario}: already format 2, nothing to do", err=True)


def main() -> None:
    """Console entry point (pyproject: rlspaace = rlspaace.cli:main)."""
    app(prog_name="rlspaace")


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
