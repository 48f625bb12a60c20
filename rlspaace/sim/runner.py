"""Run and score runs (rlspaace.scenario.runs.Run): the one path for evaluation runs and
training episodes alike.

A `Runner` keeps one built plant and its steady state per run structure (initial set
points, shunt kinds and buses), so a training episode costs only its own EMT steps; the
shunt values of each run (fault type, phases, resistance; load P and Q) are set on the
cached plant before it runs, which leaves the cached steady state exact because every
event shunt is open in it.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Callable

import numpy as np

from rlspaace.analysis.metrics import event_metrics
from rlspaace.engine.simulate import Simulation
from rlspaace.errors import DivergenceError
from rlspaace.rl.trainer import EpisodeStats, TransientsEnded
from rlspaace.scenario.runs import EpisodeSampler, Run
from rlspaace.scenario.schema import Scenario
from rlspaace.sim.build import build_plant, controller_rows

#: built plants kept per runner: every structure of a fixed distribution fits (buses x fault
#: kinds x load signs); a drawn starting set point (staircases) is a new plant each episode,
#: and the bound keeps those from filling the memory
PLANT_CACHE_SIZE = 64
#: the settle band of the reported settling time (../shared/DESIGN.md section 3: 2 %)
METRIC_SETTLE_BAND = 0.02
#: event_metrics keyword -> recorded signal (rlspaace.engine.SIGNALS)
METRIC_SIGNALS = {
    "x_sp_issued": "x_sp_issued",
    "saturation": "sat",
    "i_max_pu": "i_abc_max",
    "v_pcc_pu": "v_pcc",
    "v_pcc_min_pu": "v_pcc_min",
    "v_pcc_max_pu": "v_pcc_max",
}


class Runner:
    """Builds, caches and runs the plants of a scenario's runs."""

    def __init__(self, s: Scenario):
        self.s = s
        self._plants: OrderedDict[tuple, tuple] = OrderedDict()

    def plant(self, run: Run):
        """(plant, steady state) for `run`, with this run's shunt values set."""
        key = run.structure()
        if key in self._plants:
            self._plants.move_to_end(key)
        else:
            shunts = [ev.shunt(run.shunt_name(i)) for i, ev in enumerate(run.events) if ev.shunt_key() is not None]
            plant = build_plant(self.s, dict(run.initial_pu), shunts)
            self._plants[key] = (plant, plant.initial_state())
            if len(self._plants) > PLANT_CACHE_SIZE:
                self._plants.popitem(last=False)
        plant, st0 = self._plants[key]
        for i, ev in enumerate(run.events):  # each event sets its own shunt's values of this run
            ev.refresh(plant, run.shunt_name(i))
        return plant, st0

    def simulation(
        self, run: Run, rows, tables=None, record_interval_s: float | None = None, extra_actions=()
    ) -> Simulation:
        """A ready-to-run simulation of `run` (steady state copied from the cache)."""
        plant, st0 = self.plant(run)
        actions = sorted(list(run.terms().actions) + list(extra_actions), key=lambda a: a.t_s)
        return Simulation(
            plant,
            actions,
            record_interval_s=record_interval_s or self.s.simulation.comm_interval_s,
            record_nodes=False,
            controllers=rows,
            tables=tables,
            initial_state=st0,
        )

    def run(
        self,
        run: Run,
        rows,
        tables=None,
        *,
        rng=None,
        learn: bool = False,
        epsilon: float = 0.0,
        stop=None,
        record_interval_s: float | None = None,
        extra_actions=(),
    ):
        """Simulate `run` to its end (or until `stop(sim)`) with controller settings `rows`;
        (Trace, Simulation)."""
        sim = self.simulation(run, rows, tables, record_interval_s, extra_actions)
        trace = sim.run(run.t_end_s, rng=rng, learn=learn, epsilon=epsilon, stop=stop)
        sim.finish()
        return trace, sim

    def metrics(self, run: Run, trace, controller: str, window_trace=None) -> list[dict]:
        """Metric rows of a trace: one per supervised inverter and event of that inverter.

        `window_trace(ev, window_s)`, if given, is asked for each event's Trace instead of
        `trace` (a streamed run read back per window: rlspaace.workflows.streaming); it must hold the
        window and the samples before it that the metrics look back to.
        """
        rows = []
        for inv in self.s.supervised_inverters:
            limit_band = self.s.rl_spaace_of(inv.name).limit_band
            for ev, window in run.windows():
                paradigm = ev.paradigm(run, inv.name, inv.tracked_variable)
                if paradigm is None:
                    continue
                tr = trace if window_trace is None else window_trace(ev, window)
                x = tr.signal(inv.name, "x")
                x_sp = tr.signal(inv.name, "x_sp")
                signals = {key: tr.signal(inv.name, name) for key, name in METRIC_SIGNALS.items()}
                m = event_metrics(
                    tr.t_s,
                    x,
                    x_sp,
                    t_event_s=ev.t_s,
                    window_s=window,
                    paradigm=paradigm,
                    comm_interval_s=self.s.comm_interval_of(inv.name),
                    settle_band=METRIC_SETTLE_BAND,
                    limit_band=limit_band,
                    target_pu=ev.metric_target_pu,
                    **signals,
                )
                rows.append(
                    {
                        "controller": controller,
                        "inverter": inv.name,
                        "event": ev.display_name,
                        "t_event_s": ev.t_s,
                        **m.as_dict(),
                    }
                )
        return rows


def comparable_peak(row: dict) -> float:
    """The peak that compares across random events: % of the step for set point changes,
    % of the pre-event value for disturbances."""
    return row["peak_excursion_pct"] if row["paradigm"] == "disturbance" else row["peak_excursion_step_pct"]


class TrainingEpisodes(Runner):
    """The trainer's episode contract (rlspaace.rl.trainer): `sample(rng)` draws a run from
    the scenario's training distribution, `run_episode` runs it with learning."""

    def __init__(self, s: Scenario):
        super().__init__(s)
        self.sampler = EpisodeSampler(s)
        self.rows = controller_rows(s, "rl-spaace")
        self.baseline_rows = controller_rows(s, "baseline")
        self.t_event_s = self.sampler.t_event_s
        self.t_end_s = self.sampler.t_end_s

    def sample(self, rng: np.random.Generator, distribution: int | None = None) -> Run:
        return self.sampler.sample(rng, distribution)

    def run_episode(self, tables, run: Run, rng: np.random.Generator, epsilon: float, learn: bool) -> EpisodeStats:
        try:
            # the trainer's rule ends a learning episode once every agent's transient has ended
            _, sim = self.run(
                run,
                self.rows,
                tables,
                rng=rng,
                learn=learn,
                epsilon=epsilon,
                stop=TransientsEnded(self.s.training.end_hold_s) if learn else None,
            )
        except DivergenceError as exc:
            # the event, not only the time within it; the trainer adds the episode's number
            events = ", ".join(ev.display_name for ev in run.events) or "no event"
            raise DivergenceError(f"({events}): {exc}") from None
        return EpisodeStats.from_state(sim.sup_st)

    def event_metrics(self, run: Run, tables, rows, controller: str = "") -> list[dict]:
        """Metric rows of one greedy run of `run`, each with its `peak` (comparable_peak)."""
        trace, _ = self.run(run, rows, tables)
        out = self.metrics(run, trace, controller)
        for r in out:
            r["peak"] = comparable_peak(r)
        return out

    def floor_metrics(self, run: Run) -> list[dict]:
        """event_metrics of `run` without supplementary control (the validation floor)."""
        return self.event_metrics(run, None, self.baseline_rows)


#: generator of the validation events: training seed + this (the summary's and
#: `evaluate --random`'s offsets are rlspaace.robustness's; training uses the seed itself)
VALIDATION_SEED_OFFSET = 3_000_017


class Validation:
    """The fixed validation set of a training run (rlspaace.rl.trainer's `validator`): `n`
    runs of the training distribution drawn with generator seed + VALIDATION_SEED_OFFSET
    (each distribution its weight's share, validation_runs),
    and each event's baseline peak and settling, the safety floor.

    Called with tables: (comparable peak % per event row, whether that row is no worse than
    the baseline: a peak at most the baseline's, S_e at most `s_e_ratio` times the
    baseline's, and for a set point step the target reached at least once, so a policy that
    parks the response short of it never passes). The S_e bound is loose on purpose: in
    Case 3 every policy learned lowers the peak at 1.2-1.5x the baseline's S_e on the
    training distribution (docs/results.md)."""

    def __init__(
        self, episodes: TrainingEpisodes, seed: int, n: int, map_runs: Callable | None = None, s_e_ratio: float = 2.0
    ):
        self.episodes = episodes
        self.runs = validation_runs(episodes, seed, n)
        # map_runs(tables, floor) -> (the metric rows of every run, in run order; with `floor`
        # also the baseline's rows of every run, else None). None: in this process;
        # rlspaace.workflows.parallel spreads them over the training's processes
        self.map_runs = map_runs
        self.s_e_ratio = s_e_ratio
        # the floor is measured with the first validation, in the same spread: before the
        # first round it ran the baseline on every run in this process alone (docs/scaling.md)
        self.floor_peak = self.floor_s_e = self._names = None

    def _set_floor(self, base_rows: list[list[dict]]) -> None:
        rows = [(k, r) for k, per_run in enumerate(base_rows) for r in per_run]
        self.floor_peak = np.array([r["peak"] for _, r in rows])
        self.floor_s_e = self.s_e_ratio * np.array([r["s_e"] for _, r in rows])
        self._names = [
            f"validation event {k} ({_run_text(self.runs[k])}; {r['inverter']} {r['event']}: baseline "
            f"peak {r['peak']:.1f} %)"
            for k, r in rows
        ]

    def floor_rows(self) -> list[list[dict]]:
        """The baseline's metric rows of every validation run, in this process (run order)."""
        return [self.episodes.floor_metrics(run) for run in self.runs]

    @property
    def names(self) -> list[str]:
        """Each validation event row in words, with its baseline peak."""
        if self._names is None:
            self._set_floor(self.floor_rows())
        return self._names

    def rows(self, tables) -> list[list[dict]]:
        """The greedy policy's metric rows of every validation run (run order); the first call
        also measures the floor."""
        floor = self.floor_peak is None
        if self.map_runs is not None:
            got, base = self.map_runs(tables, floor)
        else:
            base = self.floor_rows() if floor else None
            got = [self.episodes.event_metrics(run, tables, self.episodes.rows) for run in self.runs]
        if floor:
            self._set_floor(base)
        return got

    def __call__(self, tables) -> tuple[np.ndarray, np.ndarray]:
        rows = [r for per_run in self.rows(tables) for r in per_run]
        peak = np.array([r["peak"] for r in rows])
        s_e = np.array([r["s_e"] for r in rows])
        reached = np.array([r["paradigm"] == "disturbance" or np.isfinite(r["t_cross_s"]) for r in rows])
        ok = (peak <= self.floor_peak) & (s_e <= self.floor_s_e) & reached
        return peak, ok


def validation_runs(episodes: TrainingEpisodes, seed: int, n: int) -> list:
    """The `n` validation runs of training seed `seed` (generator seed + VALIDATION_SEED_OFFSET),
    stratified over the training distributions (EpisodeSampler.strata) unless
    training.validation_strata is "none"."""
    rng = np.random.default_rng(int(seed) + VALIDATION_SEED_OFFSET)
    if episodes.s.training.validation_strata == "none":
        return [episodes.sample(rng) for _ in range(int(n))]
    return [episodes.sample(rng, j) for j in episodes.sampler.strata(int(n))]


def _run_text(run: Run) -> str:
    """A sampled run in a few words: its distribution and its events' parameters."""
    evs = "; ".join(
        ", ".join(
            f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}"
            for k, v in ev.model_dump(mode="json").items()
            if v is not None and k != "label"
        )
        for ev in run.events
    )
    init = ", ".join(f"{k}={v:.4g}" for k, v in dict(run.initial_pu).items())
    return f"{run.label}" + (f", initial {init}" if init else "") + (f": {evs}" if evs else "")
