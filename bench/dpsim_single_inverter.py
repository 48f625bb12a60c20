#!/usr/bin/env python
"""DPsim 1.4 reference for the `single-inverter` benchmark (issue 2, target (a)).

The same circuit as `rlspaace.studies.bench.single_inverter_plant`, built in DPsim's EMT domain:

    slack 12.47 kV --[source Z, 500 MVA, R/X 0.1]-- n1 --[1 km pi-line]-- n2 (PCC)
        n2: AvVoltageSourceInverterDQ (averaged GFL VSI, Rf-Lf-Cf-Rc filter,
            built-in 480 V / 12.47 kV step-up transformer), P_ref 0.5 MW, Q_ref 0
        n2: 0.5 MW resistive load (per-phase R to ground), switched in at t_final/2

dt 10 us, t_final 0.2 s (20,000 steps), all DPsim logging off. DPsim is started from a
single-phase SP power flow (`init_with_powerflow`), as DPsim's own examples do, with the
controller integrators set to their steady-state values, so the run starts close to rest.

Not identical to rlspaace (DPsim does not allow it): DPsim's control is PLL + outer P/Q PI +
inner grid-side current PI without voltage feed-forward or decoupling; its filter needs
Rc = 0.1 pu passive damping to be stable; its connection transformer has no resistance;
the pi-line is per-phase (no mutual coupling). The network size and the per-step work are
the same kind: 3-phase nodes, one averaged VSI with LC filter + transformer, one switch.

Timing: one warm-up build+run (also the cold start: from `import dpsimpy` to the end of
that run), then best of N fresh builds. For each, `sim.start()` (DPsim's initialisation:
MNA assembly, LU factorisation, task graph) is called first and timed separately, then
`sim.run()` is timed alone, so `us_per_step` is the step loop only (events, scheduler,
component pre/post steps, sparse solve) -- the number to set against rlspaace's kernel.

DPsim's default scheduler is sequential (one thread); the script reports the process CPU
time over the timed run divided by its wall time, so the thread use is measured, not assumed.

Prints ONE JSON object on stdout. Without dpsim installed it prints a `skipped` object
and exits 0. `pip install dpsim` (the optional `bench` extra) provides it.

    .venv/bin/python bench/dpsim_single_inverter.py [--repeats 3] [--t-final 0.2] [--check]
"""

from __future__ import annotations

import argparse
import cmath
import contextlib
import json
import math
import os
import sys
import tempfile
import time

NAME = "dpsim-single-inverter"

# ---- circuit data (SI), matching rlspaace.studies.bench.single_inverter_plant -------------------
F_HZ = 60.0
OMEGA = 2.0 * math.pi * F_HZ
V_MV = 12.47e3  # line-to-line RMS, slack and PCC
V_LV = 480.0  # inverter side of the step-up transformer
S_INV = 1.0e6  # inverter rating (VA)
P_INV = 0.5e6  # inverter active power set point (W), = i_d 0.5 pu in rlspaace
Q_INV = 0.0
P_LOAD = 0.5e6  # switched resistive load at the PCC (W at rated voltage)

# grid Thevenin impedance: 500 MVA short-circuit level, R/X = 0.1
SC_MVA, R_OVER_X = 500.0, 0.1
Z_SRC = V_MV**2 / (SC_MVA * 1e6)
X_SRC = Z_SRC / math.sqrt(1.0 + R_OVER_X**2)
R_SRC, L_SRC = R_OVER_X * X_SRC, X_SRC / OMEGA

# 1 km CIGRE MV cable, positive sequence (DPsim's PiLine takes per-phase matrices; the
# diagonal form used here has no phase coupling, see the report)
LINE_KM = 1.0
R_LINE = 0.501 * LINE_KM
L_LINE = 2.279e-3 * LINE_KM
C_LINE = 151.1749e-9 * LINE_KM

# inverter power stage, per unit on the inverter's LV base (rlspaace InverterSite defaults)
Z_LV = V_LV**2 / S_INV
LF = 0.08 * Z_LV / OMEGA
RF = 0.003 * Z_LV
CF = 0.074 / (Z_LV * OMEGA)
# DPsim's filter is vs-Rf-Lf-(Cf to ground)-Rc-transformer and its current loop regulates the
# grid-side current (through Rc) with no active damping; with a 1.16 kHz LCL resonance
# (< f_s/6) that loop is unstable unless the filter is passively damped. Rc = 0.1 pu is the
# damping that makes DPsim's model settle (0.001-0.05 pu diverge); it is not in rlspaace.
RC = 0.1 * Z_LV
# step-up transformer, 0.005 + j0.06 pu on 1 MVA, referred to the 12.47 kV side (DPsim's
# convention). DPsim's built-in connection transformer has no resistive losses in its
# dynamic model but uses the resistance in its initialisation, so passing R_TR only spoils
# the steady start; it is left out (0.005 pu, negligible for the timing)
Z_MV = V_MV**2 / S_INV
X_TR, R_TR = 0.06 * Z_MV, 0.005 * Z_MV
L_TR = X_TR / OMEGA

R_LOAD = V_MV**2 / P_LOAD  # per phase, star to ground

# controller (DPsim gains are SI on its power-invariant dq quantities, |v_dq| = V_LL)
KP_PLL, KI_PLL = 50.0 / V_LV, 2000.0 / V_LV  # rlspaace: 50 rad/s/pu, 2000 rad/s^2/pu
KP_P, KI_P = 5e-4, 5e-2  # outer P/Q loop (A per W, A per W s); DPsim only (see report)
KP_I, KI_I = 0.1 * Z_LV, 100.0 * Z_LV  # rlspaace current PI: 0.1 pu, 100 pu/s
OMEGA_CUT = OMEGA  # power-measurement filter cut-off (DPsim's parameter)


def controller_init(v_pcc_rms_ll: complex) -> dict:
    """Steady-state integrator values of DPsim's PowerControllerVSI for the power-flow
    voltage at the PCC, from the same phasor relations DPsim uses to initialise the
    inverter's virtual nodes (EMT_Ph3_AvVoltageSourceInverterDQ, balanced case).

    DPsim's current loop has no voltage feed-forward: v_s,dq = Kp_i (i_ref - i) + Ki_i gamma,
    i_ref,dq = Kp_p (P_ref - P) + Ki_p phi (q axis with the opposite sign convention), so in
    steady state phi = i_dq / Ki_p and gamma = v_s,dq / Ki_i.
    """
    j = 1j
    ratio = V_MV / V_LV
    v_hv = math.sqrt(2.0 / 3.0) * v_pcc_rms_ll  # peak phase-a phasor at the terminal
    i_hv = -(2.0 / 3.0 * complex(P_INV, Q_INV) / v_hv).conjugate()  # into the component
    v_lv = (v_hv - complex(0.0, OMEGA * L_TR) * i_hv) / ratio  # control (measurement) node
    i_lv = i_hv * ratio
    v_c = v_lv - i_lv * RC
    i_cf = v_c * j * OMEGA * CF
    v_f = v_c - (i_lv - i_cf) * j * OMEGA * LF
    v_s = v_f - (i_lv - i_cf) * RF
    rot = math.sqrt(1.5) * cmath.exp(-j * cmath.phase(v_lv))  # power-invariant dq, PLL-aligned
    i_dq = -i_lv * rot
    vs_dq = v_s * rot
    states = {
        "phi_d_init": i_dq.real / KI_P,
        "phi_q_init": i_dq.imag / KI_P,
        "gamma_d_init": vs_dq.real / KI_I,
        "gamma_q_init": vs_dq.imag / KI_I,
    }
    shift = cmath.exp(-2j * math.pi / 3.0)
    vs_abc = [(v_s * shift**k).real for k in range(3)]  # instantaneous at t = 0
    return states, vs_abc


def _topology(dpsimpy, nodes, slack, src, line, inv, ideal_slack: bool):
    """slack - [grid impedance] - line - inverter; the same wiring in the SP and EMT domains.
    With `ideal_slack` the grid impedance is left out and the line starts at the slack."""
    n0, n1, n2 = nodes
    if ideal_slack:
        n1 = n0
    slack.connect([n0])
    line.connect([n1, n2])
    inv.connect([n2])
    if ideal_slack:
        return dpsimpy.SystemTopology(F_HZ, [n0, n2], [slack, line, inv])
    src.connect([n0, n1])
    return dpsimpy.SystemTopology(F_HZ, [n0, n1, n2], [slack, src, line, inv])


def _powerflow(dpsimpy, ideal_slack: bool):
    """Single-phase SP power flow that DPsim uses to initialise the EMT model."""
    sp = dpsimpy.sp
    n0 = sp.SimNode("n0", dpsimpy.PhaseType.Single)
    n1 = sp.SimNode("n1", dpsimpy.PhaseType.Single)
    n2 = sp.SimNode("n2", dpsimpy.PhaseType.Single)
    slack = sp.ph1.NetworkInjection("slack", dpsimpy.LogLevel.off)
    slack.set_parameters(voltage_set_point=V_MV)
    slack.set_base_voltage(V_MV)
    slack.modify_power_flow_bus_type(dpsimpy.PowerflowBusType.VD)
    src = sp.ph1.PiLine("src_z", dpsimpy.LogLevel.off)
    src.set_parameters(R=R_SRC, L=L_SRC)
    src.set_base_voltage(V_MV)
    line = sp.ph1.PiLine("line", dpsimpy.LogLevel.off)
    line.set_parameters(R=R_LINE, L=L_LINE, C=C_LINE)
    line.set_base_voltage(V_MV)
    inv = sp.ph1.Load("inv_pq", dpsimpy.LogLevel.off)  # the inverter as a negative load
    inv.set_parameters(active_power=-P_INV, reactive_power=-Q_INV, nominal_voltage=V_MV)
    inv.modify_power_flow_bus_type(dpsimpy.PowerflowBusType.PQ)
    system = _topology(dpsimpy, (n0, n1, n2), slack, src, line, inv, ideal_slack)
    sim = dpsimpy.Simulation("pf", dpsimpy.LogLevel.off)
    sim.set_system(system)
    sim.set_time_step(1.0)
    sim.set_final_time(1.0)
    sim.set_domain(dpsimpy.Domain.SP)
    sim.set_solver(dpsimpy.Solver.NRP)
    sim.do_init_from_nodes_and_terminals(False)
    sim.run()
    return system


def build(dpsimpy, dt: float, t_final: float, ideal_slack: bool = False):
    """The EMT simulation, ready to start. Returns (sim, handles for checks)."""
    import numpy as np

    emt, ph3 = dpsimpy.emt, dpsimpy.emt.ph3
    off = dpsimpy.LogLevel.off
    three = dpsimpy.Math.single_phase_parameter_to_three_phase
    system_pf = _powerflow(dpsimpy, ideal_slack)

    gnd = emt.SimNode.gnd
    n0 = emt.SimNode("n0", dpsimpy.PhaseType.ABC)
    n1 = emt.SimNode("n1", dpsimpy.PhaseType.ABC)
    n2 = emt.SimNode("n2", dpsimpy.PhaseType.ABC)

    slack = ph3.NetworkInjection("slack", off)
    src = ph3.PiLine("src_z", off)  # series R-L, no shunt: the grid's Thevenin impedance
    src.set_parameters(series_resistance=three(R_SRC), series_inductance=three(L_SRC))
    line = ph3.PiLine("line", off)
    line.set_parameters(
        series_resistance=three(R_LINE), series_inductance=three(L_LINE), parallel_capacitance=three(C_LINE)
    )

    inv = ph3.AvVoltageSourceInverterDQ("inv", "inv", off, with_trafo=True)
    inv.set_parameters(sys_omega=OMEGA, sys_volt_nom=V_MV, p_ref=P_INV, q_ref=Q_INV)
    inv.set_controller_parameters(
        Kp_pll=KP_PLL,
        Ki_pll=KI_PLL,
        Kp_power_ctrl=KP_P,
        Ki_power_ctrl=KI_P,
        Kp_curr_ctrl=KP_I,
        Ki_curr_ctrl=KI_I,
        omega_cutoff=OMEGA_CUT,
    )
    inv.set_filter_parameters(Lf=LF, Cf=CF, Rf=RF, Rc=RC)
    inv.set_transformer_parameters(
        nom_voltage_end_1=V_MV,
        nom_voltage_end_2=V_LV,
        rated_power=S_INV,
        ratio_abs=V_MV / V_LV,
        ratio_phase=0.0,
        resistance=0.0,
        inductance=L_TR,
        omega=OMEGA,
    )
    inv.with_control(True)

    system = _topology(dpsimpy, (n0, n1, n2), slack, src, line, inv, ideal_slack)
    system.init_with_powerflow(system_pf, dpsimpy.Domain.EMT)
    # controller integrators at their steady-state values (DPsim's example leaves them at
    # zero, which starts the run with a large control transient)
    states, vs_abc = controller_init(system.node("n2").initial_single_voltage())
    inv.set_initial_state_values(p_init=P_INV, q_init=Q_INV, **states)
    # the source applies the previous step's reference, which is zero before the first
    # control step; give it the steady-state value instead of a one-step 0 V kick
    inv.attr("Vsref").set(np.array(vs_abc).reshape(3, 1))

    # the load: a three-phase switch to ground whose closed resistance is the load
    load = ph3.Switch("load", off)
    load.set_parameters(np.identity(3) * 1e9, np.identity(3) * R_LOAD)
    load.open()
    system.add_component(load)
    system.connect_component(load, [gnd, n2])

    sim = dpsimpy.Simulation("emt_single_inverter", off)
    sim.set_system(system)
    sim.set_domain(dpsimpy.Domain.EMT)
    sim.set_time_step(dt)
    sim.set_final_time(t_final)
    t_sw = round(0.5 * t_final / dt) * dt
    sim.add_event(dpsimpy.event.SwitchEvent3Ph(t_sw, load, True))
    return sim, {"inv": inv, "slack": slack}


def _state(h) -> dict:
    """End-of-run values, to check the run did what it should (not part of the timing).
    DPsim's Switch does not update its own i_intf, so the load shows up as the slack's
    current falling from the inverter's export (~33 A peak) to the line charging current."""
    ps = h["inv"].attr("powerctrl_states").get()
    v = [float(x[0]) for x in h["inv"].attr("v_intf").get()]
    i = [float(x[0]) for x in h["slack"].attr("i_intf").get()]
    amp = lambda x: math.sqrt(sum(y * y for y in x) / 1.5)  # peak of a balanced set
    return {
        "p_inv_mw": float(ps[0][0]) / 1e6,
        "q_inv_mvar": float(ps[1][0]) / 1e6,
        "v_pcc_kv_ll_rms": amp(v) * math.sqrt(1.5) / 1e3,
        "i_slack_a_peak": amp(i),
    }


@contextlib.contextmanager
def _stdout_to_stderr():
    """DPsim's C++ side prints (e.g. "Handle event time") on fd 1; keep stdout for the JSON."""
    sys.stdout.flush()
    saved = os.dup(1)
    os.dup2(2, 1)
    try:
        yield
    finally:
        sys.stdout.flush()
        os.dup2(saved, 1)
        os.close(saved)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dt", type=float, default=1e-5)
    ap.add_argument("--t-final", type=float, default=0.2)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument(
        "--ideal-slack", action="store_true", help="no grid Thevenin impedance (rlspaace's single-inverter has one)"
    )
    ap.add_argument("--check", action="store_true", help="add end-of-run state to the JSON")
    args = ap.parse_args(argv)

    t_import = time.perf_counter()
    try:
        import dpsimpy  # noqa: F401
    except ImportError:
        print(json.dumps({"name": NAME, "skipped": "dpsim not installed"}))
        return 0
    try:
        from importlib.metadata import version

        dpsim_version = version("dpsim")
    except Exception:  # pragma: no cover - version metadata missing
        dpsim_version = getattr(dpsimpy, "__version__", "unknown")

    n_steps = int(round(args.t_final / args.dt))
    with tempfile.TemporaryDirectory(prefix="dpsim_bench_") as log_dir:
        # DPsim writes its (empty, level off) log files under the log dir; keep them out of
        # the working tree
        dpsimpy.Logger.set_log_dir(log_dir)
        cwd = os.getcwd()
        os.chdir(log_dir)
        try:
            with _stdout_to_stderr():
                # warm-up = cold start: build + start + run, first time in this process
                sim, h = build(dpsimpy, args.dt, args.t_final, args.ideal_slack)
                sim.run()
                cold_start_s = time.perf_counter() - t_import
                check = _state(h) if args.check else None

                best_run = best_init = float("inf")
                cpu_ratio = None
                for _ in range(max(1, args.repeats)):
                    sim, h = build(dpsimpy, args.dt, args.t_final, args.ideal_slack)
                    t0 = time.perf_counter()
                    sim.start()  # DPsim initialisation (run() skips it once done)
                    t1 = time.perf_counter()
                    c1 = time.process_time()
                    sim.run()
                    t2 = time.perf_counter()
                    c2 = time.process_time()
                    best_init = min(best_init, t1 - t0)
                    if t2 - t1 < best_run:
                        best_run = t2 - t1
                        cpu_ratio = (c2 - c1) / (t2 - t1)
        finally:
            os.chdir(cwd)

    out = {
        "name": NAME,
        "us_per_step": best_run / n_steps * 1e6,
        "rtf": n_steps * args.dt / best_run,
        "cold_start_s": cold_start_s,
        "n_steps": n_steps,
        "dpsim_version": dpsim_version,
        "dt_s": args.dt,
        "init_s": best_init,
        "repeats": args.repeats,
        "cpu_per_wall": cpu_ratio,
        "scheduler": "sequential (DPsim default)",
        "grid_impedance": not args.ideal_slack,
    }
    if check is not None:
        out["check"] = check
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
