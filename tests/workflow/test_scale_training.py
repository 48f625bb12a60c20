"""Parallel training is exact (same tables for 1, 2, 3 Dask workers and in-process),
checkpoints resume to the uninterrupted result, SIGINT / SIGTERM / SIGKILL of a real
`rlspaace train` leave readable files, and the library writes last_scenario."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from rlspaace import store
from rlspaace.errors import Interrupted
from rlspaace.rl.merge import EpisodeDelta, copy_tables, merge_delta
from rlspaace.scenario.load import load_scenario
from rlspaace.sim import library as api
from rlspaace.workflows import parallel
from rlspaace.workflows import training as training_run

ROOT = Path(__file__).resolve().parents[2]
CASE1 = ROOT / "scenarios" / "case1.yaml"
N_EPISODES = 24


def tiny_case(tmp_path: Path, round_episodes=4, checkpoint_every=4) -> Path:
    """Case 1 with short rounds and frequent checkpoints (same physics)."""
    text = CASE1.read_text().replace(
        "  patience_episodes: 50\n",
        f"  patience_episodes: 50\n  round_episodes: {round_episodes}\n"
        f"  checkpoint_every_episodes: {checkpoint_every}\n",
    )
    assert "round_episodes" in text
    p = tmp_path / "case1.yaml"
    p.write_text(text)
    return p


def arrays_equal(a, b) -> bool:
    da, db = a.to_dict(), b.to_dict()
    return all(np.array_equal(da[k], db[k]) for k in da)


@pytest.fixture(scope="module")
def client():
    pytest.importorskip("distributed")
    # processes, one thread each; 3 on a 2-core machine on purpose (same bits with any count)
    with parallel.cluster(workers=3, oversubscribe=True) as c:
        yield c


@pytest.fixture(scope="module")
def scenario(tmp_path_factory):
    return load_scenario(tiny_case(tmp_path_factory.mktemp("scn")))


@pytest.fixture(scope="module")
def reference(scenario):
    """The in-process tables of the tiny run (the reference every other path must equal)."""
    tables, result, settings = api.train_tables(scenario, max_episodes=N_EPISODES)
    return tables, result, settings


def test_merged_episode_statistics_equal_the_episode_own(scenario):
    """One episode's delta merged into its start tables gives its own counts and pool, exactly."""
    from rlspaace.rl.trainer import play_episode
    from rlspaace.sim.build import new_tables
    from rlspaace.sim.runner import TrainingEpisodes

    ep = TrainingEpisodes(scenario)
    start = new_tables(scenario)
    start.ensure_capacity(api.trainer_settings(scenario).max_decisions_per_episode)
    _, d0 = play_episode(start, ep.run_episode, ep.sample, 3, 0, 0.3, 10_000)
    merged = copy_tables(start)
    merge_delta(merged, d0)
    assert d0.decisions > 0 and merged.n_sa.sum() == d0.decisions
    # replay episode 1 on the merged tables by hand: its delta's counts add up exactly
    _, d1 = play_episode(merged, ep.run_episode, ep.sample, 3, 1, 0.3, 10_000)
    both = copy_tables(merged)
    merge_delta(both, d1)
    for g in range(both.n_agents):
        used = both.pool_used[g]
        assert both.succ_count[g, :used].sum() == both.n_sa[g].sum() == d0.decisions + d1.decisions
    for s, a in zip(*np.nonzero(both.n_sa[0, 0])):
        assert sum(both.successors(0, 0, s, a).values()) == both.n_sa[0, 0, s, a]
    assert isinstance(d1, EpisodeDelta)


@pytest.mark.parametrize("n_workers", [1, 2, 3])
def test_same_tables_bit_for_bit_with_1_2_3_dask_workers(client, scenario, reference, n_workers):
    tables, result, settings = reference
    mr = parallel.DaskRounds(client, scenario, scenario.seed, settings.max_decisions_per_episode)
    mr.n_workers = n_workers  # blocks per round: the split the round is played in
    got, res, _ = api.train_tables(scenario, max_episodes=N_EPISODES, map_round=mr)
    assert arrays_equal(got, tables)
    np.testing.assert_array_equal(res.curve["ret"], result.curve["ret"])
    assert res.episodes == result.episodes == N_EPISODES


@pytest.mark.parametrize("n_workers", [1, 2])
def test_same_tables_bit_for_bit_when_the_driver_plays_a_block(client, scenario, reference, n_workers):
    """driver_plays: this process plays the first block of each round (and validates a share)
    beside 1 or 2 actors; the tables, curve and kept policy are those of one process."""
    tables, result, settings = reference
    mr = parallel.DaskRounds(client, scenario, scenario.seed, settings.max_decisions_per_episode, driver_plays=True)
    mr.n_workers = n_workers
    val = parallel.DaskValidation(client, scenario, scenario.seed, scenario.training.validation_events, mr)
    got, res, _ = api.train_tables(scenario, max_episodes=N_EPISODES, map_round=mr, map_validation=val)
    assert arrays_equal(got, tables)
    np.testing.assert_array_equal(res.curve["ret"], result.curve["ret"])
    assert res.kept_episode == result.kept_episode and res.episodes == result.episodes


class _UpAfter(parallel.Starting):
    """A cluster that is up from the `after`-th look on (no thread: the test's own client)."""

    def __init__(self, client, after: int):
        self._c, self._after, self.looks = client, after, 0

    def get(self, wait: bool = True):
        self.looks += 1
        return self._c if wait or self.looks > self._after else None


def test_actors_that_join_mid_training_give_the_bits_of_one_process(client, scenario, reference):
    """While the cluster starts (parallel.Starting) this process plays whole rounds and
    validates alone; the actors join once up and warm, sent the tables whole. Same tables,
    curve and kept policy as one process, and both kinds of round happened."""
    tables, result, settings = reference
    up = _UpAfter(client, after=3)
    mr = parallel.DaskRounds(up, scenario, scenario.seed, settings.max_decisions_per_episode, driver_plays=True)
    start = mr._start_actors
    mr._start_actors = lambda: [f for f in start() if f.result() or True]  # warm at once: join at round 4
    here, sent = [], []  # episodes this process plays per round; whether tables went whole
    mr.local = _recorded(mr.local, [], before=lambda t, jobs: here.append(len(jobs)))
    submit = mr._submit
    mr._submit = lambda t, u, e, jobs, token=-1: sent.append(t is not None) or submit(t, u, e, jobs, token)
    val = parallel.DaskValidation(None, scenario, scenario.seed, scenario.training.validation_events, mr)
    got, res, _ = api.train_tables(scenario, max_episodes=N_EPISODES, map_round=mr, map_validation=val)
    assert arrays_equal(got, tables)
    np.testing.assert_array_equal(res.curve["ret"], result.curve["ret"])
    assert res.kept_episode == result.kept_episode and res.validations == result.validations
    assert up.looks > 3 and mr.actors and sent and sent[0] and not any(sent[1:])
    alone = [n == settings.round_episodes for n in here]
    assert all(alone[:3]) and not all(alone) and alone == sorted(alone, reverse=True)


@pytest.mark.parametrize("driver_plays", [False, True])
def test_the_final_validation_runs_on_the_actors(client, scenario, reference, monkeypatch, driver_plays):
    """After the budget's last round the actors merge and plan it too, so the validation at
    the budget's end finds their tables equal to the driver's and runs on them: it went out
    as one scheduler task per run (and a scatter of the tables) because they were a round
    behind."""
    tables, result, settings = reference
    sent = []
    monkeypatch.setattr(parallel.DaskValidation, "_as_tasks", lambda self, t, floor: sent.append(1) or ([], None))
    mr = parallel.DaskRounds(
        client, scenario, scenario.seed, settings.max_decisions_per_episode, driver_plays=driver_plays
    )
    mr.join()
    val = parallel.DaskValidation(client, scenario, scenario.seed, scenario.training.validation_events, mr)
    got, res, _ = api.train_tables(scenario, max_episodes=N_EPISODES, map_round=mr, map_validation=val)
    assert sent == [] and arrays_equal(got, tables) and res.kept_episode == result.kept_episode


@pytest.mark.parametrize("driver_plays", [False, True])
def test_before_a_due_validation_the_actors_merge_but_play_nothing(client, scenario, reference, driver_plays):
    """A round that ends in a periodic validation starts no episodes ahead: the actors only
    merge and plan (an empty round), so the validation runs on them and here at once instead
    of waiting out the actors' next block (and they then idled through this process's). The
    round after it sends neither the tables whole nor the deltas again; same bits."""
    tables, result, settings = reference
    often = scenario.model_copy(
        update={"training": scenario.training.model_copy(update={"validation_every_episodes": 8})}
    )
    local, res_local, _ = api.train_tables(often, max_episodes=N_EPISODES)
    mr = parallel.DaskRounds(client, often, often.seed, settings.max_decisions_per_episode, driver_plays=driver_plays)
    mr.join()  # spread from the first round (else this process plays until the actors are warm)
    aheads, sent = [], []
    mr.ahead = _recorded(mr.ahead, [], before=lambda jobs: aheads.append(len(jobs)))
    submit = mr._submit

    def watched(tables, update, expect, jobs, token=-1):
        sent.append((tables is not None, update is None, len(jobs)))
        return submit(tables, update, expect, jobs, token)

    mr._submit = watched
    val = parallel.DaskValidation(client, often, often.seed, often.training.validation_events, mr)
    used = []
    val._on_actors = _recorded(val._on_actors, used)
    got, res, _ = api.train_tables(often, max_episodes=N_EPISODES, map_round=mr, map_validation=val)
    assert arrays_equal(got, local) and res.validations == res_local.validations
    assert res.kept_episode == res_local.kept_episode
    # rounds of 4, validation every 8 episodes: every other round ends in one (and the last)
    assert aheads == [4, 0, 4, 0, 4, 0][: len(aheads)] and len(aheads) == N_EPISODES // 4
    # every validation ran on the actors (a re-check of the kept tables at the end, when they
    # failed the floor, is of other tables than theirs: tasks)
    assert len(res.validations) == N_EPISODES // 8 and all(u is not None for u in used[: len(res.validations)])
    # after each empty round the next one is played on the resident tables: no update, no copy
    assert sent[0][0] and sum(1 for whole, none, n in sent if none and n > 0) == N_EPISODES // 8 - 1
    assert not any(whole for whole, _, _ in sent[1:])


def test_the_floor_is_measured_in_the_spread(client, scenario, reference, monkeypatch):
    """The validation floor (the baseline on every validation run) is measured with the first
    validation, this process playing only its share: it ran all of them here, one after the
    other, before the first round. Floor and kept policy are those of one process."""
    from rlspaace.sim.runner import TrainingEpisodes, Validation

    tables, result, settings = reference
    here = []
    monkeypatch.setattr(
        TrainingEpisodes, "floor_metrics", _recorded(TrainingEpisodes.floor_metrics, here), raising=True
    )
    mr = parallel.DaskRounds(client, scenario, scenario.seed, settings.max_decisions_per_episode, driver_plays=True)
    mr.join()
    val = parallel.DaskValidation(client, scenario, scenario.seed, scenario.training.validation_events, mr)
    got, res, _ = api.train_tables(scenario, max_episodes=N_EPISODES, map_round=mr, map_validation=val)
    n = scenario.training.validation_events
    assert n >= 4 and 0 < len(here) <= n // 2
    assert arrays_equal(got, tables) and res.kept_episode == result.kept_episode
    assert res.validations == result.validations
    one = Validation(TrainingEpisodes(scenario), scenario.seed, n)
    assert one.floor_peak is None  # nothing run before the first validation
    one(tables)
    spread = Validation(TrainingEpisodes(scenario), scenario.seed, n, val)
    spread(tables)
    np.testing.assert_array_equal(spread.floor_peak, one.floor_peak)
    np.testing.assert_array_equal(spread.floor_s_e, one.floor_s_e)
    assert spread.names == one.names


def test_one_dask_rounds_serves_a_second_training_and_resends_its_tables(client, scenario, reference):
    """The actors keep the first run's tables; a new training (new tables, as after a resume)
    must be sent whole, not patched with the old run's deltas."""
    tables, _, settings = reference
    mr = parallel.DaskRounds(client, scenario, scenario.seed, settings.max_decisions_per_episode)
    api.train_tables(scenario, max_episodes=8, map_round=mr)
    got, _, _ = api.train_tables(scenario, max_episodes=N_EPISODES, map_round=mr)
    assert arrays_equal(got, tables)


def test_resident_tables_refuse_to_play_on_a_copy_unlike_the_driver(client, scenario, reference):
    from rlspaace.rl.merge import pack_deltas

    tables, _, settings = reference
    actor = client.submit(
        parallel.ResidentTables, scenario, scenario.seed, settings.max_decisions_per_episode, actor=True, pure=False
    ).result()
    good = parallel.digest(tables)
    stats, packed, got = actor.play(tables, pack_deltas([]), good, [(0, 0.3)]).result()
    assert len(stats) == len(packed) == 1 and got == good
    bad = good[:1] + (good[1] + 1,) + good[2:]  # one visit more on the driver
    with pytest.raises(RuntimeError, match="differ from the driver's"):
        actor.play(None, pack_deltas([]), bad, [(1, 0.3)]).result()


def test_a_round_started_ahead_is_that_of_a_call(client, scenario, reference):
    """DaskRounds.ahead starts the next round before the driver merged the last one: the
    collected round equals a plain call's, the actor's Q it hands back (solved) is the one
    the driver's own planning gives, a round asked for with other jobs falls back to the
    tables sent whole, and a driver whose tables moved refuses the early results."""
    from rlspaace.rl.trainer import backup_spec, merge_round, round_jobs
    from rlspaace.sim.build import controller_rows, new_tables

    _, _, settings = reference
    n_actions, gamma = backup_spec(controller_rows(scenario, "rl-spaace"), 1)
    update = settings.round_update()

    def two_rounds(early: str):
        mr = parallel.DaskRounds(client, scenario, scenario.seed, settings.max_decisions_per_episode)
        tables = new_tables(scenario)
        tables.ensure_capacity(settings.max_decisions_per_episode)
        first = mr(tables, round_jobs(settings, 0))
        nxt = round_jobs(settings, len(first))
        solved = mr.ahead(nxt[1:] if early == "other" else nxt) if early != "none" else None
        merge_round(tables, [d for _, d in first], n_actions, gamma, update, solved if early == "same" else None)
        planned.append(tables.q.copy())
        if early == "moved":
            tables.q.flat[0] = np.nextafter(tables.q.flat[0], np.inf)
        tables.ensure_capacity(settings.max_decisions_per_episode)
        out = mr(tables, nxt)
        mr.settle()
        return [(s.ret, s.decisions, d.pair.tobytes()) for s, d in out]

    planned = []
    plain = two_rounds("none")
    assert two_rounds("same") == plain
    assert np.array_equal(planned[1], planned[0])  # the actor's Q (solved) is the driver's own plan
    assert two_rounds("other") == plain
    with pytest.raises(RuntimeError, match="differ from the driver's"):
        two_rounds("moved")


def test_a_failed_update_fails_its_solution_at_once(client, scenario, reference):
    """An update play cannot apply (here: no tables yet) fails the driver's wait for its Q with
    play's own error, not after the solution's time-out."""
    from rlspaace.rl.merge import pack_deltas

    _, _, settings = reference
    actor = client.submit(
        parallel.ResidentTables, scenario, scenario.seed, settings.max_decisions_per_episode, actor=True, pure=False
    ).result()
    with pytest.raises(RuntimeError, match="before the tables"):
        actor.play(None, pack_deltas([]), None, [], 7).result()
    with pytest.raises(RuntimeError, match="before the tables"):
        actor.solution(7, 5.0).result()


def test_no_round_plays_beside_a_validation(client, scenario, reference):
    """Validation tasks share a worker's TrainingEpisodes with its actor: a round started ahead
    must have finished on every worker when a validation runs (it corrupted Case 4's runs)."""
    _, _, settings = reference
    mr = parallel.DaskRounds(client, scenario, scenario.seed, settings.max_decisions_per_episode)
    val = parallel.DaskValidation(client, scenario, scenario.seed, scenario.training.validation_events)
    idle = []

    def watched(tables, floor):
        idle.append(mr._ahead is None or all(f.done() for f in mr._ahead[1]))
        return val(tables, floor)

    s = scenario.model_copy(update={"training": scenario.training.model_copy(update={"validation_every_episodes": 4})})
    api.train_tables(s, max_episodes=N_EPISODES, map_round=mr, map_validation=watched)
    assert len(idle) >= 3 and all(idle)


_SERVED = """
import os, sys
from rlspaace.workflows import parallel
def mark():  # pickled by value, `parallel` by reference: the worker's own module
    return getattr(parallel, "test_mark", None), os.getppid(), "rlspaace.sim.runner" in sys.modules
if __name__ == "__main__":
    assert parallel.local_start_method() == "forkserver"
    parallel.test_mark = os.getpid()  # set in the driver only: a worker forked from it would have it
    with parallel.cluster(workers=2) as client:
        got = client.run(mark)
    assert len(got) == 2, got
    for marks, parent, preloaded in got.values():
        assert marks is None and parent != os.getpid() and preloaded, got
    print("served")
"""


def test_a_command_starts_its_local_workers_from_a_fork_server(tmp_path):
    """Workers never fork from the command's process (its threads' locks would stay held in
    them: a worker hung flushing sys.stderr): they fork from the fork server, begin with its
    preloaded modules and with none of the command's state."""
    import multiprocessing

    if "forkserver" not in multiprocessing.get_all_start_methods():
        pytest.skip("this platform has no fork server")
    _script_prints(tmp_path, _SERVED, "served")


def _script_prints(tmp_path, text: str, word: str) -> None:
    """Run `text` as a script of its own (a fresh process: its fork server is its own) and
    check that it ends well, printing `word`."""
    script = tmp_path / "script.py"
    script.write_text(text)
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[2])}
    r = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, env=env, timeout=120)
    assert r.returncode == 0 and word in r.stdout, r.stderr[-2000:]


_FORKED_SERVER = """
import os, signal, sys
from multiprocessing import forkserver
from rlspaace.workflows import parallel
def seen():
    return (getattr(parallel, "before", None), getattr(parallel, "after", None), os.getppid(),
            signal.getsignal(signal.SIGINT) == signal.SIG_IGN, "rlspaace.studies.sweep" in sys.modules)
if __name__ == "__main__":
    assert "rlspaace.studies.sweep" not in sys.modules  # the server imports it (FORKSERVER_PRELOAD)
    parallel.before = os.getpid()  # set before the fork: the server and its workers have it
    parallel.start_worker_server(from_here=True)
    parallel.after = os.getpid()  # after it: they do not
    server = forkserver._forkserver._forkserver_pid
    with open(f"/proc/{server}/stat") as f:
        assert int(f.read().rsplit(")", 1)[1].split()[1]) == os.getpid()  # its parent: this process
    with open(f"/proc/{server}/cmdline", "rb") as f:
        assert b"forkserver" not in f.read()  # a copy of this process, not a fresh interpreter
    with parallel.cluster(workers=2) as client:
        got = client.run(seen)
    assert len(got) == 2, got
    for before, after, parent, ignored, preloaded in got.values():
        assert before == os.getpid() and after is None and parent == server and ignored and preloaded, got
    print("forked server")
"""


def test_a_command_s_fork_server_is_a_fork_of_it_when_it_has_one_thread(tmp_path):
    """start_worker_server(from_here=True), as the CLI calls it: the fork server is a copy of
    the command's process taken before any other thread started (it skips a fresh
    interpreter's ~0.9 s of imports) and imports what the command had not; workers fork
    from it, with the command's state as of that moment and SIGINT ignored."""
    import multiprocessing

    if "forkserver" not in multiprocessing.get_all_start_methods() or not (3, 11) <= sys.version_info[:2] <= (3, 13):
        pytest.skip("a forked fork server needs the fork server of Python 3.11-3.13")
    _script_prints(tmp_path, _FORKED_SERVER, "forked server")


def test_no_fork_server_is_forked_from_a_process_with_another_thread():
    """The lock another thread holds at a fork stays held in the copy: with a second thread
    the server is a fresh interpreter instead."""
    import threading

    stop = threading.Event()
    other = threading.Thread(target=stop.wait)
    other.start()
    try:
        assert parallel._fork_server() is False
    finally:
        stop.set()
        other.join()


def test_workers_are_never_forked_from_this_process_whatever_its_threads():
    """Another thread (a lock it holds would stay held in a forked child) or none: never fork."""
    import threading

    assert parallel.local_start_method() in ("forkserver", "spawn")
    stop = threading.Event()
    other = threading.Thread(target=stop.wait)
    other.start()
    try:
        assert parallel.local_start_method() in ("forkserver", "spawn")
    finally:
        stop.set()
        other.join()


def test_digest_sees_bits_not_float_sums():
    """Equal bits give equal digests whatever the alignment; one ulp of Q changes it."""
    t = copy_tables(random_q_tables())
    buf = np.empty(t.q.nbytes + 8, dtype=np.uint8)[1 : 1 + t.q.nbytes].view(np.float64).reshape(t.q.shape)
    buf[...] = t.q  # an unaligned copy, as Dask may unpickle one
    u = copy_tables(t)
    u.q = buf
    assert not buf.flags.aligned and parallel.digest(u) == parallel.digest(t)
    u.q = t.q.copy()
    u.q.flat[7] = np.nextafter(u.q.flat[7], 1.0)
    assert parallel.digest(u) != parallel.digest(t)


def random_q_tables():
    from rlspaace.rl.tables import AgentTables

    t = AgentTables.allocate(1, 30, 4, pool_capacity=16)
    t.q[...] = np.random.default_rng(0).standard_normal(t.q.shape)
    return t


def test_round_size_note_when_local_workers_get_too_few_episodes(scenario):
    from rlspaace import workflows

    note = parallel.round_size_note(4, 2)
    assert "2 per round" in note and "training.round_episodes >= 16" in note
    assert parallel.round_size_note(16, 2) is None and parallel.round_size_note(40, 3) is None
    assert parallel.round_size_note(4, 1) is None and parallel.round_size_note(4, None) is None
    rounds = scenario.training.round_episodes
    assert workflows.parallel_notes(scenario, rounds) == [parallel.round_size_note(rounds, rounds)]
    assert workflows.parallel_notes(scenario, None) == []
    assert workflows.parallel_notes(scenario, rounds, processes=False) == []  # threads: no exchange


def test_extra_seeds_on_the_cluster_give_the_files_and_rows_of_one_process(client, scenario, tmp_path):
    from rlspaace.studies import seeds as robustness

    seeds = [7, 8]
    local = robustness.train_seeds(scenario, seeds, results_dir=tmp_path / "one", max_episodes=4)
    seen = []
    remote = robustness.train_seeds(
        scenario,
        seeds,
        results_dir=tmp_path / "dask",
        max_episodes=4,
        client=client,
        progress=lambda seed, info: seen.append((seed, info["episode"], info["of"])),
    )
    assert remote == local and {r["seed"] for r in remote} == set(seeds)
    assert seen == [(7, 1, 2), (8, 2, 2)]
    for seed in seeds:
        a = store.read_tables(store.seed_training_file(tmp_path / "one", scenario.name, seed))
        b = store.read_tables(store.seed_training_file(tmp_path / "dask", scenario.name, seed))
        assert arrays_equal(a, b)


def test_a_seed_task_lost_with_its_worker_is_a_cluster_error_naming_the_finished_seeds(scenario, tmp_path):
    from rlspaace.errors import ClusterError
    from rlspaace.studies import seeds as robustness

    class Done:
        def result(self):
            return [{"seed": 7}]

    class Lost:
        def result(self):
            raise OSError("Timed out trying to connect to tcp://127.0.0.1:1")  # as a vanished worker gives

    class Client:
        def __init__(self):
            self.futures = iter([Done(), Lost()])

        def submit(self, *a, **k):
            return next(self.futures)

    with pytest.raises(ClusterError, match=r"seed 8: the Dask cluster failed \(OSError.*seeds \[7\] finished"):
        robustness.train_seeds(scenario, [7, 8], results_dir=tmp_path, client=Client())


@pytest.mark.parametrize(
    "update",
    [{"planning": "visited", "backup_sweeps": 3}, {"plan_residual": 1e-2}],
    ids=["visited-3-sweeps", "coarser-residual"],
)
def test_round_update_settings_change_the_tables_and_stay_exact_on_workers(client, scenario, reference, update):
    """The round's Q update (planning mode, backup_sweeps, plan_residual) is replayed by the
    workers' resident tables: same bits with 2 workers as in one process, and other tables
    than the default's."""
    tables, _, _ = reference
    swept = scenario.model_copy(update={"training": scenario.training.model_copy(update=update)})
    local, _, settings = api.train_tables(swept, max_episodes=N_EPISODES)
    assert all(getattr(settings, k) == v for k, v in update.items()) and not arrays_equal(local, tables)
    mr = parallel.DaskRounds(client, swept, swept.seed, settings.max_decisions_per_episode)
    mr.n_workers = 2
    got, _, _ = api.train_tables(swept, max_episodes=N_EPISODES, map_round=mr)
    assert arrays_equal(got, local)


def test_lost_cluster_tells_dask_failures_from_the_work_own_errors():
    import distributed
    from distributed.comm.core import CommClosedError

    from rlspaace.errors import DivergenceError

    for exc in (
        RuntimeError("Worker holding Actor was lost.  Status: error"),
        CommClosedError("in: closed"),
        OSError("Timed out trying to connect"),
        TimeoutError(),
        distributed.KilledWorker("k", None, 3),
    ):
        assert parallel.lost_cluster(exc), exc
    for exc in (
        DivergenceError("training episode 3 (increase): diverged at t = 0.01 s"),
        ValueError("bug"),
        RuntimeError("resident tables differ from the driver's: ..."),
    ):
        assert not parallel.lost_cluster(exc), exc


def test_another_seed_gives_other_tables(scenario, reference):
    other = scenario.model_copy(update={"seed": scenario.seed + 1})
    got, _, _ = api.train_tables(other, max_episodes=8)
    t8, _, _ = api.train_tables(scenario, max_episodes=8)
    assert not arrays_equal(got, t8)


def test_interrupt_writes_checkpoint_and_resume_equals_uninterrupted(tmp_path, scenario, reference):
    tables, result, _ = reference
    calls = []

    def progress(info):  # SIGINT to ourselves in the middle of round 3 (episode 10)
        calls.append(info["episode"])
        if info["episode"] == 10:
            os.kill(os.getpid(), signal.SIGINT)

    with pytest.raises(Interrupted, match=r"--resume") as exc:
        training_run.train(
            scenario, results_dir=tmp_path, max_episodes=N_EPISODES, progress=lambda info: progress(info)
        )
    ckpt = store.checkpoint_file(tmp_path, scenario.name)
    assert str(ckpt) in str(exc.value) and "SIGINT" in str(exc.value)
    cp = store.read_checkpoint(ckpt)
    assert cp.next_episode == 12  # the round of episode 10 finished, then it stopped
    assert not store.training_file(tmp_path, scenario.name).exists()
    assert store.verify(ckpt, "training") > 0
    out = training_run.train(scenario, results_dir=tmp_path, max_episodes=N_EPISODES, resume=True)
    assert arrays_equal(store.read_tables(out), tables)
    np.testing.assert_array_equal(store.read_training_curve(out)["ret"], result.curve["ret"])
    assert not ckpt.exists()  # the finished training file replaced it


def test_a_killed_worker_keeps_the_finished_rounds_and_resume_equals_uninterrupted(tmp_path, scenario, reference):
    """SIGKILL of a Dask worker mid-run: ClusterError, a checkpoint of the last finished
    round, and --resume (here in one process) ends with the uninterrupted tables."""
    from rlspaace.errors import ClusterError

    tables, result, _ = reference
    with parallel.cluster(workers=2) as own:
        pids = own.run(os.getpid)

        def progress(info):
            if info["episode"] == 9:  # round 3 (episodes 8-11) is being reported: kill before round 4
                for pid in pids.values():
                    os.kill(pid, signal.SIGKILL)

        with pytest.raises(ClusterError, match=r"episodes (\d+)-\d+.*--resume") as exc:
            training_run.train(scenario, results_dir=tmp_path, max_episodes=N_EPISODES, progress=progress, client=own)
    # the round in flight is 12-15, or 16-19 when round 4 (started ahead, before episode 9 is
    # reported) had finished and come back before the kill, as on a loaded machine: either
    # way the checkpoint is of the last finished round, the one before the round named
    failed = int(re.search(r"episodes (\d+)-\d+", str(exc.value)).group(1))
    ckpt = store.checkpoint_file(tmp_path, scenario.name)
    assert failed in (12, 16) and str(ckpt) in str(exc.value)
    assert store.read_checkpoint(ckpt).next_episode == failed
    out = training_run.train(scenario, results_dir=tmp_path, max_episodes=N_EPISODES, resume=True)
    assert arrays_equal(store.read_tables(out), tables)
    np.testing.assert_array_equal(store.read_training_curve(out)["ret"], result.curve["ret"])


def test_resume_refuses_other_settings_and_missing_checkpoint(tmp_path, scenario):
    from rlspaace.errors import UserError

    with pytest.raises(UserError, match="no checkpoint"):
        training_run.train(scenario, results_dir=tmp_path, max_episodes=8, resume=True)


def _cli(*args):
    return [sys.executable, "-m", "rlspaace.cli.commands", *map(str, args)]


def test_sigterm_then_sigkill_of_a_real_train_process(tmp_path):
    """A real `rlspaace train`: SIGTERM -> exit 130 with a checkpoint; SIGKILL at several
    points leaves every written file readable; --resume ends with the uninterrupted tables."""
    case = tiny_case(tmp_path, round_episodes=2, checkpoint_every=2)
    s = load_scenario(case)
    n = 60
    results = tmp_path / "results"
    ckpt = store.checkpoint_file(results, s.name)
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    args = ["train", case, "--results-dir", results, "--max-episodes", n, "-v"]  # -v: episode lines

    def start():
        return subprocess.Popen(_cli(*args), env=env, stderr=subprocess.PIPE, stdout=subprocess.PIPE, text=True)

    def wait_for_episode(proc, k):
        for line in proc.stderr:
            if line.startswith("episode ") and int(line.split()[1]) >= k:
                return True
        return False

    proc = start()
    assert wait_for_episode(proc, 7)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130 and "SIGTERM" in err and "--resume" in err, err
    first = store.read_checkpoint(ckpt).next_episode
    assert first >= 8
    for k in (first + 6, first + 16):  # kill with SIGKILL at later points, resuming each time
        proc = subprocess.Popen(
            _cli(*args, "--resume"), env=env, stderr=subprocess.PIPE, stdout=subprocess.PIPE, text=True
        )
        assert wait_for_episode(proc, k)
        proc.kill()
        proc.wait(timeout=30)
        for p in results.rglob("*.h5"):
            store.verify(p)  # every file there is whole
        cp = store.read_checkpoint(ckpt)
        # at most one checkpoint interval (2 episodes) plus the round in flight is lost
        assert cp.next_episode >= k - 2 * s.training.checkpoint_every_episodes
    r = subprocess.run(_cli(*args, "--resume"), env=env, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    want, _, _ = api.train_tables(s, max_episodes=n)
    assert arrays_equal(store.read_tables(store.training_file(results, s.name)), want)
    last = store.read_last_scenario(results)
    assert Path(last.scenario_path) == case.resolve() and not ckpt.exists()


def test_library_train_writes_last_scenario(tmp_path, scenario):
    out = training_run.train(scenario, results_dir=tmp_path, max_episodes=4)
    last = store.read_last_scenario(tmp_path)
    assert Path(last.results_file) == out.resolve() and last.scenario_sha256 == scenario.source_sha256


def test_workers_and_scheduler_together_is_exit_2(tmp_path):
    from typer.testing import CliRunner

    from rlspaace.cli.commands import app

    r = CliRunner().invoke(
        app, ["train", str(CASE1), "--results-dir", str(tmp_path), "--workers", "2", "--scheduler", "tcp://127.0.0.1:1"]
    )
    assert r.exit_code == 2 and "exclude each other" in r.output


def test_train_refuses_a_folder_locked_by_another_process(tmp_path, scenario):
    """A second writer of the same scenario folder gets ResultsLocked (exit 2) naming the holder."""
    folder = store.training_file(tmp_path, scenario.name).parent
    code = (
        "import sys, time; from rlspaace import store\n"
        f"with store.results_lock({str(folder)!r}, 'holder-test'):\n"
        "    print('locked', flush=True); time.sleep(60)\n"
    )
    holder = subprocess.Popen(
        [sys.executable, "-c", code], stdout=subprocess.PIPE, text=True, env={**os.environ, "PYTHONPATH": str(ROOT)}
    )
    try:
        assert holder.stdout.readline().strip() == "locked"
        with pytest.raises(store.ResultsLocked, match=rf"pid {holder.pid}.*holder-test"):
            training_run.train(scenario, results_dir=tmp_path, max_episodes=4)
        assert not store.training_file(tmp_path, scenario.name).exists()
    finally:
        holder.kill()
        holder.wait(timeout=30)


def test_validation_on_the_workers_keeps_the_same_policy(client, scenario):
    """The kept policy and every validation score are the same whether the validation runs
    are played in this process or as tasks on the workers (parallel.DaskValidation)."""
    often = scenario.model_copy(
        update={
            "training": scenario.training.model_copy(update={"validation_every_episodes": 8, "validation_events": 3})
        }
    )
    local, res_local, settings = api.train_tables(often, max_episodes=N_EPISODES)
    assert len(res_local.validations) == 3
    for on_actors in (False, True):
        mr = parallel.DaskRounds(client, often, often.seed, settings.max_decisions_per_episode)
        mr.n_workers = 2
        val = parallel.DaskValidation(client, often, often.seed, 3, mr if on_actors else None)
        used = []
        val._on_actors = _recorded(val._on_actors, used)
        got, res, _ = api.train_tables(often, max_episodes=N_EPISODES, map_round=mr, map_validation=val)
        assert arrays_equal(got, local) and res.validations == res_local.validations
        assert res.kept_episode == res_local.kept_episode >= 8
        # with the rounds' actors every validation runs on them (after the final round they
        # merge and plan it too); the kept policy's re-check at the end is of other tables
        # than the actors': tasks
        assert [u is not None for u in used] == ([True, True, True, False] if on_actors else [False] * 4)


def _recorded(f, into: list, before=None):
    """`f` that also appends each of its results to `into` (and first calls `before(*args)`)."""

    def g(*args):
        if before is not None:
            before(*args)
        into.append(f(*args))
        return into[-1]

    return g


def test_validation_on_actors_whose_tables_differ_falls_back_to_tasks(client, scenario, reference):
    """An actor refuses to validate tables that are not its own (digest); the runs then go
    out as tasks, with the rows of this process."""
    tables, _, settings = reference
    mr = parallel.DaskRounds(client, scenario, scenario.seed, settings.max_decisions_per_episode)
    api.train_tables(scenario, max_episodes=8, map_round=mr)  # actors hold an 8-episode copy
    val = parallel.DaskValidation(client, scenario, scenario.seed, 2, mr)
    assert val.rounds is mr and val._on_actors(tables, True) is None
    # the actors draw validation runs from their own scenario: another one never uses them
    other = scenario.model_copy(update={"seed": scenario.seed + 1})
    assert parallel.DaskValidation(client, other, other.seed, 2, mr).rounds is None
    from rlspaace.sim.runner import TrainingEpisodes, Validation

    here = Validation(TrainingEpisodes(scenario), scenario.seed, 2)
    local = here.rows(tables)
    assert json.dumps(val(tables, True)) == json.dumps((local, here.floor_rows()))


def test_seeds_side_by_side_on_two_workers_give_the_files_of_one_process(scenario, tmp_path):
    """`train --seeds 2 --workers 2` trains both seeds as tasks at once (the run's own seed
    among them), and writes what `--seeds 2` writes in one process, bit for bit."""
    from typer.testing import CliRunner

    from rlspaace.cli.commands import app

    (tmp_path / "scn").mkdir()
    path = tiny_case(tmp_path / "scn")
    outs = {}
    for tag, extra in (("one", []), ("two", ["--workers", "2"])):
        args = ["train", str(path), "--seeds", "2", "--max-episodes", "4", "--results-dir", str(tmp_path / tag)]
        r = CliRunner().invoke(app, args + extra)
        assert r.exit_code == 0, r.output
        outs[tag] = r.output
    name, seed = scenario.name, scenario.seed
    pairs = [(store.training_file(tmp_path / t, name)) for t in ("one", "two")]
    assert arrays_equal(store.read_tables(pairs[0]), store.read_tables(pairs[1]))
    for k in (seed, seed + 1):
        a = store.read_tables(store.seed_training_file(tmp_path / "one", name, k))
        b = store.read_tables(store.seed_training_file(tmp_path / "two", name, k))
        assert arrays_equal(a, b)
    spread = [line for line in outs["one"].splitlines() if "seed" in line and "%" in line]
    assert spread and all(line in outs["two"] for line in spread)


def test_validating_the_same_tables_again_and_again_on_the_workers(client, scenario, reference):
    """Equal tables scattered with a content key share it: the first call's release then
    cancelled the next call's tasks ('lost dependencies', seen in `rlspaace bench`, where
    repeated trainings validate identical tables). Each scatter has its own key now."""
    tables = reference[0]
    val = parallel.DaskValidation(client, scenario, scenario.seed, 2)
    first = json.dumps(val(tables))  # NaN (a response that never settles) equal to NaN
    for _ in range(6):
        assert json.dumps(val(copy_tables(tables))) == first


def test_a_round_started_ahead_on_a_lost_worker_is_a_cluster_error(scenario, reference):
    """An actor whose worker Dask already knows is gone refuses even the call (not only its
    result): starting the next round ahead on it is a ClusterError naming the round, as a
    lost round is (it escaped as a RuntimeError when the kill landed between two rounds)."""
    import time

    from rlspaace.errors import ClusterError
    from rlspaace.rl.trainer import round_jobs

    _, _, settings = reference
    with parallel.cluster(workers=1) as own:
        mr = parallel.DaskRounds(own, scenario, scenario.seed, settings.max_decisions_per_episode)
        tables, _, _ = api.train_tables(scenario, max_episodes=4)
        mr(tables, round_jobs(settings, 4))  # a round played: the next may start ahead
        for pid in own.run(os.getpid).values():
            os.kill(pid, signal.SIGKILL)
        deadline = time.monotonic() + 60
        while mr.actors[0]._future.status == "finished" and time.monotonic() < deadline:
            time.sleep(0.05)
        assert mr.actors[0]._future.status != "finished"
        with pytest.raises(ClusterError, match=r"round of episodes 8-11"):
            mr.ahead(round_jobs(settings, 8))
        assert mr.actors == []


def test_a_cluster_that_fails_to_start_while_training_keeps_the_rounds_played(scenario, tmp_path, monkeypatch):
    """`train --workers 2 --processes` plays while its cluster starts (parallel.Starting). A start that
    fails ends the run as a ClusterError naming why, with a checkpoint of the rounds played
    meanwhile, and --resume gives the tables of one uninterrupted process."""
    import multiprocessing
    import time

    from rlspaace import workflows
    from rlspaace.errors import ClusterError

    if "forkserver" not in multiprocessing.get_all_start_methods():
        pytest.skip("a cluster starts in the background only with a fork server")
    played = []

    def refuse(n):
        while not played:  # fails once this process has finished a round
            time.sleep(0.01)
        raise OSError("no ports left")

    monkeypatch.setattr(parallel, "_local_cluster", refuse)
    monkeypatch.setattr(parallel, "check_workers", lambda n, **kw: None)  # any core count
    monkeypatch.setattr(parallel, "local_rounds", _counting(parallel.local_rounds, played))
    with pytest.raises(ClusterError, match=r"did not start \(OSError: no ports left\); checkpoint .* --resume"):
        workflows.train(scenario, results_dir=tmp_path, max_episodes=N_EPISODES, workers=2, processes=True)
    monkeypatch.undo()
    out = workflows.train(scenario, results_dir=tmp_path, max_episodes=N_EPISODES, resume=True)
    ref = workflows.train(scenario, results_dir=tmp_path / "one", max_episodes=N_EPISODES)
    assert arrays_equal(store.read_tables(out), store.read_tables(ref))


def _counting(make_rounds, into: list):
    """local_rounds whose map_round appends to `into` after every round it plays."""

    def made(*args, **kwargs):
        rounds = make_rounds(*args, **kwargs)

        def played(tables, jobs):
            got = rounds(tables, jobs)
            into.append(len(jobs))
            return got

        return played

    return made


def test_periodic_checkpoints_are_written_while_training_goes_on(scenario, tmp_path, monkeypatch):
    """A periodic checkpoint is written in a thread (training.BackgroundWrites): the first
    one does not finish until the training has played on past it, which a write in the
    training's thread could never see. The files are those of a run without the wait, and
    no checkpoint is left."""
    import threading

    from rlspaace import workflows
    from rlspaace.workflows import training

    real = training.store.write_training
    ckpt = store.checkpoint_file(tmp_path, scenario.name)
    episodes, seen = [], {}
    on = threading.Event()

    def slow(path, **kw):
        if Path(path) == ckpt and "at" not in seen:
            seen["at"] = episodes[-1]
            seen["went_on"] = on.wait(60)  # set once an episode after this checkpoint's is played
        return real(path, **kw)

    def progress(row):
        episodes.append(row["episode"])
        if "at" in seen and row["episode"] > seen["at"]:
            on.set()

    monkeypatch.setattr(training.store, "write_training", slow)
    out = workflows.train(scenario, results_dir=tmp_path, max_episodes=N_EPISODES, progress=progress)
    monkeypatch.undo()
    assert seen["went_on"] and seen["at"] < N_EPISODES
    ref = workflows.train(scenario, results_dir=tmp_path / "plain", max_episodes=N_EPISODES)
    assert arrays_equal(store.read_tables(out), store.read_tables(ref))
    assert not ckpt.exists()
