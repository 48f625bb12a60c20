"""Engine defects found while validating, all four now fixed; each test guards its fix.
Numbers are measured at dt = 10 us."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from rlspaace.emt.assemble import assemble
from rlspaace.emt.plant import InverterControl, Plant, PlantInverter
from rlspaace.engine.simulate import Simulation
from rlspaace.network.cigre_mv_na import cigre_mv_na
from tests.emt._circuits import PassiveSimulation, dc_plant, run_sampled
from tests.emt.test_inverter_vs_ode import NET, SITE, ode_case
from tests.reference import analytic, inverter_ode

DT = 1e-5


# fixed: Simulation.reset() no longer reshapes new_state(n_inv) (failed for n_inv = 0)
def test_simulation_of_a_plant_without_inverters():
    plant, _, _ = dc_plant("rlc", 100.0, 2.0, 10e-3, 100e-6, DT)
    Simulation(plant, from_rest=True).run(0.001)


# fixed by the critical damping adjustment of the first step from rest (kernel.damped_step)
def test_rc_source_current_from_rest():
    v, r, c = 100.0, 10.0, 100e-6
    plant, src, _ = dc_plant("rc", v, r, 0.0, c, DT)
    ts = np.arange(1, 201) * DT
    i = run_sampled(PassiveSimulation(plant, from_rest=True), ts, src)
    i_ref = analytic.rc_step_current(ts, v, r, c)
    assert np.abs(i[:, 0] - i_ref).max() / (v / r) < 1e-4  # measured 1.0


# fixed by the critical damping adjustment of the first step from rest (kernel.damped_step)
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
    plant = Plant(assemble(NET, {"S4": True, "S1": True}, [site]), [PlantInverter(site, ctl)], DT, 60.0)
    tr = Simulation(plant, record_interval_s=1e-4).run(0.01)
    _, info = inverter_ode.steady_state(ode_case(site, ctl), 0.0, 0.0)
    assert abs(tr.signal("INV", "v_d")[-1] - info["v_dq"].real) < 1e-3
