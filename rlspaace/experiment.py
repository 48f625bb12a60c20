"""Orchestration of the user's workflow: train, evaluate, compare, simulate, tune, bench, plot.

Each function takes a validated Scenario, calls the engine (rlspaace.emt via
rlspaace.build), the controllers and the trainer, and writes HDF5 through rlspaace.store.
The CLI only parses arguments, calls these and prints.
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict
from pathlib import Path

import h5py
import numpy as np

from rlspaace import provenance, store
from rlspaace.build import CONTROLLERS, build_plant, controller_rows, evaluation_events, new_tables
from rlspaace.engine.simulate import SIGNAL_UNITS, SIGNALS, Simulation
from rlspaace.episodes import EpisodeRunner
from rlspaace.errors import UserError
from rlspaace.metrics import event_metrics, paradigm_for
from rlspaace.rl.tables import AgentTables
from rlspaace.rl.trainer import TrainerSettings
from rlspaace.rl.trainer import train as rtdp_train
from rlspaace.scenario.schema import PARADIGMS, Scenario

TABLES_GROUP = "agent_tables"


# -- training --------------------------------------------------------------------------------
def trainer_settings(s: Scenario, episode_end_s: float, max_episodes: int | None = None) -> TrainerSettings:
    rl = s.controllers.rl_spaace
    tr = s.training
    # pool headroom: at most one new successor entry per decision of every agent
    n_dec = int(round(episode_end_s / s.simulation.comm_interval_s)) * max(1, len(s.supervised_inverters))
    return TrainerSettings(
        n_episodes=max_episodes or tr.max_episodes, max_decisions_per_episode=n_dec + 16,
        epsilon_start=rl.epsilon_start, epsilon_end=rl.epsilon_end, decay_episodes=rl.epsilon_decay_episodes,
        patience=tr.patience_episodes, change_tolerance=tr.convergence_tolerance_states,
    )


def train(s: Scenario, *, results_dir: Path, max_episodes: int | None = None, progress=None) -> Path:
    """Algorithm 1 on the scenario's training distribution; writes the training file."""
    t0 = time.time()
    runner = EpisodeRunner(s)
    tables = new_tables(s)
    rng = np.random.default_rng(s.seed)
    settings = trainer_settings(s, runner.t_end_s, max_episodes)

    def report(episode, n_episodes, row):
        if progress is not None:
            progress({"episode": episode + 1, "of": n_episodes, **{k: row[k] for k in row if k != "episode"}})

    result = rtdp_train(tables, runner.run_episode, runner.sample, rng, settings, report)
    tables.check_size()
    out = store.training_file(results_dir, s.name)
    out.parent.mkdir(parents=True, exist_ok=True)
    agents = _agent_records(s, tables, result)
    prov = provenance.from_scenario(s, command="train", wall_time_start_s=t0,
                                    extra={"episodes": result.episodes, "converged": int(result.converged)})
    hyper = {"trainer": json.dumps(asdict(settings)), "rl_spaace": s.controllers.rl_spaace.model_dump_json(),
             "converged": int(result.converged), "episodes": result.episodes}
    # one atomic write: an interrupted run never leaves agents without their tables
    with store.atomic_h5(out) as f:
        store.write_provenance(f, prov, "training")
        store.write_attrs(f.create_group("hyperparameters"), hyper)
        for a in agents:
            store.write_agent(f, a)
        g = f.create_group(TABLES_GROUP)
        for k, v in tables.to_dict().items():
            g.create_dataset(k, data=v if v.dtype.kind != "U" else v.astype("S"))
        c = f.create_group("training_curve")
        for k, v in result.curve.items():
            c.create_dataset(k, data=np.asarray(v))
    return out


def _agent_records(s: Scenario, tables: AgentTables, result) -> list:
    rl = s.controllers.rl_spaace
    recs = []
    for g, inv in enumerate(s.supervised_inverters):
        for p, name in enumerate(PARADIGMS):
            n_a = len(getattr(rl.paradigms, name).actions_m)
            q = tables.q[g, p, :-1, :n_a]
            ss, aa, nn, cc = [], [], [], []
            for si, ai in zip(*np.nonzero(tables.n_sa[g, p, :, :n_a])):
                for sn, cnt in tables.successors(g, p, int(si), int(ai)).items():
                    ss.append(si), aa.append(ai), nn.append(sn), cc.append(cnt)
            dm = tables.decision_matrix(g, p).reshape(rl.n_e_bins, rl.n_de_bins)
            recs.append(store.AgentRecord(
                inverter=inv.name, paradigm=name, q=q, actions_m=np.array(getattr(rl.paradigms, name).actions_m),
                visits=tables.n_sa[g, p, :, :n_a], reward_sum=tables.r_sum[g, p, :, :n_a],
                transitions=store.SparseTransitions(ss, aa, nn, cc), decision_matrix=dm,
                decision_history={"episode": np.asarray(result.curve["episode"]),
                                  "n_changed": np.asarray(result.curve["dm_changes"])},
                training_curve={k: np.asarray(v) for k, v in result.curve.items()},
            ))
    return recs


def load_tables(s: Scenario, results_dir: Path) -> AgentTables:
    path = store.training_file(results_dir, s.name)
    if not path.exists():
        raise UserError(f"no trained agent for scenario {s.name!r}: {path} does not exist "
                        f"(run `rlspaace train` on the scenario first)")
    with h5py.File(path, "r") as f:
        if TABLES_GROUP not in f:
            raise UserError(f"{path}: no agent tables in this file")
        d = {k: f[TABLES_GROUP][k][()] for k in f[TABLES_GROUP]}
    return AgentTables.from_dict(d, extra_capacity=16)


# -- evaluation ------------------------------------------------------------------------------
def run_scenario(s: Scenario, controller: str, tables: AgentTables | None = None,
                 spaace_override: dict | None = None, events=None, plant=None):
    """One evaluation run of the scenario's events with `controller`; returns the Trace."""
    plant = plant or build_plant(s)
    rows = controller_rows(s, controller, spaace_override)
    sim = Simulation(plant, evaluation_events(s) if events is None else events,
                     record_interval_s=s.simulation.record_interval_effective_s, record_nodes=False,
                     controllers=rows, tables=tables)
    trace = sim.run(s.simulation.t_end_s)
    sim.finish()
    return trace


def trace_metrics(s: Scenario, trace, controller: str) -> list[dict]:
    """Metric rows (one per supervised inverter and event) of a trace."""
    rows = []
    rl = s.controllers.rl_spaace
    for inv in s.supervised_inverters:
        x = trace.signal(inv.name, "x")
        x_sp = trace.signal(inv.name, "x_sp")
        for ev, window in s.event_windows():
            if ev.kind == "setpoint_step" and ev.inverter != inv.name:
                continue
            if ev.kind == "setpoint_step" and ev.variable != inv.tracked_variable:
                continue
            before = x_sp[trace.t_s < ev.t_s]
            pre = float(before[-1]) if len(before) else float(x_sp[0])
            paradigm = paradigm_for(pre, ev.value_pu) if ev.kind == "setpoint_step" else "disturbance"
            m = event_metrics(trace.t_s, x, x_sp, t_event_s=ev.t_s, window_s=window, paradigm=paradigm,
                              comm_interval_s=s.simulation.comm_interval_s, settle_band=0.02,
                              limit_band=rl.limit_band)
            rows.append({"controller": controller, "inverter": inv.name, "event": ev.display_name,
                         "t_event_s": ev.t_s, **m.as_dict()})
    return rows


def _run_record(name: str, s: Scenario, trace) -> store.RunRecord:
    sig = {}
    for inv in trace.inverter_names:
        for k, (nm, un) in enumerate(zip(SIGNALS, SIGNAL_UNITS)):
            sig[f"{inv}/{nm}"] = store.Signal(trace.signal(inv, nm), un)
        sig[f"{inv}/error"] = store.Signal(trace.signal(inv, "x_sp") - trace.signal(inv, "x"), "pu",
                                           "x_sp - x")
    return store.RunRecord(name=name, time_s=trace.t_s, signals=sig, attrs={"wall_s": trace.wall_s})


def evaluate(s: Scenario, *, results_dir: Path, controllers: list[str], progress=None) -> list[dict]:
    """Run the scenario's events with each controller; write the evaluation file; metric rows."""
    t0 = time.time()
    rows, runs = [], []
    tables = load_tables(s, results_dir) if "rl-spaace" in controllers else None
    plant = build_plant(s)
    order = [c for c in CONTROLLERS if c in controllers]
    for c in order:
        if c == "spaace" and s.controllers.spaace is None:
            continue
        trace = run_scenario(s, c, tables if c == "rl-spaace" else None, plant=plant)
        runs.append(_run_record(c, s, trace))
        rows.extend(trace_metrics(s, trace, c))
        if progress is not None:
            progress({"controller": c, "wall_s": round(trace.wall_s, 3)})
    out = store.evaluation_file(results_dir, s.name)
    out.parent.mkdir(parents=True, exist_ok=True)
    store.save_results(out, provenance=provenance.from_scenario(s, command="evaluate", wall_time_start_s=t0),
                       kind="evaluation", runs=runs, metrics=rows)
    return rows


def simulate(s: Scenario, *, controller: str, results_dir: Path, output: Path | None = None) -> Path:
    t0 = time.time()
    tables = load_tables(s, results_dir) if controller == "rl-spaace" else None
    trace = run_scenario(s, controller, tables)
    out = Path(output) if output is not None else store.simulation_file(results_dir, s.name, controller)
    out.parent.mkdir(parents=True, exist_ok=True)
    store.save_results(out, provenance=provenance.from_scenario(s, command=f"simulate {controller}",
                                                                wall_time_start_s=t0),
                       kind="simulation", runs=[_run_record(controller, s, trace)],
                       metrics=trace_metrics(s, trace, controller))
    return out


# -- benchmarks, tuning, plots -----------------------------------------------------------------
def bench(*, scenario: Scenario | None = None, n_steps: int = 20000) -> list[dict]:
    """The engine benchmarks (rlspaace.bench), or with a scenario the timing of its own
    plant over its whole run (baseline, best of 3); one JSON object per benchmark."""
    from rlspaace import bench as B

    if scenario is None:
        return B.run_all(n_steps)
    plant = build_plant(scenario)
    run_scenario(scenario, "baseline", plant=plant)  # compile / load from cache
    walls = [run_scenario(scenario, "baseline", plant=plant).wall_s for _ in range(3)]
    n = scenario.simulation.n_steps
    best = min(walls)
    return [{"name": scenario.name, "us_per_step": best / n * 1e6, "rtf": scenario.simulation.t_end_s / best,
             "n_steps": n, "n_nodes": plant.net.n_nodes, "n_elements": len(plant.el.names)}]


# m stops at 0.8, the reach of RL-SPAACE's disturbance actions (x'_sp down to 0.2 x_sp)
SPAACE_GRID_M = (0.1, 0.2, 0.4, 0.6, 0.8)
SPAACE_GRID_T_PRED_S = (100e-6, 200e-6, 400e-6, 800e-6, 1600e-6, 3200e-6, 6400e-6, 12800e-6, 25600e-6,
                        51200e-6, 102400e-6)


def tune_spaace(s: Scenario, *, results_dir: Path, progress=None, n_events: int = 8) -> dict:
    """Grid search of SPAACE's m and t_pred on the TRAINING distribution (never the
    evaluation events): the lowest mean peak excursion, S_e breaking ties."""
    if s.controllers.spaace is None:
        raise UserError(f"scenario {s.name!r} has no SPAACE settings (controllers.spaace is null)")
    runner = EpisodeRunner(s)
    rng = np.random.default_rng(s.seed + 7919)  # a stream apart from training's
    events = [runner.sample(rng) for _ in range(n_events)]
    dummy = AgentTables.dummy()

    def score(rows) -> tuple[float, float]:
        got = [r for ev in events for r in runner.event_metrics(ev, dummy, rows)]
        return float(np.mean([r["peak"] for r in got])), float(np.mean([r["s_e"] for r in got]))

    # recorded for context: a long horizon brakes on the sign of dx/dt alone, and its S_e
    # tells whether a low peak came with a slow approach
    _, s_e_baseline = score(controller_rows(s, "baseline"))
    results = []
    for m in SPAACE_GRID_M:
        for tp in SPAACE_GRID_T_PRED_S:
            peak, s_e = score(controller_rows(s, "spaace", {"m": m, "t_pred_s": tp}))
            results.append({"m": m, "t_pred_s": tp, "mean_peak_pct": peak, "mean_s_e": s_e})
            if progress is not None:
                progress(results[-1])
    best = min(results, key=lambda r: (round(r["mean_peak_pct"], 6), r["mean_s_e"]))
    out = store.scenario_dir(results_dir, s.name) / "spaace_tuning.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    with store.atomic_path(out) as tmp:
        tmp.write_text(json.dumps({"best": best, "grid": results, "n_events": n_events,
                                   "baseline_mean_s_e": s_e_baseline}, indent=2))
    return {"best": best, "file": str(out), "scenario_setting": {"m": s.controllers.spaace.m,
                                                                  "t_pred_s": s.controllers.spaace.t_pred_s}}


def plot(results_file: Path, *, out_dir: Path) -> list[Path]:
    from rlspaace import plots

    return plots.plot_file(Path(results_file), Path(out_dir))


def reproduce(*, scenarios_dir: Path, results_dir: Path, max_episodes: int | None = None, progress=None,
              extra_seeds: int | None = None) -> Path:
    """All case studies of the paper: rlspaace.reproduce."""
    from rlspaace import reproduce as R

    missing = [c for c in R.CASES if not (Path(scenarios_dir) / f"{c}.yaml").exists()]
    if missing:
        raise UserError(f"{scenarios_dir}: missing case files {missing}")
    return R.reproduce(Path(scenarios_dir), Path(results_dir), progress, max_episodes=max_episodes,
                       n_extra_seeds=R.N_EXTRA_SEEDS if extra_seeds is None else extra_seeds)
