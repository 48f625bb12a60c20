"""Training rounds and independent tasks on a Dask cluster (dask.distributed).

`cluster(workers=N)` starts a LocalCluster of N single-threaded worker processes, forked
from a fork server where the platform has one (`local_start_method`);
`cluster(scheduler=ADDRESS)` connects to a running scheduler; `Starting` starts a local one
in a background thread, so that a command works while it starts. `DaskRounds` is the
trainer's `map_round` (rlspaace.rl.trainer.train): the episodes of a round are split into
one contiguous block per worker and the (stats, delta) pairs come back in episode order, so
the trainer's result is that of one process.

The tables stay on the workers. Each worker holds a Dask actor (`ResidentTables`) with its
own copy, sent whole once; after that a round's call carries only the previous round's
episode deltas, which the actor applies with the driver's own update
(rlspaace.rl.trainer.merge_round), so its copy stays bit-equal to the driver's. Actor calls
go straight from the driver to the worker, not through the scheduler: a round trip took
4.4 ms here against 16-18 ms for a task, and a full copy of Case 1's tables 12 ms to scatter.
A cheap digest of the driver's tables (pool use, visit count, bit sums of Q and reward sums)
travels with every call and the actor refuses to play on a copy that differs.

Workers keep one built `TrainingEpisodes` per scenario (module cache keyed by the
scenario's JSON digest): plants and kernels are built once per worker process. A worker
begins with the fork server's imports and loads the kernels from the shared numba cache
(NUMBA_CACHE_DIR, inherited from the driver's environment), never compiled per task.
"""

from __future__ import annotations

import asyncio
import contextlib
import hashlib
import os
import re
import signal
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import NoReturn

import numpy as np

from rlspaace.errors import ClusterError, Interrupted, UserError
from rlspaace.rl.merge import PackedDeltas, copy_tables, pack_deltas, same_shapes, unpack_deltas
from rlspaace.rl.trainer import backup_spec, local_rounds, merge_round, play_episode

#: worker side: scenario digest -> TrainingEpisodes (built once per worker, not per task)
_EPISODES: dict = {}
_RUNS: dict = {}  # this worker's validation runs, by ("validation", seed, n)
#: memory of one local worker process with the kernels loaded and a scenario's tables (a
#: bound for the up-front check, not a measurement of every scenario)
WORKER_MEMORY_BYTES = 400 << 20

#: dask config of the local cluster (set the same on the workers of a remote one)
PROFILER_OFF = {"distributed.worker.profile.enabled": False}


#: what the fork server imports once, so that every worker forked from it begins with them
#: (a worker's tasks: training, seeds and sweep points, and distributed's worker itself)
FORKSERVER_PRELOAD = [
    "rlspaace.workflows.parallel",
    "rlspaace.workflows.training",
    "rlspaace.studies.seeds",
    "rlspaace.studies.sweep",
    "rlspaace.sim.runner",
    "distributed",
]


def start_worker_server(from_here: bool = False) -> None:
    """Start the fork server now, in the background, if local workers will come from one:
    its imports then run beside this process's own instead of before the cluster's start.
    With `from_here`, a fork of this process if it has no other thread (`_fork_server`),
    else a fresh one."""
    import multiprocessing

    if local_start_method() == "forkserver":
        from multiprocessing import forkserver

        multiprocessing.set_forkserver_preload(FORKSERVER_PRELOAD)
        if from_here and _fork_server():
            return
        with _workers_ignore_sigint():  # the server's workers then start with it ignored
            forkserver.ensure_running()


def _fork_server() -> bool:
    """Make multiprocessing's fork server a fork of this process, which has imported what a
    worker needs already: a fresh server spends ~0.9 s of a core importing them again, while
    the command waits for its workers. Only while this process has no other thread (a lock
    another thread held at the fork would stay held in the copy: the hang of
    local_start_method), and only on the Pythons whose fork server is known (3.11-3.13:
    `ForkServer.ensure_running` spawns `forkserver.main(listener_fd, alive_r, preload)`;
    this does the same by fork). False if not done (the caller starts a fresh one)."""
    import socket
    import sys
    from multiprocessing import connection, forkserver, resource_tracker, util

    server = forkserver._forkserver
    if not (3, 11) <= sys.version_info[:2] <= (3, 13) or threading.active_count() != 1:
        return False
    if server._forkserver_pid is not None:
        return True  # one runs already (forked or fresh)
    resource_tracker.ensure_running()  # as ensure_running does: the workers share it
    listener = socket.socket(socket.AF_UNIX)
    address = connection.arbitrary_address("AF_UNIX")
    listener.bind(address)
    if not util.is_abstract_socket_namespace(address):
        os.chmod(address, 0o600)
    listener.listen()
    alive_r, alive_w = os.pipe()  # EOF once this process and every worker are gone: it ends
    for stream in (sys.stdout, sys.stderr):  # else each worker writes their buffers again
        stream.flush()
    pid = os.fork()
    if pid == 0:  # the server: no thread but this one, SIGINT ignored (its workers inherit it)
        try:
            os.close(alive_w)
            signal.signal(signal.SIGINT, signal.SIG_IGN)
            # what the command had not imported (distributed, for one): once here, not per worker
            forkserver.main(listener.fileno(), alive_r, FORKSERVER_PRELOAD)
        finally:
            os._exit(0)
    os.close(alive_r)
    listener.close()
    server._forkserver_address, server._forkserver_alive_fd, server._forkserver_pid = address, alive_w, pid
    return True


def local_start_method() -> str:
    """How a LocalCluster starts its workers: "forkserver" where the platform has one, else
    "spawn"; never "fork". distributed forks each worker from its event-loop thread while the
    scheduler's threads run, and a lock one of them holds at that instant stays held in the
    child for ever: the test suite's 3-worker cluster hung with a worker stuck flushing
    sys.stderr (and earlier, forked from a pytest-xdist worker, at start). The fork server is
    a fresh process of one thread that imports FORKSERVER_PRELOAD once, or a command's copy of
    itself taken while it had one thread (start_worker_server); workers fork from it.
    A 2-worker cluster, started with a first task and closed: 1.2 s the first time in a
    process, 0.2 s after; forked from the driver 0.17 s; spawned 0.7-0.8 s."""
    import multiprocessing

    return "forkserver" if "forkserver" in multiprocessing.get_all_start_methods() else "spawn"


def scenario_key(s) -> str:
    """Digest of everything that defines a scenario's runs (its validated JSON)."""
    return hashlib.sha256(s.model_dump_json().encode()).hexdigest()


def training_episodes(s):
    """This process's TrainingEpisodes of `s` (built on first use, then reused)."""
    from rlspaace.sim.runner import TrainingEpisodes

    key = scenario_key(s)
    if key not in _EPISODES:
        _EPISODES.clear()  # one scenario at a time per worker: plants are large
        _EPISODES[key] = TrainingEpisodes(s)
    return _EPISODES[key]


def digest(tables) -> tuple:
    """A cheap fingerprint of tables: pool use, visits, and the wrapping integer sums of the
    bit patterns of Q and the reward sums (a float sum is not: numpy's pairwise sum of the
    same values can differ in the last bit with the array's alignment)."""
    with np.errstate(over="ignore"):
        bits = tuple(int(a.view(np.int64).sum()) for a in (tables.q, tables.r_sum))
    return (tuple(int(u) for u in tables.pool_used), int(tables.n_sa.sum())) + bits


class ResidentTables:
    """Dask actor: one worker's copy of the training tables and the episodes it plays."""

    def __init__(self, s, seed: int, max_decisions: int):
        self.s, self.seed, self.max_decisions = s, int(seed), int(max_decisions)
        # the trainer's round update from the same fields (rlspaace.sim.build.trainer_settings)
        from rlspaace.sim.build import trainer_settings

        self.update = trainer_settings(s).round_update()
        self.tables = None
        self.scratch = None
        self.solved = (-1, None, None, None)  # (token, Q, report, error) of the last update tried
        self._lock = threading.Lock()  # solved and _waiters: play's thread, solution's event loop
        self._waiters: dict = {}  # token -> (event loop, future) of a solution waiting for it
        self._warm()

    def _warm(self) -> None:
        """Build this worker's plants and load its kernels from numba's cache (~0.5 s) before
        the first round: a throw-away episode and validation run on empty tables. The driver
        plays on meanwhile and lets the actors join when this is done (DaskRounds._joined)."""
        from rlspaace.sim.build import new_tables

        ep = training_episodes(self.s)
        tables = new_tables(self.s)
        tables.ensure_capacity(self.max_decisions)
        play_episode(tables, ep.run_episode, ep.sample, self.seed, 0, 1.0, self.max_decisions, copy_tables(tables))
        n = self.s.training.validation_events
        if n:
            _validation_block(self.s, self.seed, n, [0], tables, floor=True)

    def play(self, tables, update: PackedDeltas | None, expect: tuple | None, jobs: list, token: int = -1) -> tuple:
        """Take a copy of `tables` (not None) or apply the previous round's deltas `update`
        (None: the resident tables are already the driver's, as after a round of no episodes);
        check the copy against the driver's digest `expect` (None: the driver checks the
        returned digest itself, DaskRounds.ahead); play `jobs` [(episode, epsilon)]. Returns
        the episodes' stats, their deltas packed, and the copy's digest; the update's Q and
        report are kept under `token` for `solution`."""
        ep = training_episodes(self.s)
        if tables is not None:
            # a copy: arrays unpickled by Dask are views of the message, possibly unaligned,
            # and numba's unaligned variant of the loop ran each episode 2-3x slower here
            self.tables = copy_tables(tables)
        elif update is None:  # the resident tables are up to date (an empty round merged them)
            if self.tables is None:
                raise RuntimeError("resident tables: a round arrived before the tables")
        else:
            try:
                deltas = unpack_deltas(update)
                if self.tables is None:
                    raise RuntimeError("resident tables: a round update arrived before the tables")
                n_actions, gamma = backup_spec(ep.rows, self.tables.n_agents)
                report = merge_round(self.tables, deltas, n_actions, gamma, self.update)
            except Exception as exc:
                self._solve(int(token), None, None, exc)  # a waiting solution fails now, not at its time-out
                raise
            # a copy: the driver may read it (solution) while the episodes below run
            self._solve(int(token), self.tables.q.copy(), report)
        got = digest(self.tables)
        if expect is not None and got != tuple(expect):
            raise RuntimeError(f"resident tables differ from the driver's: {got} against {tuple(expect)}")
        self.tables.ensure_capacity(self.max_decisions)
        if self.scratch is None or not same_shapes(self.scratch, self.tables):
            self.scratch = copy_tables(self.tables)
        played = [
            play_episode(self.tables, ep.run_episode, ep.sample, self.seed, e, eps, self.max_decisions, self.scratch)
            for e, eps in jobs
        ]
        return [stats for stats, _ in played], pack_deltas([d for _, d in played]), got

    def validate(self, expect: tuple, seed: int, n: int, ks: list, floor: bool = False) -> tuple | None:
        """_validation_block of runs `ks` of `n` (DaskValidation) with the greedy policy of the
        resident tables; None if they are not the driver's (digest `expect`)."""
        if self.tables is None or digest(self.tables) != tuple(expect):
            return None
        return _validation_block(self.s, seed, n, ks, self.tables, floor)

    def _solve(self, token: int, q, report, error: Exception | None = None) -> None:
        """Keep an update's result (or its error) and wake the solution waiting for it."""
        with self._lock:
            self.solved = (token, q, report, error)
            waiter = self._waiters.pop(token, None)
        if waiter is not None:
            loop, fut = waiter
            loop.call_soon_threadsafe(_resolve, fut, (q, report), error)

    async def solution(self, token: int, timeout_s: float = 600.0) -> tuple:
        """(Q, report) of the update that play was given with `token`, as soon as play has
        applied it (DaskRounds.ahead). A coroutine: Dask runs it on the worker's event loop,
        beside the episodes that play runs on the actor's thread; it waits on a future that
        play resolves, never polling (a polling loop took the GIL from the episodes)."""
        loop = asyncio.get_running_loop()
        with self._lock:
            if self.solved[0] == token:
                if self.solved[3] is not None:
                    raise self.solved[3]
                return self.solved[1], self.solved[2]
            fut = loop.create_future()
            self._waiters[token] = (loop, fut)
        try:
            return await asyncio.wait_for(fut, timeout_s)
        except TimeoutError:
            raise RuntimeError(f"resident tables: update {token} not applied within {timeout_s:g} s") from None


def _resolve(fut, value, error: Exception | None = None) -> None:
    if fut.done():
        return
    if error is not None:
        fut.set_exception(error)
    else:
        fut.set_result(value)


def shares(items: list, n_remote: int, here: bool) -> list[list]:
    """`items` as [this process's block (empty unless `here`), then n_remote blocks], all
    contiguous and nearly equal; a remote block may be empty."""
    n = n_remote + here
    blocks = split(items, n)
    blocks += [[]] * (n - len(blocks))
    return blocks if here else [[], *blocks]


def split(jobs: list, n: int) -> list[list]:
    """`jobs` cut into at most n contiguous, nearly equal blocks."""
    n = max(1, min(n, len(jobs)))
    q, r = divmod(len(jobs), n)
    out, i = [], 0
    for k in range(n):
        m = q + (1 if k < r else 0)
        out.append(jobs[i : i + m])
        i += m
    return out


class DaskRounds:
    """map_round on a dask.distributed Client (see the module docstring)."""

    def __init__(self, client, s, seed: int, max_decisions: int, *, driver_plays: bool = False):
        # a cluster still starting (Starting): this process plays whole rounds until its
        # actors are up and warm, then they join (the same bits: an episode's outcome is its
        # own, wherever it is played, and the first call to them sends the tables whole)
        self._starting = client if isinstance(client, Starting) else None
        self.client = None if self._starting is not None else client
        self._actor_futures: list = []
        self.s = s
        self.seed = int(seed)
        self.max_decisions = int(max_decisions)
        # this process plays the first block of every round (and validates a share) while
        # the actors play theirs: one process fewer to start and to exchange with
        self.local = None
        if driver_plays:
            ep = training_episodes(s)
            self.local = local_rounds(ep.run_episode, ep.sample, self.seed, self.max_decisions)
        self.n_workers: int | None = None  # blocks per round; None: one per worker
        self.actors: list = []
        self._last = None  # (tables, expected visit count, packed deltas) after the previous call
        self._ahead = None  # (jobs, actor futures) of a round started early (ahead)
        self._token = 0  # numbers the updates sent ahead (ResidentTables.solution)

    def validation(self, seed: int, n: int) -> DaskValidation:
        """Validation.map_runs on this cluster: the runs go to these actors (DaskValidation)."""
        return DaskValidation(self.client, self.s, seed, n, self)

    def join(self) -> None:
        """Wait until the actors are up and warm: every round from now on is spread."""
        self._joined(wait=True)

    def _joined(self, wait: bool = False) -> bool:
        """Whether the actors play this round. They start once the cluster is up and join
        once warm (ResidentTables._warm); until then this process plays whole rounds, and
        waits only if it plays no block (or `wait`)."""
        if self.actors:
            return True
        wait = wait or self.local is None
        if self.client is None:
            self.client = self._starting.get(wait=wait)
            if self.client is None:
                return False
        if not self._actor_futures:
            self._actor_futures = self._start_actors()
        if not wait and not all(f.done() for f in self._actor_futures):
            return False
        futures, self._actor_futures = self._actor_futures, []
        try:
            self.actors = [f.result() for f in futures]
        except Exception as exc:
            self._lost(exc, "while its actors started")
        return True

    def _start_actors(self) -> list:
        # one actor per worker, pinned to it: each block of a round runs on its own core
        workers = sorted(self.client.scheduler_info()["workers"])
        n = min(self.n_workers or len(workers), len(workers))
        return [
            self.client.submit(
                ResidentTables,
                self.s,
                self.seed,
                self.max_decisions,
                actor=True,
                workers=[w],
                allow_other_workers=False,
                pure=False,
            )
            for w in workers[:n]
        ]

    def __call__(self, tables, jobs: list) -> list:
        if not self._joined():
            return self.local(tables, jobs)
        ahead, self._ahead = self._ahead, None
        last = self._last
        # the previous round's deltas are enough when `tables` are the driver's same tables,
        # merged since with exactly them (a new or resumed training sends its tables whole)
        update = last is not None and last[0] is tables and int(tables.n_sa.sum()) == last[1]
        expect = digest(tables)
        merged = False  # the actors merged `last` in a round of no episodes (ahead([]))
        if ahead is not None and not (update and ahead[0] == jobs):
            done = self._wait(ahead[1])
            # not the round asked for: its actors merged `last`. An empty one leaves them
            # holding these very tables (their digest is checked), any other the tables whole
            merged = update and not ahead[0] and done
            update = update and merged
            ahead = None
        if ahead is None:
            delta = None if merged else (last[2] if update else pack_deltas([]))
            futures = self._submit(tables if not update else None, delta, expect, jobs)
        else:
            futures = ahead[1]
        mine = self.local(tables, self._blocks(jobs)[0]) if self.local is not None else []
        results = self._results(futures, jobs)
        for _, _, got in results:
            if got != expect:  # an early round's actors checked nothing (ahead)
                self._last = None
                raise RuntimeError(f"resident tables differ from the driver's: {got} against {expect}")
        out = list(mine)
        for stats, packed, _ in results:
            out.extend(zip(stats, unpack_deltas(packed)))
        # the next round's update: this round's deltas in episode order, packed once
        update_next = pack_deltas([d for _, d in out])
        self._last = (tables, expect[1] + sum(d.decisions for _, d in out), update_next)
        return out

    def ahead(self, jobs: list) -> Callable | None:
        """Start the round `jobs` now, on the tables the driver is about to have: the actors
        merge and plan the last round's deltas with the trainer's own update, and the next
        call with these `jobs` collects the results (after checking the actors' digests
        against the driver's merged tables). Returns merge_round's `solved`: the first
        actor's Q and report of that update, so the driver need not plan the same model
        again (None if nothing was started, or if this process plays a block: it then plans
        itself, beside the actors, and starts its block sooner than their Q would arrive).
        Results bit for bit those of a call."""
        if self._last is None or not self.actors:
            return None
        self._token += 1
        token, actor = self._token, self.actors[0]
        try:
            self._ahead = (list(jobs), self._submit(None, self._last[2], None, jobs, token))
        except Exception as exc:  # an actor whose worker is already known lost refuses the call
            self._lost(exc, _round_text(jobs))
        if self.local is not None:
            return None  # this process plans beside the actors: sooner than their Q arrives

        def solved() -> tuple:
            try:
                return actor.solution(token).result()
            except Exception as exc:
                self._lost(exc, "while planning")

        return solved

    def quiesce(self) -> None:
        """Wait until a round started ahead has finished on every actor, its results kept for
        the next call: validation tasks then run on idle workers, never beside an actor's
        episodes, with which they share the worker's TrainingEpisodes (plants, scratch
        buffers). Run side by side, the two corrupted each other: Case 4 with `--workers 2`
        stopped after 1104 episodes instead of one process's 1600."""
        if self._ahead is not None:
            self._wait(self._ahead[1])  # an error comes back when the round is collected

    def settle(self) -> None:
        """Wait for a round started ahead that nobody collected (the run stopped after the
        previous round); its results are dropped and the next call sends the tables whole."""
        if self._ahead is not None:
            self._wait(self._ahead[1])
            self._ahead, self._last = None, None

    def _blocks(self, jobs: list) -> list[list]:
        """The round's blocks: this process's, then one per actor (every actor takes the update)."""
        return shares(jobs, len(self.actors), self.local is not None)

    def _submit(self, tables, update, expect, jobs: list, token: int = -1) -> list:
        blocks = self._blocks(jobs)[1:]
        return [actor.play(tables, update, expect, block, token) for actor, block in zip(self.actors, blocks)]

    def _results(self, futures: list, jobs: list) -> list:
        try:
            return [f.result() for f in futures]
        except Exception as exc:
            self._lost(exc, _round_text(jobs))

    def _lost(self, exc: Exception, when: str) -> NoReturn:
        """Raise `exc` if it is the work's own (a diverged episode, a bug), else a ClusterError
        saying `when` the cluster failed; a later call then starts afresh from whole tables."""
        if not lost_cluster(exc):
            raise exc
        self.actors, self._last = [], None
        raise ClusterError(f"the Dask cluster failed {when} ({type(exc).__name__}: {exc})") from exc

    @staticmethod
    def _wait(futures: list) -> bool:
        """Wait for every future; True if none failed. Its outcome is the collector's (or
        nobody's, if dropped)."""
        ok = True
        for f in futures:
            try:
                f.result()
            except Exception:
                ok = False
        return ok


def _round_text(jobs: list) -> str:
    return f"during the round of episodes {jobs[0][0]}-{jobs[-1][0]}"


def validation_rows(s, seed: int, n: int, k: int, tables, floor: bool = False) -> tuple:
    """Worker task: _validation_block of validation run `k` of `n` (training seed `seed`) with
    the greedy policy of `tables` (rlspaace.sim.runner.Validation)."""
    # a copy: arrays unpickled by Dask may be unaligned views (see ResidentTables.play)
    return _validation_block(s, seed, n, [k], copy_tables(tables), floor)


def _validation_block(s, seed: int, n: int, ks: list, tables, floor: bool = False) -> tuple:
    """validation_block of validation runs `ks` of `n` on this process's episodes."""
    ep = training_episodes(s)
    return validation_block(ep, [_validation_run(s, ep, seed, n, k) for k in ks], tables, floor)


def validation_block(ep, runs: list, tables, floor: bool = False) -> tuple:
    """(the metric rows of `runs` on TrainingEpisodes `ep` with the greedy policy of `tables`,
    with `floor` the baseline's rows of the same runs, else None)."""
    rows = [ep.event_metrics(run, tables, ep.rows) for run in runs]
    return rows, ([ep.floor_metrics(run) for run in runs] if floor else None)


def joined_blocks(blocks: list[tuple]) -> tuple:
    """One (rows, baseline rows or None) of validation_block results in run order."""
    rows = [r for got, _ in blocks for r in got]
    if blocks[0][1] is None:
        return rows, None
    return rows, [r for _, base in blocks for r in base]


def _validation_run(s, ep, seed: int, n: int, k: int):
    """Validation run `k` of `n` of training seed `seed`, drawn once per worker."""
    from rlspaace.sim.runner import validation_runs

    key = ("validation", scenario_key(s), int(seed), int(n))
    if key not in _RUNS:
        _RUNS.clear()
        _RUNS[key] = validation_runs(ep, seed, n)
    return _RUNS[key][k]


class DaskValidation:
    """Validation.map_runs on a cluster; the rows are those of one process (the same
    deterministic runs). With `rounds` (the training's DaskRounds), the runs go to its actors
    when their resident tables are the driver's (digest), as after every merged round of
    `train`: one actor call per worker, no tables sent. Otherwise the tables are sent once to
    every worker and each run is a task (each costs a scheduler round trip, ~16 ms here)."""

    def __init__(self, client, s, seed: int, n: int, rounds: DaskRounds | None = None):
        self.client, self.s, self.seed, self.n = client, s, int(seed), int(n)
        # the actors draw the runs from their own scenario: only the same one will do
        same = rounds is not None and scenario_key(rounds.s) == scenario_key(s)
        self.rounds = rounds if same else None

    def __call__(self, tables, floor: bool = False) -> tuple:
        """(rows of every run, the baseline's rows of every run with `floor`, else None)."""
        if self.rounds is not None and self.rounds.local is not None and not self.rounds.actors:
            # the actors have not joined (a cluster still starting): this process plays on
            return _validation_block(self.s, self.seed, self.n, list(range(self.n)), tables, floor)
        try:
            rows = self._on_actors(tables, floor)
            return rows if rows is not None else self._as_tasks(tables, floor)
        except Exception as exc:
            if not lost_cluster(exc):
                raise
            raise ClusterError(f"the Dask cluster failed during a validation ({type(exc).__name__}: {exc})") from exc

    def _on_actors(self, tables, floor: bool) -> tuple | None:
        actors = self.rounds.actors if self.rounds is not None else []
        if not actors:
            return None
        expect = digest(tables)
        # with the driver playing a block it validates the first share too
        blocks = shares(list(range(self.n)), len(actors), self.rounds.local is not None)
        futures = [a.validate(expect, self.seed, self.n, b, floor) for a, b in zip(actors, blocks[1:])]
        mine = _validation_block(self.s, self.seed, self.n, blocks[0], tables, floor)
        got = [f.result() for f in futures]
        if any(g is None for g in got):
            return None  # an actor's copy is not these tables (e.g. before its first update)
        return joined_blocks([mine, *got])

    def _as_tasks(self, tables, floor: bool) -> tuple:
        # hash=False: equal tables would share a content key, and an earlier call's release of
        # it cancels this call's tasks ("lost dependencies", dask/distributed#4612)
        client = self.client if self.client is not None else self.rounds.client
        ref = client.scatter(tables, broadcast=True, hash=False)
        futures = [
            client.submit(validation_rows, self.s, self.seed, self.n, k, ref, floor, pure=False) for k in range(self.n)
        ]
        return joined_blocks([f.result() for f in futures])


#: episodes per worker and round below which parallel training is not expected to gain
#: (each round costs an actor round trip, the workers' merge and the slower block's wait;
#: docs/scaling.md has the measured speed-ups per round size)
MIN_EPISODES_PER_WORKER = 8


def round_size_note(round_episodes: int, workers: int | None) -> str | None:
    """A note when `workers` local workers would get too few of a round's episodes to gain."""
    if workers is None or workers < 2 or round_episodes >= MIN_EPISODES_PER_WORKER * workers:
        return None
    return (
        f"note: rounds of {round_episodes} episodes give each of the {workers} workers "
        f"{round_episodes / workers:g} per round, too few for the per-round exchange to pay off: "
        f"parallel training may run slower than one process. training.round_episodes >= "
        f"{MIN_EPISODES_PER_WORKER * workers} gains (it changes the result; docs/scaling.md)"
    )


def lost_cluster(exc: BaseException) -> bool:
    """True for what Dask raises when a worker, the scheduler or a connection went away:
    connection and time-out errors (OSError, TimeoutError), cancelled futures, a task whose
    workers kept dying (KilledWorker), a call to an actor whose worker is gone. An exception
    raised by the work itself comes back as itself (a DivergenceError, a bug) and is not."""
    import concurrent.futures

    distributed = _distributed()
    if isinstance(exc, (OSError, TimeoutError, concurrent.futures.CancelledError, distributed.KilledWorker)):
        return True
    return isinstance(exc, RuntimeError) and "Worker holding Actor was lost" in str(exc)


def _distributed():
    try:
        import distributed
    except ImportError:  # pragma: no cover - a core dependency
        raise UserError("parallel runs need dask.distributed: pip install 'distributed'") from None
    return distributed


@contextlib.contextmanager
def cluster(workers: int | None = None, scheduler: str | None = None, *, oversubscribe: bool = False) -> Iterator:
    """A dask.distributed Client: on `scheduler` if given, else on a LocalCluster of
    `workers` processes (one thread each). UserError if the scheduler cannot be reached, or
    (check_workers) for more workers than the cores unless `oversubscribe` (tests of
    determinism across worker counts)."""
    distributed = _distributed()
    if scheduler is not None:
        check_scheduler_address(scheduler)
        try:
            client = distributed.Client(scheduler, timeout="10s")
        except (OSError, TimeoutError, ValueError, TypeError) as exc:
            raise UserError(f"--scheduler {scheduler}: cannot connect to a Dask scheduler there ({exc})") from None
        with client:
            yield client
        return
    n = int(workers or 1)
    check_workers(n, oversubscribe=oversubscribe)
    with _local_cluster(n) as lc, distributed.Client(lc) as client:
        yield client


def _local_cluster(n: int):
    """A started LocalCluster of `n` one-thread worker processes."""
    # worker processes inherit os.environ, where rlspaace.runtime put NUMBA_CACHE_DIR.
    # Dask's sampling profiler is off: its thread competes for the GIL with the compiled
    # loop (which holds it) at every return to Python, and halved the workers' speed here.
    import dask

    distributed = _distributed()
    start_worker_server()  # now, unless a command started it at its option check (cli _scale_options)
    start = {"distributed.worker.multiprocessing-method": local_start_method()}
    with dask.config.set({**PROFILER_OFF, **start}), _workers_ignore_sigint():
        return distributed.LocalCluster(
            n_workers=n, threads_per_worker=1, processes=True, dashboard_address=":0", silence_logs=40
        )


@contextlib.contextmanager
def task_pool(workers: int | None = None, scheduler: str | None = None, soon: bool = False) -> Iterator[tuple]:
    """(client, share) for independent tasks; with `soon` a local cluster's client is a
    `Starting` (its Client once up) and this process need not wait for it. Locally this
    process is one of the `workers`: the cluster has workers - 1 and `share` is `workers`, so
    that side_by_side runs every `share`-th call here instead of idling while the cluster
    works (a worker fewer to start; with 2 workers one process beside this one). On
    `scheduler` every call goes to the cluster (share 0)."""
    if scheduler is not None:
        with cluster(scheduler=scheduler) as client:
            yield client, 0
        return
    n = int(workers or 1)
    if n < 2:
        raise ValueError(f"task_pool: {n} worker(s); this process alone needs no cluster")
    check_workers(n)
    if soon and local_start_method() == "forkserver":
        with Starting(n - 1) as starting:
            yield starting, n
        return
    with cluster(workers=n - 1) as client:
        yield client, n


class Starting:
    """A local cluster of `n` workers starting in a background thread (task_pool with
    `soon`), so that this process works meanwhile: the fork server's imports and the
    workers' start took ~1.0 s of `train case1 --workers 2`'s 5.3 s, all of it with the
    driver waiting. `get(wait)` is the Client once it is up (None while it starts, unless
    `wait`); ClusterError if it failed to start. Only with the fork server: its workers
    ignore SIGINT from the server (start_worker_server, from this thread), where a spawned
    worker takes the disposition of the thread that starts it, and only the main thread
    may set one (_workers_ignore_sigint)."""

    def __init__(self, n: int):
        start_worker_server()
        self._up = threading.Event()  # set when the start ended, its `then` calls run
        self._lock = threading.Lock()
        self._then: list[Callable] | None = []  # None once the client is there
        self._cluster = self._client = self._error = None
        self.up_s: float | None = None  # time.monotonic() when the client was there
        threading.Thread(target=self._start, args=(n,), name="rlspaace-cluster-start", daemon=True).start()

    def _start(self, n: int) -> None:
        # not `with Client`: its context variable could not be reset from the thread that
        # closes it (__exit__)
        try:
            self._cluster = _local_cluster(n)
            self._client = _distributed().Client(self._cluster)
            self.up_s = time.monotonic()
            with self._lock:
                todo, self._then = self._then, None
            for fn in todo:
                fn(self._client)
        except BaseException as exc:  # noqa: BLE001 - handed to the thread that asks (get)
            self._error = exc
        finally:
            self._up.set()

    def then(self, fn: Callable) -> None:
        """`fn(client)` as soon as the cluster is up: in the starting thread, or now if it is
        up already. An error of the start or of `fn` comes back from `get`."""
        with self._lock:
            if self._then is not None and not self._up.is_set():
                self._then.append(fn)
                return
        fn(self.get())

    def get(self, wait: bool = True):
        if not wait and not self._up.is_set():
            return None
        self._up.wait()
        if self._error is not None:
            exc = self._error
            if isinstance(exc, (UserError, ClusterError)):
                raise exc
            raise ClusterError(f"the local Dask cluster did not start ({type(exc).__name__}: {exc})") from exc
        return self._client

    def __enter__(self) -> Starting:
        return self

    def __exit__(self, *exc_info) -> None:
        self._up.wait()  # a cluster still starting is closed once it is up, never left behind
        for part in (self._client, self._cluster):
            if part is not None:
                part.close()


class Outcome:
    """A call's result or error, read like a Dask future (`result()` returns or raises). A
    stop asked for (Interrupted, Ctrl-C) is not kept: it leaves at once."""

    def __init__(self, fn: Callable, *args, **kwargs):
        try:
            self._value, self._error = fn(*args, **kwargs), None
        except Interrupted:
            raise
        except Exception as exc:
            self._value, self._error = None, exc

    def result(self):
        if self._error is not None:
            raise self._error
        return self._value


def side_by_side(client, calls: list[tuple], share: int, between: Callable | None = None) -> list:
    """A future per call (fn, args, kwargs), in call order: calls 0, share, 2 share, ... run
    in this process after the others were submitted (share 0: none), the rest on `client`.
    `between(futures)` runs after each local call with the {index: future} so far (to take
    in the finished work as it ends)."""
    here = set(range(0, len(calls), share)) if share > 0 else set()
    out: dict = {}

    def submit(c) -> None:
        for k, (fn, args, kwargs) in enumerate(calls):
            if k not in here:
                out[k] = c.submit(fn, *args, pure=False, **kwargs)

    if isinstance(client, Starting):
        client.then(submit)  # once the cluster is up; this process begins its calls now
    else:
        submit(client)
    for k in sorted(here):
        fn, args, kwargs = calls[k]
        out[k] = Outcome(fn, *args, **kwargs)
        if between is not None:
            between(dict(out))  # a copy: the cluster's start may be adding its futures
    if isinstance(client, Starting):
        client.get()  # its futures are submitted (or the start failed: ClusterError)
    return [out[k] for k in range(len(calls))]


@contextlib.contextmanager
def _workers_ignore_sigint() -> Iterator[None]:
    """SIGINT ignored while the local workers start, so that they start with it ignored
    (an ignored signal stays ignored through fork and exec, and a spawned Python then
    installs no KeyboardInterrupt handler): a terminal's Ctrl-C goes to the whole process group, and
    only the driver may take it (it finishes the round, checkpoints, exits 130). Before,
    the workers died of it and the run ended as "the Dask cluster failed" (exit 3). A
    Ctrl-C during the few seconds of the start is ignored."""
    if threading.current_thread() is not threading.main_thread():
        yield  # signal dispositions can only be changed from the main thread
        return
    old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)


_ADDRESS = re.compile(r"^(?:(?:tcp|tls|inproc|ucx|ws|wss)://)?(?:\[[0-9A-Fa-f:]+\]|[A-Za-z0-9_.-]+):(\d{1,5})$")


def check_scheduler_address(address: str) -> None:
    """`[tcp://]host:port` (port 1-65535), or a UserError saying what was expected."""
    m = _ADDRESS.match(address.strip())
    if m is None or not 1 <= int(m.group(1)) <= 65535:
        raise UserError(
            f"--scheduler {address!r}: expected a Dask scheduler address like tcp://host:8786 "
            "(protocol optional, a host name or IP and a port 1-65535)"
        )


def usable_cores() -> int:
    """The cores this process may run on (its CPU affinity), at least 1."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


def check_workers(n: int, *, oversubscribe: bool = False, processes: bool = True) -> None:
    """Refuse before any process starts: fewer than 1 worker, more than the usable cores
    (`--workers 64` on 2 cores started 64 processes and was killed after 190 s), or, for
    worker `processes`, more than the available memory holds at WORKER_MEMORY_BYTES each
    (a thread adds only its own plants, rlspaace.workflows.threads)."""
    if n < 1:
        raise UserError(f"--workers must be >= 1, got {n}")
    cores = usable_cores()
    if n > cores and not oversubscribe:
        raise UserError(
            f"--workers {n}: this machine lets rlspaace use {cores} core(s); at most {cores} workers "
            "run side by side (each worker is a process or a thread busy on one core). Use --workers "
            f"{cores}, or --scheduler to use a cluster"
        )
    available = _available_memory_bytes() if processes else None
    if available is not None and n * WORKER_MEMORY_BYTES > available:
        raise UserError(
            f"--workers {n}: each worker process needs about {WORKER_MEMORY_BYTES >> 20} MiB and "
            f"{available >> 20} MiB are available; use at most {max(1, available // WORKER_MEMORY_BYTES)}"
        )


def _available_memory_bytes() -> int | None:
    """MemAvailable of /proc/meminfo (None where there is none)."""
    with contextlib.suppress(OSError, ValueError):
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) * 1024
    return None


def check_scale(workers: int | None, scheduler: str | None, processes: bool = True) -> None:
    """The checks a cluster start makes of --workers / --scheduler, made before anything is
    written (a refused run left an empty results folder behind); `processes`: the local
    workers are processes, not threads (check_workers)."""
    if scheduler is not None:
        check_scheduler_address(scheduler)
    elif workers is not None:
        check_workers(workers, processes=processes)


def wants_cluster(workers: int | None, scheduler: str | None) -> bool:
    """True if the options ask for Dask (more than one worker, or a scheduler address)."""
    return scheduler is not None or (workers is not None and workers > 1)
