"""Engine defects found while validating (xfail strict: each turns into an XPASS failure
once the engine is fixed, so the marker must then be removed). Not fixed here: the
tests' part of the tree is tests/ only. Numbers are measured at dt = 10 us."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from rlspaace.emt.plant import InverterControl, InverterSpec, Plant
from rlspaace.emt.simulate import Simulation
from rlspaace.network.assemble import assemble
from rlspaace.network.cigre_mv_na import cigre_mv_na
from tests.emt._circuits import PassiveSimulation, dc_plant, run_sampled
from tests.emt.test_inverter_vs_ode import NET, SITE, ode_case
from tests.reference import analytic, inverter_ode

DT = 1e-5


# fixed: Simulation.reset() no longer reshapes new_state(n_inv) (failed for n_inv = 0)
def test_simulation_of_a_plant_without_inverters():
    plant, _, _ = dc_plant("rlc", 100.0, 2.0, 10e-3, 100e-6, DT)
    Simulation(plant, from_rest=True).run(0.001)


@pytest.mark.xfail(strict=True, reason=(
    "rlspaace/emt/plant.py rest_state() sets i_0 = 0 and h_1 = Hv e_src for every R-L "
    "element; for an R-L element with L = 0 (a resistive source, legal per elements.py) the "
    "law is algebraic, i_0 = u_0/R, and since Hi = -1 the inconsistency never decays: the "
    "source current of a series RC from rest alternates 19.90, -0.20, 19.70, -0.39 A ... "
    "instead of 9.90, 9.80, 9.70 A. Setting i_0 = Y u_0 alone breaks KCL with the capacitor "
    "(i_C(0+) = V/R too): a consistent t = 0+ solve or critical damping adjustment is needed."))
def test_rc_source_current_from_rest():
    v, r, c = 100.0, 10.0, 100e-6
    plant, src, _ = dc_plant("rc", v, r, 0.0, c, DT)
    ts = np.arange(1, 201) * DT
    i = run_sampled(PassiveSimulation(plant, from_rest=True), ts, src)
    i_ref = analytic.rc_step_current(ts, v, r, c)
    assert np.abs(i[:, 0] - i_ref).max() / (v / r) < 1e-4  # measured 1.0


@pytest.mark.xfail(strict=True, reason=(
    "rlspaace/emt/plant.py:348-374 rest_state(): all node voltages are set to 0 at t = 0 "
    "while the source EMF is applied; nodes joined only by inductive branches and "
    "resistive switches (bus 0, the Dyn1 delta side, and grid.t) have an algebraic "
    "voltage (the inductive divider) that is not 0 at t = 0+, and the trapezoidal rule "
    "never damps the resulting two-step oscillation there: from rest on the CIGRE network "
    "bus 0 carries +-0.951 pu (of 93.9 kV) alternating every step, unchanged from 0.1 s to "
    "1 s, while its 60 Hz part is right to 2e-7 (test_cigre_steady_state). A consistent "
    "start (solve the t = 0+ network for the node voltages, or damp the first steps, e.g. "
    "critical damping adjustment) would remove it."))
def test_from_rest_no_numerical_oscillation_at_bus0():
    net = cigre_mv_na()
    plant = Plant(assemble(net, {"S4": True}, []), [], DT, 60.0)
    sim = PassiveSimulation(plant, from_rest=True, record_interval_s=DT)
    sim.run(0.5)
    tr = sim.run(0.51)
    v = tr.v_node_v[:, plant.bus_node_indices(0)]
    # two-step oscillation: half the second difference
    alt = np.abs(v[2:] - 2 * v[1:-1] + v[:-2]).max() / 4
    v_base = net.v_base_kv(0) * 1e3 * math.sqrt(2 / 3)
    assert alt / v_base < 1e-3


# fixed: assemble._turns_ratio gives Dyn1 inverter sites V_LV,phase / V_HV,line
def test_dyn1_inverter_site_no_load_voltage():
    site = dataclasses.replace(SITE, xfmr_connection="Dyn1")
    ctl = InverterControl(v_dc_kv=3.0)  # room for the wrong voltage, so the run starts
    plant = Plant(assemble(NET, {"S4": True, "S1": True}, [site]), [InverterSpec(site, ctl)], DT, 60.0)
    tr = Simulation(plant, record_interval_s=1e-4).run(0.01)
    _, info = inverter_ode.steady_state(ode_case(site, ctl), 0.0, 0.0)
    assert abs(tr.signal("INV", "v_d")[-1] - info["v_dq"].real) < 1e-3
