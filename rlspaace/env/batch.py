"""make_vec("rlspaace/Setpoint-v0", num_envs=N): N plants of SetpointEnv stepped together in one
compiled call.

A gymnasium VectorEnv with gymnasium's default autoreset (AutoresetMode.NEXT_STEP): the
step after a sub-environment terminated or truncated resets it, ignores its action and
returns its first observation with reward 0. With autoreset_mode="same_step" the ending
step itself resets it, returns the new first observation and puts the last one in
infos["final_obs"] (mask infos["_final_obs"]), as stable-baselines3's VecEnv expects.
reset(seed=s) seeds sub-environment i with s + i, as gymnasium.vector.SyncVectorEnv does, so
its trajectories equal a SyncVectorEnv
of N SetpointEnv with the same seeds and actions (tests/env). Each sub-environment keeps
its own SetpointEnv (plant cache, sampler, np_random) for resets; the steps run in
rlspaace.env.batch_kernel.step_batch.
"""

from __future__ import annotations

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space
from numba import typed

from rlspaace.engine import loop as K
from rlspaace.env.batch_kernel import step_batch
from rlspaace.env.setpoint import OBS_HIGH, OBS_LOW, SetpointEnv


def _plant_args(sim) -> tuple:
    """Simulation.advance's engine arguments of `sim` (no recording), as one tuple."""
    p = sim.plant
    rec, sup, ev = sim.lean_recorder(), sim.engine_supervision(), sim.engine_events()
    return (
        p.net,
        sim.state,
        sim.inverters,
        sup,
        K.Tables(*sim.tables.arrays()),
        ev,
        rec,
        np.zeros(4),
        float(p.dt_s),
        p.v_bound,
    )


class SetpointBatchEnv(VectorEnv):
    """N copies of rlspaace/Setpoint-v0 (same scenario, inverter, action kind) as one VectorEnv."""

    metadata = {"render_modes": [], "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(
        self,
        scenario,
        num_envs: int = 8,
        inverter: str | None = None,
        action: str = "discrete",
        learn: bool = True,
        autoreset_mode: str = "next_step",
    ):
        from rlspaace.errors import UserError

        if int(num_envs) < 1:
            raise UserError(f"num_envs must be at least 1, received {num_envs}")
        modes = {"next_step": AutoresetMode.NEXT_STEP, "same_step": AutoresetMode.SAME_STEP}
        modes.update({m.value: m for m in modes.values()})  # gymnasium's own names (NextStep, SameStep)
        key = getattr(autoreset_mode, "value", autoreset_mode)
        if key not in modes:
            raise UserError(f"autoreset_mode must be 'next_step' or 'same_step', received {autoreset_mode!r}")
        self.autoreset_mode = modes[key]
        self.metadata = {**self.metadata, "autoreset_mode": self.autoreset_mode}
        self.num_envs = int(num_envs)
        first = SetpointEnv(scenario, inverter, action=action, learn=learn)
        self.envs = [first] + [
            SetpointEnv(first.s, first.inverter, action=action, learn=learn) for _ in range(self.num_envs - 1)
        ]
        self.single_observation_space = first.observation_space
        self.single_action_space = first.action_space
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.k, self.learn, self.discrete = first.k, bool(learn), action == "discrete"
        ms = first.m_values
        width = max(len(m) for m in ms)
        self._m_table = np.array([np.concatenate([m, np.full(width - len(m), m[-1])]) for m in ms])
        self._m_count = np.array([len(m) for m in ms], dtype=np.int64)
        self._m_lo = np.array([m.min() for m in ms])
        self._m_hi = np.array([m.max() for m in ms])
        self._obs_lo, self._obs_hi = OBS_LOW.astype(np.float64), OBS_HIGH.astype(np.float64)
        n = self.num_envs
        self._plants = None  # typed List of _plant_args, filled at reset
        self._step_next = np.zeros(n, dtype=np.int64)
        self._n_end = np.zeros(n, dtype=np.int64)
        self._obs = np.zeros((n, 5))
        self._reward = np.zeros(n)
        self._terminated = np.zeros(n, dtype=np.bool_)
        self._truncated = np.zeros(n, dtype=np.bool_)
        self._status = np.zeros(n, dtype=np.int64)
        self._autoreset = np.zeros(n, dtype=np.bool_)
        self._rng = np.random.default_rng(0)  # the engine draws only for RL-SPAACE rows, none here
        self._var = self._delay = 0

    def _started(self, i: int, obs: np.ndarray) -> None:
        """Sub-environment i has a new simulation: take its arguments and observation."""
        sim = self.envs[i].sim
        args = _plant_args(sim)
        if self._plants is None:
            self._plants = typed.List([args] * self.num_envs)
            self._var, self._delay = int(sim.sup_var[self.k]), int(sim.sup_delay[self.k])
        else:
            self._plants[i] = args
        self._step_next[i] = sim.step
        self._n_end[i] = self.envs[i].n_end
        self._obs[i] = obs

    def reset(self, *, seed: int | list | None = None, options: dict | None = None):
        super().reset(seed=seed if seed is None or isinstance(seed, (int, np.integer)) else None)
        if seed is None:
            seeds = [None] * self.num_envs
        elif isinstance(seed, (int, np.integer)):
            seeds = [int(seed) + i for i in range(self.num_envs)]
        else:
            seeds = list(seed)
            if len(seeds) != self.num_envs:
                raise ValueError(f"{len(seeds)} seeds for {self.num_envs} environments")
        for i, (env, s) in enumerate(zip(self.envs, seeds)):
            obs, _ = env.reset(seed=s, options=options)
            self._started(i, env._obs64())
        self._autoreset[:] = False
        return self._obs.astype(np.float32), {}

    def step(self, actions):
        if self._plants is None:
            raise RuntimeError("call reset() before step()")
        acts = np.asarray(actions, dtype=np.float64).reshape(self.num_envs)
        live = ~self._autoreset
        step_batch(
            self._plants,
            live,
            self.k,
            self._var,
            self._delay,
            self.envs[0].steps_per_interval,
            self._step_next,
            self._n_end,
            self.learn,
            self._rng,
            self.discrete,
            acts,
            self._m_table,
            self._m_count,
            self._m_lo,
            self._m_hi,
            self._obs_lo,
            self._obs_hi,
            self._obs,
            self._reward,
            self._terminated,
            self._truncated,
            self._status,
        )
        bad = np.flatnonzero(live & (self._status != K.STATUS_OK) & (self._status != K.STATUS_WATCH))
        if bad.size:
            i = int(bad[0])
            sim = self.envs[i].sim
            sim._raise_on(int(self._status[i]), self._plants[i][7])
        infos: dict = {}
        if self.autoreset_mode == AutoresetMode.SAME_STEP:
            done = self._terminated | self._truncated
            if done.any():
                final = np.full(self.num_envs, None, dtype=object)
                for i in np.flatnonzero(done):
                    final[i] = self._obs[i].astype(np.float32)
                    self._reset_one(int(i))
                infos = {"final_obs": final, "_final_obs": done.copy()}
            return self._step_result(infos)
        for i in np.flatnonzero(self._autoreset):
            self._reset_one(int(i))
            self._reward[i] = 0.0
            self._terminated[i] = self._truncated[i] = False
        self._autoreset = self._terminated | self._truncated
        return self._step_result(infos)

    def _step_result(self, infos: dict) -> tuple:
        """(obs, reward, terminated, truncated, infos) of the step just taken, as copies."""
        return (
            self._obs.astype(np.float32),
            self._reward.copy(),
            self._terminated.copy(),
            self._truncated.copy(),
            infos,
        )

    def _reset_one(self, i: int) -> None:
        env = self.envs[i]
        env.reset()
        self._started(i, env._obs64())

    def close_extras(self, **kwargs):
        self._plants = None


def make_batch(scenario, num_envs: int = 8, **kwargs) -> SetpointBatchEnv:
    """gymnasium vector_entry_point of rlspaace/Setpoint-v0."""
    return SetpointBatchEnv(scenario, num_envs=num_envs, **kwargs)


__all__ = ["SetpointBatchEnv", "make_batch"]
