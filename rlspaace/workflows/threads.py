"""Training rounds on threads of this process: `train --workers N` on one machine.

The compiled loop releases the GIL (rlspaace.engine.loop.run, `nogil=True`), so threads of
one process play a round's episodes side by side with nothing to start: no worker process,
no imports, no tables sent, the round's start tables read in place. Each thread has its own
TrainingEpisodes (a plant is mutable state); a round's episodes are cut into one contiguous
block per thread (parallel.split) and come back in episode order, so the trainer's result is
that of one process, bit for bit. The calling thread plays the first block. The round's
planning is shared the same way, by (agent, paradigm) pair (`plan`), and so are the
validation runs (`validation`).

The Python part of an episode (its set-up, the stop rule's checks, its delta) holds the GIL,
so threads gain less than processes per core and stop gaining near 2x whatever their
number; a Dask cluster of processes (parallel.DaskRounds) is the path past that.
docs/scaling.md has the measured speed-ups of both.
"""

from __future__ import annotations

from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor, wait

import numpy as np

from rlspaace.rl.planning import plan
from rlspaace.rl.trainer import local_rounds
from rlspaace.sim.runner import TrainingEpisodes, validation_runs
from rlspaace.workflows.parallel import joined_blocks, split, validation_block


class ThreadRounds:
    """map_round on `n` threads of this process (the caller's and n - 1 more); a context
    manager that stops the extra threads on exit."""

    def __init__(self, s, seed: int, max_decisions: int, n: int):
        if n < 1:
            raise ValueError(f"ThreadRounds needs n >= 1 threads, got {n}")
        self.s, self.seed, self.n_workers = s, int(seed), int(n)
        self.episodes = [TrainingEpisodes(s) for _ in range(self.n_workers)]
        self._play = [local_rounds(e.run_episode, e.sample, self.seed, int(max_decisions)) for e in self.episodes]
        self._pool = ThreadPoolExecutor(self.n_workers - 1, "rlspaace-worker") if self.n_workers > 1 else None

    def __enter__(self) -> ThreadRounds:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        """Stop the extra threads (a block still playing finishes first)."""
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)

    def __call__(self, tables, jobs: list) -> list:
        calls = [lambda k=k, b=b: self._play[k](tables, b) for k, b in enumerate(split(jobs, self.n_workers))]
        return [r for got in self._spread(calls) for r in got]

    def plan(self, tables, n_actions, gamma, residual: float, max_sweeps: int) -> np.ndarray:
        """rl.planning.plan with the (agent, paradigm) pairs shared among the threads. No pair
        reads another's values, so Q and the report are one process's, bit for bit. Largest
        pair first, to the least loaded thread (weight: the pair's tried (s, a) count)."""
        n_actions = np.asarray(n_actions)
        pairs = [(g, p) for g in range(n_actions.shape[0]) for p in range(n_actions.shape[1]) if n_actions[g, p] > 0]
        if self.n_workers < 2 or len(pairs) < 2:
            return plan(tables, n_actions, gamma, residual, max_sweeps)
        weight = {gp: int(np.count_nonzero(tables.n_sa[gp])) for gp in pairs}
        groups, load = [[] for _ in range(self.n_workers)], [0] * self.n_workers
        for gp in sorted(pairs, key=lambda gp: (-weight[gp], gp)):
            k = min(range(self.n_workers), key=lambda k: (load[k], k))
            groups[k].append(gp)
            load[k] += weight[gp]

        def solve(group: list) -> np.ndarray:
            mine = np.zeros_like(n_actions)  # plan skips the pairs without actions
            for g, p in group:
                mine[g, p] = n_actions[g, p]
            return plan(tables, mine, gamma, residual, max_sweeps)

        # each pair's report is non-zero in one group's only: the sum is exact
        return sum(self._spread([lambda grp=grp: solve(grp) for grp in groups if grp]))

    def validation(self, seed: int, n: int) -> Callable:
        """Validation.map_runs (rlspaace.sim.runner) on these threads: the runs split in
        contiguous blocks, each thread's drawn from its own episodes (the same runs)."""
        runs = [validation_runs(e, seed, n) for e in self.episodes]
        ks = split(list(range(int(n))), self.n_workers)

        def block(k: int, tables, floor: bool) -> tuple:
            return validation_block(self.episodes[k], [runs[k][i] for i in ks[k]], tables, floor)

        def map_runs(tables, floor: bool = False) -> tuple:
            return joined_blocks(self._spread([lambda k=k: block(k, tables, floor) for k in range(len(ks))]))

        return map_runs

    def _spread(self, calls: list) -> list:
        """[call() for call in calls], the first in this thread, the others on the pool. Every
        block finishes before anything is returned or raised (none then reads tables the
        caller goes on with); an error is the first failing block's, in block order: the
        earliest episode's, as in one process."""
        futures = [self._pool.submit(c) for c in calls[1:]] if len(calls) > 1 else []
        try:
            first = calls[0]()
        finally:
            wait(futures)
        return [first, *(f.result() for f in futures)]
