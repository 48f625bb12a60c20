"""Self-tests of tests/reference/phasor.py on the CIGRE MV NA network and on small circuits
whose answer is known by hand (single-phase equivalents, sequence networks)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from rlspaace.network.cigre_mv_na import CABLE, cigre_mv_na
from rlspaace.network.data import Bus, GridSource, Line, Load, NetworkData
from tests.reference import analytic
from tests.reference.phasor import (
    grid_emf,
    grid_z,
    line_half_shunt_y,
    sequence_components,
    solve_network,
)

W60 = 2 * math.pi * 60.0
ROT = np.exp(-2j * math.pi / 3)  # b = a * ROT, c = a * ROT^2


@pytest.fixture(scope="module")
def net():
    return cigre_mv_na()


@pytest.fixture(scope="module")
def base(net):
    return solve_network(net, {"S4": True})


def _kcl_rel(sol) -> float:
    """Worst KCL residual over all nodes, relative to the largest element current there."""
    worst = 0.0
    for b in sol.net.bus_indices():
        res = np.abs(sol.element_currents_into_bus(b)).max()
        scale = max(np.abs(sol.grid_i).max(), max(np.abs(i).max() for i in sol.line_i_from.values()))
        worst = max(worst, res / scale)
    return worst


def _balance_rel(sol) -> float:
    p = sol.power
    return abs(p.mismatch_va) / abs(p.grid_va + p.injections_va)


# ------------------------------------------------------------------ CIGRE base case


def test_bus0_voltage_is_emf_minus_source_drop(base, net):
    e_peak = 1.03 * 115e3 / math.sqrt(3) * math.sqrt(2)  # 96.72 kV
    assert abs(base.grid_emf_v[0]) == pytest.approx(e_peak, rel=1e-12)
    zg = grid_z(net, W60, W60)
    assert abs(zg) == pytest.approx(115.0**2 / 5000.0, rel=1e-12)
    np.testing.assert_allclose(base.v[0], base.grid_emf_v - zg * base.grid_i, rtol=1e-12)
    # a 5000 MVA grid feeding about 19 MVA drops well under 1 %
    drop = 1 - abs(base.v[0][0]) / e_peak
    assert 0 < drop < 0.01


def test_kcl_at_every_bus(base):
    assert _kcl_rel(base) < 1e-9


def test_power_balance(base):
    p = base.power
    assert _balance_rel(base) < 1e-9
    assert abs(p.source_emf_va - (p.grid_va + p.source_loss_va)) < 1e-9 * abs(p.source_emf_va)
    assert p.line_losses_va.real > 0 and p.trafo_losses_va.real > 0
    assert p.line_losses_va.imag < 0 < p.trafo_losses_va.imag  # cable charging, leakage
    print(
        f"\ngrid S = {p.grid_va / 1e6:.4f} MVA, loads {p.loads_va / 1e6:.4f}, "
        f"line losses {p.line_losses_va / 1e6:.4f}, trafo losses {p.trafo_losses_va / 1e6:.4f}"
    )


def test_balanced_network_gives_balanced_voltages(base):
    for b, v in base.v.items():
        scale = abs(v[0])
        assert abs(v[1] - v[0] * ROT) < 1e-9 * scale, b
        assert abs(v[2] - v[0] * ROT**2) < 1e-9 * scale, b


def test_dyn1_shifts_mv_side_by_minus_30_degrees(net, base):
    no_load = solve_network(dataclasses.replace(net, loads=()), {"S4": True})
    for lv in (1, 12):
        shift = np.degrees(np.angle(no_load.v_pos_pu(lv) / no_load.v_pos_pu(0)))
        assert shift == pytest.approx(-30.0, abs=0.05)
        assert abs(no_load.v_pos_pu(lv)) == pytest.approx(abs(no_load.v_pos_pu(0)), rel=0.01)
        loaded = np.degrees(np.angle(base.v_pos_pu(lv) / base.v_pos_pu(0)))
        assert -35.0 < loaded < -30.0  # the load drop adds lag
    yy = [dataclasses.replace(t, connection="YNyn0") for t in net.transformers]
    yy_sol = solve_network(dataclasses.replace(net, loads=(), transformers=tuple(yy)), {"S4": True})
    assert np.degrees(np.angle(yy_sol.v_pos_pu(1) / yy_sol.v_pos_pu(0))) == pytest.approx(0.0, abs=0.05)


def test_bus1_positive_sequence_pu_plausible(base):
    v1 = base.v_pos_pu(1)
    print(f"\nbus 1 positive sequence: {abs(v1):.5f} pu at {np.degrees(np.angle(v1)):.3f} deg")
    assert 0.95 <= abs(v1) <= 1.03
    for b in range(15):
        assert 0.9 < abs(base.v_pos_pu(b)) < 1.05, b


def test_base_case_table(base, net):
    """Prints the per-unit table; checks radial drops along feeder 1 (1 > 2 > 3 > 4 > 5 > 6)."""
    print("\nbus |V1| pu  angle deg")
    for b in range(15):
        v = base.v_pos_pu(b)
        print(f"{b:3d} {abs(v):.5f} {np.degrees(np.angle(v)):9.4f}")
    mags = [abs(base.v_pos_pu(b)) for b in (1, 2, 3, 4, 5, 6)]
    assert all(x > y for x, y in zip(mags, mags[1:]))


def test_omega_override_at_nominal_is_identity(net, base):
    again = solve_network(net, {"S4": True}, omega=W60)
    for b in base.v:
        np.testing.assert_array_equal(again.v[b], base.v[b])


# ------------------------------------------------------------------ unbalance


def test_single_line_to_ground_shunt_unbalances(net, base):
    sol = solve_network(net, {"S4": True}, extra_shunts_ohm={(14, "a"): 5.0})
    v14 = sol.v[14]
    seq = sequence_components(v14)
    assert abs(seq[2]) / abs(seq[1]) > 1e-2
    assert abs(seq[0]) / abs(seq[1]) > 1e-2
    assert abs(v14[0]) < min(abs(v14[1]), abs(v14[2]))
    base_seq = sequence_components(base.v[14])
    assert abs(base_seq[2]) < 1e-9 * abs(base_seq[1])
    # the delta winding blocks zero sequence: none on the 115 kV side, none from the grid
    assert abs(sol.v_seq(0)[0]) < 1e-9 * abs(sol.v_seq(0)[1])
    assert abs(sol.grid_i.sum()) < 1e-9 * np.abs(sol.grid_i).max()
    assert _kcl_rel(sol) < 1e-9
    assert _balance_rel(sol) < 1e-9
    p_shunt = 0.5 * abs(v14[0]) ** 2 / 5.0
    assert sol.power.shunts_va.real == pytest.approx(p_shunt, rel=1e-12)


def test_grid_switch_open(net):
    sol = solve_network(net, {"S4": False})
    assert sol.used_lstsq and not sol.grid_connected
    assert all(np.abs(v).max() == 0.0 for v in sol.v.values())
    # a balanced injection at bus 1 feeds the island; bus 0 floats in zero sequence -> set to 0
    inj = {(1, p): 10.0 * ROT**k for k, p in enumerate("abc")}
    sol = solve_network(net, {"S4": False}, current_injections=inj)
    assert np.all(sol.grid_i == 0)
    assert abs(sol.v_seq(0)[0]) < 1e-9 * abs(sol.v_seq(0)[1])
    assert _kcl_rel_inj(sol) < 1e-9
    assert abs(sol.power.mismatch_va) < 1e-9 * abs(sol.power.injections_va)


def _kcl_rel_inj(sol) -> float:
    scale = max(abs(i) for i in sol.injections.values())
    return max(np.abs(sol.element_currents_into_bus(b)).max() for b in sol.net.bus_indices()) / scale


def test_unknown_switch_rejected(net):
    with pytest.raises(ValueError, match="S4"):
        solve_network(net, {"S5": True})


# ------------------------------------------------------------------ trapezoidal option


def test_trapezoidal_converges_with_dt_squared(net, base):
    dts = [2e-4, 1e-4, 5e-5, 2.5e-5]
    scale = max(np.abs(v).max() for v in base.v.values())
    errs = []
    for dt in dts:
        sol = solve_network(net, {"S4": True}, trapezoidal_dt_s=dt)
        errs.append(max(np.abs(sol.v[b] - base.v[b]).max() for b in base.v) / scale)
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    print(f"\ntrapezoidal rel. errors {errs}, orders {orders}")
    np.testing.assert_allclose(orders, 2.0, atol=0.02)
    assert errs[-1] < 1e-5


# ------------------------------------------------------------------ small circuits by hand


def _one_bus_net(v_kv=12.47, sc_mva=50.0, r_over_x=0.2, angle_deg=17.0, lines=(), loads=(), n_bus=1):
    buses = tuple(Bus(i, f"B{i}", v_kv) for i in range(n_bus))
    grid = GridSource(bus=0, v_kv=v_kv, v_pu=1.0, sc_mva=sc_mva, r_over_x=r_over_x, angle_deg=angle_deg)
    return NetworkData("test", 60.0, buses, tuple(lines), (), tuple(loads), grid)


def test_source_into_resistor_matches_analytic_rl():
    """Grid EMF behind R+jX shorted by R_f per phase is a series RL: phasor vs analytic, in time."""
    net = _one_bus_net()
    rf = 2.0
    sol = solve_network(net, extra_shunts_ohm={(0, p): rf for p in "abc"})
    zg = grid_z(net, W60, W60)
    emf = grid_emf(net)
    t = np.linspace(0.0, 1 / 30, 101)
    for k in range(3):
        i_ref = analytic.rl_sine_steady_state_phasor(abs(emf[k]), zg.real + rf, zg.imag / W60, W60, np.angle(emf[k]))
        assert abs(sol.grid_i[k] - i_ref) < 1e-12 * abs(i_ref)
        i_t = analytic.rl_sine_steady_state_current(t, abs(emf[k]), zg.real + rf, zg.imag / W60, W60, np.angle(emf[k]))
        np.testing.assert_allclose(np.real(sol.grid_i[k] * np.exp(1j * W60 * t)), i_t, atol=1e-12 * abs(i_ref))
        assert sol.shunt_i[(0, k)] == pytest.approx(sol.grid_i[k], rel=1e-12)


def _line_net():
    line = Line("L01", 0, 1, 3.7, CABLE)
    load = Load(1, 2.0, 0.8, 12.47)
    return _one_bus_net(lines=(line,), loads=(load,), n_bus=2), line, load


def test_line_positive_sequence_equivalent():
    """Balanced excitation of the phase-matrix pi equals the single-phase Z1, C1 pi."""
    net, line, load = _line_net()
    sol = solve_network(net)
    lt = line.line_type
    z1 = (lt.r1_ohm_per_km + 1j * W60 * lt.l1_mh_per_km * 1e-3) * line.length_km
    yh1 = 1j * W60 * lt.c1_nf_per_km * 1e-9 * line.length_km / 2
    v2 = 12.47e3**2
    yl = load.p_mw * 1e6 / v2 + 1 / (1j * v2 / (load.q_mvar * 1e6))
    zg = grid_z(net, W60, W60)
    e = grid_emf(net)[0]
    # nodal equations of the single-phase circuit
    y = np.array([[1 / zg + 1 / z1 + yh1, -1 / z1], [-1 / z1, 1 / z1 + yh1 + yl]])
    v = np.linalg.solve(y, np.array([e / zg, 0]))
    assert abs(sol.v[0][0] - v[0]) < 1e-12 * abs(v[0])
    assert abs(sol.v[1][0] - v[1]) < 1e-12 * abs(v[1])
    s_load = 0.5 * 3 * abs(v[1]) ** 2 * np.conj(yl)
    assert sol.power.loads_va == pytest.approx(s_load, rel=1e-12)
    # at exactly rated voltage the load draws its rated P, Q (R = V^2/P, X = V^2/Q)
    s_rated = 0.5 * 3 * (12.47e3 * math.sqrt(2 / 3)) ** 2 * np.conj(yl)
    assert s_rated == pytest.approx(complex(2e6, 0.8e6), rel=1e-12)


def test_line_to_ground_fault_matches_sequence_networks():
    """SLG fault through R_f at the line end: I_f = 3 V_pre / (Z0 + Z1 + Z2 + 3 R_f) with the
    Thevenin impedances of the three sequence networks built by hand from Z0, Z1, C0, C1."""
    net, line, load = _line_net()
    rf = 1.5
    pre = solve_network(net)
    sol = solve_network(net, extra_shunts_ohm={(1, "a"): rf})
    lt = line.line_type
    v2 = 12.47e3**2
    yl = load.p_mw * 1e6 / v2 + 1 / (1j * v2 / (load.q_mvar * 1e6))
    zg = grid_z(net, W60, W60)

    def z_th(r, l_mh, c_nf):
        z = (r + 1j * W60 * l_mh * 1e-3) * line.length_km
        yh = 1j * W60 * c_nf * 1e-9 * line.length_km / 2
        return 1 / (yl + yh + 1 / (z + 1 / (1 / zg + yh)))

    z1 = z_th(lt.r1_ohm_per_km, lt.l1_mh_per_km, lt.c1_nf_per_km)
    z0 = z_th(lt.r0_ohm_per_km, lt.l0_mh_per_km, lt.c0_nf_per_km)
    i_f = 3 * pre.v[1][0] / (z0 + 2 * z1 + 3 * rf)
    assert abs(sol.shunt_i[(1, 0)] - i_f) < 1e-10 * abs(i_f)
    # and the sound phases: V_b = a^2 V1 + a V2 + V0 with V1 = Vpre - Z1 I_f/3, V2 = -Z1 I_f/3, V0 = -Z0 I_f/3
    i0 = i_f / 3
    v_seq = np.array([-z0 * i0, pre.v[1][0] - z1 * i0, -z1 * i0])
    np.testing.assert_allclose(sequence_components(sol.v[1]), v_seq, rtol=1e-10)


def test_half_shunt_matrix_from_sequence_capacitances():
    """C phase matrix: self (C0 + 2 C1)/3, mutual (C0 - C1)/3 (negative when C0 < C1)."""
    line = Line("L", 0, 1, 2.0, cigre_mv_na().lines[-1].line_type)  # overhead, C0 = 0.6 C1
    y = line_half_shunt_y(line, W60)
    lt = line.line_type
    cs = (lt.c0_nf_per_km + 2 * lt.c1_nf_per_km) / 3 * 1e-9 * 2.0 / 2
    cm = (lt.c0_nf_per_km - lt.c1_nf_per_km) / 3 * 1e-9 * 2.0 / 2
    assert y[0, 0] == pytest.approx(1j * W60 * cs, rel=1e-14)
    assert y[0, 1] == pytest.approx(1j * W60 * cm, rel=1e-14)
    assert y[0, 1].imag < 0
