"""Checks made before the first training episode, so that nothing found only at write time
throws finished training away (issue 13, item 3); and the results lock held by the commands
that write one scenario's results (evaluate, simulate, tune).

`check_training` refuses (PreflightError, exit 2):
* a seed outside [0, 2**63 - 1] or a name that cannot be a results folder (a scenario copied
  in code skips validation, e.g. reproduce's other seeds);
* agent tables whose dense part alone exceeds the per-agent size limit
  (rl.tables.AGENT_SIZE_LIMIT_BYTES), known from the bin and action counts;
* a results folder that cannot be created or written (a probe file is written and removed),
  or whose file system has less free space than the largest the training file can be;
* a training episode whose recorded waveforms exceed the memory limit;
* a set-point distribution whose start (from_pu, from_max_pu) has no steady state within
  the inverter's limits (rlspaace.sim.targets): the plant refuses every such episode.
"""

from __future__ import annotations

import functools
import os
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path

from rlspaace import store
from rlspaace.engine.simulate import check_record_memory
from rlspaace.errors import UserError
from rlspaace.rl.tables import AGENT_SIZE_LIMIT_BYTES
from rlspaace.scenario.schema import MAX_SEED, Scenario
from rlspaace.sim import targets
from rlspaace.sim.build import table_shape, trainer_settings
from rlspaace.slots import N_PARADIGMS

#: bytes per (state, action) of the dense tables: q, n_sa, r_sum, head (8 bytes each)
_DENSE_BYTES_PER_SA = 4 * 8
#: bytes per successor-pool entry: state, count, next (int64 each)
_POOL_BYTES_PER_ENTRY = 3 * 8
#: free space kept beyond the training file: HDF5 metadata, the temporary copy's rename
_SPACE_MARGIN_BYTES = 16 * 2**20


class PreflightError(UserError):
    """A training run that would fail after its episodes, refused before the first (exit 2)."""


@dataclass(frozen=True)
class TrainingEstimate:
    """Per-agent sizes of the training file's tables, bytes."""

    dense_bytes: int  # q, n_sa, r_sum, head: known before training
    pool_max_bytes: int  # successor pool if every decision of every episode added an entry
    n_agents: int

    @property
    def max_file_bytes(self) -> int:
        return self.n_agents * (self.dense_bytes + self.pool_max_bytes)


def estimate_training(s: Scenario, max_episodes: int | None = None, settings=None) -> TrainingEstimate:
    """Sizes of the tables rlspaace.sim.build.new_tables allocates (without allocating them)."""
    n_agents, n_s, n_a = table_shape(s)
    # q has one extra (terminal) state row; the others S rows
    dense = N_PARADIGMS * (8 * (n_s + 1) * n_a + 3 * 8 * n_s * n_a)
    settings = trainer_settings(s, max_episodes) if settings is None else settings
    entries = min(settings.n_episodes * settings.max_decisions_per_episode, N_PARADIGMS * n_s * n_a * n_s)
    return TrainingEstimate(dense_bytes=dense, pool_max_bytes=_POOL_BYTES_PER_ENTRY * entries, n_agents=n_agents)


def _probe_writable(folder: Path, need_bytes: int) -> None:
    try:
        folder.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(prefix=".preflight.", suffix=".tmp", dir=folder)
        try:
            os.write(fd, b"rlspaace pre-flight probe\n")
            os.fsync(fd)
        finally:
            os.close(fd)
            os.unlink(probe)
    except OSError as exc:
        raise PreflightError(
            f"{folder}: the results folder cannot be written ({exc.strerror or exc}); "
            "choose another --results-dir or fix its permissions before training"
        ) from None
    free = shutil.disk_usage(folder).free
    if free < need_bytes + _SPACE_MARGIN_BYTES:
        raise PreflightError(
            f"{folder}: {free / 2**20:.1f} MiB free, but the training file can take up to "
            f"{need_bytes / 2**20:.1f} MiB (+{_SPACE_MARGIN_BYTES / 2**20:.0f} MiB margin); free space first"
        )


def check_training(
    s: Scenario, *, results_dir: Path, max_episodes: int | None = None, settings=None
) -> TrainingEstimate:
    """Everything a `train` of `s` could fail on at write time, checked now (PreflightError);
    `settings`: the run's trainer settings (rlspaace.sim.build.trainer_settings)."""
    if isinstance(s.seed, bool) or not isinstance(s.seed, int) or not 0 <= s.seed <= MAX_SEED:
        raise PreflightError(f"seed {s.seed!r}: expected an integer in [0, 2**63 - 1]")
    out = store.training_file(results_dir, s.name)  # the store's own name and path checks
    est = estimate_training(s, max_episodes, settings)
    if est.dense_bytes > AGENT_SIZE_LIMIT_BYTES:
        rl = s.rl_spaace_of(s.supervised_inverters[0].name) if s.supervised_inverters else s.controllers.rl_spaace
        raise PreflightError(
            f"scenario {s.name!r}: one agent's tables would take {est.dense_bytes / 2**20:.1f} MiB "
            f"({rl.n_e_bins} x {rl.n_de_bins} states, 3 paradigms), above the "
            f"{AGENT_SIZE_LIMIT_BYTES / 2**20:.0f} MiB limit: reduce n_e_bins * n_de_bins or the action count"
        )
    starts = targets.infeasible_training_starts(s)
    if starts:
        raise PreflightError(
            f"{starts[0].message}: every training episode of that distribution starts there, and the plant has "
            "no steady-state start (`rlspaace steady-state --all-targets` lists every point); lower the "
            "distribution's start or change the inverter"
        )
    comm = min(s.comm_interval_of(inv.name) for inv in s.supervised_inverters)
    t_ep = s.training.t_end_s
    check_record_memory(int(round(t_ep / comm)) + 1, len(s.inverters), 0, comm, t_ep)
    # the pool grows with what training visits: its bound may exceed the limit without the
    # file doing so; only the free space is checked against it
    _probe_writable(out.parent, est.max_file_bytes)
    with store.results_lock(out.parent, "rlspaace train (pre-flight)"):
        pass  # another process writing this scenario's results is refused now, not after training
    return est


def holding_results_lock(command: str):
    """Decorator of a workflow `fn(s, *, results_dir, ...)`: the scenario's results lock is held
    for the whole call, so a second concurrent run of the same name is refused at its start."""

    def wrap(fn):
        @functools.wraps(fn)
        def locked(s, *args, results_dir, **kwargs):
            with store.results_lock(store.scenario_dir(results_dir, s.name), command):
                return fn(s, *args, results_dir=results_dir, **kwargs)

        return locked

    return wrap
