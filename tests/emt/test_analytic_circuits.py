"""Step responses of hand-built series RL, RC and RLC circuits vs the closed forms of
tests/reference/analytic.py, and second-order convergence of the trapezoidal rule.

DC source (f_hz = 0): phase a steps to +V, phases b and c to -V/2, three independent
circuits; every check covers all three phases. Errors are relative to the peak of the
analytic waveform. The trapezoidal rule's local error is (dt^3/12) x''' per step, so the
global error of a mode with rate s is about (s dt)^2/12 of the response; the bounds are
2x that estimate, and the measurements sit below it.
"""

from __future__ import annotations

import math

import numpy as np

from tests.emt._circuits import PassiveSimulation, dc_plant, run_sampled
from tests.reference import analytic

V = 100.0
PHASE = np.array([1.0, -0.5, -0.5])
DT = 1e-5

RL = dict(r_ohm=1.0, r_load_ohm=1.0, l_h=10e-3)  # tau = L/(R+R_load) = 5 ms
RC = dict(r_ohm=10.0, c_f=100e-6)  # tau = RC = 1 ms
RLC = dict(r_ohm=2.0, l_h=10e-3, c_f=100e-6)  # w0 = 1000 rad/s, zeta = 0.1


def _rel(x, ref):
    return np.abs(x - ref).max() / np.abs(ref).max()


def _rl(dt):
    plant, src, nodes = dc_plant("rl", V, RL["r_ohm"], RL["l_h"], 0.0, dt, RL["r_load_ohm"])
    sim = PassiveSimulation(plant, from_rest=True, record_interval_s=dt)
    tr = sim.run(0.025)
    sim2 = PassiveSimulation(plant, from_rest=True)
    ts = np.arange(1, 126) * 2e-4
    i = run_sampled(sim2, ts, src)
    return tr, nodes, ts, i


def test_rl_step_current_err_1p25e7():
    """Series RL (R 1 + 1 ohm, L 10 mH, tau 5 ms) over 5 tau: source current (sampled
    from the state every 0.2 ms) and the load-resistor voltage R_load i (every step).

    Measured 9.5e-7 (1.25e-7 before the first step was damped). Estimate: the start from
    rest is taken as two backward-Euler half steps (critical damping adjustment), whose
    local error is 2 * (1/2) (dt/2 / tau)^2 = (dt/tau)^2/4 = 1.0e-6, plus the trapezoidal
    (dt/tau)^2/12 = 3.3e-7 of the rest; bound 2x their sum.
    """
    tr, nodes, ts, i = _rl(DT)
    r_tot = RL["r_ohm"] + RL["r_load_ohm"]
    i_ref = analytic.rl_step_current(ts, V, r_tot, RL["l_h"])
    v_ref = RL["r_load_ohm"] * analytic.rl_step_current(tr.t_s, V, r_tot, RL["l_h"])
    x = DT * r_tot / RL["l_h"]
    bound = 2 * (x**2 / 12 + x**2 / 4)
    assert _rel(i, i_ref[:, None] * PHASE) < bound
    assert _rel(tr.v_node_v[:, nodes], v_ref[:, None] * PHASE) < bound


def test_rc_step_capacitor_voltage_err_3p1e6():
    """Series RC (10 ohm, 100 uF, tau 1 ms) over 20 tau, capacitor voltage every step.

    Measured 2.47e-5 (3.07e-6 before the first step was damped): the damped start's
    (dt/tau)^2/4 = 2.5e-5, as in test_rl_step_current; plus (dt/tau)^2/12 = 8.3e-6 for the
    trapezoidal steps; bound 2x their sum. The source current is checked in
    test_engine_bugs.py.
    """
    plant, src, nodes = dc_plant("rc", V, RC["r_ohm"], 0.0, RC["c_f"], DT)
    tr = PassiveSimulation(plant, from_rest=True, record_interval_s=DT).run(0.02)
    v_ref = analytic.rc_step_voltage(tr.t_s, V, RC["r_ohm"], RC["c_f"])
    tau = RC["r_ohm"] * RC["c_f"]
    x = DT / tau
    assert _rel(tr.v_node_v[:, nodes], v_ref[:, None] * PHASE) < 2 * (x**2 / 12 + x**2 / 4)


def _rlc(dt, t_end=0.02, sample_every_s=2e-4):
    plant, src, nodes = dc_plant("rlc", V, RLC["r_ohm"], RLC["l_h"], RLC["c_f"], dt)
    tr = PassiveSimulation(plant, from_rest=True, record_interval_s=dt).run(t_end)
    ts = np.arange(1, int(round(t_end / sample_every_s)) + 1) * sample_every_s
    i = run_sampled(PassiveSimulation(plant, from_rest=True), ts, src)
    return tr, nodes, ts, i


def test_rlc_underdamped_step_err_1p8e5_voltage_3p6e5_current():
    """Series RLC (2 ohm, 10 mH, 100 uF: w0 1000 rad/s, zeta 0.1) over 3 periods.

    Measured: capacitor voltage 1.78e-5, loop current 3.57e-5. Estimate: the trapezoidal
    rule rings at a frequency off by (w0 dt)^2/12 = 8.3e-6; the phase error w t (w0 dt)^2/12
    on the decaying envelope A e^{-alpha t} peaks at t = 1/alpha with A (w/alpha) e^-1
    (w0 dt)^2/12, i.e. 1.77e-5 of the voltage peak (A = V) and 3.6e-5 of the current peak
    (A = V / (w L)) -- the measurements. Bound 2x the estimate.
    """
    tr, nodes, ts, i = _rlc(DT)
    v_ref = analytic.rlc_step_capacitor_voltage(tr.t_s, V, RLC["r_ohm"], RLC["l_h"], RLC["c_f"])
    i_ref = analytic.rlc_step_current(ts, V, RLC["r_ohm"], RLC["l_h"], RLC["c_f"])
    assert analytic.rlc_damping(RLC["r_ohm"], RLC["l_h"], RLC["c_f"]) == "under"
    alpha = RLC["r_ohm"] / (2 * RLC["l_h"])
    w = math.sqrt(1 / (RLC["l_h"] * RLC["c_f"]) - alpha**2)
    w0dt = DT / math.sqrt(RLC["l_h"] * RLC["c_f"])
    phase_err = (w / alpha) * math.exp(-1.0) * w0dt**2 / 12
    v_est = phase_err * V / np.abs(v_ref).max()
    i_est = phase_err * (V / (w * RLC["l_h"])) / np.abs(i_ref).max()
    assert _rel(tr.v_node_v[:, nodes], v_ref[:, None] * PHASE) < 2 * v_est
    assert _rel(i, i_ref[:, None] * PHASE) < 2 * i_est


def test_rlc_second_order_convergence_orders_2p00():
    """dt = 40, 20, 10, 5 us on the RLC circuit, errors on the common 40 us grid.

    Measured log2 ratios: voltage 2.000, 2.000, 2.000; current 2.000, 2.000, 2.000
    (voltage errors 2.84e-4 ... 4.44e-6, current 5.74e-4 ... 8.96e-6). Assert 1.8..2.2: a first-order
    error anywhere (a wrong history term, a half-step offset of the source) would give 1.0.
    """
    errs_v, errs_i = [], []
    for dt in (4e-5, 2e-5, 1e-5, 5e-6):
        tr, nodes, ts, i = _rlc(dt, t_end=0.02, sample_every_s=4e-4)
        keep = np.abs(np.round(tr.t_s / 4e-5) * 4e-5 - tr.t_s) < 1e-12
        t = tr.t_s[keep]
        v_ref = analytic.rlc_step_capacitor_voltage(t, V, RLC["r_ohm"], RLC["l_h"], RLC["c_f"])
        i_ref = analytic.rlc_step_current(ts, V, RLC["r_ohm"], RLC["l_h"], RLC["c_f"])
        errs_v.append(_rel(tr.v_node_v[keep][:, nodes], v_ref[:, None] * PHASE))
        errs_i.append(_rel(i, i_ref[:, None] * PHASE))
    for errs in (errs_v, errs_i):
        orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
        assert np.all((orders > 1.8) & (orders < 2.2)), (errs, orders)
