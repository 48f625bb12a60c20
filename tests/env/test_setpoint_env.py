"""rlspaace/Setpoint-v0: the Gymnasium contract, eq. 2 recomputed from the observations,
the baseline reproduced by m = 0, x'_sp of eq. 1, and seeded resets."""

import pathlib

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import rlspaace.env  # noqa: F401
import rlspaace.slots
from rlspaace.sim.build import controller_rows
from rlspaace.sim.runner import Runner

ROOT = pathlib.Path(__file__).resolve().parents[2]
CASE1 = str(ROOT / "scenarios" / "case1.yaml")


@pytest.fixture(scope="module")
def env():
    return gym.make("rlspaace/Setpoint-v0", scenario=CASE1, inverter="IBR1").unwrapped


# The continuous action is m in the paradigms' own units, a Box [min m, max m] (Case 1: [-0.8, 1.75]);
# the checker recommends a symmetric, normalised Box. SB3's SAC/TD3 map their squashed actions onto
# the Box's bounds themselves, so the recommendation is heard here, not repeated on every run.
@pytest.mark.filterwarnings("ignore:.*we recommend using a symmetric and normalized space:UserWarning")
@pytest.mark.parametrize("action", ["discrete", "continuous"])
def test_passes_the_gymnasium_env_checker(action):
    e = gym.make("rlspaace/Setpoint-v0", scenario=CASE1, inverter="IBR1", action=action)
    check_env(e.unwrapped, skip_render_check=True)
    assert isinstance(e.action_space, gym.spaces.Discrete if action == "discrete" else gym.spaces.Box)


def test_reward_is_eq2_of_the_next_observation_and_the_change_of_m(env):
    obs, _ = env.reset(seed=11)
    lam = env.s.rl_spaace_of("IBR1").penalty_lambda
    rng = np.random.default_rng(5)
    m_prev, checked, terminal = 0.0, 0, None
    for _ in range(1000):
        a = int(rng.integers(env.action_space.n))
        obs, r, term, trunc, info = env.step(a)
        m = info["m"]
        if term and info["reason"] == 2:  # violation: the paper's -1000
            assert r == env.s.rl_spaace_of("IBR1").violation_reward
            terminal = "violation"
            break
        want = -abs(float(env.sim.sup_st[env.k, rlspaace.slots.ST_E_NORM])) - lam * abs(m - m_prev)
        assert r == pytest.approx(want, rel=1e-12, abs=1e-12)
        # the observation carries that e_norm (float32)
        if not term:
            assert obs[0] == pytest.approx(env.sim.sup_st[env.k, rlspaace.slots.ST_E_NORM], rel=1e-6, abs=1e-6)
        checked += 1
        m_prev = m
        if term or trunc:
            terminal = "settled" if term else "time"
            break
    assert checked > 5 and terminal is not None


def test_m_zero_reproduces_the_baseline_run_and_eq1_sets_x_issued(env):
    obs, info = env.reset(seed=2)
    run = env.run_spec
    trace, _ = Runner(env.s).run(run, controller_rows(env.s, "baseline"))
    x_base = trace.signal("IBR1", "x")
    dt, comm = env.s.simulation.dt_s, env.s.comm_interval_of("IBR1")
    xs, ts = [], []
    while True:
        x_sp = env.sim.sup_st[env.k, rlspaace.slots.ST_X_SP_PREV]
        obs, r, term, trunc, info = env.step(0)
        assert info["x_sp_issued_pu"] == x_sp  # m = 0: x'_sp = x_sp
        xs.append(env.sim.sup_st[env.k, rlspaace.slots.ST_X_PREV])
        ts.append(info["t_s"])
        if term or trunc:
            break
    idx = [int(round(t / comm)) - 1 for t in ts]  # the trace records one row per interval, from t = comm
    np.testing.assert_array_equal(np.array(xs), x_base[idx])
    assert len(xs) > 10 and dt < comm
    # eq. 1 on an increase: x'_sp = (1 - m) x_sp (action_reference setpoint)
    obs, _ = env.reset(seed=2)
    assert int(obs[4]) == 0
    _, _, _, _, info = env.step(2)
    m = env.s.rl_spaace_of("IBR1").paradigms.increase.actions_m[2]
    assert info["m"] == m and info["x_sp_issued_pu"] == pytest.approx((1 - m) * float(obs[3]), rel=1e-6)


def test_same_seed_same_episode_and_terminated_apart_from_truncated(env):
    def episode(seed):
        obs, _ = env.reset(seed=seed)
        out = [obs]
        for _ in range(30):
            obs, r, term, trunc, _ = env.step(1)
            out.append(obs)
            assert not (term and trunc)
            if term or trunc:
                break
        return np.array(out)

    a, b, c = episode(7), episode(7), episode(8)
    np.testing.assert_array_equal(a, b)
    assert a.shape != c.shape or not np.array_equal(a, c)


def test_bad_arguments_are_user_errors():
    from rlspaace.errors import UserError

    with pytest.raises(UserError, match="IBR9"):
        gym.make("rlspaace/Setpoint-v0", scenario=CASE1, inverter="IBR9")
    with pytest.raises(UserError, match="'discrete' or 'continuous'"):
        gym.make("rlspaace/Setpoint-v0", scenario=CASE1, action="both")


def test_run_policy_with_m_zero_records_the_baseline_trace_bit_for_bit():
    from rlspaace.env import run_policy
    from rlspaace.scenario.load import load_scenario

    s = load_scenario(CASE1)
    run = s.evaluation_run()
    base, _ = Runner(s).run(
        run, controller_rows(s, "baseline"), record_interval_s=s.simulation.record_interval_effective_s
    )
    rl = s.rl_spaace_of("IBR1").paradigms
    zero = [list(getattr(rl, p).actions_m).index(0.0) for p in ("increase", "decrease", "disturbance")]
    got = run_policy(s, run, lambda obs: zero[int(obs[4])], record_interval_s=s.simulation.record_interval_effective_s)
    assert np.count_nonzero(got.signal("IBR1", "x_sp") != s.inverter("IBR1").control.i_d_pu) > 100
    np.testing.assert_array_equal(got.t_s, base.t_s)
    np.testing.assert_array_equal(got.inv, base.inv)


def test_run_policy_driven_by_the_exported_greedy_tables_reproduces_rl_spaace(tmp_path):
    """The external kind is RL-SPAACE with the decision made outside: the trained tables'
    greedy policy (rlspaace.export.policy) through run_policy gives RL-SPAACE's trace."""
    from typer.testing import CliRunner

    from rlspaace.cli.commands import app
    from rlspaace.env import run_policy
    from rlspaace.export.policy import read_policies
    from rlspaace.scenario.load import load_scenario
    from rlspaace.sim import library as api

    out = CliRunner().invoke(app, ["train", CASE1, "--max-episodes", "12", "--results-dir", str(tmp_path)])
    assert out.exit_code == 0, out.output
    s = load_scenario(CASE1)
    pol = read_policies(tmp_path / "case1" / "training.h5")[0]
    want = api.run_scenario(s, "rl-spaace", api.load_tables(s, tmp_path))
    got = run_policy(
        s,
        s.evaluation_run(),
        lambda o: pol.action_index(int(o[4]), o[0], o[1]),
        record_interval_s=s.simulation.record_interval_effective_s,
    )
    x_sp, issued = want.signal("IBR1", "x_sp"), want.signal("IBR1", "x_sp_issued")
    assert np.count_nonzero(issued != x_sp) > 20  # the policy acts
    np.testing.assert_array_equal(got.inv, want.inv)
