"""Deep-RL baselines on rlspaace/Setpoint-v0 (the optional extra `[deep]`:
stable-baselines3 with CPU torch).

train_agent trains DQN or PPO (the paper's discrete action set) or SAC (action="continuous",
m in the paradigms' range) for the scenario's first supervised inverter, on N plants of the
batched vector env (rlspaace.env.batch) behind SB3's VecNormalize: observations and
rewards are normalised by running statistics, which are saved beside the model
(policy-<agent>-vecnormalize.pkl) and applied, frozen, at evaluation. Seeded with the
scenario's seed, one torch thread, CPU. Every `eval_every` env steps the current greedy
policy is scored on the scenario's evaluation events (the learning curve, recorded in
the provenance JSON; it selects nothing: the saved model is the last one). The schedules
do not depend on the budget (constant learning rates, DQN's epsilon decays over a fixed
number of steps), so a run's curve point at n steps is the policy a run of budget n ends
with. tune_agent searches hyperparameters with optuna on runs drawn from the training
distribution (never the evaluation events).
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from rlspaace import store
from rlspaace.env.setpoint import SetpointEnv, run_policy
from rlspaace.errors import UserError
from rlspaace.scenario.schema import Scenario
from rlspaace.sim.runner import Runner
from rlspaace.store import provenance

#: environment steps of a training run unless --timesteps says otherwise (a few minutes here)
DEFAULT_TIMESTEPS = 30_000
#: env steps between two points of the learning curve unless train_agent is told otherwise
DEFAULT_EVAL_EVERY = 10_000
#: the action space each agent acts in
ACTION_KIND = {"dqn": "discrete", "ppo": "discrete", "sac": "continuous"}
#: plants stepped together (rlspaace.env.batch) per agent
N_ENVS = {"dqn": 8, "ppo": 8, "sac": 4}

#: Hyperparameters per agent (SB3 keyword arguments; exploration_steps is DQN's epsilon
#: decay in env steps, turned into SB3's exploration_fraction of the budget). DQN and PPO: the
#: best of tune_agent's 4 trials of 10,000 env steps each on Case 1's training distribution
#: (optuna TPE, seed 1; SEARCH_SPACE; validation on 16 training-distribution runs; rounded to
#: 3 digits; docs/ecosystem.md). SAC: SB3's defaults with a shorter warm-up, not tuned.
HYPERPARAMETERS = {
    "dqn": {
        "learning_rate": 1.28e-3,
        "buffer_size": 100_000,
        "learning_starts": 1_000,
        "batch_size": 32,
        "gamma": 0.95,
        "train_freq": 1,
        "gradient_steps": 1,
        "target_update_interval": 250,
        "exploration_steps": 5_000,
        "exploration_final_eps": 0.05,
        "net_arch": [128, 128],
    },
    "ppo": {
        "learning_rate": 4.13e-4,
        "n_steps": 128,
        "batch_size": 64,
        "n_epochs": 10,
        "gamma": 0.99,
        "gae_lambda": 0.98,
        "clip_range": 0.2,
        "ent_coef": 3.86e-5,
        "net_arch": [128, 128],
    },
    "sac": {
        "learning_rate": 3e-4,
        "buffer_size": 100_000,
        "learning_starts": 1_000,
        "batch_size": 256,
        "gamma": 0.99,
        "train_freq": 1,
        "gradient_steps": 1,
        "net_arch": [64, 64],
    },
}


def _sb3():
    try:
        import stable_baselines3 as sb3
        import torch
    except ImportError as exc:
        raise UserError(
            "deep-RL agents need the optional extra: pip install -e '.[deep]' "
            f"(stable-baselines3 and CPU torch; missing: {exc.name})"
        ) from None
    return sb3, torch


def _model_class(agent: str):
    sb3, _ = _sb3()
    if agent not in store.DEEP_AGENTS:
        raise UserError(f"unknown agent {agent!r} (agents: rl-spaace, {', '.join(store.DEEP_AGENTS)})")
    return {"dqn": sb3.DQN, "ppo": sb3.PPO, "sac": sb3.SAC}[agent]


def sb3_vec_env(s: Scenario, agent: str, n_envs: int, inverter: str | None = None):
    """The batched env as a stable-baselines3 VecEnv (same-step autoreset, terminal_observation)."""
    from stable_baselines3.common.vec_env import VecEnv

    from rlspaace.env.batch import SetpointBatchEnv

    class BatchVecEnv(VecEnv):
        def __init__(self):
            self.batch = SetpointBatchEnv(
                s, num_envs=n_envs, inverter=inverter, action=ACTION_KIND[agent], autoreset_mode="same_step"
            )
            super().__init__(n_envs, self.batch.single_observation_space, self.batch.single_action_space)
            self._actions = None

        def reset(self):
            seeds = None if self._seeds[0] is None else [int(x) for x in self._seeds]
            obs, _ = self.batch.reset(seed=seeds)
            self._reset_seeds()
            self._reset_options()
            return obs

        def step_async(self, actions):
            self._actions = actions

        def step_wait(self):
            obs, reward, term, trunc, info = self.batch.step(self._actions)
            done = term | trunc
            infos = [{} for _ in range(self.num_envs)]
            for i in np.flatnonzero(done):
                infos[i] = {
                    "terminal_observation": info["final_obs"][i],
                    "TimeLimit.truncated": bool(trunc[i] and not term[i]),
                }
            return obs, reward.astype(np.float32), done, infos

        def close(self):
            self.batch.close()

        def _targets(self, indices):
            return [self.batch.envs[i] for i in self._get_indices(indices)]

        def get_attr(self, attr_name, indices=None):
            return [getattr(e, attr_name) for e in self._targets(indices)]

        def set_attr(self, attr_name, value, indices=None):
            for e in self._targets(indices):
                setattr(e, attr_name, value)

        def env_method(self, method_name, *method_args, indices=None, **method_kwargs):
            return [getattr(e, method_name)(*method_args, **method_kwargs) for e in self._targets(indices)]

        def env_is_wrapped(self, wrapper_class, indices=None):
            return [False for _ in self._targets(indices)]

    return BatchVecEnv()


def _model(agent: str, venv, seed: int, timesteps: int, hp: dict):
    cls = _model_class(agent)
    kw = dict(hp)
    arch = kw.pop("net_arch", [64, 64])
    if agent == "dqn":
        kw["exploration_fraction"] = min(1.0, kw.pop("exploration_steps") / max(1, timesteps))
    return cls("MlpPolicy", venv, seed=seed, device="cpu", verbose=0, policy_kwargs={"net_arch": list(arch)}, **kw)


def _greedy(model, normaliser, agent: str):
    """policy(obs64) -> action of `model` on observations normalised by the frozen statistics."""

    def policy(obs):
        o = normaliser.normalize_obs(np.asarray(obs, dtype=np.float32)[None, :])
        a, _ = model.predict(o, deterministic=True)
        return int(np.asarray(a).reshape(-1)[0]) if ACTION_KIND[agent] == "discrete" else np.asarray(a).reshape(-1)

    return policy


def score(s: Scenario, agent: str, model, normaliser, runner: Runner) -> list[dict]:
    """The greedy policy on the scenario's evaluation events: its metric rows."""
    trace = run_policy(
        s,
        s.evaluation_run(),
        _greedy(model, normaliser, agent),
        action=ACTION_KIND[agent],
        record_interval_s=s.simulation.record_interval_effective_s,
        runner=runner,
    )
    return runner.metrics(s.evaluation_run(), trace, agent)


def _curve_point(rows: list[dict], n: int, wall_s: float) -> dict:
    return {
        "env_steps": int(n),
        "train_wall_s": round(float(wall_s), 3),
        "events": [
            {
                "event": r.get("event"),
                "inverter": r.get("inverter"),
                "peak_excursion_pct": float(r["peak_excursion_pct"]),
                "s_e": float(r["s_e"]),
            }
            for r in rows
            if "peak_excursion_pct" in r
        ],
    }


def _learn(s: Scenario, agent: str, n: int, hp: dict, *, eval_every: int | None, n_envs: int | None, on_point=None):
    """(model, normaliser, curve, train wall s, episodes) of one training run."""
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.vec_env import VecNormalize

    _, torch = _sb3()
    torch.set_num_threads(1)  # one thread: the same seed gives the same bits
    n_envs = int(n_envs or N_ENVS[agent])
    venv = VecNormalize(
        sb3_vec_env(s, agent, n_envs), norm_obs=True, norm_reward=True, gamma=float(hp.get("gamma", 0.99))
    )
    model = _model(agent, venv, s.seed, n, hp)
    runner = Runner(s)
    curve: list[dict] = []
    clock = {"train": 0.0, "since": time.perf_counter()}

    class Curve(BaseCallback):
        def __init__(self):
            super().__init__()
            self.next_at = eval_every

        def _on_step(self) -> bool:
            if self.next_at is not None and self.num_timesteps >= self.next_at:
                now = time.perf_counter()
                clock["train"] += now - clock["since"]
                point = _curve_point(score(s, agent, self.model, venv, runner), self.num_timesteps, clock["train"])
                curve.append(point)
                if on_point is not None:
                    on_point(point)
                while self.next_at <= self.num_timesteps:
                    self.next_at += eval_every
                clock["since"] = time.perf_counter()
            return True

    model.learn(total_timesteps=n, callback=Curve())
    clock["train"] += time.perf_counter() - clock["since"]
    if not curve or curve[-1]["env_steps"] != model.num_timesteps:
        curve.append(_curve_point(score(s, agent, model, venv, runner), model.num_timesteps, clock["train"]))
    episodes = sum(e.episodes_started for e in venv.venv.batch.envs) - n_envs
    return model, venv, curve, clock["train"], episodes


def train_agent(
    s: Scenario,
    agent: str,
    *,
    results_dir: Path,
    timesteps: int | None = None,
    eval_every: int | None = DEFAULT_EVAL_EVERY,
    n_envs: int | None = None,
    progress=None,
) -> Path:
    """Train `agent` on the scenario's training distribution; the saved policy's path."""
    _model_class(agent)
    sb3, torch = _sb3()
    n = int(timesteps or DEFAULT_TIMESTEPS)
    hp = HYPERPARAMETERS[agent]
    t0 = time.time()

    def on_point(p):
        if progress is not None:
            progress(
                {
                    "agent": agent,
                    "env_steps": p["env_steps"],
                    "train_wall_s": p["train_wall_s"],
                    "peak_pct": [round(e["peak_excursion_pct"], 1) for e in p["events"]],
                }
            )

    model, venv, curve, wall, episodes = _learn(
        s, agent, n, hp, eval_every=eval_every, n_envs=n_envs, on_point=on_point
    )
    out = store.deep_policy_file(results_dir, s.name, agent)
    store.make_folder(out.parent)
    with store.results_lock(out.parent, f"rlspaace train --agent {agent}"):
        with store.atomic_path(out) as tmp:
            model.save(str(tmp))  # SB3 appends .zip to a path without it
            zipped = Path(str(tmp) + ".zip")
            if zipped.exists():
                zipped.replace(tmp)
        policy_sha256 = store.file_sha256(out)
        venv.training = False
        inner, venv.venv = venv.venv, None  # the statistics alone: the plants stay here
        normaliser_sha256 = store.write_deep_normaliser(results_dir, s.name, agent, venv)
        venv.venv = inner
        prov = provenance.from_scenario(
            s,
            command=f"train --agent {agent}",
            wall_time_start_s=t0,
            extra={
                "agent": agent,
                "inverter": inner.batch.envs[0].inverter,
                "action": ACTION_KIND[agent],
                "timesteps": n,
                "env_steps_done": int(model.num_timesteps),
                "n_envs": inner.num_envs,
                "hyperparameters": hp,
                "normalisation": "VecNormalize(norm_obs, norm_reward)",
                "train_wall_s": wall,
                "episodes": episodes,
                "curve": curve,
                "stable_baselines3": sb3.__version__,
                "torch": torch.__version__,
                "policy_file": out.name,
                # the reader (store.read_deep_policy) loads neither file unless both match
                "policy_sha256": policy_sha256,
                "normaliser_sha256": normaliser_sha256,
            },
        )
        store.write_text(
            store.deep_provenance_file(results_dir, s.name, agent),
            json.dumps(prov, indent=2, sort_keys=True, default=str) + "\n",
        )
    if progress is not None:
        progress({"agent": agent, "timesteps": n, "train_wall_s": round(wall, 2)})
    return out


def load_agent(s: Scenario, agent: str, results_dir: Path):
    """(model, normaliser) of the saved `agent` of the scenario (both files verified first)."""
    cls = _model_class(agent)
    path, normaliser = store.read_deep_policy(results_dir, s.name, agent)
    try:
        model = cls.load(str(path), device="cpu")
    except Exception as exc:  # a verified file that still does not load: the user's file, not a bug
        raise UserError(f"{path}: cannot load the {agent} policy ({type(exc).__name__}: {exc})") from None
    return model, normaliser


def evaluation_trace(s: Scenario, agent: str, results_dir: Path, runner: Runner | None = None):
    """The saved `agent` (greedy, deterministic, frozen normalisation) on the scenario's events; the Trace."""
    model, normaliser = load_agent(s, agent, results_dir)
    return run_policy(
        s,
        s.evaluation_run(),
        _greedy(model, normaliser, agent),
        action=ACTION_KIND[agent],
        record_interval_s=s.simulation.record_interval_effective_s,
        runner=runner,
    )


# -- hyperparameter search --------------------------------------------------------------------
#: the search space of tune_agent per agent: name -> ("log", lo, hi) | ("cat", [choices])
SEARCH_SPACE = {
    "dqn": {
        "learning_rate": ("log", 1e-4, 3e-3),
        "batch_size": ("cat", [32, 64, 128]),
        "target_update_interval": ("cat", [250, 1000, 4000]),
        "exploration_steps": ("cat", [5_000, 20_000]),
        "gamma": ("cat", [0.95, 0.99]),
        "net_arch": ("cat", [[64, 64], [128, 128]]),
    },
    "ppo": {
        "learning_rate": ("log", 1e-4, 3e-3),
        "n_steps": ("cat", [128, 256, 512]),
        "batch_size": ("cat", [64, 256]),
        "gamma": ("cat", [0.95, 0.99]),
        "ent_coef": ("log", 1e-6, 1e-2),
        "gae_lambda": ("cat", [0.9, 0.95, 0.98]),
        "net_arch": ("cat", [[64, 64], [128, 128]]),
    },
}
#: validation runs per trial, drawn from the training distribution with this seed offset
VALIDATION_RUNS, VALIDATION_SEED_OFFSET = 16, 100_003


def validation_return(s: Scenario, agent: str, model, normaliser, n_runs: int = VALIDATION_RUNS) -> float:
    """Mean eq. 2 return of the greedy policy on `n_runs` runs drawn from the training
    distribution (seed = scenario seed + VALIDATION_SEED_OFFSET), not the evaluation events."""
    env = SetpointEnv(s, action=ACTION_KIND[agent], learn=True)
    rng = np.random.default_rng(s.seed + VALIDATION_SEED_OFFSET)
    policy = _greedy(model, normaliser, agent)
    total = 0.0
    for _ in range(n_runs):
        obs, _ = env.start(env.sampler.sample(rng))
        done = False
        while not done:
            obs, r, term, trunc, _ = env.step(policy(obs.astype(np.float64)))
            total += r
            done = term or trunc
    return total / n_runs


def tune_agent(s: Scenario, agent: str, *, n_trials: int, timesteps: int, progress=None) -> dict:
    """optuna (TPE, seeded) over SEARCH_SPACE[agent]: each trial trains `timesteps` steps and
    scores validation_return; the record of every trial and the best."""
    try:
        import optuna
    except ImportError:
        raise UserError("tuning needs optuna: pip install optuna") from None
    if agent not in SEARCH_SPACE:
        raise UserError(f"no search space for {agent!r} (tunable: {', '.join(SEARCH_SPACE)})")
    space = SEARCH_SPACE[agent]
    trials = []

    def objective(trial):
        hp = dict(HYPERPARAMETERS[agent])
        for name, spec in space.items():
            if spec[0] == "log":
                hp[name] = trial.suggest_float(name, spec[1], spec[2], log=True)
            else:
                hp[name] = spec[1][trial.suggest_categorical(name, list(range(len(spec[1]))))]
        if agent == "ppo":
            hp["batch_size"] = min(hp["batch_size"], hp["n_steps"] * N_ENVS[agent])
        t = time.perf_counter()
        model, venv, _, wall, _ = _learn(s, agent, timesteps, hp, eval_every=None, n_envs=None)
        venv.training = False
        value = validation_return(s, agent, model, venv)
        trials.append(
            {
                "number": trial.number,
                "hyperparameters": hp,
                "validation_return": value,
                "train_wall_s": wall,
                "wall_s": time.perf_counter() - t,
            }
        )
        if progress is not None:
            progress({"trial": trial.number, "validation_return": round(value, 2), "wall_s": round(wall, 1)})
        return value

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.create_study(direction="maximize", sampler=optuna.samplers.TPESampler(seed=s.seed))
    study.optimize(objective, n_trials=n_trials)
    best = max(trials, key=lambda t: t["validation_return"])
    return {
        "agent": agent,
        "scenario": s.name,
        "n_trials": n_trials,
        "timesteps_per_trial": timesteps,
        "validation_runs": VALIDATION_RUNS,
        "search_space": {k: list(v) for k, v in space.items()},
        "trials": trials,
        "best": best,
    }
