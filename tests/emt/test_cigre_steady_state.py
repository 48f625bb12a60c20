"""Full CIGRE MV NA network (S4 closed, no inverter) against the independent 60 Hz phasor
nodal solution tests/reference/phasor.py, started in steady state, started from rest,
and with switched single-line-to-ground and three-phase faults.

Errors are per unit of each bus's peak phase base voltage (V_LL sqrt(2/3)) and, for line
currents, of the largest line current in the network. The phasor reference has no breaker
model: S4's closed resistance (SWITCH_R_ON_OHM = 1 mOhm) is folded into its source R
(`with_breaker_in_source`); without it the 60 Hz comparison would show 1.4e-6 from the
breaker alone, ten times the trapezoidal effect we want to see.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from rlspaace.emt.assemble import SWITCH_R_ON_OHM, FaultShunt, assemble
from rlspaace.emt.plant import Plant
from rlspaace.engine.simulate import SwitchEvent
from rlspaace.network.cigre_mv_na import cigre_mv_na
from tests.emt._circuits import PassiveSimulation, fundamental_fit, with_breaker_in_source
from tests.reference.phasor import solve_network

DT = 1e-5
W = 2.0 * math.pi * 60.0
CYCLES3 = 0.05  # 3 cycles of 60 Hz = 5000 steps of 10 us
#: relative change of every reactance and susceptance by the trapezoidal rule at DT:
#: tan(w dt/2)/(w dt/2) - 1 ~ (w dt)^2/12 = 1.18e-6
WARP = math.tan(W * DT / 2) / (W * DT / 2) - 1.0
BUSES = range(15)


@pytest.fixture(scope="module")
def net():
    return cigre_mv_na()


@pytest.fixture(scope="module")
def ref_net(net):
    return with_breaker_in_source(net, SWITCH_R_ON_OHM)


@pytest.fixture(scope="module")
def plant(net):
    return Plant(assemble(net, {"S4": True}, []), [], DT, 60.0)


def _v_base(net, b):
    return net.v_base_kv(b) * 1e3 * math.sqrt(2.0 / 3.0)


def _voltage_error(net, plant, tr, ref, mask=None):
    """Worst |v_emt(t_n) - Re{V e^{j w t_n}}| / V_base over all buses, phases, samples."""
    m = np.ones(len(tr.t_s), bool) if mask is None else mask
    t = tr.t_s[m]
    worst = 0.0
    for b in BUSES:
        v = tr.v_node_v[m][:, plant.bus_node_indices(b)]
        v_ref = np.real(ref.v[b][None, :] * np.exp(1j * W * t[:, None]))
        worst = max(worst, np.abs(v - v_ref).max() / _v_base(net, b))
    return worst


@pytest.fixture(scope="module")
def steady_run(net, plant):
    """3 cycles from the engine's own steady state; voltages every step, line currents
    (not recorded by the engine, read from the state) every 7 steps."""
    sim = PassiveSimulation(plant, record_interval_s=DT)
    lines = [ln for ln in net.lines if ln.in_service]
    idx = [plant.asm.element_of[ln.name] for ln in lines]
    t_cur, cur, traces = [], [], []
    for n in range(7, int(round(CYCLES3 / DT)) + 1, 7):
        traces.append(sim.run(n * DT))
        t_cur.append(n * DT)
        cur.append(sim.state.i_el[idx].copy())
    t_s = np.concatenate([tr.t_s for tr in traces])
    v = np.concatenate([tr.v_node_v for tr in traces])
    return {"t_s": t_s, "v": v, "lines": lines, "t_cur": np.array(t_cur), "cur": np.array(cur)}


class _Tr:
    def __init__(self, t_s, v):
        self.t_s, self.v_node_v = t_s, v


def _line_current_error(run, ref):
    t = run["t_cur"]
    scale = max(np.abs(ref.line_i_series[ln.name]).max() for ln in run["lines"])
    worst = 0.0
    for k, ln in enumerate(run["lines"]):
        i_ref = np.real(ref.line_i_series[ln.name][None, :] * np.exp(1j * W * t[:, None]))
        worst = max(worst, np.abs(run["cur"][:, k, :] - i_ref).max() / scale)
    return worst


# ---------------------------------------------------------------------------- (a) steady start
def test_steady_state_voltages_vs_60hz_phasor_err_1p5e7(net, ref_net, plant, steady_run):
    """All 15 buses x 3 phases, 5000 instantaneous samples: measured 1.52e-7 pu.

    The engine solves the network whose X and B are warped by the trapezoidal rule
    (relative WARP = 1.18e-6 at 10 us); a node voltage moves by a fraction of that, so
    WARP is the bound. The error must also be well above the roundoff floor (> 1e-8),
    showing that the comparison resolves the warping at all.
    """
    ref = solve_network(ref_net, {"S4": True})
    err = _voltage_error(net, plant, _Tr(steady_run["t_s"], steady_run["v"]), ref)
    assert 1e-8 < err < WARP


def test_steady_state_voltages_vs_warped_phasor_err_4e10(net, ref_net, plant, steady_run):
    """Against the reference evaluated with trapezoidal_dt_s = dt: measured 3.8e-10 pu.

    What remains is roundoff of 5000 LU solves in a 115 kV / 12.47 kV system (V ~ 1e5,
    double precision 1e-16 per operation, growth ~ sqrt(steps) and the condition number of
    the nodal matrix ~1e5): bound 5e-9, 13x the measurement and 30x below the warping.
    """
    ref = solve_network(ref_net, {"S4": True}, trapezoidal_dt_s=DT)
    err = _voltage_error(net, plant, _Tr(steady_run["t_s"], steady_run["v"]), ref)
    assert err < 5e-9


def test_steady_state_line_currents_err_3e7(ref_net, steady_run):
    """Series current of all 12 in-service lines, 3 phases, 714 instants, per unit of the
    largest line current: 60 Hz reference measured 3.1e-7 (bound 2 WARP: a series
    current is a voltage difference over an impedance, both warped; without the breaker
    folded into the reference it would be 1.5e-6), warped reference measured 1.1e-11
    (bound 5e-9 as for the voltages)."""
    e60 = _line_current_error(steady_run, solve_network(ref_net, {"S4": True}))
    etr = _line_current_error(steady_run, solve_network(ref_net, {"S4": True}, trapezoidal_dt_s=DT))
    assert e60 < 2 * WARP
    assert etr < 5e-9


# ---------------------------------------------------------------------------- (b) from rest
@pytest.fixture(scope="module")
def rest_run(plant):
    """1 s from rest (all states zero, source EMF switched on at t = 0-); the last 3 cycles
    sampled every 7 steps (odd, for the (-1)^n term of the fit)."""
    sim = PassiveSimulation(plant, from_rest=True, record_interval_s=7 * DT)
    sim.run(0.95 - 7 * DT)
    tr = sim.run(1.0)
    return tr


def test_from_rest_fundamental_after_1s_matches_phasor_err_2e7(net, ref_net, plant, rest_run):
    """Independent check of the time stepping: from rest, after 1 s, the fitted 60 Hz
    component of every node voltage (DC, ramp and (-1)^n removed) vs the references.

    Measured: vs the 60 Hz reference 1.9e-7 pu, vs the warped reference 3.8e-8. Bounds:
    WARP (as in (a)) and 2e-7 for the warped one: what is left of the start-up at 1 s is
    the slow DC offset in the load inductances (removed by the fit's DC and ramp terms)
    and the tail of the 0.2 s transformer mode, which leaks a few 1e-8 into the fit.
    """
    t = rest_run.t_s
    w60 = solve_network(ref_net, {"S4": True})
    wtr = solve_network(ref_net, {"S4": True}, trapezoidal_dt_s=DT)
    e60 = etr = 0.0
    for b in BUSES:
        ph, _, _ = fundamental_fit(t, rest_run.v_node_v[:, plant.bus_node_indices(b)], W, DT)
        vb = _v_base(net, b)
        e60 = max(e60, np.abs(ph - w60.v[b]).max() / vb)
        etr = max(etr, np.abs(ph - wtr.v[b]).max() / vb)
    assert e60 < WARP
    assert etr < 2e-7


def test_from_rest_lv_buses_instantaneous_after_1s_err_1p1e3(net, ref_net, plant, rest_run):
    """Instantaneous samples of buses 1..14 (12.47 kV) after 1 s from rest vs the 60 Hz
    reference: measured 1.1e-3 pu (bus 14), all of it the DC offset still decaying in the
    loads' inductances (R = 0 shunt L, loop R a few 10 mOhm: time constants of seconds;
    the fit above shows the 60 Hz part agrees to 1e-7). Bound 3e-3. Bus 0 is excluded
    here: see test_engine_bugs.py (undamped numerical oscillation)."""
    ref = solve_network(ref_net, {"S4": True})
    t = rest_run.t_s
    worst = 0.0
    for b in range(1, 15):
        v = rest_run.v_node_v[:, plant.bus_node_indices(b)]
        v_ref = np.real(ref.v[b][None, :] * np.exp(1j * W * t[:, None]))
        worst = max(worst, np.abs(v - v_ref).max() / _v_base(net, b))
    assert worst < 3e-3


# ---------------------------------------------------------------------------- faults
FAULTS = {
    # name: (bus, R ohm, fault_type, phases); measured fundamental errors at 0.25..0.30 s
    "SLG14_5ohm": (14, 5.0, "single_line_to_ground", "a"),
    "3PH5_1ohm": (5, 1.0, "three_phase", "abc"),
}


@pytest.mark.parametrize("name", sorted(FAULTS))
def test_switched_fault_steady_state_matches_phasor(net, ref_net, name):
    """Fault closed at 20 ms (SwitchEvent on a FaultShunt group); over 0.25..0.30 s the
    fitted 60 Hz voltage of every bus vs the phasor solution with the fault as
    extra_shunts_ohm.

    Measured (SLG 5 ohm bus 14 / 3-phase 1 ohm bus 5): warped reference 2.8e-9 / 9.3e-8,
    60 Hz reference 3.1e-7 / 1.9e-7. Bounds: 5e-7 for the warped reference (the fault's
    electrical transient, slowest 0.2 s time constant through the 25 MVA transformers
    with X/R 75, leaves < 1e-7 in the fit by 0.25 s) and WARP + 5e-7 for 60 Hz. The
    pre-fault cycle must match the unfaulted reference (1e-6) and the faulted phase
    voltage must have collapsed, so the event demonstrably acted.
    """
    bus, r, fault_type, letters = FAULTS[name]
    phases = tuple(p in letters for p in "abc")
    asm = assemble(net, {"S4": True}, [], [FaultShunt(name, bus, fault_type, letters, r)])
    plant = Plant(asm, [], DT, 60.0)
    sim = PassiveSimulation(plant, [SwitchEvent(0.02, name, True)], record_interval_s=7 * DT)
    tr_pre = sim.run(0.0175)
    sim.run(0.25 - 7 * DT)
    tr = sim.run(0.30)
    shunts = {(bus, p): r for p in range(3) if phases[p]}
    ref60 = solve_network(ref_net, {"S4": True}, extra_shunts_ohm=shunts)
    reftr = solve_network(ref_net, {"S4": True}, extra_shunts_ohm=shunts, trapezoidal_dt_s=DT)
    e60 = etr = 0.0
    for b in BUSES:
        ph, _, _ = fundamental_fit(tr.t_s, tr.v_node_v[:, plant.bus_node_indices(b)], W, DT)
        vb = _v_base(net, b)
        e60 = max(e60, np.abs(ph - ref60.v[b]).max() / vb)
        etr = max(etr, np.abs(ph - reftr.v[b]).max() / vb)
    assert etr < 5e-7
    assert e60 < WARP + 5e-7
    pre = solve_network(ref_net, {"S4": True})
    assert _voltage_error(net, plant, tr_pre, pre) < 1e-6
    faulted = int(np.flatnonzero(phases)[0])
    assert abs(reftr.v[bus][faulted]) < 0.5 * abs(pre.v[bus][faulted])
