"""Training rounds and independent tasks on a Dask cluster (dask.distributed).

`cluster(workers=N)` starts a LocalCluster of N single-threaded worker processes;
`cluster(scheduler=ADDRESS)` connects to a running scheduler. `DaskRounds` is the
trainer's `map_round` (rlspaace.rl.trainer.train): the round's start tables are sent once
to every worker, the episodes are split into one contiguous block per worker, and the
(stats, delta) pairs come back in episode order, so the trainer's result is that of one
process.

Workers keep one built `TrainingEpisodes` per scenario (module cache keyed by the
scenario's JSON digest): plants and kernels are built once per worker process, and the
kernels load from the shared numba cache (NUMBA_CACHE_DIR, inherited from the driver's
environment by a LocalCluster), never compiled per task.
"""

from __future__ import annotations

import contextlib
import hashlib
from typing import Iterator

from rlspaace.errors import UserError
from rlspaace.rl.trainer import play_episode

#: worker side: scenario digest -> TrainingEpisodes (built once per worker, not per task)
_EPISODES: dict = {}
#: dask config of the local cluster (set the same on the workers of a remote one)
PROFILER_OFF = {"distributed.worker.profile.enabled": False}


def scenario_key(s) -> str:
    """Digest of everything that defines a scenario's runs (its validated JSON)."""
    return hashlib.sha256(s.model_dump_json().encode()).hexdigest()


def training_episodes(s):
    """This process's TrainingEpisodes of `s` (built on first use, then reused)."""
    from rlspaace.runner import TrainingEpisodes

    key = scenario_key(s)
    if key not in _EPISODES:
        _EPISODES.clear()  # one scenario at a time per worker: plants are large
        _EPISODES[key] = TrainingEpisodes(s)
    return _EPISODES[key]


def play_block(s, tables, jobs, seed: int, max_decisions: int) -> list:
    """Worker task: the episodes `jobs` [(episode, epsilon)] of one round on `tables`."""
    ep = training_episodes(s)
    return [play_episode(tables, ep.run_episode, ep.sample, seed, e, eps, max_decisions) for e, eps in jobs]


def split(jobs: list, n: int) -> list[list]:
    """`jobs` cut into at most n contiguous, nearly equal blocks."""
    n = max(1, min(n, len(jobs)))
    q, r = divmod(len(jobs), n)
    out, i = [], 0
    for k in range(n):
        m = q + (1 if k < r else 0)
        out.append(jobs[i:i + m])
        i += m
    return out


class DaskRounds:
    """map_round on a dask.distributed Client (see the module docstring)."""

    def __init__(self, client, s, seed: int, max_decisions: int):
        self.client = client
        self.s_future = client.scatter(s, broadcast=True, hash=False)
        self.seed = int(seed)
        self.max_decisions = int(max_decisions)
        self.n_workers: int | None = None  # blocks per round; None: one per worker

    def __call__(self, tables, jobs: list) -> list:
        # one block per worker, pinned to it: left free, the scheduler may queue two
        # blocks on one worker (it did here), which serialises the round
        workers = sorted(self.client.scheduler_info()["workers"])
        t_future = self.client.scatter(tables, broadcast=True, hash=False)
        blocks = split(jobs, self.n_workers or len(workers))
        futures = [self.client.submit(play_block, self.s_future, t_future, block, self.seed, self.max_decisions,
                                      pure=False, workers=[workers[i % len(workers)]], allow_other_workers=False)
                   for i, block in enumerate(blocks)]
        out = []
        for block in self.client.gather(futures):
            out.extend(block)
        return out


def _distributed():
    try:
        import distributed
    except ImportError:  # pragma: no cover - a core dependency
        raise UserError("parallel runs need dask.distributed: pip install 'distributed'") from None
    return distributed


@contextlib.contextmanager
def cluster(workers: int | None = None, scheduler: str | None = None) -> Iterator:
    """A dask.distributed Client: on `scheduler` if given, else on a LocalCluster of
    `workers` processes (one thread each). UserError if the scheduler cannot be reached."""
    distributed = _distributed()
    if scheduler is not None:
        try:
            client = distributed.Client(scheduler, timeout="10s")
        except (OSError, TimeoutError) as exc:
            raise UserError(f"--scheduler {scheduler}: cannot connect to a Dask scheduler there ({exc})") from None
        with client:
            yield client
        return
    n = int(workers or 1)
    if n < 1:
        raise UserError(f"--workers must be >= 1, got {n}")
    # worker processes inherit os.environ, where rlspaace/__init__ put NUMBA_CACHE_DIR.
    # Dask's sampling profiler is off: its thread competes for the GIL with the compiled
    # loop (which holds it) at every return to Python, and halved the workers' speed here.
    import dask

    with dask.config.set(PROFILER_OFF), distributed.LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=":0",
                                  silence_logs=40) as lc, distributed.Client(lc) as client:
        yield client


def wants_cluster(workers: int | None, scheduler: str | None) -> bool:
    """True if the options ask for Dask (more than one worker, or a scheduler address)."""
    return scheduler is not None or (workers is not None and workers > 1)
