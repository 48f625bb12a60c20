"""The kernels run as plain Python under NUMBA_DISABLE_JIT=1 and give the same numbers."""

import os
import pathlib
import subprocess
import sys

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[2]

SCRIPT = r"""
import sys, numpy as np
from rlspaace import slots as L
from rlspaace.rl.tables import AgentTables
from rlspaace.rl.trainer import TrainerSettings, train
from tests.rl.toy import ZETA_60_PERCENT, ToyPlant, step_sampler
from tests.rows import row

def run():
    par = row("rl_spaace", comm_interval_s=1e-3, settle_count=10,
                     de_range_per_s=((-400.0, 400.0),) * 3)
    plant = ToyPlant(par=par[None], omega_rad_s=np.array([2 * np.pi * 50]),
                     zeta=np.array([ZETA_60_PERCENT]), n_decisions=120)
    t = AgentTables.allocate(1, L.n_states(par), 7, pool_capacity=256)
    train(t, plant.run_episode, step_sampler(0.0, 0.1, 1.1), 3,
          TrainerSettings(n_episodes=8, max_decisions_per_episode=150, patience=100, round_episodes=4), par=plant.par)
    st, x, u = plant.simulate(t, {"x_sp0": 0.0, "x_sp1": 1.0}, np.random.default_rng(0))
    return t.q, t.n_sa, x, u

if __name__ == "__main__":
    q, n, x, u = run()
    np.savez(sys.argv[1], q=q, n=n, x=x, u=u)
"""


def test_disable_jit_matches_jit(tmp_path):
    script = tmp_path / "nojit_run.py"
    script.write_text(SCRIPT)
    out = tmp_path / "nojit.npz"
    env = dict(os.environ, NUMBA_DISABLE_JIT="1", PYTHONPATH=str(ROOT))
    subprocess.run([sys.executable, str(script), str(out)], env=env, check=True, timeout=120)
    nojit = np.load(out)

    sys.path.insert(0, str(tmp_path))
    try:
        import nojit_run
    finally:
        sys.path.remove(str(tmp_path))
    q, n, x, u = nojit_run.run()
    assert n.sum() > 100  # something was learned
    # no fastmath: the compiled and the interpreted kernels do the same IEEE operations
    np.testing.assert_array_equal(nojit["n"], n)
    np.testing.assert_array_equal(nojit["q"], q)
    np.testing.assert_array_equal(nojit["x"], x)
    np.testing.assert_array_equal(nojit["u"], u)
