"""EMT and training benchmarks (run by `rlspaace bench` / `make bench`, never as tests).

Each benchmark reports us per EMT step, real-time factor (simulated s per wall s) and
the cold start (a fresh interpreter: import, build, first step, numba cache warm).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from rlspaace.emt.assemble import FaultShunt, InverterSite, assemble
from rlspaace.emt.plant import InverterControl, Plant, PlantInverter
from rlspaace.engine.simulate import SetpointEvent, Simulation, SwitchEvent
from rlspaace.network.cigre_mv_na import CABLE, IBR_SITES, cigre_mv_na
from rlspaace.network.data import Bus, GridSource, Line, NetworkData

DT_S = 1e-5


def single_inverter_plant() -> Plant:
    """3-phase slack + 1 km pi-line + one averaged grid-following inverter (with step-up
    transformer) + a 0.5 MW resistive load switched at the inverter bus."""
    net = NetworkData(
        name="single-inverter",
        f_hz=60.0,
        buses=(Bus(0, "slack", 12.47), Bus(1, "pcc", 12.47)),
        lines=(Line("line", 0, 1, 1.0, CABLE),),
        transformers=(),
        loads=(),
        grid=GridSource(bus=0, v_kv=12.47, v_pu=1.0, sc_mva=500.0, r_over_x=0.1),
    )
    site = InverterSite("IBR", 1, 1.0, "S1")
    load_r = 12.47e3**2 / 0.5e6
    # the resistive load switched straight to ground, as DPsim's side switches it (a
    # three-phase shunt through load_r is exactly that element)
    asm = assemble(net, {"S1": True, "S4": True}, [site], [FaultShunt("load", 1, "three_phase", "abc", load_r)])
    ctl = InverterControl(current_kp_pu=0.1, current_ki_pu_per_s=100.0, i_d_pu=0.5)
    return Plant(asm, [PlantInverter(site, ctl)], DT_S, 60.0)


def cigre_plant(names: list[str]) -> Plant:
    switches = {"S1": False, "S2": False, "S3": False, "S4": True}
    sites = []
    for n in names:
        bus, mva, sw = IBR_SITES[n]
        switches[sw] = True
        sites.append(InverterSite(n, bus, mva, sw, l1_pu=0.2))
    asm = assemble(cigre_mv_na(), switches, sites)
    ctl = InverterControl(current_kp_pu=0.1, current_ki_pu_per_s=100.0)
    return Plant(asm, [PlantInverter(s, ctl) for s in sites], DT_S, 60.0)


CASES = {
    "single-inverter": (single_inverter_plant, lambda: [SwitchEvent(0.1, "load", True)], "IBR"),
    "cigre-case1": (lambda: cigre_plant(["IBR1"]), lambda: [SetpointEvent(0.1, "IBR1", "i_d", 1.0)], "IBR1"),
    "cigre-case2": (
        lambda: cigre_plant(["IBR2", "IBR3"]),
        lambda: [SetpointEvent(0.1, "IBR2", "i_d", 1.0), SetpointEvent(0.1, "IBR3", "i_d", 1.0)],
        "IBR2",
    ),
}


def time_plant(plant: Plant, events=(), n_steps: int = 20000, repeats: int = 7) -> tuple[list[float], list[float]]:
    """Wall and process CPU times of `repeats` runs of `n_steps` steps (baseline control,
    no recording of node voltages), after one short run that compiles or loads the kernels.
    (CPU time leaves out the time the process waited for a core: on a loaded machine it
    is the engine's own cost.)"""
    sim = Simulation(plant, events, comm_interval_s=1e-4, record_interval_s=1e-4, record_nodes=False)
    sim.run(10 * DT_S)
    walls, cpus = [], []
    for _ in range(repeats):
        sim.reset()
        c = time.process_time()
        walls.append(sim.run(n_steps * DT_S).wall_s)
        cpus.append(time.process_time() - c)
    return walls, cpus


def time_case(name: str, n_steps: int = 20000, repeats: int = 7) -> dict:
    """us per step: best and median of `repeats` runs (the machine is shared: the best is
    the engine's own cost, the median what a user sees on a busy day)."""
    make, events, _ = CASES[name]
    plant = make()
    walls, cpus = time_plant(plant, events(), n_steps, repeats)
    best = min(walls)
    t_end = n_steps * DT_S
    return {
        "name": name,
        "us_per_step": best / n_steps * 1e6,
        "rtf": t_end / best,
        "us_per_step_median": float(np.median(walls)) / n_steps * 1e6,
        "us_per_step_cpu": min(cpus) / n_steps * 1e6,
        "n_steps": n_steps,
        "repeats": repeats,
        "n_nodes": plant.net.n_nodes,
        "n_elements": len(plant.el.names),
    }


def cold_start_s(name: str) -> float:
    """Wall time of a fresh interpreter that imports, builds and runs one step."""
    code = (
        "import time; t=time.perf_counter(); from rlspaace.studies.bench import CASES, DT_S; "
        "from rlspaace.engine.simulate import Simulation; "
        f"m,e,_=CASES[{name!r}]; s=Simulation(m(), e(), comm_interval_s=1e-4); s.run(DT_S); "
        "print(time.perf_counter()-t)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return float(out.stdout.strip().splitlines()[-1])


def bench_scenario_path(name: str):
    """A shipped case file (scenarios/ beside the package: a source checkout or editable install)."""

    from rlspaace.errors import UserError

    path = Path(__file__).resolve().parents[2] / "scenarios" / name
    if not path.is_file():
        raise UserError(
            f"the training benchmark needs the shipped case file {path}, which is not there "
            "(run `rlspaace bench` from a source checkout of rlspaace)"
        )
    return path


def training_rate(n_episodes: int = 200, blocks: int = 4) -> dict:
    """Decisions per second while training Case 1 (one process), with its spread over
    `blocks` consecutive blocks of episodes, and the RL bookkeeping overhead."""
    from rlspaace.scenario.load import load_scenario
    from rlspaace.sim.build import controller_rows, new_tables
    from rlspaace.sim.runner import TrainingEpisodes
    from rlspaace.slots import ST_DECISIONS

    s = load_scenario(bench_scenario_path("case1.yaml"))
    runner = TrainingEpisodes(s)
    tables = new_tables(s)
    rng = np.random.default_rng(0)
    evs = [runner.sample(rng) for _ in range(n_episodes)]
    tables.ensure_capacity(100000)
    runner.run_episode(tables, evs[0], rng, 0.3, True)  # warm-up
    # learning episodes, run to the full episode length so both sides time the same steps
    t_rl = 0.0
    decisions = 0
    per_episode = int(round(runner.t_end_s / s.simulation.comm_interval_s))
    block_walls = [0.0] * blocks  # the spread: consecutive blocks of episodes
    for j, ev in enumerate(evs):
        tables.ensure_capacity(2000)
        sim = runner.simulation(ev, runner.rows, tables)
        tr = sim.run(runner.t_end_s, rng=rng, learn=True, epsilon=0.2)
        t_rl += tr.wall_s
        block_walls[j * blocks // n_episodes] += tr.wall_s
        sim.finish()
        decisions += int(sim.sup_st[:, ST_DECISIONS].sum())
    base_rows = controller_rows(s, "baseline")
    t_base = 0.0
    for ev in evs:
        sim = runner.simulation(ev, base_rows, tables)
        tr = sim.run(runner.t_end_s)
        t_base += tr.wall_s
    n_comm = n_episodes * per_episode
    counts = np.bincount([j * blocks // n_episodes for j in range(n_episodes)], minlength=blocks)
    rates = [per_episode * int(c) / w for c, w in zip(counts, block_walls) if c]
    return {
        "name": "training-case1",
        "decisions_per_s": n_comm / t_rl,
        "decisions_per_s_spread": [min(rates), max(rates)],
        "rl_decisions": decisions,
        "episodes": n_episodes,
        "bookkeeping_overhead_pct": 100.0 * (t_rl - t_base) / t_base,
        "episode_wall_ms": 1e3 * t_rl / n_episodes,
    }


def env_rate(n_envs: int = 8, n_steps: int = 500, seed: int = 0, rounds: int = 5) -> dict:
    """Environment steps per second of gymnasium.vector.SyncVectorEnv over `n_envs` copies
    of rlspaace/Setpoint-v0 on Case 1 with random actions (resets included)."""

    import gymnasium

    import rlspaace.env  # noqa: F401  (registers the environment)

    path = str(bench_scenario_path("case1.yaml"))
    venv = gymnasium.vector.SyncVectorEnv(
        [lambda: gymnasium.make("rlspaace/Setpoint-v0", scenario=path, inverter="IBR1") for _ in range(n_envs)]
    )
    venv.action_space.seed(seed)
    venv.reset(seed=seed)
    venv.step(venv.action_space.sample())  # compile / load from cache
    walls = []
    for _ in range(rounds):
        t0 = time.perf_counter()
        for _ in range(n_steps):
            venv.step(venv.action_space.sample())
        walls.append(time.perf_counter() - t0)
    venv.close()
    n = n_envs * n_steps
    # best: the engine's own cost; median: what a shared machine gives (as time_case)
    return {
        "name": "env-sync-vector-case1",
        "env_steps_per_s": n / min(walls),
        "env_steps_per_s_median": n / float(np.median(walls)),
        "env_steps_per_s_spread": [n / max(walls), n / min(walls)],
        "n_envs": n_envs,
        "steps_per_env": n_steps,
        "rounds": rounds,
        "us_per_env_step": min(walls) / n * 1e6,
    }


def batch_env_rate(n_envs: int = 64, n_steps: int = 200, seed: int = 0, rounds: int = 5) -> dict:
    """Environment steps per second of rlspaace/Setpoint-v0's batched vector env
    (rlspaace.env.batch: N plants per compiled call) against gymnasium.vector.SyncVectorEnv
    of the same N, Case 1, the same random actions (resets included), timed in alternated
    rounds; the ratio is batched over sync, per round."""
    import time

    import gymnasium

    import rlspaace.env  # noqa: F401  (registers the environment)

    path = str(bench_scenario_path("case1.yaml"))
    batch = gymnasium.make_vec(
        "rlspaace/Setpoint-v0", num_envs=n_envs, vectorization_mode="vector_entry_point", scenario=path, inverter="IBR1"
    )
    sync = gymnasium.make_vec(
        "rlspaace/Setpoint-v0", num_envs=n_envs, vectorization_mode="sync", scenario=path, inverter="IBR1"
    )
    actions = np.random.default_rng(seed).integers(0, batch.single_action_space.n, size=(n_steps, n_envs))
    walls: dict[str, list[float]] = {"batch": [], "sync": []}
    for venv in (batch, sync):
        venv.reset(seed=seed)
        venv.step(actions[0])  # compile / load from cache
    for _ in range(rounds):
        for name, venv in (("batch", batch), ("sync", sync)):
            t0 = time.perf_counter()
            for a in actions:
                venv.step(a)
            walls[name].append(time.perf_counter() - t0)
    batch.close()
    sync.close()
    n = n_envs * n_steps
    ratios = [s_ / b for b, s_ in zip(walls["batch"], walls["sync"])]
    return {
        "name": f"env-batch-vector-case1-n{n_envs}",
        "env_steps_per_s": n / min(walls["batch"]),
        "env_steps_per_s_median": n / float(np.median(walls["batch"])),
        # every round: a random policy's run ends after at most 600 decisions, so each
        # sub-environment resets within the rounds, and the best round may hold none
        "env_steps_per_s_all_rounds": n * rounds / sum(walls["batch"]),
        "sync_env_steps_per_s": n / min(walls["sync"]),
        "sync_env_steps_per_s_all_rounds": n * rounds / sum(walls["sync"]),
        "speedup_vs_sync_median": float(np.median(ratios)),
        "speedup_vs_sync_min": float(min(ratios)),
        "n_envs": n_envs,
        "steps_per_env": n_steps,
        "rounds": rounds,
        "us_per_env_step": min(walls["batch"]) / n * 1e6,
    }


def dpsim_reference() -> dict:
    """DPsim 1.4 on the single-inverter circuit (bench/dpsim_single_inverter.py), if installed."""

    script = Path(__file__).resolve().parents[2] / "bench" / "dpsim_single_inverter.py"
    if not script.exists():
        return {"name": "dpsim-single-inverter", "skipped": "bench/dpsim_single_inverter.py not found"}
    out = subprocess.run([sys.executable, str(script)], capture_output=True, text=True)
    try:
        return json.loads(out.stdout.strip().splitlines()[-1])
    except (ValueError, IndexError):
        return {"name": "dpsim-single-inverter", "skipped": f"failed: {out.stderr.strip()[-300:]}"}


def spread(x: list[float]) -> list[float]:
    """[min, max] of a list of figures."""
    return [float(min(x)), float(max(x))]


def alternated(n_steps: int = 20000, pairs: int = 5) -> list[dict]:
    """DPsim and rlspaace's engine cases timed in alternation, `pairs` rounds in one run.

    Each round runs DPsim on the single-inverter circuit (its own best of 3 builds) and
    then each of rlspaace's cases (best of 3 runs), so every figure of a round sees the same
    machine (its speed drifts by up to 2x over minutes here). The speed-up is the median of
    the rounds' own ratios, with their spread [min, max]; without DPsim (`pip install
    dpsim`, the bench extra) its row says why and no ratio is printed.
    """
    ours = {name: [] for name in CASES}
    theirs = []
    dps = {"name": "dpsim-single-inverter", "skipped": "not run"}
    for _ in range(pairs):
        dps = dpsim_reference()
        if "us_per_step" in dps:
            theirs.append(dps)
        for name in CASES:
            ours[name].append(time_case(name, n_steps, repeats=3))
    rows = []
    for name in CASES:
        r = dict(ours[name][0])
        us = [x["us_per_step"] for x in ours[name]]
        cpu = [x["us_per_step_cpu"] for x in ours[name]]
        r.update(
            us_per_step=float(np.median(us)),
            us_per_step_spread=spread(us),
            rounds=pairs,
            rtf=1.0 / float(np.median(us)) * DT_S * 1e6,
            us_per_step_cpu=float(np.median(cpu)),
            us_per_step_cpu_spread=spread(cpu),
        )
        r.pop("us_per_step_median", None)
        if name == "single-inverter" and len(theirs) == pairs:
            ratios = [a["us_per_step"] / b for a, b in zip(theirs, us)]
            r.update(speedup_vs_dpsim=float(np.median(ratios)), speedup_vs_dpsim_spread=spread(ratios))
            if all(a.get("cpu_per_wall") for a in theirs):  # both sides' CPU time per step
                ratios = [a["us_per_step"] * a["cpu_per_wall"] / b for a, b in zip(theirs, cpu)]
                r.update(speedup_vs_dpsim_cpu=float(np.median(ratios)), speedup_vs_dpsim_cpu_spread=spread(ratios))
        r["cold_start_s"] = cold_start_s(name)
        rows.append(r)
    if theirs:
        us = [a["us_per_step"] for a in theirs]
        dps = {**dps, "us_per_step": float(np.median(us)), "us_per_step_spread": spread(us), "rounds": len(us)}
    rows.insert(1, dps)
    return rows


def eu_plant(n_inverters: int) -> Plant:
    """CIGRE MV EU with `n_inverters` averaged grid-following inverters (0.4 MVA, i_d 0.5 pu),
    placed round-robin on MV buses 1-14, each behind its own closed switch."""
    from rlspaace.network.cigre_mv_eu import cigre_mv_eu

    net = cigre_mv_eu()
    sites = [InverterSite(f"IBR{k + 1}", 1 + k % 14, 0.4, f"SW{k + 1}", l1_pu=0.2) for k in range(n_inverters)]
    asm = assemble(net, {"S4": True, **{x.switch: True for x in sites}}, sites)
    ctl = InverterControl(current_kp_pu=0.1, current_ki_pu_per_s=100.0, i_d_pu=0.5)
    return Plant(asm, [PlantInverter(x, ctl) for x in sites], DT_S, net.f_hz)


def feeder_plant(n_buses: int) -> Plant:
    """A radial 12.47 kV cable feeder: the grid at bus 0, then `n_buses` buses 1 km apart
    with a 0.02 MW / 0.005 Mvar load each, and one inverter (1 MVA) at bus 1."""
    from rlspaace.network.data import Load

    buses = tuple(Bus(i, f"bus{i}", 12.47) for i in range(n_buses + 1))
    lines = tuple(Line(f"line{i}", i, i + 1, 1.0, CABLE) for i in range(n_buses))
    loads = tuple(Load(i, 0.02, 0.005, 12.47) for i in range(1, n_buses + 1))
    net = NetworkData(
        name=f"feeder-{n_buses}",
        f_hz=60.0,
        buses=buses,
        lines=lines,
        transformers=(),
        loads=loads,
        grid=GridSource(bus=0, v_kv=12.47, v_pu=1.0, sc_mva=500.0, r_over_x=0.1),
    )
    site = InverterSite("IBR", 1, 1.0, "S1", l1_pu=0.2)
    asm = assemble(net, {"S1": True, "S4": True}, [site])
    ctl = InverterControl(current_kp_pu=0.1, current_ki_pu_per_s=100.0, i_d_pu=0.5)
    return Plant(asm, [PlantInverter(site, ctl)], DT_S, 60.0)


def scaling(
    n_steps: int = 10000, repeats: int = 5, inverters=(1, 3, 10, 30), feeder_buses=(2, 8, 32, 128)
) -> list[dict]:
    """us per step against the work: inverters on the EU network, then network size (a
    radial feeder with one inverter). Best of `repeats`; us per node and per inverter
    show how the cost grows."""
    rows = []
    for what, sizes, make in (("eu-inverters", inverters, eu_plant), ("feeder-buses", feeder_buses, feeder_plant)):
        for k in sizes:
            plant = make(k)
            walls, cpus = time_plant(plant, (), n_steps, repeats)
            us = min(walls) / n_steps * 1e6
            rows.append(
                {
                    "name": f"scaling-{what}-{k}",
                    "us_per_step": us,
                    "us_per_step_median": float(np.median(walls)) / n_steps * 1e6,
                    "us_per_step_cpu": min(cpus) / n_steps * 1e6,
                    "n_inverters": len(plant.inverters),
                    "n_nodes": plant.net.n_nodes,
                    "n_elements": len(plant.el.names),
                    "lu_blocks": len(plant.net.l_col) + len(plant.net.u_col),
                    "ns_per_node_cpu": 1e3 * min(cpus) / n_steps * 1e6 / plant.net.n_nodes,
                }
            )
    return rows


#: the benchmark groups of run_all, in their order (`rlspaace bench --only GROUP`)
GROUPS = ("engine", "scaling", "training", "env", "parallel")


def run_all(n_steps: int = 20000, pairs: int = 5, only: tuple[str, ...] = GROUPS) -> list[dict]:
    """Every benchmark of the groups `only` in one run: the alternated engine cases and
    DPsim, the scaling, training, the env, and parallel training and seeds."""
    unknown = sorted(set(only) - set(GROUPS))
    if unknown:
        raise ValueError(f"unknown benchmark groups {unknown}; valid: {', '.join(GROUPS)}")
    rows = []
    if "engine" in only:
        rows += alternated(n_steps, pairs)
    if "scaling" in only:
        rows += scaling()
    if "training" in only:
        rows.append(training_rate())
    if "env" in only:
        rows.append(env_rate())
        rows += [batch_env_rate(n_envs=n) for n in (1, 8, 64)]
    if "parallel" in only:
        # the scenario's rounds (16 since issue 18, with the ceiling), then the other sizes
        rows.append(parallel_training())
        rows.append(parallel_training(round_episodes=64, ceiling=False))
        rows.append(parallel_training(round_episodes=4, ceiling=False))
        rows.append(parallel_train_command())
        rows.append(parallel_seeds())
        rows.append(parallel_sweep())
    return rows


def _episode_block(s, tables, jobs: list, seed: int, max_decisions: int) -> float:
    """Worker task of the ceiling: play `jobs` on private copies of `tables`, no merging;
    the wall time inside the worker."""
    import time as _time

    from rlspaace.rl.merge import copy_tables
    from rlspaace.rl.trainer import play_episode
    from rlspaace.workflows import parallel

    ep = parallel.training_episodes(s)
    start = copy_tables(tables)
    start.ensure_capacity(max_decisions)
    scratch = copy_tables(start)
    t = _time.perf_counter()
    for e, eps in jobs:
        play_episode(start, ep.run_episode, ep.sample, seed, e, eps, max_decisions, scratch)
    return _time.perf_counter() - t


def parallel_ceiling(
    client, s, tables, first_episode: int, n_jobs: int = 48, max_decisions: int = 10_000, repeats: int = 3
) -> dict:
    """The machine's own 2-worker speed-up on training episodes: the same block of `n_jobs`
    episodes (on fixed `tables`, nothing merged or sent back but a time) on one worker
    alone, then on two workers at once. No training scheme can beat it: on shared or
    virtual cores two busy processes each run slower than one alone."""
    import time as _time

    workers = sorted(client.scheduler_info()["workers"])[:2]
    jobs = [(first_episode + k, 0.2) for k in range(n_jobs)]
    t_f = client.scatter(tables, broadcast=True, hash=False)  # own keys (DaskValidation)
    s_f = client.scatter(s, broadcast=True, hash=False)

    def on(ws):
        t = _time.perf_counter()
        client.gather(
            [client.submit(_episode_block, s_f, t_f, jobs, s.seed, max_decisions, workers=[w], pure=False) for w in ws]
        )
        return _time.perf_counter() - t

    on(workers)  # warm-up (plants built on each worker)
    ratios = []
    for _ in range(repeats):  # alternated, so both see the same machine
        solo = on(workers[:1])
        ratios.append(2 * solo / on(workers))
    return {"ceiling_2w": float(np.median(ratios)), "ceiling_2w_rounds": ratios, "ceiling_block_episodes": n_jobs}


def parallel_training(
    case: str = "case1",
    n_episodes: int = 256,
    round_episodes: int | None = None,
    repeats: int = 7,
    ceiling: bool = True,
    backup_sweeps: int | None = None,
) -> dict:
    """Training episodes/s of `case` in this process, with 2 threads as `train --workers 2`
    runs them (rlspaace.workflows.threads), and with 2 processes as `train --workers 2
    --processes` does (this process and one local worker's actor); same tables, checked;
    rounds of `round_episodes` and `backup_sweeps` (defaults: the case's).

    The three are timed in alternation, `repeats` triples (the processes on one cluster),
    because this machine's speed drifts within seconds (3 pairs gave medians from 1.09x to
    1.30x for the same code within minutes; 7 do better); `speedup_2w` (threads) and
    `speedup_2w_processes` are the medians of the ratios to the one-process run of the same
    triple. `driver_ms_per_round_*` is the time per round outside the episodes' play (merge,
    backup, convergence; for processes also the transport). With `ceiling`, a 2-worker
    cluster then measures parallel_ceiling, and `efficiency_2w*` is speed-up / ceiling. The
    cluster start and a warm-up run are not timed."""
    import time as _time

    from rlspaace.rl.trainer import local_rounds
    from rlspaace.scenario.load import load_scenario
    from rlspaace.sim import library as api
    from rlspaace.sim.build import trainer_settings
    from rlspaace.workflows import parallel, threads

    s = load_scenario(Path(__file__).resolve().parents[2] / "scenarios" / f"{case}.yaml")
    given = {k: v for k, v in (("round_episodes", round_episodes), ("backup_sweeps", backup_sweeps)) if v is not None}
    if given:
        s = s.model_copy(update={"training": s.training.model_copy(update=given)})
    settings = trainer_settings(s, n_episodes)
    # the machine's load is part of the figure: on shared cores a speed-up needs free ones
    out = {
        "name": f"parallel-training-{case}-rounds-{settings.round_episodes}-sweeps-{settings.backup_sweeps}",
        "episodes": n_episodes,
        "round_episodes": settings.round_episodes,
        "backup_sweeps": settings.backup_sweeps,
        "load_average_1min_start": os.getloadavg()[0],
    }
    # one warm runner for every run here, as within one command: a new one per run rebuilt the
    # validation's plants in one process only (the 2-worker runs validate on the cached one),
    # ~40 ms a run, which flattered the speed-up by ~5 %
    ep = parallel.training_episodes(s)
    local = local_rounds(ep.run_episode, ep.sample, s.seed, settings.max_decisions_per_episode)

    def timed(map_round, map_validation=None):
        spent = {"rounds": 0, "play_s": 0.0}

        def wrapped(tables, jobs):
            t = _time.perf_counter()
            res = map_round(tables, jobs)
            spent["play_s"] += _time.perf_counter() - t
            spent["rounds"] += 1
            return res

        # a round started ahead (DaskRounds.ahead) as `train` does, its wait counting as play;
        # the threads' planning (ThreadRounds.plan)
        for name in ("ahead", "quiesce", "settle", "plan"):
            if hasattr(map_round, name):
                setattr(wrapped, name, getattr(map_round, name))

        t = _time.perf_counter()
        tables, result, _ = api.train_tables(
            s, max_episodes=n_episodes, map_round=wrapped, map_validation=map_validation, episodes=ep
        )
        wall = _time.perf_counter() - t
        return tables.to_dict(), result.episodes / wall, (wall - spent["play_s"]) / max(spent["rounds"], 1)

    rates = {1: [], 2: [], "2p": []}
    driver = {1: [], 2: [], "2p": []}
    same = True
    threaded = threads.ThreadRounds(s, s.seed, settings.max_decisions_per_episode, 2)
    thread_val = threaded.validation(s.seed, s.training.validation_events) if s.training.validation_events else None
    # as `train --workers 2 --processes` does: this process plays a block beside one worker's actor
    with threaded, parallel.cluster(workers=1) as client:
        dask_rounds = parallel.DaskRounds(client, s, s.seed, settings.max_decisions_per_episode, driver_plays=True)
        dask_rounds.join()  # every timed round spread (a command plays alone until its actors are warm)
        # as `train --workers 2` does: the validation runs here and on the rounds' actor
        dask_val = (
            parallel.DaskValidation(client, s, s.seed, s.training.validation_events, dask_rounds)
            if s.training.validation_events
            else None
        )
        runs = ((1, local, None), (2, threaded, thread_val), ("2p", dask_rounds, dask_val))
        for _, mr, mv in runs:  # warm-up: plants, kernels, actors, validation
            api.train_tables(s, max_episodes=settings.round_episodes, map_round=mr, map_validation=mv, episodes=ep)
        ref = None
        for _ in range(repeats):
            for n, mr, mv in runs:
                d, rate, drv = timed(mr, mv)
                ref = d if ref is None else ref
                same = same and all(np.array_equal(ref[k], d[k]) for k in ref)
                rates[n].append(rate)
                driver[n].append(drv)
    if ceiling:  # a cluster of its own: two Clients in one process confuse Dask's actors
        with parallel.cluster(workers=2) as client:
            out.update(
                parallel_ceiling(
                    client,
                    s,
                    api.train_tables(s, max_episodes=n_episodes)[0],
                    n_episodes,
                    max_decisions=settings.max_decisions_per_episode,
                    repeats=max(repeats, 5),
                )
            )
    for n, tag in ((1, "1w"), (2, "2w"), ("2p", "2w_processes")):
        out[f"eps_per_s_{tag}"] = float(np.median(rates[n]))
        out[f"driver_ms_per_round_{tag}"] = 1e3 * float(np.median(driver[n]))
    out["same_tables"] = bool(same)
    for n, tag in ((2, ""), ("2p", "_processes")):
        out[f"speedup_2w{tag}_rounds"] = [b / a for a, b in zip(rates[1], rates[n])]
        out[f"speedup_2w{tag}"] = float(np.median(out[f"speedup_2w{tag}_rounds"]))
        if "ceiling_2w" in out:
            out[f"efficiency_2w{tag}"] = out[f"speedup_2w{tag}"] / out["ceiling_2w"]
    out["load_average_1min_end"] = os.getloadavg()[0]
    return out


def _cli_wall_s(args: list[str]) -> subprocess.Popen:
    """`rlspaace ARGS` in a fresh interpreter (start-up, imports and numba cache included)."""
    return subprocess.Popen(
        [sys.executable, "-m", "rlspaace.cli.commands", *args], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE
    )


def _timed(*procs_args: list[str]) -> float:
    """Wall time of the commands started together, all waited for; RuntimeError if one fails."""
    t = time.perf_counter()
    procs = [_cli_wall_s(a) for a in procs_args]
    for p, a in zip(procs, procs_args):
        _, err = p.communicate()
        if p.returncode != 0:
            raise RuntimeError(f"rlspaace {' '.join(a)} exited {p.returncode}: {err.decode()[-400:]}")
    return time.perf_counter() - t


def _write_numba_cache(tmp, scenario: str) -> None:
    """A short untimed `train`: numba's cache of these sources is written before any timing."""
    _timed(["train", scenario, "--results-dir", f"{tmp}/warm", "--max-episodes", "16"])


def parallel_train_command(case: str = "case1", repeats: int = 5) -> dict:
    """The whole `rlspaace train CASE --workers 2` command (2 threads) against `--workers 1`,
    each a fresh command (interpreter, imports, kernels, the writes and the summary
    included), alternated `repeats` times: what a user waits for, where parallel_training
    times the rounds alone, warm. `speedup_2w` is the median of the pairs' ratios."""
    from rlspaace import store

    scenario = str(bench_scenario_path(f"{case}.yaml"))
    out = {"name": f"parallel-train-command-{case}", "load_average_1min_start": os.getloadavg()[0]}
    one, two = [], []
    with store.scratch_results() as tmp:
        _write_numba_cache(tmp, scenario)
        for r in range(repeats):
            for walls, w in ((one, 1), (two, 2)):
                walls.append(_timed(["train", scenario, "--results-dir", f"{tmp}/w{w}-{r}", "--workers", str(w)]))
    out["wall_s_1w"], out["wall_s_2w"] = one, two
    out["speedup_2w_rounds"] = [a / b for a, b in zip(one, two)]
    out["speedup_2w"] = float(np.median(out["speedup_2w_rounds"]))
    out["load_average_1min_end"] = os.getloadavg()[0]
    return out


def parallel_seeds(case: str = "case1", n_seeds: int = 2, max_episodes: int | None = None, repeats: int = 2) -> dict:
    """`rlspaace train --seeds K --workers 2` against `--workers 1` on `case`, each a fresh
    command (interpreter, cluster start and the workers' cache loading included), beside the
    machine's two-process ceiling: `train --seed k` for each seed as two commands side by
    side against one after the other (_side_by_side_commands)."""
    from rlspaace.scenario.load import load_scenario

    scenario = str(bench_scenario_path(f"{case}.yaml"))
    seed = load_scenario(scenario).seed
    budget = [] if max_episodes is None else ["--max-episodes", str(max_episodes)]

    def many(tmp, tag: str, workers: int) -> list[str]:
        return [
            "train",
            scenario,
            "--results-dir",
            f"{tmp}/{tag}",
            *budget,
            "--seed",
            str(seed),
            "--seeds",
            str(n_seeds),
            "--workers",
            str(workers),
        ]

    def single(tmp, tag: str, k: int) -> list[str]:
        return ["train", scenario, "--results-dir", f"{tmp}/{tag}", *budget, "--seed", str(seed + k)]

    out = {"name": f"parallel-seeds-{case}-{n_seeds}", "seeds": n_seeds, "max_episodes": max_episodes}
    return out | _side_by_side_commands(many, single, n_seeds, repeats, scenario)


def parallel_sweep(case: str = "case1", n_points: int = 2, max_episodes: int | None = None, repeats: int = 2) -> dict:
    """`rlspaace sweep --param seed=... --workers 2` (RL-SPAACE trained and evaluated at each
    point) against `--workers 1`, fresh commands, beside the two-process ceiling: each point
    as a sweep of its own, side by side against one after the other."""
    from rlspaace.scenario.load import load_scenario

    scenario = str(bench_scenario_path(f"{case}.yaml"))
    seeds = [load_scenario(scenario).seed + k for k in range(n_points)]
    budget = [] if max_episodes is None else ["--max-episodes", str(max_episodes)]

    def sweep(tmp, tag: str, values: list[int], *extra: str) -> list[str]:
        return [
            "sweep",
            scenario,
            "--param",
            "seed=" + ",".join(map(str, values)),
            "-c",
            "rl-spaace",
            "--out",
            f"{tmp}/{tag}",
            "--results-dir",
            f"{tmp}/{tag}-results",
            *budget,
            *extra,
        ]

    out = {"name": f"parallel-sweep-{case}-{n_points}", "points": n_points, "max_episodes": max_episodes}
    return out | _side_by_side_commands(
        lambda tmp, tag, w: sweep(tmp, tag, seeds, "--workers", str(w)),
        lambda tmp, tag, k: sweep(tmp, tag, [seeds[k]]),
        n_points,
        repeats,
        scenario,
    )


def _side_by_side_commands(many, single, n: int, repeats: int, scenario: str) -> dict:
    """`many(tmp, tag, workers)` (one command of `n` independent runs) with 1 and 2 workers,
    and the ceiling: the runs `single(tmp, tag, k)` as `n` commands side by side (`pair`)
    against one after the other (`solo`). Each repeat times the four in turn; medians.

    `efficiency_2w` is the speed-up over `solo / pair`. The `--workers 1` command starts one
    interpreter for all `n` runs and `solo` one per run; that difference (`start_s` per
    command) no `--workers 2` can win back, so its efficiency is bounded by
    `efficiency_bound_2w` = wall 1w / solo even at no cost of its own. `ceiling_same_work_2w`
    is wall 1w / pair: the same runs as separate commands side by side against the one
    `--workers 1` command (docs/results.md, "The seeds' and the sweep's ceiling")."""
    from rlspaace import store

    out = {"load_average_1min_start": os.getloadavg()[0]}
    one, two, solo, pair = [], [], [], []
    with store.scratch_results() as tmp:
        _write_numba_cache(tmp, scenario)
        for r in range(repeats):
            one.append(_timed(many(tmp, f"w1-{r}", 1)))
            two.append(_timed(many(tmp, f"w2-{r}", 2)))
            solo.append(sum(_timed(single(tmp, f"solo-{r}-{k}", k)) for k in range(n)))
            pair.append(_timed(*(single(tmp, f"pair-{r}-{k}", k) for k in range(n))))
    out["wall_s_1w"], out["wall_s_2w"], out["wall_s_solo"], out["wall_s_pair"] = one, two, solo, pair
    out["speedup_2w_rounds"] = [a / b for a, b in zip(one, two)]
    out["speedup_2w"] = float(np.median(out["speedup_2w_rounds"]))
    out["ceiling_2w_rounds"] = [s / p for s, p in zip(solo, pair)]
    out["ceiling_2w"] = float(np.median(out["ceiling_2w_rounds"]))
    out["efficiency_2w"] = out["speedup_2w"] / out["ceiling_2w"]
    out["start_s"] = float(np.median([(s - w) / max(n - 1, 1) for s, w in zip(solo, one)]))
    out["efficiency_bound_2w"] = float(np.median([w / s for w, s in zip(one, solo)]))
    out["ceiling_same_work_2w"] = float(np.median([w / p for w, p in zip(one, pair)]))
    out["efficiency_same_work_2w"] = out["speedup_2w"] / out["ceiling_same_work_2w"]
    out["load_average_1min_end"] = os.getloadavg()[0]
    return out


# `rlspaace bench` (was rlspaace.workflows.bench: a study, above the workflows)
def bench(*, scenario=None, n_steps: int = 20000, only: tuple[str, ...] = GROUPS) -> list[dict]:
    """The benchmarks of the groups `only` (run_all), or with a scenario the timing of its
    own plant over its whole run (baseline, best of 3); one JSON object per benchmark."""
    if scenario is None:
        return run_all(n_steps, only=only)
    from rlspaace.sim import library as api
    from rlspaace.sim.runner import Runner

    runner = Runner(scenario)
    api.run_scenario(scenario, "baseline", runner=runner)  # compile / load from cache
    walls = [api.run_scenario(scenario, "baseline", runner=runner).wall_s for _ in range(3)]
    plant, _ = runner.plant(scenario.evaluation_run())
    n = scenario.simulation.n_steps
    best = min(walls)
    return [
        {
            "name": scenario.name,
            "us_per_step": best / n * 1e6,
            "rtf": scenario.simulation.t_end_s / best,
            "n_steps": n,
            "n_nodes": plant.net.n_nodes,
            "n_elements": len(plant.el.names),
        }
    ]


if __name__ == "__main__":
    print(json.dumps(run_all(), indent=2))
