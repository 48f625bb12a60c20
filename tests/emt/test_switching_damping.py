"""Critical damping adjustment: a switching event leaves no trapezoidal two-step oscillation."""

from pathlib import Path

import numpy as np

from rlspaace.engine.simulate import Simulation
from rlspaace.scenario.load import load_scenario
from rlspaace.sim.runner import Runner

CASE4 = Path(__file__).resolve().parents[2] / "scenarios" / "case4.yaml"


def test_bolted_fault_voltage_has_no_step_to_step_alternation():
    """Case 4: 0.01 ohm three-phase fault at bus 5, whose cable capacitance must discharge
    at once. Undamped, the trapezoidal rule left the faulted voltage alternating every step
    (3.2, -1.4, 4.2, -0.95 V ...: 19 sign changes of the first difference in 20 steps);
    with the event step taken as two backward-Euler half steps only the network's own
    kHz ringing remains (measured 1 sign change in 20 steps)."""
    s = load_scenario(CASE4)
    run = s.evaluation_run()
    plant, _ = Runner(s).plant(run)
    tr = Simulation(plant, run.terms().actions, record_interval_s=1e-5).run(0.2505)
    v = tr.v_node_v[:, plant.bus_node_indices(5)[0]]
    after = v[tr.t_s >= 0.25][:21]
    sign_changes = int(np.count_nonzero(np.diff(np.sign(np.diff(after))) != 0))
    assert sign_changes <= 4
    assert np.abs(after).max() < 0.01 * np.abs(v[tr.t_s < 0.25]).max()  # the fault holds bus 5 near 0
