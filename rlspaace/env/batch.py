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

import copy

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space
from numba import typed

from rlspaace.engine import loop as K
from rlspaace.env.batch_kernel import DO_NOTHING, DO_START, box, put, step_batch
from rlspaace.env.setpoint import OBS_HIGH, OBS_LOW, SetpointEnv
from rlspaace.sim.build import build_plant
from rlspaace.sim.runner import PLANT_CACHE_SIZE, Runner


class _Prototypes:
    """Built plants shared by the sub-environments: one (plant, steady state) per run structure."""

    def __init__(self, s):
        self.s = s
        self.built: dict[tuple, tuple] = {}

    def get(self, run) -> tuple:
        key = run.structure()
        if key not in self.built:
            shunts = [ev.shunt(run.shunt_name(i)) for i, ev in enumerate(run.events) if ev.shunt_key() is not None]
            plant = build_plant(self.s, dict(run.initial_pu), shunts)
            self.built[key] = (plant, plant.initial_state())
        return self.built[key]


class _SharedRunner(Runner):
    """A Runner whose plants come from shared prototypes instead of being built: a run
    structure without event shunts shares the prototype itself (its runs never change
    it), one with shunts gets its own deep copy (each run sets its shunt values on it);
    the cache and its eviction are Runner.plant's, so every sub-environment's plant has
    the history, and the bits, of a single environment's own."""

    def __init__(self, s, prototypes: _Prototypes):
        super().__init__(s)
        self.prototypes = prototypes

    def plant(self, run):
        key = run.structure()
        if key in self._plants:
            self._plants.move_to_end(key)
        else:
            plant, st0 = self.prototypes.get(run)
            self._plants[key] = (copy.deepcopy(plant) if key[1] else plant, st0)
            if len(self._plants) > PLANT_CACHE_SIZE:
                self._plants.popitem(last=False)
        plant, st0 = self._plants[key]
        for i, ev in enumerate(run.events):
            ev.refresh(plant, run.shunt_name(i))
        return plant, st0


def _plant_args(sim) -> tuple:
    """The engine arguments of `sim` (Simulation.advance's, no recording) and
    engine.loop.run's two scratch buffers, as one tuple."""
    p = sim.plant
    rec, sup, ev = sim.lean_recorder(), sim.engine_supervision(), sim.engine_events()
    tab = K.Tables(*sim.tables.arrays())
    return (
        p.net,
        sim.state,
        sim.inverters,
        sup,
        tab,
        ev,
        rec,
        np.zeros(4),
        float(p.dt_s),
        p.v_bound,
        bool(sim.from_rest),
        np.zeros(9 + max(sup.watch.shape[0], 1)),
        np.zeros(len(sim.inverters.par), dtype=np.int64),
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
        self.num_envs = n = int(num_envs)
        first = SetpointEnv(scenario, inverter, action=action, learn=learn)
        self.envs = [first] + [SetpointEnv(first.s, first.inverter, action=action, learn=learn) for _ in range(n - 1)]
        prototypes = _Prototypes(first.s)
        for env in self.envs:
            env.runner = _SharedRunner(first.s, prototypes)
        self.single_observation_space = first.observation_space
        self.single_action_space = first.action_space
        self.observation_space = batch_space(self.single_observation_space, n)
        self.action_space = batch_space(self.single_action_space, n)
        self.k, self.learn, self.discrete = first.k, bool(learn), action == "discrete"
        ms = first.m_values
        width = max(len(m) for m in ms)
        self._m = (
            np.array([np.concatenate([m, np.full(width - len(m), m[-1])]) for m in ms]),
            np.array([len(m) for m in ms], dtype=np.int64),
            np.array([m.min() for m in ms]),
            np.array([m.max() for m in ms]),
            OBS_LOW.astype(np.float64),
            OBS_HIGH.astype(np.float64),
        )
        self._plants = None  # typed List of PlantBox(_plant_args), filled at reset
        self._ctx = None  # PlantBox of step_batch's other arguments, made at reset
        self._diag: list = [None] * n  # each plant's engine diagnosis array (its args[7])
        self._todo = np.full(n, DO_NOTHING, dtype=np.int64)  # DO_STEP after every call
        self._actions = np.zeros(n)
        self._step_next = np.zeros(n, dtype=np.int64)
        self._n_end = np.zeros(n, dtype=np.int64)
        self._obs = np.zeros((n, 5))
        self._reward = np.zeros(n)
        self._terminated = np.zeros(n, dtype=np.bool_)
        self._truncated = np.zeros(n, dtype=np.bool_)
        self._status = np.zeros(n, dtype=np.int64)
        self._done = np.zeros(n, dtype=np.bool_)  # ended at the last step: next step's autoresets
        self._out = (self._step_next, self._n_end, self._obs, self._reward, self._terminated, self._truncated)
        self._out += (self._done, self._status)
        self._n_done = 0  # how many of _done
        self._rng = np.random.default_rng(0)  # the engine draws only for RL-SPAACE rows, none here
        self._entry = None  # step_batch's compiled entry point, after its first call
        self._put_entry: dict = {}  # put's, per run structure

    def _begin(self, i: int, seed: int | None = None) -> None:
        """Sub-environment i draws and builds its next run; the next compiled call starts it."""
        env = self.envs[i]
        env.begin(env.draw(seed))
        sim = env.sim
        args = _plant_args(sim)
        if self._plants is None:
            self._plants = typed.List([box(args)] * self.num_envs)
            var, delay = int(sim.sup_var[self.k]), int(sim.sup_delay[self.k])
            agent = (self.k, var, delay, env.steps_per_interval, self.learn, self.discrete)
            self._ctx = box((agent, self._todo, self._actions, *self._m, self._out, self._rng))
            self._put(env.run_spec, i, args)  # load put now, not at the first autoreset
        else:
            self._put(env.run_spec, i, args)
        self._diag[i] = args[7]
        self._step_next[i] = sim.step
        self._n_end[i] = env.n_end
        self._todo[i] = DO_START

    def _put(self, run, i: int, args: tuple) -> None:
        """plants[i] = args through put's compiled entry point for the arguments' types, found
        once per run structure (resolving the types of a plant's ~75 arrays takes ~5 ms)."""
        key = run.structure()
        entry = self._put_entry.get(key)
        if entry is None:
            put(self._plants, i, args)
            cres = put.overloads.get(tuple(put.typeof_pyval(a) for a in (self._plants, i, args)))
            self._put_entry[key] = getattr(cres, "entry_point", None) or put
        else:
            entry(self._plants, i, args)

    def _call(self) -> int:
        """One compiled call over the plants marked in _todo: how many stepped plants ended;
        raises a sub-environment's error."""
        args = (self._plants, self._ctx)
        if self._entry is None:
            n_done = step_batch(*args)
            # the compiled code for exactly these argument types (always the same ones):
            # calling it directly skips the dispatcher's type resolution of every argument
            cres = step_batch.overloads.get(tuple(step_batch.typeof_pyval(a) for a in args))
            self._entry = getattr(cres, "entry_point", None) or step_batch
        else:
            n_done = self._entry(*args)
        if n_done < 0:
            i = -1 - n_done
            self.envs[i].sim._raise_on(int(self._status[i]), self._diag[i])
        return n_done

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
        for i, s in enumerate(seeds):
            self._begin(i, s)
        self._n_done = self._call()
        return self._obs.astype(np.float32), {}

    def step(self, actions):
        if self._plants is None:
            raise RuntimeError("call reset() before step()")
        if isinstance(actions, np.ndarray):
            self._actions[:] = actions.reshape(self.num_envs)
        else:
            self._actions[:] = np.asarray(actions, dtype=np.float64).reshape(self.num_envs)
        if self.autoreset_mode == AutoresetMode.SAME_STEP:
            if not self._call():
                return self._step_result({})
            done = self._done.copy()
            final = np.full(self.num_envs, None, dtype=object)
            for i in np.flatnonzero(done):
                final[i] = self._obs[i].astype(np.float32)
                self._begin(int(i))
            self._todo[~done] = DO_NOTHING
            self._call()
            return self._step_result({"final_obs": final, "_final_obs": done})
        if self._n_done:  # gymnasium's next-step autoreset: those plants start, actions ignored
            ended = self._done.copy()
            for i in np.flatnonzero(ended):
                self._begin(int(i))
            self._reward[ended] = 0.0
            self._terminated[ended] = False
            self._truncated[ended] = False
        self._n_done = self._call()
        return self._step_result({})

    def _step_result(self, infos: dict) -> tuple:
        """(obs, reward, terminated, truncated, infos) of the step just taken, as copies."""
        return (
            self._obs.astype(np.float32),
            self._reward.copy(),
            self._terminated.copy(),
            self._truncated.copy(),
            infos,
        )

    def close_extras(self, **kwargs):
        self._plants = None
        self._entry = None


def make_batch(scenario, num_envs: int = 8, **kwargs) -> SetpointBatchEnv:
    """gymnasium vector_entry_point of rlspaace/Setpoint-v0."""
    return SetpointBatchEnv(scenario, num_envs=num_envs, **kwargs)


__all__ = ["SetpointBatchEnv", "make_batch"]
