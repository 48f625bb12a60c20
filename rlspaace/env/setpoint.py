"""Gymnasium environment of one supervised inverter's supplementary controller.

Each step is one communication interval of the scenario's compiled plant (the same
plant, classifier and reward as RL-SPAACE's training, rlspaace.sim.runner): the agent's m
reaches the plant through the external controller kind (slots.KIND_EXTERNAL), which
classifies the decision and rewards it (eq. 2) in the kernel exactly as RL-SPAACE does.

Observation (float32, clipped to the Box; bounds in OBS_LOW / OBS_HIGH):
    0 e_norm        (x_sp - x) / scale of the running transient (1); 0 when idle
    1 de_norm/dt    d(e_norm)/dt over the last interval (1/s); 0 when idle
    2 x             measured tracked variable (pu)
    3 x_sp          secondary set point (pu)
    4 paradigm      0 increase, 1 decrease, 2 disturbance, -1 none
Action: Discrete(n) index into the active paradigm's actions_m (an index beyond a
paradigm's set takes its last m), or with action="continuous" a Box m, clipped to the
active paradigm's [min m, max m]. x'_sp = (1 - m) x_sp on an increase, (1 + m) x_sp on a
decrease or disturbance (x_sp -/+ m scale with action_reference: scale).
Reward: eq. 2, -|e_norm| - lambda |m - m_prev|, or the violation reward beyond the limit.
terminated: the transient settled or crossed the limit band (a violation ends a training
transient, as in RL-SPAACE's training); truncated: the run's end time was reached.
reset(seed=) draws a run from the scenario's training distribution (EpisodeSampler) with
the env's np_random and advances to the first decision of its transient.
"""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np

from rlspaace.scenario.runs import EpisodeSampler, Run
from rlspaace.scenario.schema import PARADIGMS, Scenario
from rlspaace.sim.build import controller_rows
from rlspaace.sim.runner import Runner
from rlspaace.slots import (
    KIND_BASELINE,
    KIND_EXTERNAL,
    P_KIND,
    REASON_SETTLED,
    REASON_VIOLATION,
    ST_ACTIVE,
    ST_DE_NORM_PER_S,
    ST_E_NORM,
    ST_PARADIGM,
    ST_RETURN,
    ST_STATE,
    ST_TERMINAL_REASON,
    ST_X_PREV,
    ST_X_SP_PREV,
)

#: observation bounds (the Box): e_norm, de_norm/dt (1/s), x (pu), x_sp (pu), paradigm
OBS_LOW = np.array([-10.0, -1.0e5, -5.0, -5.0, -1.0], dtype=np.float32)
OBS_HIGH = np.array([10.0, 1.0e5, 5.0, 5.0, 2.0], dtype=np.float32)
OBS_NAMES = ("e_norm", "de_norm_per_s", "x_pu", "x_sp_pu", "paradigm")
_LOW, _HIGH = tuple(float(v) for v in OBS_LOW), tuple(float(v) for v in OBS_HIGH)


def observation(st) -> np.ndarray:
    """The observation (float64, clipped to the Box) of one inverter's controller row `st`."""
    active = st[ST_ACTIVE] != 0.0 or st[ST_STATE] >= 0.0
    o = (
        float(st[ST_E_NORM]) if active else 0.0,
        float(st[ST_DE_NORM_PER_S]) if active else 0.0,
        float(st[ST_X_PREV]),
        float(st[ST_X_SP_PREV]),
        float(st[ST_PARADIGM]) if active else -1.0,
    )
    # scalar clipping: np.clip on five values costs more than the rest of this function
    return np.array([min(max(v, lo), hi) for v, lo, hi in zip(o, _LOW, _HIGH)])


def _scenario(scenario) -> Scenario:
    if isinstance(scenario, Scenario):
        return scenario
    from rlspaace.scenario.load import load_scenario

    return load_scenario(Path(scenario))


def external_rows(s: Scenario, inverter: str) -> np.ndarray:
    """Controller rows: `inverter` external (RL-SPAACE's settings), every other baseline."""
    rows = controller_rows(s, "rl-spaace").copy()
    names = [inv.name for inv in s.inverters]
    k = names.index(inverter)
    rows[:, P_KIND] = KIND_BASELINE
    rows[k, P_KIND] = KIND_EXTERNAL
    return rows


class SetpointEnv(gym.Env):
    """rlspaace/Setpoint-v0: shape one inverter's transients by choosing m per interval."""

    metadata = {"render_modes": []}

    def __init__(self, scenario, inverter: str | None = None, action: str = "discrete", learn: bool = True):
        from rlspaace.errors import UserError

        self.s = _scenario(scenario)
        supervised = [inv.name for inv in self.s.supervised_inverters]
        if not supervised:
            raise UserError(f"scenario {self.s.name!r} has no supervised inverter (supplementary: true)")
        inverter = inverter or supervised[0]
        if inverter not in supervised:
            raise UserError(
                f"inverter {inverter!r} is not a supervised inverter of scenario {self.s.name!r} "
                f"(supervised: {supervised})"
            )
        if action not in ("discrete", "continuous"):
            raise UserError(f"action must be 'discrete' or 'continuous', received {action!r}")
        self.inverter, self.action_kind, self.learn = inverter, action, bool(learn)
        self.k = [inv.name for inv in self.s.inverters].index(inverter)
        rl = self.s.rl_spaace_of(inverter)
        self.m_values = [np.asarray(getattr(rl.paradigms, p).actions_m, dtype=np.float64) for p in PARADIGMS]
        if action == "discrete":
            self.action_space = gym.spaces.Discrete(max(len(m) for m in self.m_values))
        else:
            lo = min(float(m.min()) for m in self.m_values)
            hi = max(float(m.max()) for m in self.m_values)
            self.action_space = gym.spaces.Box(np.float32(lo), np.float32(hi), shape=(1,), dtype=np.float32)
        self.observation_space = gym.spaces.Box(OBS_LOW, OBS_HIGH, dtype=np.float32)
        self.rows = external_rows(self.s, inverter)
        self.runner = Runner(self.s)
        self.sampler = EpisodeSampler(self.s)
        comm = self.s.comm_interval_of(inverter)
        self.steps_per_interval = int(round(comm / self.s.simulation.dt_s))
        self.sim = None
        self.run_spec: Run | None = None
        self.episodes_started = 0  # resets so far (training reports count episodes with it)

    # -- helpers -------------------------------------------------------------------------------
    def _obs(self) -> np.ndarray:
        return self._obs64().astype(np.float32)

    def _obs64(self) -> np.ndarray:
        """The observation in float64 (clipped to the Box)."""
        return observation(self.sim.sup_st[self.k])

    def _m_of(self, action) -> float:
        return self._m_of_state(self.sim.sup_st[self.k], action)

    def _m_of_state(self, st, action) -> float:
        """m of `action` in the paradigm of controller row `st` (eq. 1's m)."""
        p = int(st[ST_PARADIGM])
        m = self.m_values[p]
        if self.action_kind == "discrete":
            return float(m[min(int(action), len(m) - 1)])
        return float(np.clip(np.asarray(action, dtype=np.float64).reshape(-1)[0], m.min(), m.max()))

    def _interval(self) -> None:
        self.sim.advance(self.steps_per_interval, self._rng, learn=self.learn)

    def _time_up(self) -> bool:
        return self.sim.step_done >= self.n_end

    # -- gymnasium API ---------------------------------------------------------------------------
    def begin(self, run: Run) -> None:
        """Build the simulation of `run` (any Run of the scenario) at its first step."""
        self.run_spec = run
        self.sim = self.runner.simulation(run, self.rows)
        self.n_end = int(round(run.t_end_s / self.s.simulation.dt_s))
        self._rng = np.random.default_rng(0)  # decide() draws only for RL-SPAACE rows

    def start(self, run: Run) -> tuple[np.ndarray, dict]:
        """Begin `run` and advance to its first awaited decision."""
        self.begin(run)
        while not self.sim.awaits_action(self.k) and not self._time_up():
            self._interval()
        return self._obs(), {"t_s": self.sim.step_done * self.s.simulation.dt_s, "run": run.label}

    def draw(self, seed: int | None = None) -> Run:
        """reset()'s run: seed np_random (gymnasium's rule), count the episode, sample a run."""
        super().reset(seed=seed)
        self.episodes_started += 1
        return self.sampler.sample(self.np_random)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        return self.start(self.draw(seed))

    def step(self, action):
        if self.sim is None:
            raise RuntimeError("call reset() before step()")
        st = self.sim.sup_st[self.k]
        ret0 = st[ST_RETURN]
        info = {}
        if self.sim.awaits_action(self.k):
            m = self._m_of(action)
            info["x_sp_issued_pu"] = self.sim.act_external(self.k, m)
            info["m"] = m
        self._interval()
        reward = float(st[ST_RETURN] - ret0)
        ended = st[ST_ACTIVE] == 0.0 and not self.sim.awaits_action(self.k)
        terminated = bool(ended and st[ST_TERMINAL_REASON] in (REASON_SETTLED, REASON_VIOLATION))
        truncated = bool(not terminated and self._time_up())
        info["t_s"] = self.sim.step_done * self.s.simulation.dt_s
        info["reason"] = int(st[ST_TERMINAL_REASON])
        return self._obs(), reward, terminated, truncated, info


def run_policy(
    s: Scenario,
    run: Run,
    policy,
    inverter: str | None = None,
    action: str = "discrete",
    record_interval_s: float | None = None,
    runner: Runner | None = None,
):
    """`run` with `inverter`'s m chosen by `policy(obs) -> action` (obs in float64) at every awaited
    decision (evaluation: a violation does not end the transient, as for RL-SPAACE's
    evaluation); the recorded Trace, one row per record interval like Runner.run."""
    from rlspaace.engine.simulate import SIGNALS, Trace

    env = SetpointEnv(s, inverter, action=action, learn=False)
    if runner is not None:
        env.runner = runner
    sim = env.runner.simulation(run, env.rows, record_interval_s=record_interval_s)
    env.sim = sim
    comm = s.comm_interval_of(env.inverter)
    n_intervals = int(round(run.t_end_s / comm))
    parts = []
    i_issued, i_ref = SIGNALS.index("x_sp_issued"), SIGNALS.index("x_ref")
    delay = int(sim.sup_delay[env.k])
    for j in range(1, n_intervals + 1):
        tr = sim.run(j * comm)
        if sim.awaits_action(env.k):
            x = sim.act_external(env.k, env._m_of(policy(env._obs64())))
            # the row recorded at this decision step saw the held value: it is x'_sp now
            if tr.t_s.size and abs(tr.t_s[-1] - sim.step_done * s.simulation.dt_s) < 0.5 * s.simulation.dt_s:
                tr.inv[-1, env.k, i_issued] = x
                if delay == 0:
                    tr.inv[-1, env.k, i_ref] = x
        parts.append(tr)
    sim.finish()
    return Trace(
        t_s=np.concatenate([p.t_s for p in parts]),
        inv=np.concatenate([p.inv for p in parts]),
        v_node_v=np.concatenate([p.v_node_v for p in parts]),
        inverter_names=sim.inv_names,
        wall_s=float(sum(p.wall_s for p in parts)),
    )
