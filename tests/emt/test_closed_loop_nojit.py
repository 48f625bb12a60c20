"""The closed loop runs as plain Python under NUMBA_DISABLE_JIT=1 (namedtuple arguments,
chunks, delayed channel, new signals) and gives the compiled loop's numbers bit for bit."""

import os
import pathlib
import subprocess
import sys

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[2]

SCRIPT = r"""
import sys, numpy as np
from rlspaace.engine.simulate import SetpointEvent, Simulation
from tests.emt.test_closed_loop import T, small_plant
from tests.rows import row

def run():
    plant = small_plant()
    rows = np.array([row("spaace", comm_interval_s=T, delay_intervals=1, spaace_relative=True)])
    sim = Simulation(plant, [SetpointEvent(3e-4, "IBR", "i_d", 0.9)], record_interval_s=2e-5,
                     controllers=rows)
    tr = sim.run(1.5e-3, chunk_steps=37)
    return tr.inv, tr.v_node_v, sim.state.v

if __name__ == "__main__":
    inv, v, vs = run()
    np.savez(sys.argv[1], inv=inv, v=v, vs=vs)
"""


def test_closed_loop_without_jit_matches_jit(tmp_path):
    script = tmp_path / "loop_nojit_run.py"
    script.write_text(SCRIPT)
    out = tmp_path / "nojit.npz"
    env = dict(os.environ, NUMBA_DISABLE_JIT="1", PYTHONPATH=str(ROOT))
    subprocess.run([sys.executable, str(script), str(out)], env=env, check=True, timeout=600)
    nojit = np.load(out)
    sys.path.insert(0, str(tmp_path))
    try:
        import loop_nojit_run
    finally:
        sys.path.remove(str(tmp_path))
    inv, v, vs = loop_nojit_run.run()
    assert inv.shape[0] == 75 and np.ptp(inv[:, 0, 1]) > 0.1  # SPAACE acted on the step
    np.testing.assert_array_equal(nojit["inv"], inv)
    np.testing.assert_array_equal(nojit["v"], v)
    np.testing.assert_array_equal(nojit["vs"], vs)
