"""The closed loop (rlspaace.engine): chunked runs, the caller's stop predicate, the command
channel's transport delay and the recorded PCC / converter-current signals."""

from __future__ import annotations

import math
from collections import deque

import numpy as np
import pytest

from rlspaace import slots as L
from rlspaace.emt import inverter_control as ic
from rlspaace.emt.assemble import InverterSite, SwitchedLoad, assemble
from rlspaace.emt.plant import InverterControl, Plant, PlantInverter
from rlspaace.engine import loop as K
from rlspaace.engine.simulate import SIGNAL_UNITS, SIGNALS, SetpointEvent, Simulation, SwitchEvent
from rlspaace.network.cigre_mv_na import CABLE
from rlspaace.network.data import Bus, GridSource, Line, NetworkData
from rlspaace.rl.trainer import TransientsEnded
from rlspaace.scenario.load import load_scenario
from rlspaace.sim.build import new_tables
from rlspaace.sim.runner import TrainingEpisodes
from tests.rows import row

DT = 1e-5
T = 1e-4  # communication interval: 10 steps
ROOT = __import__("pathlib").Path(__file__).resolve().parents[2]


def small_plant() -> Plant:
    """Slack + 1 km cable + one grid-following inverter (6 MVA-class controls on 1 MVA) and a
    switchable 0.5 MW load at the inverter's MV bus."""
    net = NetworkData(
        name="small",
        f_hz=60.0,
        buses=(Bus(0, "slack", 12.47), Bus(1, "pcc", 12.47)),
        lines=(Line("line", 0, 1, 1.0, CABLE),),
        transformers=(),
        loads=(),
        grid=GridSource(bus=0, v_kv=12.47, v_pu=1.0, sc_mva=500.0, r_over_x=0.1),
    )
    site = InverterSite("IBR", 1, 1.0, "S1")
    asm = assemble(net, {"S1": True, "S4": True}, [site], [SwitchedLoad("load", 1, 0.5, 0.0)])
    ctl = InverterControl(current_kp_pu=0.1, current_ki_pu_per_s=100.0, i_d_pu=0.5)
    return Plant(asm, [PlantInverter(site, ctl)], DT, 60.0)


def _trace_equal(a, b):
    np.testing.assert_array_equal(a.t_s, b.t_s)
    np.testing.assert_array_equal(a.inv, b.inv)
    np.testing.assert_array_equal(a.v_node_v, b.v_node_v)


def _tables_equal(a, b):
    for x, y in zip(a.arrays(), b.arrays()):
        np.testing.assert_array_equal(x, y)


# ------------------------------------------------------------------------ chunks
@pytest.fixture(scope="module")
def case1():
    return load_scenario(ROOT / "scenarios" / "case1.yaml")


def _learning_episode(s, runner, ev, chunk_steps, stop):
    tables = new_tables(s)
    tables.ensure_capacity(5000)
    sim = runner.simulation(ev, runner.rows, tables)
    tr = sim.run(
        runner.t_end_s, rng=np.random.default_rng(7), learn=True, epsilon=0.3, stop=stop, chunk_steps=chunk_steps
    )
    sim.finish()
    return sim, tr, tables


def test_chunked_learning_run_is_bit_identical_to_one_chunk(case1):
    """Odd chunk sizes (not multiples of the decision or record interval), with learning and
    epsilon-greedy draws: the rng, tables, records and state carry over between chunks."""
    runner = TrainingEpisodes(case1)
    ev = runner.sample(np.random.default_rng(3))
    ref_sim, ref_tr, ref_tab = _learning_episode(case1, runner, ev, 10**9, None)
    assert ref_sim.sup_st[0, L.ST_DECISIONS] > 50 and ref_sim.sup_st[0, L.ST_EXPLORATORY] > 0
    for chunk in (7, 1013):
        sim, tr, tab = _learning_episode(case1, runner, ev, chunk, None)
        _trace_equal(tr, ref_tr)
        _tables_equal(tab, ref_tab)
        np.testing.assert_array_equal(sim.sup_st, ref_sim.sup_st)
        np.testing.assert_array_equal(sim.state.v, ref_sim.state.v)
        assert sim.step == ref_sim.step


def test_stop_predicate_ends_at_the_decision_where_it_turns_true(case1):
    """The watched return stops at the same step as asking the rule after every single step."""
    runner = TrainingEpisodes(case1)
    ev = runner.sample(np.random.default_rng(5))
    rule = TransientsEnded()
    sim, tr, tab = _learning_episode(case1, runner, ev, 10**9, rule)
    assert sim.stopped_early and sim.step_done < round(runner.t_end_s / DT)

    def every_step(s):  # the same rule, no watch: asked after each one-step chunk
        return rule(s)

    slow, slow_tr, slow_tab = _learning_episode(case1, runner, ev, 1, every_step)
    assert slow.step == sim.step and slow.stopped_early
    _trace_equal(tr, slow_tr)
    _tables_equal(tab, slow_tab)
    # the per-step run stops at the first step where the rule holds: so does the watched one
    assert sim.sup_st[0, L.ST_TRANSIENTS] >= 1 and sim.sup_st[0, L.ST_ACTIVE] == 0
    assert sim.step_done % sim.sup_every[0] == 0


def test_interrupt_between_chunks_leaves_a_resumable_run():
    """A KeyboardInterrupt raised between chunks (as Ctrl-C is) stops the run at a chunk
    boundary; running on from there ends in the same state as an uninterrupted run."""
    plant = small_plant()
    ev = [SwitchEvent(0.01, "load", True)]
    full = Simulation(plant, ev, comm_interval_s=T, record_interval_s=T)
    full.run(0.03)
    calls = []

    def interrupt(sim):
        calls.append(sim.step)
        if len(calls) == 3:
            raise KeyboardInterrupt
        return False

    sim = Simulation(plant, ev, comm_interval_s=T, record_interval_s=T)
    with pytest.raises(KeyboardInterrupt):
        sim.run(0.03, stop=interrupt, chunk_steps=500)
    assert calls == [501, 1001, 1501] and sim.step == 1501
    sim.run(0.03)
    assert sim.step == full.step
    np.testing.assert_array_equal(sim.state.v, full.state.v)
    np.testing.assert_array_equal(sim.state.inv_st, full.state.inv_st)


# ------------------------------------------------------------------------ delay
class TwinChannel:
    """Pure-Python transport delay of d decisions, filled with the initial set point."""

    def __init__(self, d, x0):
        self.q = deque([x0] * d)

    def send(self, x):
        self.q.append(x)
        return self.q.popleft()


@pytest.mark.parametrize("d", [0, 1, 2, 5])
def test_channel_matches_python_twin(d):
    rng = np.random.default_rng(d)
    ring = np.full((2, 7), 0.25)
    n_dec = np.zeros(2, dtype=np.int64)
    twin = TwinChannel(d, 0.25)
    xs = rng.normal(size=40)
    got = [K.transmit(ring, n_dec, 1, d, float(x)) for x in xs]
    assert got == [twin.send(float(x)) for x in xs]
    assert n_dec[1] == 40 and n_dec[0] == 0 and np.all(ring[0] == 0.25)  # the other row untouched


def _delayed_run(kind, d, events, t_end=0.02, **kw):
    plant = small_plant()
    rows = np.array([row(kind, comm_interval_s=T, delay_intervals=d, **kw)])
    sim = Simulation(plant, events, record_interval_s=DT, record_nodes=False, controllers=rows)
    return sim.run(t_end)


@pytest.mark.parametrize("d", [1, 3])
def test_baseline_setpoint_step_reaches_the_primary_controller_d_intervals_later(d):
    ev = [SetpointEvent(0.005, "IBR", "i_d", 0.9)]
    t0 = _delayed_run("baseline", 0, ev)
    td = _delayed_run("baseline", d, ev)
    # open loop: the issued sequence does not depend on the delay
    np.testing.assert_array_equal(td.signal("IBR", "x_sp_issued"), t0.signal("IBR", "x_sp_issued"))
    ref0, refd = t0.signal("IBR", "x_ref"), td.signal("IBR", "x_ref")
    k0 = int(np.argmax(ref0 == 0.9))
    kd = int(np.argmax(refd == 0.9))
    assert ref0[k0 - 1] == 0.5 and refd[kd - 1] == 0.5
    assert round((td.t_s[kd] - t0.t_s[k0]) / T, 9) == d  # exactly d communication intervals
    shift = d * round(T / DT)
    np.testing.assert_array_equal(refd[shift:], ref0[:-shift])
    np.testing.assert_array_equal(refd[:shift], 0.5)


def test_delay_zero_is_the_undelayed_loop():
    ev = [SetpointEvent(0.005, "IBR", "i_d", 0.9)]
    a = _delayed_run("spaace", 0, ev, spaace_relative=True)
    np.testing.assert_array_equal(a.signal("IBR", "x_ref"), a.signal("IBR", "x_sp_issued"))


def test_spaace_closed_loop_applies_what_it_issued_d_decisions_before():
    """SPAACE reacts to the delayed response, so its issued sequence changes with d; at every
    decision the applied reference is still the value issued d decisions earlier."""
    d = 2
    ev = [SetpointEvent(0.005, "IBR", "i_d", 0.9)]
    tr = _delayed_run("spaace", d, ev, spaace_relative=True)
    every = round(T / DT)
    dec = np.arange(0, len(tr.t_s))[np.round(tr.t_s / DT).astype(int) % every == 0]
    issued, applied = tr.signal("IBR", "x_sp_issued")[dec], tr.signal("IBR", "x_ref")[dec]
    assert np.ptp(issued) > 0.1  # SPAACE did act
    np.testing.assert_array_equal(applied[d:], issued[:-d])
    undelayed = _delayed_run("spaace", 0, ev, spaace_relative=True).signal("IBR", "x_sp_issued")[dec]
    assert not np.array_equal(undelayed, issued)


# ------------------------------------------------------------------------ signals
def test_new_signals_are_listed_with_units():
    for name in ("x_ref", "i_abc_max", "v_pcc", "v_pcc_min", "v_pcc_max"):
        assert SIGNAL_UNITS[SIGNALS.index(name)] == "pu"
    assert len(SIGNALS) == K.N_REC


def _v_pcc_python(plant, v_node_v):
    """Space-vector magnitude of the MV bus voltage, pu of its peak phase base, in numpy."""
    nodes = plant.inv_pcc[0]
    va, vb, vc = (v_node_v[:, n] for n in nodes)
    alpha = (2 * va - vb - vc) / 3
    beta = (vb - vc) / math.sqrt(3)
    site = plant.inverters[0].site
    return np.hypot(alpha, beta) / (plant.asm.bus_v_base_kv[site.bus] * 1e3 * math.sqrt(2 / 3))


def test_v_pcc_against_recorded_node_voltages():
    """Per-step records: v_pcc from the recorded MV bus node voltages; coarser records: the
    interval min/max are the extremes of the per-step values over each interval."""
    plant = small_plant()
    ev = [SwitchEvent(0.004, "load", True), SetpointEvent(0.006, "IBR", "i_d", 1.0)]
    fine = Simulation(plant, ev, comm_interval_s=T, record_interval_s=DT, record_nodes=True).run(0.01)
    v = _v_pcc_python(plant, fine.v_node_v)
    np.testing.assert_allclose(fine.signal("IBR", "v_pcc"), v, rtol=1e-13)
    np.testing.assert_array_equal(fine.signal("IBR", "v_pcc_min"), fine.signal("IBR", "v_pcc"))
    np.testing.assert_array_equal(fine.signal("IBR", "v_pcc_max"), fine.signal("IBR", "v_pcc"))
    # the MV bus of a stiff 12.47 kV feeder: near 1 pu before the load switches in, which
    # then dips it (to 0.64 pu for ~50 us: the cable's charge feeds the load first)
    pre = fine.t_s < 0.004
    assert 0.95 < v[pre].min() and v[pre].max() < 1.05 and np.ptp(v[pre]) < 1e-9
    assert v[~pre].min() < 0.9
    n = 20
    coarse = Simulation(plant, ev, comm_interval_s=T, record_interval_s=n * DT, record_nodes=True).run(0.01)
    win = fine.signal("IBR", "v_pcc")[: len(coarse.t_s) * n].reshape(-1, n)  # steps 1..n, n+1..2n, ...
    np.testing.assert_array_equal(coarse.t_s, fine.t_s[n - 1 :: n])
    np.testing.assert_array_equal(coarse.signal("IBR", "v_pcc"), win[:, -1])
    np.testing.assert_array_equal(coarse.signal("IBR", "v_pcc_min"), win.min(axis=1))
    np.testing.assert_array_equal(coarse.signal("IBR", "v_pcc_max"), win.max(axis=1))
    # the load switching makes the interval extremes differ somewhere (they are not one sample)
    assert (coarse.signal("IBR", "v_pcc_max") > coarse.signal("IBR", "v_pcc_min")).any()


def test_i_abc_max_against_the_converter_current():
    """i_abc_max at a per-step record is max |i_conv,abc| / peak base of that step (read from
    the state after the run), and over a coarser interval the max of the per-step values.
    In the balanced steady state it lies between cos(30 deg) |i_dq| and |i_dq|."""
    plant = small_plant()
    ev = [SetpointEvent(0.003, "IBR", "i_d", 1.0)]
    sim = Simulation(plant, ev, comm_interval_s=T, record_interval_s=DT, record_nodes=False)
    fine, tr = [], None
    for t_end in (0.001, 0.0035, 0.004, 0.008):
        tr = sim.run(t_end)
        fine.append(tr.signal("IBR", "i_abc_max"))
        i_conv = sim.state.i_el[plant.inv_conv[0]]
        expect = np.abs(i_conv).max() / plant.inv_par[0, ic.P_I_BASE_PEAK_A]
        assert tr.signal("IBR", "i_abc_max")[-1] == pytest.approx(expect, rel=1e-15)
    fine = np.concatenate(fine)
    i_dq = math.hypot(tr.signal("IBR", "i_d")[-1], tr.signal("IBR", "i_q")[-1])
    assert fine[-1] > 0.9 and math.cos(math.pi / 6) * 0.99 * i_dq <= fine[-1] <= 1.01 * i_dq
    n = 40
    coarse = Simulation(plant, ev, comm_interval_s=T, record_interval_s=n * DT, record_nodes=False).run(0.008)
    win = fine[: len(coarse.t_s) * n].reshape(-1, n)
    np.testing.assert_array_equal(coarse.signal("IBR", "i_abc_max"), win.max(axis=1))


def test_phase_channels_are_the_node_voltages_and_the_converter_currents():
    """v_pcc_a..c: the MV bus node voltages over its peak phase base, exactly; i_a..c: per
    record, their largest magnitude is i_abc_max (per-step records) and their space vector has
    the magnitude of the controller's measured (i_d, i_q), the Park transform's invariant."""
    plant = small_plant()
    ev = [SwitchEvent(0.004, "load", True), SetpointEvent(0.006, "IBR", "i_d", 1.0)]
    tr = Simulation(plant, ev, comm_interval_s=T, record_interval_s=DT, record_nodes=True).run(0.01)
    site = plant.inverters[0].site
    base = plant.asm.bus_v_base_kv[site.bus] * 1e3 * math.sqrt(2 / 3)
    for p, node in zip("abc", plant.inv_pcc[0]):
        np.testing.assert_array_equal(tr.signal("IBR", f"v_pcc_{p}"), tr.v_node_v[:, node] / base)
    i = np.stack([tr.signal("IBR", f"i_{p}") for p in "abc"], axis=1)
    np.testing.assert_allclose(np.abs(i).max(axis=1), tr.signal("IBR", "i_abc_max"), rtol=1e-13)
    alpha = (2 * i[:, 0] - i[:, 1] - i[:, 2]) / 3
    beta = (i[:, 1] - i[:, 2]) / math.sqrt(3)
    np.testing.assert_allclose(
        np.hypot(alpha, beta), np.hypot(tr.signal("IBR", "i_d"), tr.signal("IBR", "i_q")), rtol=1e-9, atol=1e-12
    )
    assert np.abs(i).max() > 0.5  # the converter carries current (i_d 0.5 -> 1.0 pu)
