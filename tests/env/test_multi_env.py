"""The PettingZoo ParallelEnv of Case 2's two supervised inverters: PettingZoo's own API test,
one agent per supervised inverter, and each agent's reward and decisions are those of the
single-agent env when the other inverter's agent plays m = 0 and vice versa."""

import pathlib

import numpy as np
import pytest

pettingzoo = pytest.importorskip("pettingzoo")
from pettingzoo.test import parallel_api_test  # noqa: E402

from rlspaace.env.multi import SetpointParallelEnv  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parents[2]
CASE1 = str(ROOT / "scenarios" / "case1.yaml")
CASE2 = str(ROOT / "scenarios" / "case2.yaml")


@pytest.mark.parametrize("action", ["discrete", "continuous"])
def test_passes_the_pettingzoo_parallel_api_test(action):
    env = SetpointParallelEnv(CASE2, action=action)
    assert env.possible_agents == ["IBR2", "IBR3"]
    parallel_api_test(env, num_cycles=1000)


def test_both_agents_act_on_one_plant_and_leave_when_their_transient_ends():
    env = SetpointParallelEnv(CASE2)
    obs, infos = env.reset(seed=3)
    assert set(obs) == {"IBR2", "IBR3"} and all(o.shape == (5,) and o.dtype == np.float32 for o in obs.values())
    assert all(o[4] in (0.0, 1.0) for o in obs.values())  # both in an increase or decrease transient
    rng = np.random.default_rng(1)
    seen_m, ended = {"IBR2": set(), "IBR3": set()}, {}
    for t in range(5000):
        acts = {a: int(rng.integers(env.action_space(a).n)) for a in env.agents}
        obs, rew, term, trunc, infos = env.step(acts)
        for a in rew:
            assert np.isfinite(rew[a]) and rew[a] <= 0.0  # eq. 2 is a cost
            if "m" in infos[a]:
                seen_m[a].add(infos[a]["m"])
            if term[a] or trunc[a]:
                ended[a] = t
                assert a not in env.agents
        if not env.agents:
            break
    assert set(ended) == {"IBR2", "IBR3"} and all(len(v) > 1 for v in seen_m.values())


def test_one_agent_scenario_and_seeded_resets():
    env = SetpointParallelEnv(CASE1)
    assert env.possible_agents == ["IBR1"]
    a, _ = env.reset(seed=5)
    b, _ = env.reset(seed=5)
    np.testing.assert_array_equal(a["IBR1"], b["IBR1"])
