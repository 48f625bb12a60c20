"""Deep-RL baselines on rlspaace/Setpoint-v0 (the optional extra `[deep]`:
stable-baselines3 with CPU torch).

train_agent trains DQN (the paper's discrete action set) or PPO (the same discrete set)
for the scenario's first supervised inverter, seeded with the scenario's seed, single
torch thread, on the CPU; the model is saved as results/<scenario>/policy-<agent>.zip with
a provenance JSON beside it. evaluation_rows runs a saved model through run_policy (the
external controller kind) on the scenario's events and scores it like every controller.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

from rlspaace import store
from rlspaace.store import provenance
from rlspaace.env.setpoint import SetpointEnv, run_policy
from rlspaace.errors import UserError
from rlspaace.sim.runner import Runner
from rlspaace.scenario.schema import Scenario

#: environment steps of a training run unless --timesteps says otherwise (a few minutes here)
DEFAULT_TIMESTEPS = 30_000


def _sb3():
    try:
        import stable_baselines3 as sb3
        import torch
    except ImportError as exc:
        raise UserError("deep-RL agents need the optional extra: pip install -e '.[deep]' "
                        f"(stable-baselines3 and CPU torch; missing: {exc.name})") from None
    return sb3, torch


def _model_class(agent: str):
    sb3, _ = _sb3()
    if agent not in store.DEEP_AGENTS:
        raise UserError(f"unknown agent {agent!r} (agents: rl-spaace, {', '.join(store.DEEP_AGENTS)})")
    return sb3.DQN if agent == "dqn" else sb3.PPO


def train_agent(s: Scenario, agent: str, *, results_dir: Path, timesteps: int | None = None,
                progress=None) -> Path:
    """Train `agent` on the scenario's training distribution; the saved policy's path."""
    cls = _model_class(agent)
    _, torch = _sb3()
    torch.set_num_threads(1)  # one thread: the same seed gives the same bits
    n = int(timesteps or DEFAULT_TIMESTEPS)
    env = SetpointEnv(s, action="discrete")
    env.reset(seed=s.seed)
    env.action_space.seed(s.seed)
    kw = dict(learning_starts=min(1000, n // 4), buffer_size=50_000, exploration_fraction=0.3, target_update_interval=500) \
        if agent == "dqn" else dict(n_steps=min(1024, max(64, n // 2)), batch_size=64)
    model = cls("MlpPolicy", env, seed=s.seed, device="cpu", verbose=0, **kw)
    t0 = time.time()
    wall0 = time.perf_counter()
    model.learn(total_timesteps=n)
    wall = time.perf_counter() - wall0
    out = store.deep_policy_file(results_dir, s.name, agent)
    out.parent.mkdir(parents=True, exist_ok=True)
    with store.results_lock(out.parent, f"rlspaace train --agent {agent}"):
        with store.atomic_path(out) as tmp:
            model.save(str(tmp))  # SB3 appends .zip to a path without it
            zipped = Path(str(tmp) + ".zip")
            if zipped.exists():
                zipped.replace(tmp)
        prov = provenance.from_scenario(s, command=f"train --agent {agent}", wall_time_start_s=t0,
                                        extra={"agent": agent, "inverter": env.inverter, "timesteps": n,
                                               "train_wall_s": wall,
                                               "episodes": env.episodes_started - 1,  # the first reset is ours
                                               "stable_baselines3": _sb3()[0].__version__,
                                               "torch": torch.__version__, "policy_file": out.name})
        with store.atomic_path(store.deep_provenance_file(results_dir, s.name, agent)) as tmp:
            tmp.write_text(json.dumps(prov, indent=2, sort_keys=True, default=str) + "\n")
    if progress is not None:
        progress({"agent": agent, "timesteps": n, "train_wall_s": round(wall, 2)})
    return out


def evaluation_trace(s: Scenario, agent: str, results_dir: Path, runner: Runner | None = None):
    """The saved `agent` (greedy, deterministic) on the scenario's events; the Trace."""
    cls = _model_class(agent)
    path = store.deep_policy_file(results_dir, s.name, agent)
    if not path.exists():
        raise UserError(f"no {agent} policy for scenario {s.name!r}: {path} does not exist "
                        f"(run `rlspaace train --agent {agent}` on the scenario first)")
    try:
        model = cls.load(str(path), device="cpu")
    except Exception as exc:  # a broken zip: the user's file, not a bug
        raise UserError(f"{path}: cannot load the {agent} policy ({type(exc).__name__}: {exc})") from None

    def policy(obs):
        a, _ = model.predict(obs.astype("float32"), deterministic=True)
        return int(a)

    return run_policy(s, s.evaluation_run(), policy, record_interval_s=s.simulation.record_interval_effective_s,
                      runner=runner)
