"""The public API: load a scenario, simulate it, train RL-SPAACE on it, evaluate the tables.

    import rlspaace
    s = rlspaace.load_scenario("scenarios/case1.yaml")
    trace = rlspaace.simulate(s, controller="spaace")
    tables = rlspaace.train(s, seed=3)
    rows = rlspaace.evaluate(s, tables)

Nothing here writes a file: results on disk are the workflows' (rlspaace.workflows, what
the CLI calls). Documented in docs/api.md.
"""

from __future__ import annotations

from pathlib import Path

from rlspaace.engine.simulate import Trace
from rlspaace.errors import UserError
from rlspaace.rl.tables import AgentTables
from rlspaace.scenario.load import load_scenario as _load_scenario
from rlspaace.scenario.schema import Scenario
from rlspaace.sim import library
from rlspaace.sim.controllers import controller as _controller
from rlspaace.sim.runner import Runner


def load_scenario(path: str | Path) -> Scenario:
    """The validated scenario of a YAML file (a ScenarioError, exit 2 in the CLI, names the
    file, line and field of a bad one)."""
    return _load_scenario(path)


def simulate(s: Scenario, controller: str = "baseline", tables: AgentTables | None = None) -> Trace:
    """One run of the scenario's events with `controller` (baseline, spaace or rl-spaace,
    which needs `tables`); the recorded Trace."""
    entry = _runnable(s, controller, tables)
    return library.run_scenario(s, entry.name, tables)


def train(s: Scenario, *, seed: int | None = None, max_episodes: int | None = None, progress=None) -> AgentTables:
    """RL-SPAACE's tables trained on the scenario's training distribution (Algorithm 1) with
    `seed` (default: the scenario's) and at most `max_episodes` (default: the scenario's
    budget). `progress(dict)` is called after every episode."""
    if seed is not None:
        s = library.with_seed(s, seed)
    tables, _, _ = library.train_tables(s, max_episodes=max_episodes, progress=progress)
    return tables


def evaluate(
    s: Scenario, tables: AgentTables | None = None, controllers: tuple[str, ...] = ("baseline", "spaace", "rl-spaace")
) -> list[dict]:
    """Metric rows (docs/metrics.md) of the scenario's events for each controller the
    scenario has settings for; rl-spaace runs `tables` and is left out without them."""
    runner = Runner(s)
    rows = []
    for name in controllers:
        entry = _controller(name)
        if not entry.available(s) or (entry.needs_tables and tables is None):
            continue
        _runnable(s, entry.name, tables)
        trace = library.run_scenario(s, entry.name, tables if entry.needs_tables else None, runner=runner)
        rows.extend(runner.metrics(s.evaluation_run(), trace, entry.name))
    return rows


def _runnable(s: Scenario, name: str, tables):
    entry = _controller(name)
    if entry.needs_tuning:
        raise UserError(f"{entry.name} runs the record of `rlspaace tune spaace`: use `rlspaace compare {entry.name}`")
    if not entry.available(s):
        raise UserError(
            f"scenario {s.name!r} has no {entry.display_name} settings (controllers.{entry.settings} is null)"
        )
    if entry.needs_tables and tables is None:
        raise UserError(f"{entry.name} needs trained tables: tables = rlspaace.train(scenario)")
    return entry
