"""One grid-following inverter on a stiff grid: EMT vs the independent continuous-time
model tests/reference/inverter_ode.py integrated with solve_ivp (DOP853, rtol 1e-10;
its self-consistency against rtol 1e-12 and Radau is 2e-9 pu).

Network (assemble() of a one-bus NetworkData): 12.47 kV Thevenin source, 100 MVA short
circuit, R/X 0.1, S4 closed; a 2 MVA, 0.48 kV inverter site at the same bus (YNyn0
transformer x 0.06 / r 0.005 pu, C_f 0.074 pu, L1 0.08 pu, R1 0.003 pu) behind S1. The two
closed switches (1 mOhm each) are folded into the ODE's series R. Start in steady state
at i_d = i_q = 0; i_d* steps to 1.0 pu at 20 ms; compare i_d, i_q (converter current) and
v_d (filter capacitor) in pu over 0..100 ms.

The EMT applies the converter EMF computed from the samples at t_n at t_{n+1} (one step of
delay) and integrates the PI and PLL by forward Euler: O(dt) differences from the ODE,
so halving dt must halve the error.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from rlspaace.emt.assemble import SWITCH_R_ON_OHM, InverterSite, assemble
from rlspaace.emt.plant import InverterControl, Plant, PlantInverter
from rlspaace.engine.simulate import SetpointEvent, Simulation
from rlspaace.network.data import Bus, GridSource, NetworkData
from tests.reference import inverter_ode as ode
from tests.reference.phasor import grid_emf, grid_z

F = 60.0
W = 2 * math.pi * F
T_STEP = 0.02
T_END = 0.1
SIGNALS = ("i_d", "i_q", "v_d")

NET = NetworkData("one-bus", F, (Bus(0, "MV", 12.47),), (), (), (), GridSource(0, 12.47, 1.0, 100.0, 0.1))
SITE = InverterSite("INV", 0, 2.0, "S1")


def ode_case(site: InverterSite, ctl: InverterControl) -> ode.GflCase:
    """The ODE's parameters from the data, by the per-unit definitions (not via assemble)."""
    zg = grid_z(NET, W, W)
    zb = site.z_base_ohm()
    return ode.GflCase(
        f_hz=F,
        emf_peak_v=abs(grid_emf(NET)[0]),
        r_g_ohm=zg.real + 2 * SWITCH_R_ON_OHM,
        l_g_h=zg.imag / W,
        v_hv_kv=NET.v_base_kv(site.bus),
        v_lv_kv=site.v_lv_kv,
        connection=site.xfmr_connection,
        r_t_ohm=site.xfmr_r_pu * zb,
        l_t_h=site.xfmr_x_pu * zb / W,
        c_f_f=site.c_pu / (W * zb),
        r_1_ohm=site.r1_pu * zb,
        l_1_h=site.l1_pu * zb / W,
        rating_mva=site.rating_mva,
        kp_i_pu=ctl.current_kp_pu,
        ki_i_pu_per_s=ctl.current_ki_pu_per_s,
        kp_pll=ctl.pll_kp_rad_per_s_per_pu,
        ki_pll=ctl.pll_ki_rad_per_s2_per_pu,
        pll_dmax_rad_s=ctl.pll_max_deviation_rad_s,
        feedforward=ctl.voltage_feedforward,
        decoupling=ctl.decoupling,
        v_dc_v=ctl.v_dc_kv * 1e3,
        m_max=ctl.modulation_limit,
        i_limit_pu=ctl.current_limit_pu,
    )


def emt_run(ctl: InverterControl, dt: float, site: InverterSite = SITE, t_end: float = T_END):
    asm = assemble(NET, {"S4": True, "S1": True}, [site])
    plant = Plant(asm, [PlantInverter(site, ctl)], dt, F)
    sim = Simulation(plant, [SetpointEvent(T_STEP, site.name, "i_d", 1.0)], record_interval_s=1e-5)
    return sim.run(t_end)


def compare(ctl: InverterControl):
    """EMT at 10 and 5 us vs the ODE on the 10 us record grid: errors, ODE slopes."""
    runs = {dt: emt_run(ctl, dt) for dt in (1e-5, 5e-6)}
    t = runs[1e-5].t_s
    assert np.allclose(runs[5e-6].t_s, t)
    ref = ode.simulate(ode_case(SITE, ctl), t, [(T_STEP, 1.0, 0.0)])
    errs = {dt: {s: float(np.abs(tr.signal("INV", s) - ref[s]).max()) for s in SIGNALS} for dt, tr in runs.items()}
    slope = {s: float(np.abs(np.diff(ref[s])).max() / 1e-5) for s in SIGNALS}
    for tr in runs.values():  # the ODE has no limits: the EMT must not reach them
        assert tr.signal("INV", "sat").max() == 0.0
    return errs, slope, runs, ref


@pytest.fixture(scope="module")
def no_ff():
    return compare(InverterControl(voltage_feedforward=False))


@pytest.fixture(scope="module")
def default_ctl():
    return compare(InverterControl())


def test_steady_start_agrees_before_the_step(no_ff):
    """Before the step both are in the same steady state: i_d, i_q within 1e-12 pu
    (measured 3.5e-13), v_d within 5e-8 (measured 1.4e-8: the EMT's steady state is that of
    the warped discrete network, relative (w dt)^2/12 = 1.2e-6 of the 0.006 pu rise)."""
    errs, slope, runs, ref = no_ff
    tr = runs[1e-5]
    pre = tr.t_s < T_STEP
    for s, tol in (("i_d", 1e-12), ("i_q", 1e-12), ("v_d", 5e-8)):
        assert np.abs(tr.signal("INV", s)[pre] - ref[s][pre]).max() < tol


def test_gfl_without_feedforward_first_order_err_8e3_id_5e3_iq_6e3_vd(no_ff):
    """Feed-forward off (PI + decoupling + SRF-PLL): measured at 10 us i_d 8.2e-3,
    i_q 5.4e-3, v_d 5.6e-3 pu; at 5 us 4.1e-3, 2.7e-3, 2.8e-3: ratios 2.01, 2.00, 2.01.

    Bound at 10 us: 4 dt max|dx/dt| of the ODE signal. A response delayed by one step is
    off by dt max|dx/dt| (5.5e-3, 2.1e-3, 3.7e-3 pu here); the delay also detunes the
    closed-loop modes it sits in (current loop ~470 rad/s, L-C ringing ~5000 rad/s, PLL
    ~45 rad/s), which adds an error of the same order: measured 1.5, 2.6 and 1.5 times
    the one-step figure, so 4x. Ratio 1.8..2.2: first order in dt.
    """
    errs, slope, _, _ = no_ff
    for s in SIGNALS:
        assert errs[1e-5][s] < 4 * 1e-5 * slope[s], (s, errs, slope)
        ratio = errs[1e-5][s] / errs[5e-6][s]
        assert 1.8 < ratio < 2.2, (s, ratio)


def test_gfl_default_control_err_1p6e2_id_7e2_vd(default_ctl):
    """Default control (voltage feed-forward on): measured at 10 us i_d 1.6e-2, i_q 6.6e-3,
    v_d 6.9e-2 pu; at 5 us 8.3e-3, 3.6e-3, 5.4e-2.

    i_d and i_q are first order (ratios 1.99 and 1.8). v_d converges slowly (ratio 1.28;
    1.40, 1.56 at 2.5 and 1.25 us): with the current loop feeding the measured capacitor
    voltage forward, the grid-side L-C resonance (~780 Hz, damped only by R_T and the
    grid R, sigma ~ 15 1/s) sees the one-step-old v_C, i.e. a conductance dt/L1 across C_f
    that adds damping sigma_dt = dt / (2 L1 C_f) = 120 1/s at 10 us. The ODE (no delay)
    rings for ~100 ms, the EMT for ~10 ms, and the difference is first order only once
    sigma_dt t << 1 (dt << 1 us). So: i_d, i_q ratio 1.6..2.2 and the 4 dt max|di_d/dt|
    bound as without feed-forward (i_q of the ODE is identically 0, so i_d's slope is
    the scale for both); v_d bound 0.1 pu (1.4x the measurement) and decreasing by at
    least 10 % when dt halves.
    """
    errs, slope, _, _ = default_ctl
    for s in ("i_d", "i_q"):
        assert errs[1e-5][s] < 4 * 1e-5 * slope["i_d"], (s, errs, slope)
    for s in ("i_d", "i_q"):
        ratio = errs[1e-5][s] / errs[5e-6][s]
        assert 1.6 < ratio < 2.2, (s, ratio)
    assert errs[1e-5]["v_d"] < 0.1
    assert errs[5e-6]["v_d"] < 0.9 * errs[1e-5]["v_d"]


def test_gfl_final_operating_point_matches_ode_steady_state():
    """0.5 s after the step the EMT sits at the ODE's steady state for i_d = 1 pu:
    v_d = 1.00983 pu; measured |dv_d| 4.2e-8 (the warped network's offset, order
    (w dt)^2/12 of the drops), |di_d| 1.2e-8 (the tail of the PLL mode). Bounds 1e-6."""
    ctl = InverterControl(voltage_feedforward=False)
    tr = emt_run(ctl, 1e-5, t_end=0.5)
    _, info = ode.steady_state(ode_case(SITE, ctl), 1.0, 0.0)
    assert abs(tr.signal("INV", "v_d")[-1] - info["v_dq"].real) < 1e-6
    assert abs(tr.signal("INV", "i_d")[-1] - 1.0) < 1e-6
