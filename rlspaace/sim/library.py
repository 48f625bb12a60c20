"""Library functions: run a scenario, score a trace, train tables, load tables.

Nothing here writes result files; the workflows the CLI calls (rlspaace.workflows) do,
through rlspaace.store.
"""

from __future__ import annotations

from pathlib import Path

from rlspaace import store
from rlspaace.errors import UserError
from rlspaace.rl.tables import AgentTables
from rlspaace.rl.trainer import TrainerSettings
from rlspaace.rl.trainer import train as rtdp_train
from rlspaace.scenario.schema import MAX_SEED, Scenario
from rlspaace.sim import table_fit
from rlspaace.sim.build import controller_rows, new_tables, trainer_settings
from rlspaace.sim.runner import Runner, TrainingEpisodes, Validation


def run_scenario(
    s: Scenario,
    controller: str,
    tables: AgentTables | None = None,
    spaace_override: dict | None = None,
    extra_actions=(),
    runner: Runner | None = None,
):
    """One evaluation run of the scenario's events with `controller`; the Trace.
    `extra_actions` are engine events added to the run (e.g. a held brake)."""
    runner = runner or Runner(s)
    rows = controller_rows(s, controller, spaace_override)
    trace, _ = runner.run(
        s.evaluation_run(),
        rows,
        tables,
        record_interval_s=s.simulation.record_interval_effective_s,
        extra_actions=extra_actions,
    )
    return trace


def trace_metrics(s: Scenario, trace, controller: str) -> list[dict]:
    """Metric rows (one per supervised inverter and its events) of an evaluation trace."""
    return Runner(s).metrics(s.evaluation_run(), trace, controller)


def with_seed(s: Scenario, seed: int) -> Scenario:
    """The scenario with its seed replaced (provenance then records `seed`; the file's text
    and sha256 stay, so a stale check still compares against the file)."""
    if isinstance(seed, bool) or int(seed) != seed or not 0 <= seed <= MAX_SEED:
        raise UserError(f"--seed {seed!r}: expected an integer in [0, 2**63 - 1]")
    return s.model_copy(update={"seed": int(seed)})


def train_tables(
    s: Scenario,
    *,
    max_episodes: int | None = None,
    progress=None,
    map_round=None,
    tables: AgentTables | None = None,
    state=None,
    after_round=None,
    settings: TrainerSettings | None = None,
    map_validation=None,
    episodes: TrainingEpisodes | None = None,
):
    """Algorithm 1 on the scenario's training distribution: (tables, TrainingResult, settings).
    The tables are the kept (best validated) policy's when the scenario validates
    (`training.validation_events` > 0), else the last round's.

    `map_round` spreads each round's episodes (rlspaace.workflows.parallel; default: this process);
    `tables` and `state` resume a checkpoint; `after_round(state, tables)` runs after each
    round (rlspaace.rl.trainer.train); `settings` are rlspaace.sim.build.trainer_settings(s,
    max_episodes) unless the caller computed them already; `map_validation(tables, floor)`
    gives the validation runs' metric rows (Validation.map_runs; default: this process);
    `episodes` is a TrainingEpisodes of `s` to reuse, with its built plants (default: a new one)."""
    episodes = TrainingEpisodes(s) if episodes is None else episodes
    tables = new_tables(s) if tables is None else tables
    settings = trainer_settings(s, max_episodes) if settings is None else settings

    def report(episode, n_episodes, row):
        if progress is not None:
            progress({"episode": episode + 1, "of": n_episodes, **{k: row[k] for k in row if k != "episode"}})

    validator = (
        Validation(episodes, s.seed, s.training.validation_events, map_validation, s.training.validation_s_e_ratio)
        if s.training.validation_events
        else None
    )
    result = rtdp_train(
        tables,
        episodes.run_episode,
        episodes.sample,
        s.seed,
        settings,
        report,
        par=episodes.rows,
        map_round=map_round,
        state=state,
        after_round=after_round,
        validator=validator,
    )
    return (tables if result.kept_tables is None else result.kept_tables), result, settings


def load_tables(s: Scenario, results_dir: Path, *, allow_stale: bool = False, warn=None) -> AgentTables:
    """The trained tables of scenario `s` from its training file, refused (exit 2) if they do
    not fit `s` (rlspaace.sim.table_fit) or, unless `allow_stale`, were trained on another text
    of it (then `warn(message)` reports it)."""
    path = store.training_file(results_dir, s.name)
    if not path.exists():
        raise UserError(
            f"no trained agent for scenario {s.name!r}: {path} does not exist "
            f"(run `rlspaace train` on the scenario first)"
        )
    table_fit.check_fit(s, path)  # the metas only: a misfit is refused before the tables are read
    table_fit.check_stale(s, path, allow_stale=allow_stale, warn=warn)
    return store.read_tables(path)
