"""The initial operating point (rlspaace.analysis.operating_point) against independent references.

* Bus voltages: the phasor nodal solution tests/reference/phasor.py of the same
  NetworkData, each inverter modelled there by its own means: its step-up transformer as a
  network transformer to an added 0.48 kV bus, and at that bus a current injection
  iterated to a fixed point (the set-point current in the frame of the bus's positive-
  sequence voltage, minus the filter capacitor's current). The reference knows nothing of
  the EMT element table or rlspaace.emt.steady_state.
* Inverter P, Q, current and modulation: the EMT itself, 3 cycles from the initial state,
  powers computed from the recorded node waveforms and the recorded control signals.
* The verdict: an inverter moved to the end of the overhead feeder (bus 14) injecting
  1 pu reactive current sits at 1.17 pu (warning); with v_dc 1.0 kV it needs a modulation
  index above 1 (infeasible, and Plant.initial_state refuses with the same words).
"""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

from rlspaace.analysis.operating_point import (
    LIMIT_MARGIN,
    PCC_BAND_PU,
    as_dict,
    check_start,
    feasibility,
    format_text,
    operating_point,
    verdict,
)
from rlspaace.emt.assemble import SWITCH_R_ON_OHM
from rlspaace.engine.simulate import Simulation
from rlspaace.errors import UserError
from rlspaace.network.data import Bus, Transformer
from rlspaace.scenario.load import load_scenario
from rlspaace.sim.build import build_plant, network_of
from tests.emt._circuits import with_breaker_in_source
from tests.reference.phasor import A_OP, solve_network, trapezoidal_omega

CASE1 = "scenarios/case1.yaml"
W = 2.0 * math.pi * 60.0
#: relative change of every reactance and susceptance by the trapezoidal rule at dt = 10 us
WARP = math.tan(W * 1e-5 / 2) / (W * 1e-5 / 2) - 1.0
#: IBR1 delivering active and reactive current (absorbing Q: i_q > 0), so that P, Q and
#: |i| are all far from zero and the frame angle matters
LOADED = {"i_d": 0.8, "i_q": 0.3}


def _start(s, setpoints: dict | None):
    """Scenario `s` with its (first) inverter's initial set points replaced."""
    if not setpoints:
        return s
    inv = s.inverters[0]
    gf = inv.grid_following.model_copy(update={f"{k}_pu": v for k, v in setpoints.items()})
    return s.model_copy(update={"inverters": [inv.model_copy(update={"grid_following": gf})]})


@pytest.fixture(scope="module")
def case1():
    return load_scenario(CASE1)


def _moved(s, bus: int, i_q_pu: float, v_dc_kv: float | None = None):
    """Case 1 with IBR1 at `bus`, i_q set point `i_q_pu` and optionally another v_dc."""
    inv = s.inverters[0]
    upd = {"bus": bus, "grid_following": inv.grid_following.model_copy(update={"i_q_pu": i_q_pu})}
    if v_dc_kv is not None:
        upd["v_dc_kv"] = v_dc_kv
    return s.model_copy(update={"inverters": [inv.model_copy(update=upd)]})


# ----------------------------------------------------------------------------- the reference
def _reference(s, plant, dt_s: float | None):
    """Phasor reference of the scenario's start (60 Hz, or warped to dt_s when given).

    Each connected inverter: an added bus (index 100 + k, v_lv_kv base) behind its YNyn0
    step-up transformer, the 1 mOhm closed site switch folded into the transformer R (as
    with_breaker_in_source does for S4); injection I = I_base (i_d + j i_q) e^{j angle V1}
    - j B_C V (the set-point current in the PLL frame less the filter capacitor's current).
    Returns (solution, {inverter: lv bus}).
    """
    net = with_breaker_in_source(network_of(s), SWITCH_R_ON_OHM)
    buses, trafos, sites = list(net.buses), list(net.transformers), {}
    for k, spec in enumerate(plant.inverters):
        site, c = spec.site, spec.control
        if not s.system.is_closed(site.switch):
            continue
        v_hv = net.v_base_kv(site.bus)
        r_pu = site.xfmr_r_pu + SWITCH_R_ON_OHM * site.rating_mva / v_hv**2
        lv = 100 + k
        buses.append(Bus(lv, f"{site.name}.lv", site.v_lv_kv))
        trafos.append(
            Transformer(
                f"{site.name}.T",
                site.bus,
                lv,
                site.rating_mva,
                v_hv,
                site.v_lv_kv,
                math.hypot(site.xfmr_x_pu, r_pu),
                r_pu,
                "YNyn0",
            )
        )
        z_base = site.v_lv_kv**2 / site.rating_mva
        w_el = W if dt_s is None else trapezoidal_omega(W, dt_s)
        i_base = math.sqrt(2.0) * site.rating_mva * 1e6 / (math.sqrt(3.0) * site.v_lv_kv * 1e3)
        sites[site.name] = (lv, site.c_pu / z_base * w_el / W, i_base * complex(c.i_d_pu, c.i_q_pu))
    net = dataclasses.replace(net, buses=tuple(buses), transformers=tuple(trafos))
    rot = np.array([1.0, A_OP**-1, A_OP**-2])
    inj: dict = {}
    for _ in range(100):
        sol = solve_network(net, {"S4": True}, current_injections=inj, trapezoidal_dt_s=dt_s)
        new = {}
        for lv, b_c, i_set in sites.values():
            v = sol.v[lv]
            v1 = sol.v_seq(lv)[1]
            i = i_set * v1 / abs(v1) * rot - 1j * b_c * v
            new.update({(lv, p): i[p] for p in range(3)})
        change = max([abs(new[key] - inj.get(key, 0.0)) for key in new] + [0.0])
        inj = new
        if change < 1e-13 * max([abs(x) for x in new.values()] + [1.0]):
            break
    else:
        raise AssertionError("reference fixed point did not converge")
    sol = solve_network(net, {"S4": True}, current_injections=inj, trapezoidal_dt_s=dt_s)
    return sol, {name: v[0] for name, v in sites.items()}


def _bus_errors(op, sol):
    """Worst |V_op - V_ref| (pu) and worst angle difference (deg) over all buses."""
    err_v = err_a = 0.0
    for b in op.buses:
        v_ref = sol.v_pos_pu(b.bus)
        v_op = b.v_pu * np.exp(1j * math.radians(b.angle_deg))
        err_v = max(err_v, abs(v_op - v_ref))
        err_a = max(err_a, abs(b.angle_deg - math.degrees(np.angle(v_ref))))
    return err_v, err_a


@pytest.mark.parametrize("initial", [None, LOADED], ids=["case1", "case1_loaded"])
def test_bus_voltages_vs_phasor_reference(case1, initial):
    """All 15 buses, positive sequence, Case 1 as given (IBR1 at 0 pu: only its filter C
    and transformer load bus 1) and with IBR1 at i_d 0.8, i_q 0.3 pu.

    Measured: against the reference warped to dt (the network the EMT realises) 5.7e-13 pu
    and 3.1e-11 deg (as given and loaded alike); bound 1e-10 pu / 1e-8 deg, roundoff of
    two dense solves of a 115 kV / 12.47 kV / 480 V system. Against the 60 Hz reference
    1.5e-7 pu (as given) / 1.3e-7 pu (loaded): every X and B differs by WARP = 1.18e-6
    there, bound WARP; the 60 Hz error must exceed 1e-9 so that the comparison resolves
    the warping (it is not comparing the EMT's network with itself).
    """
    plant = build_plant(_start(case1, initial))
    op = operating_point(plant)
    assert [b.bus for b in op.buses] == list(range(15))
    ev, ea = _bus_errors(op, _reference(case1, plant, plant.dt_s)[0])
    assert ev < 1e-10 and ea < 1e-8
    e60, _ = _bus_errors(op, _reference(case1, plant, None)[0])
    assert 1e-9 < e60 < WARP


def test_pcc_power_vs_phasor_reference(case1):
    """P and Q into bus 1 from IBR1's transformer in the warped reference (from its own
    element currents): measured 1.1e-11 pu of 6 MVA, bound 1e-9 (roundoff; the 60 Hz
    reference differs by the warping, ~1e-7)."""
    plant = build_plant(_start(case1, LOADED))
    ip = operating_point(plant).inverters[0]
    sol, _ = _reference(case1, plant, plant.dt_s)
    s_ref = -0.5 * np.sum(sol.v[1] * np.conj(sol.trafo_i_hv["IBR1.T"])) / 6e6
    assert abs(complex(ip.p_pcc_pu, ip.q_pcc_pu) - s_ref) < 1e-9
    # the injected P reaches the bus less the transformer and switch losses, and IBR1
    # absorbs Q (i_q > 0) on top of what its filter capacitor supplies
    assert 0.75 < ip.p_pcc_pu < ip.p_conv_pu
    assert ip.q_pcc_pu < 0


# ----------------------------------------------------------------------------- against the EMT
@pytest.fixture(scope="module")
def loaded_run(case1):
    """3 cycles (5000 steps of 10 us) of the baseline from the initial state, every step."""
    plant = build_plant(_start(case1, LOADED))
    sim = Simulation(plant, record_interval_s=plant.dt_s)
    tr = sim.run(0.05)
    return plant, operating_point(plant), tr


def _instantaneous_pq(v: np.ndarray, i: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Three-phase instantaneous p = sum v i and q = (1/sqrt 3) sum (v_b - v_c) i_a + ...
    (samples x 3): constant and equal to P, Q for balanced sinusoids."""
    p = np.sum(v * i, axis=1)
    q = sum((v[:, (k + 1) % 3] - v[:, (k + 2) % 3]) * i[:, k] for k in range(3)) / math.sqrt(3.0)
    return p, q


def test_inverter_quantities_vs_emt(loaded_run):
    """IBR1 at i_d 0.8, i_q 0.3 pu: every recorded sample of 3 cycles against the
    operating point.

    * |i| and m from the recorded i_d, i_q and m signals;
    * P, Q at the converter from the recorded p, q (at the filter capacitor, converter
      current) plus what L1 takes: r1 |i|^2 and x1' |i|^2, x1' the warped reactance the
      discrete steady state has;
    * P, Q at the PCC from the recorded node waveforms: bus 1 voltages and the site switch
      current (v_hv - v_bus) / 1 mOhm, instantaneous three-phase p and q.

    The EMT starts in the operating point's own discrete steady state, so the only
    difference is roundoff (and the 1e-9 relative convergence tolerance of the steady-
    state iteration, not reached here). Measured worst over 5000 samples: |i| 8e-13,
    m 2e-12, converter P 3e-12 / Q 6e-12, PCC P 1.6e-11 / Q 1.0e-11 pu (the switch current
    is a 0.33 V difference of 10 kV node voltages). Bound 1e-9 for all: 100x the roundoff
    and 170x below the 1.7e-7 that leaving the warping out of x1' shows in Q.
    """
    plant, op, tr = loaded_run
    ip = op.inverters[0]
    sig = {k: tr.signal("IBR1", k) for k in ("i_d", "i_q", "p", "q", "m")}
    i_mag = np.hypot(sig["i_d"], sig["i_q"])
    assert ip.current_pu == pytest.approx(math.hypot(0.8, 0.3), abs=1e-12)
    assert np.abs(i_mag - ip.current_pu).max() < 1e-9
    assert np.abs(sig["m"] - ip.modulation_index).max() < 1e-9
    site = plant.inverters[0].site
    x1 = site.l1_pu * (1.0 + WARP)
    p_conv = sig["p"] + site.r1_pu * i_mag**2
    q_conv = sig["q"] + x1 * i_mag**2
    assert np.abs(p_conv - ip.p_conv_pu).max() < 1e-9
    assert np.abs(q_conv - ip.q_conv_pu).max() < 1e-9
    v_bus = tr.v_node_v[:, plant.bus_node_indices(site.bus)]
    v_hv = tr.v_node_v[:, [plant.node_index(f"IBR1.hv.{ph}") for ph in "abc"]]
    p, q = _instantaneous_pq(v_bus, (v_hv - v_bus) / SWITCH_R_ON_OHM)
    s_va = site.rating_mva * 1e6
    assert np.abs(p / s_va - ip.p_pcc_pu).max() < 1e-9
    assert np.abs(q / s_va - ip.q_pcc_pu).max() < 1e-9
    # the PCC voltage is the bus's own
    assert ip.v_pcc_pu == op.buses[site.bus].v_pu


# ----------------------------------------------------------------------------- the verdict
def test_case1_start_is_feasible_without_findings(case1):
    plant = build_plant(case1)
    op = operating_point(plant)
    assert feasibility(op, plant) == []
    assert check_start(plant) == []
    assert PCC_BAND_PU[0] < op.inverters[0].v_pcc_pu < PCC_BAND_PU[1]
    assert op.inverters[0].modulation_ratio < 1.0 - LIMIT_MARGIN
    assert "Feasibility: ok" in format_text(op, [])
    plant.initial_state()  # and the EMT starts


def test_feeder_end_reactive_injection_warns_pcc_overvoltage(case1):
    """IBR1 at bus 14 injecting 6 Mvar (i_q = -1 pu) through 7.9 km of overhead line: the
    PCC rises to 1.17 pu (the issue's 1.16 pu case), a warning; the start still exists."""
    plant = build_plant(_moved(case1, 14, -1.0))
    op = operating_point(plant)
    findings = feasibility(op, plant)
    assert [(f.level, f.quantity) for f in findings] == [("warning", "pcc_voltage")]
    f = findings[0]
    assert f.inverter == "IBR1" and f.value == op.buses[14].v_pu > 1.1 and f.limit == 1.1
    assert "bus 14" in f.message and "above the 0.9-1.1 pu band" in f.message
    assert verdict(findings) == "warning"
    assert op.inverters[0].q_pcc_pu > 1.0  # it does deliver the reactive power
    plant.initial_state()


def test_low_dc_voltage_is_infeasible_and_refused_with_the_same_words(case1):
    """The same with v_dc 1.0 kV: the converter needs 563 V peak behind L1 and the
    transformer (1.44 pu of the 392 V base) against v_dc/2 = 500 V, modulation index
    1.13 > 1."""
    plant = build_plant(_moved(case1, 14, -1.0, v_dc_kv=1.0))
    op = operating_point(plant)
    findings = feasibility(op, plant)
    assert [(f.level, f.quantity) for f in findings] == [("infeasible", "modulation"), ("warning", "pcc_voltage")]
    f = findings[0]
    assert f.value == op.inverters[0].modulation_index > 1.0 == f.limit
    assert "v_dc_kv 1" in f.message
    assert verdict(findings) == "infeasible"
    with pytest.raises(UserError) as exc:
        plant.initial_state()
    assert f.message in str(exc.value)
    assert "INFEASIBLE: " + f.message in format_text(op, findings)


def test_current_above_limit_infeasible_and_near_limit_warned(case1):
    """|i| = 1.25 > 1.2 pu is infeasible (the reference limiter would act); |i| = 1.15 pu
    is 4.2 % below the limit, inside the 5 % margin: a warning."""
    over = build_plant(_start(case1, {"i_d": 1.2, "i_q": 0.35}))
    fo = check_start(over)
    assert [(f.level, f.quantity) for f in fo] == [("infeasible", "current")]
    assert fo[0].value == pytest.approx(1.25, abs=1e-12)
    with pytest.raises(UserError, match="current_limit_pu 1.2"):
        over.initial_state()
    near = build_plant(_start(case1, {"i_d": 1.15}))
    fn = check_start(near)
    assert [(f.level, f.quantity) for f in fn] == [("warning", "current")]
    assert "4.2 % below its limit 1.200" in fn[0].message
    near.initial_state()  # a warning does not stop the start


def test_grid_forming_low_voltage_start_is_warned_and_explained():
    """Case 5: islanded grid-forming IBR2 forming v_d = 0.1 pu (the paper's start). Its
    filter capacitor sits at 0.1 pu by construction, the PCC (bus 5, through the 0.06 pu
    transformer feeding a 25 kW load) within 2 % of it: below the band, a warning that
    says the inverter itself sets it."""
    plant = build_plant(load_scenario("scenarios/case5.yaml"))
    op = operating_point(plant)
    ip = op.inverters[0]
    assert ip.mode == "grid_forming" and ip.v_pcc_pu == pytest.approx(0.1, rel=0.02)
    # at 0.1 pu the 25 kW load draws 0.25 kW; the open S4 (1 MOhm from the 1.03 pu grid
    # EMF) leaks 1.06 kW into bus 0, so IBR2 absorbs the difference: |P| below 1e-3 pu
    assert abs(ip.p_pcc_pu) < 1e-3 and ip.current_pu < 0.1
    findings = feasibility(op, plant)
    assert [(f.level, f.quantity) for f in findings] == [("warning", "pcc_voltage")]
    assert "below the 0.9-1.1 pu band (it forms this voltage: v_d_pu 0.1" in findings[0].message


def test_as_dict_round_trips_through_json(case1):
    plant = build_plant(_moved(case1, 14, -1.0, v_dc_kv=1.0))
    op = operating_point(plant)
    findings = feasibility(op, plant)
    d = as_dict(op, findings)
    back = json.loads(json.dumps(d))
    assert back == d
    assert back["verdict"] == "infeasible"
    assert len(back["buses"]) == 15 and back["inverters"][0]["bus"] == 14
    assert back["findings"][0]["quantity"] == "modulation"
    # plain Python numbers only (no numpy scalars survive into the dict)
    leaves = [x for part in ("buses", "inverters", "findings") for row in d[part] for x in row.values()]
    assert {type(x) for x in leaves} <= {float, int, str}
