"""The end of a training episode with a hold (training.end_hold_s, rl.trainer.TransientsEnded):
it runs on for the hold after every transient ended, goes on learning a transient that
starts again, and stops at the very step where the hold ends."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from rlspaace import slots as L
from rlspaace.rl.trainer import TransientsEnded
from rlspaace.scenario.load import load_scenario
from rlspaace.sim.build import new_tables
from rlspaace.sim.runner import TrainingEpisodes

ROOT = Path(__file__).resolve().parents[2]


def fake_sim(step_done: int, active: float, transients: float = 1.0, t_start_s: float = 1e-3):
    par = np.zeros((1, L.N_PAR))
    par[0, L.P_KIND] = L.KIND_RL_SPAACE
    st = np.zeros((1, L.N_ST))
    st[0, L.ST_ACTIVE], st[0, L.ST_TRANSIENTS], st[0, L.ST_T_START_S] = active, transients, t_start_s
    return SimpleNamespace(
        step_done=step_done, last_event_step=10, plant=SimpleNamespace(dt_s=1e-5), sup_par=par, sup_st=st
    )


def test_the_hold_runs_from_the_first_ended_check_and_a_new_transient_restarts_it():
    rule = TransientsEnded(hold_s=1e-3)  # 100 steps
    assert not rule(fake_sim(50, active=1.0)) and rule.steps_to_check(fake_sim(50, 1.0)) is None
    assert not rule(fake_sim(200, active=0.0))  # ended: the hold starts at step 200
    assert rule.steps_to_check(fake_sim(250, 0.0)) == 50
    assert not rule(fake_sim(299, active=0.0))
    assert not rule(fake_sim(280, active=1.0, transients=2.0))  # started again: no hold
    assert not rule(fake_sim(320, active=0.0, transients=2.0))  # ended again: a new hold from 320
    assert not rule(fake_sim(419, active=0.0, transients=2.0)) and rule(fake_sim(420, active=0.0, transients=2.0))
    assert TransientsEnded()(fake_sim(200, active=0.0))  # no hold: at once


@pytest.fixture(scope="module")
def case4():
    return load_scenario(ROOT / "scenarios" / "case4.yaml")


def _episode(s, runner, run, stop, chunk_steps=10**9):
    tables = new_tables(s)
    tables.ensure_capacity(5000)
    sim = runner.simulation(run, runner.rows, tables)
    sim.run(runner.t_end_s, rng=np.random.default_rng(7), learn=True, epsilon=0.3, stop=stop, chunk_steps=chunk_steps)
    sim.finish()
    return sim, tables


def test_a_held_episode_learns_the_ring_down_and_stops_where_the_hold_ends(case4):
    """Case 4's fault rings down and triggers again after the first transient settled: with
    a 5 ms hold the episode learns that transient too (more transients and decisions than
    without), and it stops at the step a rule asked after every single step stops at."""
    runner = TrainingEpisodes(case4)
    run = runner.sample(np.random.default_rng(5))  # a training fault
    short, _ = _episode(case4, runner, run, TransientsEnded())
    held, tables = _episode(case4, runner, run, TransientsEnded(5e-3))
    assert short.stopped_early and held.step_done > short.step_done
    assert held.sup_st[0, L.ST_TRANSIENTS] > short.sup_st[0, L.ST_TRANSIENTS] >= 1
    assert held.sup_st[0, L.ST_DECISIONS] > short.sup_st[0, L.ST_DECISIONS]
    rule = TransientsEnded(5e-3)
    slow, slow_tables = _episode(case4, runner, run, lambda sim: rule(sim), chunk_steps=1)
    assert slow.step_done == held.step_done
    for a, b in zip(tables.arrays(), slow_tables.arrays()):
        np.testing.assert_array_equal(a, b)
