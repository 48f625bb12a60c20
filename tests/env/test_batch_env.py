"""The batched vector env (rlspaace.env.batch): N plants in one compiled call give, step for
step and bit for bit, the trajectories of gymnasium's SyncVectorEnv of N SetpointEnv with
the same seeds and actions, resets included, in both autoreset modes; it is what
gymnasium.make_vec returns for rlspaace/Setpoint-v0."""

import pathlib

import gymnasium as gym
import numpy as np
import pytest

import rlspaace.env  # noqa: F401
from rlspaace.env.batch import SetpointBatchEnv
from rlspaace.env.setpoint import SetpointEnv

ROOT = pathlib.Path(__file__).resolve().parents[2]
CASE1 = str(ROOT / "scenarios" / "case1.yaml")
CASE3 = str(ROOT / "scenarios" / "case3.yaml")


def _actions(space, n_steps, seed):
    space.seed(seed)
    return [space.sample() for _ in range(n_steps)]


@pytest.mark.parametrize("scenario, action, n_steps", [(CASE1, "discrete", 1500), (CASE3, "continuous", 400)])
def test_equals_sync_vector_env_of_single_envs(scenario, action, n_steps):
    n = 3
    batch = SetpointBatchEnv(scenario, num_envs=n, action=action)
    sync = gym.vector.SyncVectorEnv([lambda: SetpointEnv(scenario, action=action) for _ in range(n)])
    ob, _ = batch.reset(seed=7)
    os_, _ = sync.reset(seed=7)
    np.testing.assert_array_equal(ob, os_)
    ends = 0
    for t, a in enumerate(_actions(sync.action_space, n_steps, 3)):
        got, want = batch.step(a), sync.step(a)
        for name, x, y in zip(("obs", "reward", "terminated", "truncated"), got[:4], want[:4]):
            assert x.dtype == y.dtype and np.array_equal(x, y), (t, name, x, y)
        ends += int(got[2].sum() + got[3].sum())
    assert ends >= (3 if scenario == CASE1 else 0)  # the Case 1 run crosses several autoresets


def test_same_step_autoreset_returns_the_final_observation():
    n = 2
    batch = SetpointBatchEnv(CASE1, num_envs=n, autoreset_mode="same_step")
    sync = gym.vector.SyncVectorEnv(
        [lambda: SetpointEnv(CASE1) for _ in range(n)], autoreset_mode=gym.vector.AutoresetMode.SAME_STEP
    )
    batch.reset(seed=4)
    sync.reset(seed=4)
    finals = 0
    for t, a in enumerate(_actions(sync.action_space, 1500, 9)):
        got, want = batch.step(a), sync.step(a)
        for x, y in zip(got[:4], want[:4]):
            assert np.array_equal(x, y), t
        if "_final_obs" in want[4]:
            mask = want[4]["_final_obs"]
            np.testing.assert_array_equal(got[4]["_final_obs"], mask)
            for i in np.flatnonzero(mask):
                np.testing.assert_array_equal(got[4]["final_obs"][i], want[4]["final_obs"][i])
                finals += 1
        else:
            assert "_final_obs" not in got[4]
    assert finals >= 2


def test_make_vec_gives_the_batched_env_and_the_vector_checks_hold():
    venv = gym.make_vec("rlspaace/Setpoint-v0", num_envs=4, scenario=CASE1)
    assert isinstance(venv, SetpointBatchEnv)
    obs, _ = venv.reset(seed=0)
    assert obs.shape == (4, 5) and venv.observation_space.contains(obs)
    obs, r, term, trunc, _ = venv.step(venv.action_space.sample())
    assert venv.observation_space.contains(obs) and r.shape == term.shape == trunc.shape == (4,)
    assert venv.metadata["autoreset_mode"] == gym.vector.AutoresetMode.NEXT_STEP


def test_bad_arguments_are_user_errors():
    from rlspaace.errors import UserError

    with pytest.raises(UserError, match="num_envs"):
        SetpointBatchEnv(CASE1, num_envs=0)
    with pytest.raises(UserError, match="autoreset_mode"):
        SetpointBatchEnv(CASE1, num_envs=1, autoreset_mode="sometimes")


def test_sub_environments_share_built_plants(monkeypatch):
    # a plant is built once per run structure for the whole batch, not once per sub-env;
    # structures with event shunts (Case 3's loads) give each sub-env its own copy
    import rlspaace.env.batch as batch_mod

    built = []
    real = batch_mod.build_plant
    monkeypatch.setattr(batch_mod, "build_plant", lambda *a, **k: built.append(1) or real(*a, **k))
    b1 = SetpointBatchEnv(CASE1, num_envs=6)
    b1.reset(seed=0)
    structures = {env.run_spec.structure() for env in b1.envs}
    assert len(built) == len(structures) < 6
    nets = {id(env.sim.plant.net) for env in b1.envs}
    assert len(nets) == len(structures)  # no event shunt: the prototype itself
    built.clear()
    b3 = SetpointBatchEnv(CASE3, num_envs=3, action="continuous")
    b3.reset(seed=0)
    assert len(built) == 1
    assert len({id(env.sim.plant.net) for env in b3.envs}) == 3


def test_a_diverging_plant_raises_the_engine_error():
    from rlspaace.errors import DivergenceError

    b = SetpointBatchEnv(CASE1, num_envs=2)
    b.reset(seed=1)
    b.envs[1].sim.plant.v_bound[:] = 1e-9  # every node voltage is now out of bound
    with pytest.raises(DivergenceError, match="simulation diverged at t = .* node .* voltage"):
        b.step(np.zeros(2, dtype=np.int64))


def test_a_box_is_read_without_a_reference_only_by_uncounted_code():
    from numba import njit

    from rlspaace.env.batch_kernel import _borrowed, box

    b = box((np.arange(3.0),))
    assert njit(_nrt=False)(lambda b: _borrowed(b)[0][2])(b) == 2.0
    with pytest.raises(Exception, match="_nrt=False functions only"):
        njit(lambda b: _borrowed(b)[0][2])(b)
