"""A training run that survives interruption: the body of `rlspaace train`.

* the scenario's results folder is locked for the whole run (store.results_lock);
* a checkpoint (store.checkpoint) is written atomically at the first round boundary after
  every `training.checkpoint_every_episodes` episodes (from a copy, in a thread, while the
  training goes on: BackgroundWrites), and after the last round, before the training file;
  the checkpoint is removed once the training file is in place;
* `resume=True` continues from the checkpoint; rounds start at fixed episode indices and
  every episode's random stream is keyed by its index, so the resumed run ends with the
  tables of an uninterrupted one;
* Ctrl-C or SIGTERM: the running round finishes, a checkpoint is written and
  errors.Interrupted is raised (exit 130); a second Ctrl-C stops at once;
* the last_scenario pointer is written here, after the training file, for runs of a
  scenario loaded from a file.
"""

from __future__ import annotations

import contextlib
import copy
import json
import signal
import threading
import time
from dataclasses import asdict
from pathlib import Path

from rlspaace import store
from rlspaace.errors import ClusterError, Interrupted, UserError
from rlspaace.rl.trainer import STOP_BUDGET, TrainingState
from rlspaace.sim import library as api
from rlspaace.sim import table_fit
from rlspaace.sim.build import trainer_settings
from rlspaace.store import provenance
from rlspaace.workflows import parallel, preflight, threads


class BackgroundWrites:
    """Periodic checkpoints written in a thread while training goes on, one at a time: a
    write took 16 % of Case 1's training (4 checkpoints, ~110 ms each, mostly h5py) and
    stalled every round it fell in. The episodes' kernels release the GIL
    (rlspaace.engine.loop.run, rlspaace.rl.planning._plan), so the writer runs beside them.
    `wait` joins the write in flight and raises its error (a ResultFileError: a full disk)."""

    def __init__(self):
        self._thread: threading.Thread | None = None
        self._error: BaseException | None = None

    def submit(self, write) -> None:
        self.wait()
        self._thread = threading.Thread(target=self._run, args=(write,), name="rlspaace-checkpoint", daemon=True)
        self._thread.start()

    def _run(self, write) -> None:
        try:
            write()
        except BaseException as exc:  # noqa: BLE001 - raised by wait() in the training's thread
            self._error = exc

    def wait(self) -> None:
        if self._thread is not None:
            self._thread.join()
            self._thread = None
        if self._error is not None:
            exc, self._error = self._error, None
            raise exc

    def settle(self) -> None:
        """Join the write in flight, its error dropped: another one is on its way out."""
        with contextlib.suppress(BaseException):
            self.wait()


class StopRequest:
    """SIGINT / SIGTERM handlers for the run: the first sets `requested`, a second Ctrl-C
    raises KeyboardInterrupt at once. Only installed in the main thread."""

    def __init__(self):
        self.requested: str | None = None

    def _handle(self, signum, frame):
        if self.requested is not None and signum == signal.SIGINT:
            raise KeyboardInterrupt
        self.requested = signal.Signals(signum).name

    @contextlib.contextmanager
    def installed(self):
        if threading.current_thread() is not threading.main_thread():
            yield self
            return
        old = {sig: signal.signal(sig, self._handle) for sig in (signal.SIGINT, signal.SIGTERM)}
        try:
            yield self
        finally:
            for sig, h in old.items():
                signal.signal(sig, h)


def resume_key(s, settings) -> dict:
    """What a resumed run must share with its checkpoint."""
    return {"scenario": parallel.scenario_key(s), "seed": int(s.seed), "trainer": asdict(settings)}


def _hyper(s, settings, state: TrainingState, floor_failures=()) -> dict:
    return {
        "trainer": json.dumps(asdict(settings)),
        "rl_spaace": s.controllers.rl_spaace.model_dump_json(),
        "converged": int(state.converged),
        "episodes": len(state.curve["episode"]),
        **validation_attrs(state.stop_rule, state.kept_episode, state.validations, floor_failures),
    }


def validation_attrs(stop_rule: str, kept_episode: int, validations: list, floor_failures=()) -> dict:
    """What a training file records about how the run ended and which policy it kept."""
    return {
        "stop_rule": stop_rule or STOP_BUDGET,
        "kept_episode": int(kept_episode),
        "validation": json.dumps(validations),
        "floor_failures": json.dumps(list(floor_failures)),
    }


def kept_file(ckpt: Path) -> Path:
    """The kept (best validated) tables beside a checkpoint: a training file of its own."""
    return ckpt.with_name(ckpt.stem + ".kept.h5")


def _write(
    path: Path, s, settings, tables, state: TrainingState, t0: float, command: str, checkpoint=None, floor_failures=()
):
    prov = provenance.from_scenario(
        s,
        command=command,
        wall_time_start_s=t0,
        extra={
            "episodes": len(state.curve["episode"]),
            "converged": int(state.converged),
            "stop_rule": state.stop_rule or STOP_BUDGET,
        },
    )
    tables.check_size()
    store.write_training(
        path,
        provenance=prov,
        hyperparameters=_hyper(s, settings, state, floor_failures),
        tables=tables,
        agents=table_fit.scenario_agent_metas(s),
        curve=state.curve,
        checkpoint=checkpoint,
    )


def train(
    s,
    *,
    results_dir: Path,
    max_episodes: int | None = None,
    progress=None,
    workers: int | None = None,
    scheduler: str | None = None,
    resume: bool = False,
    client=None,
    command: str = "train",
    processes: bool = False,
) -> Path:
    """Train RL-SPAACE on `s` into results_dir/<name>/training.h5 (module docstring), after
    the pre-flight checks (rlspaace.workflows.preflight). Local `workers` > 1 are threads of
    this process (rlspaace.workflows.threads), or with `processes` a local Dask cluster's
    worker processes (rlspaace.workflows.parallel), as on a `scheduler`'s or `client`'s."""
    t0 = time.time()
    settings = trainer_settings(s, max_episodes)  # once, for the checks, the trainer and the file
    preflight.check_training(s, results_dir=results_dir, max_episodes=max_episodes, settings=settings)
    if client is None:
        parallel.check_scale(workers, scheduler, processes)  # before the results folder is made
    out = store.training_file(results_dir, s.name)
    ckpt = store.checkpoint_file(results_dir, s.name)
    key = resume_key(s, settings)
    every = s.training.checkpoint_every_episodes
    with store.results_lock(out.parent, f"rlspaace {command}"):
        tables = state = None
        if resume:
            if not ckpt.exists():
                raise UserError(f"{ckpt}: no checkpoint to resume from (run `rlspaace train` without --resume)")
            cp = store.read_checkpoint(ckpt)
            if cp.resume_key != json.loads(json.dumps(key)):
                raise UserError(
                    f"{ckpt}: the checkpoint was written for another scenario, seed or trainer settings "
                    f"({cp.resume_key} vs now {key}); train again without --resume"
                )
            tables = cp.tables
            state = TrainingState(
                cp.next_episode, cp.curve, tables.decision_matrices(), cp.unchanged_episodes, cp.converged
            )
            rec = json.loads((cp.extra or {}).get("validation_state", "{}"))
            kept = None
            if rec.get("kept_episode", -1) >= 0:
                kf = kept_file(ckpt)
                if not kf.exists() or int(store.read_provenance(kf).get("kept_episode", -2)) != rec["kept_episode"]:
                    raise UserError(
                        f"{ckpt}: its kept tables {kf} are missing or of another episode; train again without --resume"
                    )
                kept = store.read_tables(kf)
            state.restore_validation(rec, kept)
        stop = StopRequest()
        written = {"episode": state.next_episode if state else 0}
        behind = BackgroundWrites()
        due_from = {"episode": written["episode"]}  # the last checkpoint asked for (written or in flight)

        def write_refused(exc: store.ResultFileError) -> store.ResultFileError:
            """A write refused mid-run (a full disk): the refusal, with what is kept and how to go on."""
            if written["episode"] > 0 and ckpt.exists():
                hint = (
                    f"training stopped; the checkpoint {ckpt} written after episode {written['episode']} is "
                    f"whole: free the disk (or fix the folder), then run `rlspaace train "
                    f"{s.source_path or s.name} --resume` to continue (same seed, same result)"
                )
            else:
                hint = "training stopped before any checkpoint: free the disk (or fix the folder), then train again"
            return store.ResultFileError(exc.path, exc.problem, hint)

        def checkpoint(st: TrainingState, tab) -> None:
            try:
                write_checkpoint(st, tab)
            except store.ResultFileError as exc:
                raise write_refused(exc) from None

        def write_checkpoint(st: TrainingState, tab) -> None:
            if st.kept is not None and written.get("kept") != st.kept_episode:
                # the kept tables first: a checkpoint never names kept tables that are not on disk
                kprov = provenance.from_scenario(
                    s,
                    command=f"{command} (kept tables)",
                    wall_time_start_s=t0,
                    extra={"kept_episode": int(st.kept_episode)},
                )
                store.write_training(
                    kept_file(ckpt),
                    provenance=kprov,
                    hyperparameters=_hyper(s, settings, st),
                    tables=st.kept,
                    agents=table_fit.scenario_agent_metas(s),
                    curve=st.curve,
                )
                written["kept"] = st.kept_episode
            _write(
                ckpt,
                s,
                settings,
                tab,
                st,
                t0,
                f"{command} (checkpoint)",
                checkpoint={
                    "next_episode": st.next_episode,
                    "unchanged_episodes": st.unchanged,
                    "converged": int(st.converged),
                    "resume_key": json.dumps(key),
                    "validation_state": json.dumps(st.validation_record()),
                },
            )
            written["episode"] = st.next_episode

        def after_round(st: TrainingState, tab) -> None:
            if stop.requested is not None:
                behind.wait()
                checkpoint(st, tab)
                raise Interrupted(
                    f"{stop.requested}: training stopped after episode {st.next_episode}; checkpoint "
                    f"{ckpt} written; run `rlspaace train {s.source_path or s.name} --resume` to "
                    "continue (same seed, same result)"
                )
            if st.next_episode // every > due_from["episode"] // every:
                due_from["episode"] = st.next_episode
                # a copy: the trainer goes on with both while the copy is written
                snapshot = copy.deepcopy((st, tab))
                behind.submit(lambda: checkpoint(*snapshot))

        last = {}  # the state after the last finished round (what a failed cluster leaves)

        def after_round_kept(st: TrainingState, tab) -> None:
            last["state"], last["tables"] = st, tab
            after_round(st, tab)

        try:
            with (
                stop.installed(),
                _map_round(s, settings, workers, scheduler, client, processes) as map_round,
                _writes_settled(behind),
            ):
                # validation runs go to the workers that play the episodes
                map_validation = (
                    map_round.validation(s.seed, s.training.validation_events)
                    if map_round is not None and s.training.validation_events
                    else None
                )
                tables, result, _ = api.train_tables(
                    s,
                    max_episodes=max_episodes,
                    progress=progress,
                    map_round=map_round,
                    tables=tables,
                    state=state,
                    after_round=after_round_kept,
                    settings=settings,
                    map_validation=map_validation,
                )
        except ClusterError as exc:
            if not last:
                raise ClusterError(f"{exc}; no round had finished, nothing to keep") from None
            checkpoint(last["state"], last["tables"])  # the write in flight was joined (_writes_settled)
            raise ClusterError(
                f"{exc}; checkpoint {ckpt} written after episode {last['state'].next_episode}; run "
                f"`rlspaace train {s.source_path or s.name} --resume` to continue (same seed, same "
                "result)"
            ) from None
        final = TrainingState(
            result.episodes,
            {k: list(v) for k, v in result.curve.items()},
            result.decision_matrices,
            0,
            result.converged,
            stop_rule=result.stop_rule,
            kept_episode=result.kept_episode,
            validations=result.validations,
            kept=result.kept_tables,
        )
        if written["episode"] != final.next_episode:
            checkpoint(final, tables)  # the tables survive a failing final write
        try:
            _write(out, s, settings, tables, final, t0, command, floor_failures=result.floor_failures)
        except store.ResultFileError as exc:
            raise write_refused(exc) from None
        ckpt.unlink(missing_ok=True)
        kept_file(ckpt).unlink(missing_ok=True)
        if s.source_path:
            store.write_last_scenario(
                results_dir,
                scenario_path=s.source_path,
                scenario_name=s.name,
                scenario_sha256=s.source_sha256,
                results_file=out,
            )
    return out


@contextlib.contextmanager
def _writes_settled(behind: BackgroundWrites):
    """The training's block: a checkpoint still being written when it ends is waited for
    (before the results folder's lock goes); its error is raised unless another is."""
    try:
        yield
    except BaseException:
        behind.settle()
        raise
    behind.wait()


@contextlib.contextmanager
def _map_round(s, settings, workers, scheduler, client, processes: bool = False):
    """None (this process alone), ThreadRounds (local workers, threads) or a DaskRounds on
    the given client / a new cluster."""
    if client is not None:
        yield parallel.DaskRounds(client, s, s.seed, settings.max_decisions_per_episode)
    elif scheduler is None and workers is not None and workers > 1 and not processes:
        with threads.ThreadRounds(s, s.seed, settings.max_decisions_per_episode, workers) as rounds:
            yield rounds
    elif parallel.wants_cluster(workers, scheduler):
        # locally this process is one of the `workers`: it plays a block of every round
        # beside the cluster's workers - 1 (parallel.task_pool, DaskRounds driver_plays)
        with parallel.task_pool(workers=workers, scheduler=scheduler, soon=True) as (c, share):
            yield parallel.DaskRounds(c, s, s.seed, settings.max_decisions_per_episode, driver_plays=share > 0)
    else:
        yield None
