"""cigre_mv_eu's EMT steady state against pandapower's own CIGRE MV network power flow.

pandapower's `create_cigre_network_mv()` (with_der=False) is an independent transcription
of the same brochure; its Newton-Raphson power flow is the reference. Made comparable:

* loads constant impedance on both sides (pandapower const_z_p/q_percent = 100);
* no DER on either side; transformer magnetising is zero in pandapower's data
  (pfe_kw = i0_percent = 0) and neglected in ours;
* switch states: pandapower opens each tie line at ONE end only (its switches S1-S3), so
  those cables stay energised from the other end and their charging reaches the network
  (measured by hand, not asserted: 2.5e-4 pu at bus 11 with constant-Z loads, 2.9e-4 with
  pandapower's own constant-P loads). Ours are radial with the tie lines disconnected,
  so the test takes them out of service in pandapower too;
* pandapower's ext_grid is an ideal slack (its s_sc_mva only serves short-circuit studies):
  the slack moves to a new 110 kV bus behind a pandapower impedance equal to our Thevenin
  source plus the closed S4 breaker (SWITCH_R_ON_OHM), with the 1.03 pu EMF at 0 degrees;
* phase shift: pandapower's shift_degree = 30 and our Dyn1 both make the 20 kV side lag
  by 30 degrees, so angles compare directly.

Our side: the plant (no inverter) starts in its exact discrete steady state
(Plant.initial_state); one 50 Hz cycle of EMT steps is fitted to a phasor per node and
the positive sequence compared.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from rlspaace.emt.assemble import SWITCH_R_ON_OHM, assemble
from rlspaace.emt.plant import Plant
from rlspaace.engine.simulate import Simulation
from rlspaace.network.cigre_mv_eu import cigre_mv_eu
from tests.network._waves import phasors, positive_sequence
from tests.reference.phasor import solve_network

pp = pytest.importorskip("pandapower")
pn = pytest.importorskip("pandapower.networks")

DT = 1e-5
F = 50.0
W = 2.0 * math.pi * F
#: the trapezoidal rule's relative reactance warp at DT: (w dt)^2 / 12 = 8.2e-7
WARP = math.tan(W * DT / 2) / (W * DT / 2) - 1.0


def _pandapower_solution(net):
    ppn = pn.create_cigre_network_mv(with_der=False)
    ppn.load["const_z_p_percent"] = 100.0
    ppn.load["const_z_q_percent"] = 100.0
    assert (ppn.trafo.pfe_kw == 0).all() and (ppn.trafo.i0_percent == 0).all()
    assert (ppn.trafo.shift_degree == 30.0).all()
    for _, sw in ppn.switch.iterrows():
        if sw.et == "l" and not sw.closed:
            ppn.line.loc[sw.element, "in_service"] = False
    g = net.grid
    x = (g.v_kv**2 / g.sc_mva) / math.sqrt(1.0 + g.r_over_x**2)
    r = g.r_over_x * x + SWITCH_R_ON_OHM
    src = pp.create_bus(ppn, vn_kv=g.v_kv, name="grid EMF")
    ppn.ext_grid.loc[ppn.ext_grid.index[0], ["bus", "vm_pu", "va_degree"]] = [src, g.v_pu, 0.0]
    z_base = g.v_kv**2 / 100.0
    pp.create_impedance(
        ppn, src, int(ppn.bus.index[ppn.bus.name == "Bus 0"][0]), rft_pu=r / z_base, xft_pu=x / z_base, sn_mva=100.0
    )
    # 1e-11 MVA mismatch: Newton converges quadratically, so the answer is exact to ~1e-12 pu
    pp.runpp(ppn, tolerance_mva=1e-11, init="dc", max_iteration=50)
    out = {}
    for b in net.bus_indices():
        row = ppn.res_bus.loc[int(ppn.bus.index[ppn.bus.name == f"Bus {b}"][0])]
        out[b] = float(row.vm_pu) * np.exp(1j * math.radians(float(row.va_degree)))
    return out


@pytest.fixture(scope="module")
def net():
    return cigre_mv_eu()


@pytest.fixture(scope="module")
def ref_pp(net):
    return _pandapower_solution(net)


@pytest.fixture(scope="module")
def emt(net):
    """Positive-sequence pu voltage of every bus from one EMT cycle out of the steady state."""
    plant = Plant(assemble(net, {"S4": True}, []), [], DT, F)
    tr = Simulation(plant, record_interval_s=DT).run(1.0 / F)
    out = {}
    for b in net.bus_indices():
        ph = phasors(tr.t_s, tr.v_node_v[:, plant.bus_node_indices(b)], W)
        out[b] = positive_sequence(ph) / (net.v_base_kv(b) * 1e3 * math.sqrt(2.0 / 3.0))
    return out


def _errors(ours, ref):
    dm = max(abs(abs(ours[b]) - abs(ref[b])) for b in ref)
    da = max(abs(math.degrees(np.angle(ours[b] / ref[b]))) for b in ref)
    return dm, da


def _ref_net(net, trafo_z_pu=None):
    """`net` with the S4 breaker folded into the source R (the phasor solver has no
    breaker) and optionally another transformer |z|."""
    g = net.grid
    x = (g.v_kv**2 / g.sc_mva) / math.sqrt(1.0 + g.r_over_x**2)
    rx = (g.r_over_x * x + SWITCH_R_ON_OHM) / x
    grid = dataclasses.replace(g, r_over_x=rx, sc_mva=g.v_kv**2 / (x * math.sqrt(1 + rx**2)))
    trafos = (
        net.transformers
        if trafo_z_pu is None
        else tuple(dataclasses.replace(t, z_pu=trafo_z_pu) for t in net.transformers)
    )
    return dataclasses.replace(net, grid=grid, transformers=trafos)


def _phasor_pu(net, **kw):
    sol = solve_network(net, {"S4": True}, **kw)
    return {b: sol.v_pos_pu(b) for b in net.bus_indices()}


def test_our_data_matches_pandapower_to_solver_precision(net, ref_pp):
    """Our data with pandapower's rounded transformer |z| (vk_percent 12.00107) in the
    independent phasor solver: measured 5e-14 pu, 4e-12 deg worst. Bound 1e-11 pu, 1e-9
    deg (pandapower's 1e-11 MVA mismatch): every line, load, transformer and grid value
    and the topology agree with pandapower's transcription."""
    dm, da = _errors(_phasor_pu(_ref_net(net, trafo_z_pu=0.1200107)), ref_pp)
    print(f"phasor (vk 12.00107 %) vs pandapower: |V| {dm:.2e} pu, angle {da:.2e} deg")
    assert dm < 1e-11
    assert da < 1e-9


def test_phasor_reference_of_our_data_matches_pandapower(net, ref_pp):
    """Our data as shipped (|z| = hypot(12 %, 0.16 %) = 12.0010666 %, 2.8e-7 below
    pandapower's rounded 12.00107 %): measured 1.1e-8 pu and 1.7e-6 deg. Bound 3e-8 pu and
    5e-6 deg: 2.8e-7 of the 6 deg transformer angle drop is 1.7e-6 deg."""
    dm, da = _errors(_phasor_pu(_ref_net(net)), ref_pp)
    print(f"phasor vs pandapower: |V| {dm:.2e} pu, angle {da:.2e} deg")
    assert dm < 3e-8
    assert da < 5e-6


def test_emt_steady_state_matches_pandapower_every_bus(net, emt, ref_pp):
    """EMT at 10 us vs pandapower, every bus (0-14). Measured: |V| 1.6e-9 pu, angle
    7.4e-6 deg (bus 11). The trapezoidal rule realises every reactance and susceptance
    (1 + WARP) too large, WARP = 8.2e-7; the magnitudes barely move, the angles shift by
    about WARP times the angle drop from the EMF (at most 9.5 deg here), 7.8e-6 deg, on
    top of the |z| rounding above. Bounds: 3e-8 pu, and WARP * 10 deg * 1.5 + 5e-6 deg."""
    dm, da = _errors(emt, ref_pp)
    print(f"EMT vs pandapower: |V| {dm:.2e} pu, angle {da:.2e} deg")
    assert dm < 3e-8
    assert da < WARP * 10.0 * 1.5 + 5e-6
    # the 30 degree shift is really there: feeder buses sit near -30 deg minus the drop
    assert -45.0 < math.degrees(np.angle(emt[11])) < -30.0
    assert abs(math.degrees(np.angle(emt[0]))) < 1.0


def test_emt_steady_state_is_the_warped_phasor_solution(net, emt):
    """The same EMT cycle vs the phasor solver with the trapezoidal warp at DT: what is
    left is the engine's own arithmetic. Measured 3.4e-13 pu; bound 1e-9 pu (complex)."""
    ref = _phasor_pu(_ref_net(net), trapezoidal_dt_s=DT)
    worst = max(abs(emt[b] - ref[b]) for b in ref)
    print(f"EMT vs warped phasor: {worst:.2e} pu")
    assert worst < 1e-9
