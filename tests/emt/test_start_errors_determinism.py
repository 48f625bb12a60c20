"""Steady-state start, error reporting and determinism of the EMT engine."""

from __future__ import annotations

import re

import numpy as np
import pytest

from rlspaace.emt.assemble import Assembly, InverterSite, assemble
from rlspaace.emt.elements import ElementTable
from rlspaace.emt.plant import InverterControl, Plant, PlantInverter
from rlspaace.engine.simulate import SetpointEvent, Simulation
from rlspaace.errors import DivergenceError, NetworkError, UserError
from rlspaace.network.cigre_mv_na import IBR_SITES, cigre_mv_na

DT = 1e-5
EYE = np.eye(3)


def _site(name):
    bus, mva, sw = IBR_SITES[name]
    return InverterSite(name, bus, mva, sw)


def _plant(names, switches, ctl=None, dt=DT):
    sites = [_site(n) for n in names]
    asm = assemble(cigre_mv_na(), switches, sites)
    ctl = ctl or InverterControl(i_d_pu=1.0)
    return Plant(asm, [PlantInverter(s, ctl) for s in sites], dt, 60.0)


# ------------------------------------------------------------------------ 7. steady start
@pytest.mark.parametrize(
    "names,switches",
    [
        (("IBR1",), {"S1": True, "S4": True}),
        (("IBR2", "IBR3"), {"S1": False, "S2": True, "S3": True, "S4": True}),
    ],
    ids=["case1_IBR1", "case2_IBR2_IBR3"],
)
def test_no_event_run_shows_no_transient(names, switches):
    """0.1 s without events from the engine's initial state at i_d = 1.0 pu: measured
    max |i_d - 1| 1.2e-13 (IBR1) and 4e-13 (IBR2/3), |v_q| < 1e-12, omega = omega0 to
    1e-10 rad/s. Bound 1e-6 pu (the brief's); the start is the exact discrete steady
    state, so anything above roundoff is a transient. (Case 2: S1 open and IBR1 not
    built -- a grid-following inverter behind an open switch has nothing to follow.)"""
    plant = _plant(names, switches)
    tr = Simulation(plant, record_interval_s=1e-4, record_nodes=False).run(0.1)
    for n in names:
        assert np.abs(tr.signal(n, "i_d") - 1.0).max() < 1e-6
        assert np.abs(tr.signal(n, "i_q")).max() < 1e-6
        assert np.abs(tr.signal(n, "v_q")).max() < 1e-6
        assert np.abs(tr.signal(n, "omega") - plant.omega0).max() < 1e-6


# ------------------------------------------------------------------------ 8. errors
def test_floating_network_names_the_node():
    """An island (bus B, joined to C by a series R-L, no path to ground) next to a
    grounded source bus A."""
    t = ElementTable()
    a, b, c = t.add_node3("A"), t.add_node3("B"), t.add_node3("C")
    src = t.add_source_rl("src", a, EYE, 1e-3 * EYE)
    t.add_series_rl("island", b, c, EYE, 1e-3 * EYE)
    asm = Assembly(table=t, grid_element=src, grid_emf_peak_v=1e3, grid_angle_rad=0.0)
    with pytest.raises(NetworkError, match=r"floating network") as exc:
        Plant(asm, [], DT, 60.0)
    msg = str(exc.value)
    assert "B" in msg.split(":", 1)[1] and "C" in msg.split(":", 1)[1]
    assert not re.search(r"\bA\b", msg.split(":", 1)[1])


@pytest.mark.parametrize(
    "ctl",
    [
        InverterControl(current_kp_pu=1e4, modulation_limit=1e9),
        InverterControl(current_ki_pu_per_s=1e9, modulation_limit=1e9),
    ],
    ids=["kp_1e4", "ki_1e9"],
)
def test_divergent_current_gain_raises_with_time_and_quantity(ctl):
    """Absurd current gains (stable needs kp << x_L1 / (w0 dt) ~ 20) with the modulation
    limit out of the way: roundoff grows by ~kp/x_L1 per step and the run must stop with
    a DivergenceError naming the time and the quantity (measured: "t = 0.000100 s: node
    IBR1.cap.a voltage 1.916e+06 V" and "t = 0.000200 s: node grid.t.a voltage 3.379e+06 V",
    at the first and second check, i.e. every record interval)."""
    plant = _plant(("IBR1",), {"S1": True, "S4": True}, ctl)
    sim = Simulation(plant, [SetpointEvent(0.01, "IBR1", "i_d", 0.5)], record_interval_s=1e-4)
    with pytest.raises(DivergenceError) as exc:
        sim.run(0.1)
    msg = str(exc.value)
    m = re.search(r"t = (\d+\.\d+) s", msg)
    assert m and 0.0 < float(m.group(1)) <= 0.01, msg
    assert re.search(r"(node \S+\.[abc] voltage [-+0-9.e]+ V|inverter IBR1 current)", msg), msg


def test_absurd_gain_within_modulation_limit_saturates_and_says_so():
    """kp = 1e4 WITH the modulation limit: the converter voltage clips every step, the
    loop is a bounded limit cycle (measured i_d 0.475 pu for 0.5 pu, |i| < 0.5) -- not a
    divergence; the engine must report the saturation (sat = 1) instead."""
    plant = _plant(("IBR1",), {"S1": True, "S4": True}, InverterControl(current_kp_pu=1e4))
    sim = Simulation(plant, [SetpointEvent(0.01, "IBR1", "i_d", 0.5)], record_interval_s=1e-4)
    tr = sim.run(0.1)
    late = tr.t_s > 0.05
    assert tr.signal("IBR1", "sat")[late].min() == 1.0
    assert np.abs(tr.signal("IBR1", "i_d")[late] - 0.5).max() < 0.1


@pytest.mark.parametrize(
    "kw",
    [
        {"comm_interval_s": 1.5e-5},
        {"record_interval_s": 2.5e-5},
    ],
)
def test_interval_not_a_multiple_of_dt_is_a_user_error(kw):
    plant = _plant(("IBR1",), {"S1": True, "S4": True})
    with pytest.raises(UserError, match="not an integer multiple of dt_s"):
        Simulation(plant, **kw)


def test_end_time_not_a_multiple_of_dt_is_a_user_error():
    plant = _plant(("IBR1",), {"S1": True, "S4": True})
    with pytest.raises(UserError, match="t_end_s .* not an integer multiple"):
        Simulation(plant).run(0.0100005)


# ------------------------------------------------------------------------ 9. determinism
def test_two_runs_are_bit_identical():
    """Same plant, same events, two fresh Simulations (and one reset): identical traces
    and final states bit for bit (np.array_equal, no tolerance)."""
    plant = _plant(("IBR1",), {"S1": True, "S4": True}, InverterControl())
    ev = [SetpointEvent(0.02, "IBR1", "i_d", 1.0), SetpointEvent(0.05, "IBR1", "i_q", -0.3)]
    runs = []
    for _ in range(2):
        sim = Simulation(plant, ev, comm_interval_s=1e-4, record_interval_s=1e-4)
        runs.append((sim.run(0.08), sim.state.i_el.copy(), sim.state.v.copy()))
    sim.reset()
    runs.append((sim.run(0.08), sim.state.i_el.copy(), sim.state.v.copy()))
    (a, ia, va) = runs[0]
    assert np.abs(a.signal("IBR1", "i_q")[-1] + 0.3) < 0.05  # the events did something
    for b, ib, vb in runs[1:]:
        assert np.array_equal(a.t_s, b.t_s)
        assert np.array_equal(a.inv, b.inv)
        assert np.array_equal(a.v_node_v, b.v_node_v)
        assert np.array_equal(ia, ib) and np.array_equal(va, vb)
