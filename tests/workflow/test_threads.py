"""`train --workers N` plays its rounds on N threads of one process (rlspaace.workflows.threads):
the tables, curve, kept policy and validations of one process, bit for bit, with no cluster;
the episodes really run on other threads; an error is the one a single process raises."""

from __future__ import annotations

import threading

import numpy as np
import pytest

from rlspaace import store
from rlspaace.errors import DivergenceError
from rlspaace.scenario.load import load_scenario
from rlspaace.sim import library as api
from rlspaace.sim.runner import TrainingEpisodes
from rlspaace.workflows import parallel, threads

from .test_scale_training import CASE1, N_EPISODES, arrays_equal, tiny_case


@pytest.fixture(scope="module")
def scenario(tmp_path_factory):
    return load_scenario(tiny_case(tmp_path_factory.mktemp("scn")))


@pytest.fixture(scope="module")
def reference(scenario):
    return api.train_tables(scenario, max_episodes=N_EPISODES)


def _threaded(s, n: int):
    settings = api.trainer_settings(s, N_EPISODES)
    rounds = threads.ThreadRounds(s, s.seed, settings.max_decisions_per_episode, n)
    return rounds, rounds.validation(s.seed, s.training.validation_events)


@pytest.mark.parametrize("n_threads", [2, 3])
def test_threads_give_the_tables_of_one_process_bit_for_bit(scenario, reference, n_threads):
    ref_tables, ref, _ = reference
    rounds, validation = _threaded(scenario, n_threads)
    planned = []
    real_plan = rounds.plan
    rounds.plan = lambda *args: planned.append(1) or real_plan(*args)  # the trainer plans on the threads
    with rounds:
        tables, result, _ = api.train_tables(
            scenario, max_episodes=N_EPISODES, map_round=rounds, map_validation=validation
        )
    assert arrays_equal(tables, ref_tables)
    assert all(np.array_equal(result.curve[k], ref.curve[k]) for k in ref.curve)
    assert result.kept_episode == ref.kept_episode and result.validations == ref.validations
    assert result.stop_rule == ref.stop_rule
    assert len(planned) == -(-N_EPISODES // scenario.training.round_episodes)  # every round


def test_a_round_is_played_on_two_threads_at_once(scenario, reference):
    """Each thread plays its own contiguous block, and the two blocks overlap in time (a
    pool that ran them one after the other fails)."""
    from rlspaace.rl.merge import copy_tables
    from rlspaace.rl.trainer import local_rounds

    rounds, _ = _threaded(scenario, 2)
    tables = copy_tables(reference[0])
    both = threading.Barrier(2, timeout=30)
    seen = {}

    def meeting(real, k):
        def run_episode(*args):
            if k not in seen:  # each block's first episode waits for the other's
                seen[k] = threading.get_ident()
                both.wait()
            return real(*args)

        return run_episode

    rounds._play = [
        local_rounds(meeting(e.run_episode, k), e.sample, scenario.seed, 10_000) for k, e in enumerate(rounds.episodes)
    ]
    tables.ensure_capacity(10_000)
    with rounds:
        got = rounds(tables, [(e, 0.2) for e in range(8)])
    assert len(got) == 8
    assert sorted(seen) == [0, 1] and seen[0] != seen[1]
    assert seen[0] == threading.get_ident()  # the caller plays the first block


@pytest.mark.parametrize("failing, first", [({1}, 7), ({0, 1}, 4)])
def test_an_error_in_a_thread_is_the_one_of_one_process(scenario, failing, first):
    """Diverging episodes: the earliest one's error is raised (the episode's number, as one
    process raises it), once both blocks have finished (episodes 4-6 on this thread, 7-9 on
    the other)."""
    from rlspaace.rl.trainer import local_rounds
    from rlspaace.sim.build import new_tables

    rounds, _ = _threaded(scenario, 2)
    finished = []

    def diverging(real, k):
        def run_episode(tables, run, rng, epsilon, learn):
            if k in failing:
                raise DivergenceError("(test): the state left its bound")
            got = real(tables, run, rng, epsilon, learn)
            finished.append(k)
            return got

        return run_episode

    rounds._play = [
        local_rounds(diverging(e.run_episode, k), e.sample, scenario.seed, 10_000)
        for k, e in enumerate(rounds.episodes)
    ]
    tables = new_tables(scenario)
    tables.ensure_capacity(10_000)
    with rounds, pytest.raises(DivergenceError, match=rf"^training episode {first} \(test\)"):
        rounds(tables, [(e, 0.2) for e in range(4, 10)])
    assert finished == ([] if 0 in failing else [0, 0, 0])  # this thread's block played to its end


def test_train_with_workers_starts_no_cluster(scenario, tmp_path, monkeypatch):
    """`workflows.train(workers=2)`: threads, no Dask cluster (any start fails the test), the
    training file of one process."""
    from rlspaace import workflows

    def no_cluster(*a, **k):
        raise AssertionError("a Dask cluster was started")

    monkeypatch.setattr(parallel, "task_pool", no_cluster)
    monkeypatch.setattr(parallel, "check_workers", lambda n, **kw: None)  # any core count
    out = workflows.train(scenario, results_dir=tmp_path / "two", max_episodes=N_EPISODES, workers=2)
    ref = workflows.train(scenario, results_dir=tmp_path / "one", max_episodes=N_EPISODES)
    assert arrays_equal(store.read_tables(out), store.read_tables(ref))
    np.testing.assert_array_equal(store.read_training_curve(out)["ret"], store.read_training_curve(ref)["ret"])


def test_processes_without_workers_is_exit_2(tmp_path):
    from typer.testing import CliRunner

    from rlspaace.cli.commands import app

    r = CliRunner().invoke(app, ["train", str(CASE1), "--results-dir", str(tmp_path), "--processes"])
    assert r.exit_code == 2 and "--processes" in r.output and "--workers N" in r.output
    assert not (tmp_path / "case1").exists()


def test_thread_rounds_need_one_thread():
    with pytest.raises(ValueError, match="n >= 1"):
        threads.ThreadRounds(None, 1, 10, 0)


def test_validation_on_threads_gives_the_rows_of_one_process(scenario, reference):
    from rlspaace.sim.runner import Validation

    tables = reference[0]
    rounds, validation = _threaded(scenario, 2)
    n = scenario.training.validation_events
    with rounds:
        rows, base = validation(tables, True)
    here = Validation(TrainingEpisodes(scenario), scenario.seed, n)
    want = [r for run in here.runs for r in here.episodes.event_metrics(run, tables, here.episodes.rows)]
    assert [r["peak"] for per_run in rows for r in per_run] == [r["peak"] for r in want]
    assert len(rows) == len(base) == n


def _random_two_agent_model(seed: int, n: int = 3000):
    """Tables of 2 agents x 3 paradigms, each pair with its own random transitions."""
    from rlspaace.rl.model import record_transition
    from rlspaace.rl.tables import AgentTables

    rng = np.random.default_rng(seed)
    n_s, n_a = 8, 4
    t = AgentTables.allocate(2, n_s, n_a, pool_capacity=3 * n_s * n_a * (n_s + 1))
    for _ in range(n):
        g, p, s, a = int(rng.integers(2)), int(rng.integers(3)), int(rng.integers(n_s)), int(rng.integers(n_a))
        s2 = n_s if rng.random() < 0.05 else int(rng.integers(n_s))
        r = -float(abs(s2 - 3)) - 0.1 * a - 5.0 * p
        args = (t.n_sa, t.r_sum, t.head, t.succ_state, t.succ_count, t.succ_next, t.pool_used)
        assert record_transition(*args, g, p, s, a, s2, r) == 0
    return t, np.array([[n_a, n_a, 3], [n_a, 2, n_a]]), np.array([0.99, 0.95])


def test_planning_on_threads_gives_the_bits_of_one_process(scenario, monkeypatch):
    """ThreadRounds.plan: the (agent, paradigm) pairs are shared between two threads, and
    Q and the report are rl.planning.plan's, bit for bit."""
    from rlspaace.rl.merge import copy_tables
    from rlspaace.rl.planning import plan

    t, n_actions, gamma = _random_two_agent_model(5)
    here = copy_tables(t)
    want = plan(here, n_actions, gamma, 1e-8, 10_000)
    seen = []

    def recorded(tables, mine, *args):
        seen.append((threading.get_ident(), {(int(g), int(p)) for g, p in zip(*np.nonzero(mine))}))
        return plan(tables, mine, *args)

    monkeypatch.setattr(threads, "plan", recorded)
    rounds, _ = _threaded(scenario, 2)
    with rounds:
        got = rounds.plan(t, n_actions, gamma, 1e-8, 10_000)
    assert np.array_equal(t.q, here.q) and np.array_equal(got, want)
    assert len({ident for ident, _ in seen}) == 2  # both threads planned
    groups = [g for _, g in seen]
    assert set().union(*groups) == {(g, p) for g in range(2) for p in range(3)} and sum(map(len, groups)) == 6
