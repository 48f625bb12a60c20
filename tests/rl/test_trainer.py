"""Trainer (Algorithm 1) on the toy plant: less overshoot than baseline, determinism, Case 2
agents, convergence bookkeeping and epsilon schedule."""

import numpy as np
import pytest

from rlspaace import slots as L
from rlspaace.rl.tables import AgentTables
from rlspaace.rl.trainer import EpisodeStats, TrainerSettings, train
from tests.rl.toy import ZETA_60_PERCENT, ToyPlant, step_sampler
from tests.rows import row

T = 1e-3
OMEGA = 2 * np.pi * 50  # 20 decisions per oscillation period


def toy(kind, n_inv=1, omega=(OMEGA,)):
    pars = [
        row(
            kind,
            agent=i,
            comm_interval_s=T,
            settle_count=10,
            e_range=((-1.0, 1.2), (-1.2, 1.0), (-1.0, 1.0)),
            de_range_per_s=((-400.0, 400.0),) * 3,
        )
        for i in range(n_inv)
    ]
    return ToyPlant(
        par=np.array(pars),
        omega_rad_s=np.array(omega, dtype=float),
        zeta=np.full(n_inv, ZETA_60_PERCENT),
        n_decisions=200,
    )


def overshoot_pct(x, x_sp):
    return 100 * (x.max() - x_sp) / abs(x_sp)


def trained(seed, n_episodes, n_inv=1, omega=(OMEGA,)):
    plant = toy("rl_spaace", n_inv, omega)
    tables = AgentTables.allocate(n_inv, L.n_states(plant.par[0]), 7, pool_capacity=1024)
    settings = TrainerSettings(n_episodes=n_episodes, max_decisions_per_episode=250, patience=n_episodes)
    res = train(tables, plant.run_episode, step_sampler(0.0, 0.1, 1.1, n_inv), seed, settings, par=plant.par)
    return plant, tables, res


def test_trained_policy_cuts_overshoot_of_60_percent_toy():
    base = toy("baseline")
    dummy = AgentTables.dummy()
    _, x, _ = base.simulate(dummy, {"x_sp0": 0.0, "x_sp1": 1.0}, np.random.default_rng(0))
    assert overshoot_pct(x[:, 0], 1.0) == pytest.approx(60.0, abs=0.5)

    plant, tables, res = trained(seed=1, n_episodes=2500)
    for x_sp in (1.0, 0.4):  # one table serves all step sizes (e normalised by the step)
        st, x, u = plant.simulate(tables, {"x_sp0": 0.0, "x_sp1": x_sp}, np.random.default_rng(0))
        assert overshoot_pct(x[:, 0], x_sp) < 15.0
        assert st[0, L.ST_VIOLATIONS] == 0
        assert u[:, 0].min() < x_sp  # it did brake: x'_sp = (1 - m) x_sp with m > 0
    # the curve is recorded per episode and the late returns beat the early ones
    assert res.episodes == 2500 and len(res.curve["ret"]) == 2500
    assert res.curve["ret"][-200:].mean() > res.curve["ret"][:200].mean()
    assert res.curve["epsilon"][0] == 0.3 and res.curve["epsilon"][-1] == pytest.approx(0.1)


def test_training_is_deterministic_per_seed():
    _, t1, r1 = trained(seed=5, n_episodes=60)
    _, t2, r2 = trained(seed=5, n_episodes=60)
    _, t3, _ = trained(seed=6, n_episodes=60)
    for a, b in zip(t1.arrays(), t2.arrays()):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(r1.curve["ret"], r2.curve["ret"])
    assert not np.array_equal(t1.q, t3.q) or not np.array_equal(t1.n_sa, t3.n_sa)


def test_case2_two_agents_learn_independently():
    plant, tables, _ = trained(seed=2, n_episodes=40, n_inv=2, omega=(OMEGA, 1.5 * OMEGA))
    assert tables.n_agents == 2
    assert tables.n_sa[0].sum() > 0 and tables.n_sa[1].sum() > 0
    # each agent's pool holds only its own successors: counts add up per agent
    for g in range(2):
        used = tables.pool_used[g]
        assert tables.succ_count[g, :used].sum() == tables.n_sa[g].sum()


def test_convergence_after_patience_unchanged_episodes():
    tables = AgentTables.allocate(1, 4, 2)
    calls = []

    def run_episode(tab, event, rng, epsilon, learn):
        calls.append((event, epsilon, learn))
        if len(calls) <= 3:  # the decision matrix changes in the first three episodes only
            tab.n_sa[0, 0, len(calls), 0] = 1
        return EpisodeStats.from_state(L.new_state())

    rows = []
    res = train(
        tables,
        run_episode,
        lambda rng: rng.random(),
        0,
        TrainerSettings(n_episodes=100, patience=5, max_decisions_per_episode=10, round_episodes=1),
        progress=lambda ep, n, row: rows.append(row),
        par=np.zeros((1, L.N_PAR)),
    )
    assert res.converged and res.episodes == 8  # 3 changing + 5 unchanged
    assert list(res.curve["dm_changes"]) == [1, 1, 1, 0, 0, 0, 0, 0]
    assert len(rows) == 8 and all(learn for _, _, learn in calls)
    assert tables.free_capacity() >= 10


def test_no_convergence_within_budget_and_errors_raise():
    tables = AgentTables.allocate(1, 4, 2)

    flips = []

    def changing(tab, event, rng, epsilon, learn):
        # each episode's reward outweighs all before it, alternating between the two actions,
        # so the merged model's greedy action flips every round
        flips.append(1)
        tab.n_sa[0, 0, 0, :] += 1
        tab.r_sum[0, 0, 0, len(flips) % 2] += 10.0 ** len(flips)
        return EpisodeStats.from_state(L.new_state())

    res = train(
        tables,
        changing,
        lambda rng: None,
        0,
        TrainerSettings(
            n_episodes=12, patience=3, max_decisions_per_episode=1, round_episodes=1, planning="visited"
        ),  # no RL rows: nothing to plan, the backups do it
        par=np.zeros((1, L.N_PAR)),
    )
    assert not res.converged and res.episodes == 12

    def broken(tab, event, rng, epsilon, learn):
        st = L.new_state()
        st[L.ST_ERROR] = L.ERR_POOL_FULL
        return EpisodeStats.from_state(st)

    with pytest.raises(RuntimeError, match="max_decisions_per_episode"):
        train(
            tables,
            broken,
            lambda rng: None,
            0,
            TrainerSettings(n_episodes=3, max_decisions_per_episode=1),
            par=np.zeros((1, L.N_PAR)),
        )


def test_epsilon_schedules():
    lin = TrainerSettings(n_episodes=11)
    assert [round(lin.epsilon(i), 10) for i in (0, 5, 10, 20)] == [0.3, 0.2, 0.1, 0.1]
    exp = TrainerSettings(n_episodes=11, epsilon_schedule="exponential")
    assert exp.epsilon(5) == pytest.approx(0.3 * (1 / 3) ** 0.5)
    short = TrainerSettings(n_episodes=100, decay_episodes=3)
    assert short.epsilon(2) == pytest.approx(0.1) and short.epsilon(50) == pytest.approx(0.1)
    with pytest.raises(ValueError, match="epsilon_schedule"):
        TrainerSettings(epsilon_schedule="cosine").validate()
    with pytest.raises(ValueError, match="backup_sweeps >= 1"):
        TrainerSettings(backup_sweeps=0).validate()


def test_change_tolerance_lets_a_noisy_decision_matrix_converge():
    """With epsilon > 0 a few states keep changing; a tolerance declares convergence, 0 does not."""
    from rlspaace.rl.tables import AgentTables
    from rlspaace.rl.trainer import TrainerSettings, train
    from tests.rl.toy import ZETA_60_PERCENT, ToyPlant, step_sampler

    par = row("rl_spaace", comm_interval_s=1e-4, n_e=10, n_de=10)[None, :]
    plant = ToyPlant(par=par, omega_rad_s=np.array([700.0]), zeta=np.array([ZETA_60_PERCENT]))
    results = {}
    for tol in (0, 10_000):
        tables = AgentTables.allocate(1, 100, 7)
        st = TrainerSettings(
            n_episodes=120, patience=5, change_tolerance=tol, max_decisions_per_episode=400, round_episodes=1
        )
        results[tol] = train(tables, plant.run_episode, step_sampler(0.0, 0.1, 1.1), 0, st, par=plant.par)
    assert results[10_000].converged and results[10_000].episodes == 5
    assert results[0].episodes > 5


def test_episode_stop_waits_for_the_last_events_transient():
    """A fault that settled before it is cleared: the ended transient started before the
    clearing (the last event), so the episode goes on to learn the clearing transient."""
    from rlspaace.rl.trainer import transients_ended
    from rlspaace.slots import KIND_RL_SPAACE, N_ST, P_KIND, ST_ACTIVE, ST_T_START_S, ST_TRANSIENTS

    par = np.zeros((1, 64))
    par[0, P_KIND] = KIND_RL_SPAACE
    st = np.zeros((1, N_ST))
    st[0, ST_TRANSIENTS], st[0, ST_ACTIVE], st[0, ST_T_START_S] = 1, 0, 0.2501  # the fault's, ended
    assert transients_ended(par, st)  # the rule without an event time
    assert not transients_ended(par, st, since_s=0.3)  # cleared at 0.3 s: not yet
    st[0, ST_TRANSIENTS], st[0, ST_T_START_S] = 2, 0.3002  # the clearing transient, ended
    assert transients_ended(par, st, since_s=0.3)
