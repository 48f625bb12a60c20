"""A PettingZoo ParallelEnv of every supervised inverter of a scenario (Case 2: IBR2 and IBR3).

One agent per supervised inverter, each with SetpointEnv's observation, action and reward
(rlspaace.env.setpoint) for its own inverter; all of them are external controllers of one
plant, so their decisions act together. A step is one communication interval (the
supervised inverters must share one). An agent whose transient settles or crosses the limit
band is terminated and leaves `agents` (its inverter then passes set points through, m = 0);
at the run's end every remaining agent is truncated. reset(seed=) draws a run from the
training distribution (which steps the supervised inverters together) and advances to the
first decision of any agent.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from pettingzoo import ParallelEnv

from rlspaace.env.setpoint import OBS_HIGH, OBS_LOW, SetpointEnv, observation
from rlspaace.errors import UserError
from rlspaace.slots import (
    KIND_BASELINE,
    KIND_EXTERNAL,
    P_KIND,
    REASON_SETTLED,
    REASON_VIOLATION,
    ST_ACTIVE,
    ST_RETURN,
    ST_TERMINAL_REASON,
)


class SetpointParallelEnv(ParallelEnv):
    """Agents = the scenario's supervised inverters, each shaping its own transients."""

    metadata = {"render_modes": [], "name": "rlspaace_setpoint_parallel_v0"}

    def __init__(self, scenario, action: str = "discrete", learn: bool = True):
        base = SetpointEnv(scenario, action=action, learn=learn)  # checks scenario and action kind
        self.s = base.s
        self.render_mode = None
        self.possible_agents = [inv.name for inv in self.s.supervised_inverters]
        comms = {a: self.s.comm_interval_of(a) for a in self.possible_agents}
        if len(set(comms.values())) != 1:
            raise UserError(
                f"scenario {self.s.name!r}: the multi-agent env steps one communication interval, "
                f"but its supervised inverters have different ones ({comms})"
            )
        names = [inv.name for inv in self.s.inverters]
        self._k = {a: names.index(a) for a in self.possible_agents}
        self._single = {a: SetpointEnv(self.s, a, action=action, learn=learn) for a in self.possible_agents}
        self._obs_space = gym.spaces.Box(OBS_LOW, OBS_HIGH, dtype=np.float32)
        self._act_space = {a: e.action_space for a, e in self._single.items()}
        self.rows = base.rows.copy()
        self.rows[:, P_KIND] = KIND_BASELINE
        for k in self._k.values():
            self.rows[k, P_KIND] = KIND_EXTERNAL
        self.runner, self.sampler, self.learn = base.runner, base.sampler, bool(learn)
        self.steps_per_interval = base.steps_per_interval
        self.agents: list[str] = []
        self.sim = None
        self._np_random = None

    def observation_space(self, agent):
        return self._obs_space  # one object per agent, always the same (PettingZoo's API test checks it)

    def action_space(self, agent):
        return self._act_space[agent]

    def _obs(self, agent) -> np.ndarray:
        return observation(self.sim.sup_st[self._k[agent]]).astype(np.float32)

    def _time_up(self) -> bool:
        return self.sim.step_done >= self.n_end

    def _interval(self) -> None:
        self.sim.advance(self.steps_per_interval, self._rng, learn=self.learn)

    def reset(self, seed: int | None = None, options: dict | None = None):
        if seed is not None or self._np_random is None:
            self._np_random, _ = gym.utils.seeding.np_random(seed)
        run = self.sampler.sample(self._np_random)
        self.sim = self.runner.simulation(run, self.rows)
        self.n_end = int(round(run.t_end_s / self.s.simulation.dt_s))
        self._rng = np.random.default_rng(0)  # decide() draws only for RL-SPAACE rows, none here
        while not any(self.sim.awaits_action(k) for k in self._k.values()) and not self._time_up():
            self._interval()
        self.agents = list(self.possible_agents)
        t_s = self.sim.step_done * self.s.simulation.dt_s
        return {a: self._obs(a) for a in self.agents}, {a: {"t_s": t_s, "run": run.label} for a in self.agents}

    def step(self, actions: dict):
        if self.sim is None:
            raise RuntimeError("call reset() before step()")
        live = list(self.agents)
        ret0 = {a: float(self.sim.sup_st[self._k[a], ST_RETURN]) for a in live}
        infos = {a: {} for a in live}
        for a in live:
            k = self._k[a]
            if self.sim.awaits_action(k) and a in actions:
                m = self._single[a]._m_of_state(self.sim.sup_st[k], actions[a])
                infos[a]["x_sp_issued_pu"] = self.sim.act_external(k, m)
                infos[a]["m"] = m
        self._interval()
        time_up = self._time_up()
        obs, rew, term, trunc = {}, {}, {}, {}
        for a in live:
            st = self.sim.sup_st[self._k[a]]
            rew[a] = float(st[ST_RETURN] - ret0[a])
            ended = st[ST_ACTIVE] == 0.0 and not self.sim.awaits_action(self._k[a])
            term[a] = bool(ended and st[ST_TERMINAL_REASON] in (REASON_SETTLED, REASON_VIOLATION))
            trunc[a] = bool(not term[a] and time_up)
            obs[a] = self._obs(a)
            infos[a]["t_s"] = self.sim.step_done * self.s.simulation.dt_s
            infos[a]["reason"] = int(st[ST_TERMINAL_REASON])
        self.agents = [a for a in live if not (term[a] or trunc[a])]
        return obs, rew, term, trunc, infos

    def close(self):
        self.sim = None
