"""Fault and load shunt kinds of the assembly, and the Plant methods that change them.

Faults: a 20 kV source (uncoupled R + jX per phase, so Z0 = Z1 = Z2) feeds bus 1 through
a 2 km R-L line with Z0 != Z1 (no capacitance, so the hand solution is exact). The fault
currents' steady state after closing at 20 ms is fitted over 0.25..0.30 s and compared
with the symmetrical-components solution written out below, which knows nothing of the
phase-domain matrices: Z1 = Z2 = Z_s + R_on + Z1_line, Z0 = Z_s + R_on + Z0_line.

Loads: P and Q drawn by a SwitchedLoad, from the EMT waveforms of its internal node over
whole cycles (mean of v i and of the line-voltage form of q), rescaled to the bus's base
voltage by the measured RMS voltage (constant impedance: P, Q scale with V^2).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from rlspaace.emt.assemble import SWITCH_R_ON_OHM, FaultShunt, SwitchedLoad, assemble, fault_conductance
from rlspaace.emt.plant import Plant
from rlspaace.engine.simulate import Simulation, SwitchEvent
from rlspaace.errors import NetworkError, UserError
from rlspaace.network.data import Bus, GridSource, Line, LineType, NetworkData
from tests.network._waves import A_OP, phasors

F = 60.0
W = 2.0 * math.pi * F
DT = 1e-5
#: trapezoidal reactance warp at DT: (w dt)^2 / 12 = 1.18e-6
WARP = math.tan(W * DT / 2) / (W * DT / 2) - 1.0
R_F = 0.01
LINE = LineType(
    "RL", r1_ohm_per_km=0.3, l1_mh_per_km=1.0, c1_nf_per_km=0.0, r0_ohm_per_km=0.9, l0_mh_per_km=3.5, c0_nf_per_km=0.0
)
KM = 2.0
GRID = GridSource(bus=0, v_kv=20.0, v_pu=1.0, sc_mva=200.0, r_over_x=1.0 / 3.0)


def _fault_net() -> NetworkData:
    return NetworkData(
        name="fault-test",
        f_hz=F,
        buses=(Bus(0, "Bus 0", 20.0), Bus(1, "Bus 1", 20.0)),
        lines=(Line("L01", 0, 1, KM, LINE),),
        transformers=(),
        loads=(),
        grid=GRID,
    )


def _sequence_z():
    z = GRID.v_kv**2 / GRID.sc_mva
    x = z / math.sqrt(1.0 + GRID.r_over_x**2)
    zs = complex(GRID.r_over_x * x + SWITCH_R_ON_OHM, x)
    z1 = zs + KM * complex(LINE.r1_ohm_per_km, W * LINE.l1_mh_per_km * 1e-3)
    z0 = zs + KM * complex(LINE.r0_ohm_per_km, W * LINE.l0_mh_per_km * 1e-3)
    return z0, z1, z1


def hand_fault_currents(fault_type: str, zf: float) -> np.ndarray:
    """Phase currents a, b, c (A peak, into the fault) from symmetrical components.

    three_phase: I1 = E / (Z1 + Zf); single_line_to_ground (a): I0 = I1 = I2 = E / (Z0 + Z1 + Z2 + 3 Zf);
    line_to_line (b-c through Zf): I1 = -I2 = E / (Z1 + Z2 + Zf);
    double_line_to_ground (b, c each through Zf, no earth impedance): Zf adds to every
    sequence impedance (I_a = 0), then I1 = E / (Z1' + Z2' || Z0'), I2 = -I1 Z0' / (Z0' + Z2'),
    I0 = -I1 Z2' / (Z0' + Z2').
    """
    z0, z1, z2 = _sequence_z()
    e = GRID.v_pu * GRID.v_kv * 1e3 * math.sqrt(2.0 / 3.0)
    if fault_type == "three_phase":
        i0, i1, i2 = 0.0, e / (z1 + zf), 0.0
    elif fault_type == "single_line_to_ground":
        i0 = i1 = i2 = e / (z0 + z1 + z2 + 3.0 * zf)
    elif fault_type == "line_to_line":
        i1 = e / (z1 + z2 + zf)
        i0, i2 = 0.0, -i1
    else:
        a0, a1, a2 = z0 + zf, z1 + zf, z2 + zf
        i1 = e / (a1 + a2 * a0 / (a2 + a0))
        i2 = -i1 * a0 / (a0 + a2)
        i0 = -i1 * a2 / (a0 + a2)
    return np.array([i0 + i1 + i2, i0 + A_OP**2 * i1 + A_OP * i2, i0 + A_OP * i1 + A_OP**2 * i2])


@pytest.fixture(scope="module")
def fault_plant():
    """One plant with one switched fault; every test re-parameterises it with set_fault
    and starts from the SAME cached steady state (fault open)."""
    asm = assemble(_fault_net(), {"S4": True}, [], [FaultShunt("F", 1, "line_to_line", "bc", 1.0)])
    plant = Plant(asm, [], DT, F)
    return plant, plant.initial_state()


KINDS = [
    ("three_phase", "abc"),
    ("single_line_to_ground", "a"),
    ("line_to_line", "bc"),
    ("double_line_to_ground", "bc"),
]


@pytest.mark.parametrize("fault_type, phases", KINDS)
def test_bolted_fault_currents_match_symmetrical_components(fault_plant, fault_type, phases):
    """Measured worst relative error (all four kinds) ~1e-6: the trapezoidal warp of
    every reactance, 1.18e-6, moves the currents by at most that. Bound 2 WARP + 1e-8
    (the source X/R 3 leaves e^-30 of the DC offset by 0.25 s)."""
    plant, st0 = fault_plant
    plant.set_fault("F", fault_type, phases, R_F)
    sim = Simulation(plant, [SwitchEvent(0.02, "F", True)], record_interval_s=DT, initial_state=st0)
    pre = sim.run(0.02 - DT)
    sim.run(0.25 - DT)
    tr = sim.run(0.25 + 3.0 / F)
    bus = plant.bus_node_indices(1)
    assert np.all(np.abs(pre.v_node_v[:, bus]).max(axis=0) > 1e4)  # healthy before
    g = fault_conductance(fault_type, phases, R_F)
    i_t = tr.v_node_v[:, bus] @ g.T
    i_emt = phasors(tr.t_s, i_t, W, with_dc=True)
    i_ref = hand_fault_currents(fault_type, R_F)
    err = np.abs(i_emt - i_ref).max() / np.abs(i_ref).max()
    print(f"{fault_type}: |I| {np.abs(i_ref).round(1)} A, error {err:.2e}")
    assert err < 2 * WARP + 1e-8
    healthy = [k for k in range(3) if "abc"[k] not in phases]
    assert np.all(np.abs(i_emt[healthy]) < 1e-9 * np.abs(i_ref).max())


def test_fault_validation():
    with pytest.raises(NetworkError, match="needs 2 phase"):
        fault_conductance("line_to_line", "a", 1.0)
    with pytest.raises(NetworkError, match="distinct phases"):
        fault_conductance("double_line_to_ground", "bb", 1.0)
    with pytest.raises(NetworkError, match="distinct phases"):
        fault_conductance("single_line_to_ground", "x", 1.0)
    with pytest.raises(NetworkError, match="fault_type 'l2l'"):
        fault_conductance("l2l", "ab", 1.0)
    with pytest.raises(NetworkError, match="resistance_ohm must be > 0"):
        fault_conductance("three_phase", "abc", 0.0)
    with pytest.raises(NetworkError, match="needs 3 phase"):
        assemble(_fault_net(), {"S4": True}, [], [FaultShunt("F", 1, "three_phase", "ab", 1.0)])
    with pytest.raises(NetworkError, match="bus 7 does not exist"):
        assemble(_fault_net(), {"S4": True}, [], [FaultShunt("F", 7, "three_phase", "abc", 1.0)])
    assert np.array_equal(
        fault_conductance("line_to_line", "CA", 2.0), np.array([[0.5, 0, -0.5], [0, 0, 0], [-0.5, 0, 0.5]])
    )


# ------------------------------------------------------------------------------ loads
V_KV = 12.47


def _load_plant(p_mw, q_mvar):
    net = NetworkData(
        name="load-test",
        f_hz=F,
        buses=(Bus(0, "Bus 0", V_KV),),
        lines=(),
        transformers=(),
        loads=(),
        grid=GridSource(bus=0, v_kv=V_KV, v_pu=1.0, sc_mva=100.0, r_over_x=1.0 / 3.0),
    )
    asm = assemble(net, {"S4": True}, [], [SwitchedLoad("LD", 0, p_mw, q_mvar)])
    return Plant(asm, [], DT, F)


def _closed(plant):
    gc = plant.el.group_closed.copy()
    gc[plant.asm.groups["LD"]] = True
    return gc


def _measured_pq_at_rated(plant, tr):
    """(P MW, Q Mvar) of the load at V_KV from 3 whole cycles of its terminal voltage."""
    v_bus = tr.v_node_v[:, plant.bus_node_indices(0)]
    parts = plant.asm.switched_loads["LD"]
    if parts.resistive:  # the switched conductance to ground itself: i = G v
        v = v_bus
        i = v * plant.net.g_on[parts.switch_element][0, 0]
    else:
        v = tr.v_node_v[:, [plant.node_index(f"LD.n.{p}") for p in "abc"]]
        i = (v_bus - v) / SWITCH_R_ON_OHM  # the closed switch: the load's own current
    p = np.mean(np.sum(v * i, axis=1))
    vll = v - np.roll(v, -1, axis=1)  # v_ab, v_bc, v_ca
    q = np.mean(vll[:, 1] * i[:, 0] + vll[:, 2] * i[:, 1] + vll[:, 0] * i[:, 2]) / math.sqrt(3.0)
    v2 = np.mean(np.sum(vll**2, axis=1)) / 3.0
    k = (V_KV * 1e3) ** 2 / v2
    return p * k / 1e6, q * k / 1e6


@pytest.mark.parametrize("p_mw, q_mvar", [(3.0, 1.5), (2.0, -1.0), (10.0, 0.0), (0.0, 0.8)])
def test_switched_load_draws_p_and_q_at_rated_voltage(p_mw, q_mvar):
    """Steady state with the load switched in (Plant.initial_state with its group closed),
    then 3 cycles of EMT. P is exact to 1e-9 relative (G has no warp); Q is off by the
    trapezoidal warp of X (inductive: Q / (1 + WARP)) or B (capacitive: Q (1 + WARP)):
    that is predicted, and the rest bounded by 1e-9. Measured after it: P 6e-12 (the
    switch current is a difference over 1 mOhm), Q 6e-14."""
    plant = _load_plant(p_mw, q_mvar)
    st = plant.initial_state(_closed(plant))
    tr = Simulation(plant, record_interval_s=DT, initial_state=st).run(3.0 / F)
    assert len(tr.t_s) == 5000  # 3 whole 60 Hz cycles of 10 us
    p, q = _measured_pq_at_rated(plant, tr)
    q_pred = q_mvar / (1.0 + WARP) if q_mvar > 0 else q_mvar * (1.0 + WARP)
    s = math.hypot(p_mw, q_mvar)
    print(f"P {p:.9f} / {p_mw}, Q {q:.9f} / {q_mvar} (warped {q_pred:.9f})")
    assert abs(p - p_mw) < 1e-9 * s
    assert abs(q - q_pred) < 1e-9 * s
    assert abs(q - q_mvar) < 2 * WARP * s  # and the spec itself to the warp


def test_open_switched_load_carries_exactly_nothing():
    plant = _load_plant(3.0, 1.5)
    tr = Simulation(plant, record_interval_s=DT).run(0.01)
    inner = [plant.node_index(f"LD.n.{p}") for p in "abc"]
    assert np.all(tr.v_node_v[:, inner] == 0.0)
    assert np.abs(tr.v_node_v[:, plant.bus_node_indices(0)]).max() > 1e4


@pytest.mark.parametrize(
    "first, second", [((3.0, 1.5), (6.0, 0.5)), ((2.0, -1.0), (4.0, -0.25)), ((5.0, 0.0), (1.0, 0.0))]
)
def test_set_switched_load_equals_a_fresh_build(first, second):
    """set_switched_load on a plant whose steady state was cached with the load open, then
    the load switched in at 20 ms, against a plant built with the second values: the
    waveforms agree to the rounding of the g_fixed update (measured: bit for bit; bound
    1e-9 relative), and the updated plant's own
    closed steady state draws the new P and Q (so el, the companions and the fixed
    matrix moved together)."""
    a = _load_plant(*first)
    st_a = a.initial_state()
    a.set_switched_load("LD", *second)
    b = _load_plant(*second)
    ev = [SwitchEvent(0.02, "LD", True)]
    ta = Simulation(a, ev, record_interval_s=DT, initial_state=st_a).run(0.06)
    tb = Simulation(b, ev, record_interval_s=DT).run(0.06)
    scale = np.abs(tb.v_node_v).max()
    assert np.abs(ta.v_node_v - tb.v_node_v).max() < 1e-9 * scale
    tr = Simulation(a, record_interval_s=DT, initial_state=a.initial_state(_closed(a))).run(3.0 / F)
    p, q = _measured_pq_at_rated(a, tr)
    s = math.hypot(*second)
    assert abs(p - second[0]) < 1e-9 * s and abs(q - second[1]) < 2 * WARP * s


def test_set_switched_load_and_set_fault_validation():
    plant = _load_plant(3.0, 1.5)
    with pytest.raises(UserError, match="assembled inductive"):
        plant.set_switched_load("LD", 3.0, -1.0)
    with pytest.raises(UserError, match="assembled resistive"):
        _load_plant(5.0, 0.0).set_switched_load("LD", 1.0, -2.0)
    with pytest.raises(UserError, match="both 0"):
        plant.set_switched_load("LD", 0.0, 0.0)
    with pytest.raises(UserError, match="not a switched load"):
        plant.set_switched_load("S4", 1.0, 0.0)
    with pytest.raises(UserError, match="not a switched fault"):
        plant.set_fault("LD", "three_phase", "abc", 1.0)
    with pytest.raises(NetworkError, match="both 0"):
        _load_plant(0.0, 0.0)


def test_set_switched_load_leaves_no_trace_of_earlier_values():
    """Two cached plants that held different loads before reach the same value: the fixed
    matrix is bit-identical (an increment g_fixed += K^T dY K kept each plant's rounding
    history, so training tables depended on which episodes a worker had run)."""
    a, b = _load_plant(3.0, 1.5), _load_plant(9.0, 2.0)
    rng = np.random.default_rng(0)
    for p_mw, q_mvar in zip(rng.uniform(0.1, 10.0, 40), rng.uniform(0.1, 5.0, 40)):
        b.set_switched_load("LD", float(p_mw), float(q_mvar))
    b.set_switched_load("LD", 6.0, 0.5)
    a.set_switched_load("LD", 6.0, 0.5)
    np.testing.assert_array_equal(a.net.g_fixed, b.net.g_fixed)
    np.testing.assert_array_equal(a.net.y, b.net.y)
