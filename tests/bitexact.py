"""Bit-exactness fingerprint of the engine: sha256 of Case 1's traces and trained tables.

`python -m tests.bitexact write` stores the fingerprint of the present code in
tests/data/bitexact_case1.json; tests/test_bitexact.py recomputes it and compares. The
file was written by the code before the layering restructure (issue 9), so a match means
the restructure changed no bit of any result. The training entries (tables, curve_ret and
the rl-spaace trace) were rewritten when training moved to exact rounds (issue 11: episode
streams keyed by episode index, statistics merged per round) and again when the rounds
started planning on the learned model (issue 18, training.planning "converge"; 2026-12-18,
under PINNED_ENV); baseline and spaace entries are still the pre-restructure ones.

Bits depend on the machine through OpenBLAS, which picks its kernels by CPU at run time
(the steady-state solve and the element inverses go through LAPACK): on 2026-12-17 an AMD
EPYC gave other bits than the recorded Intel ones in 36 of 55 entries, and forcing other
OpenBLAS kernels on one machine changed the same 36. So the fingerprint is computed in a
fresh interpreter with PINNED_ENV: OpenBLAS's Nehalem kernels (SSE4.2, which any x86-64
of the last 15 years runs) and numba's generic x86-64 code. With those pins the
pre-restructure engine (2c5ee9d on 841d751) and this code gave identical baseline and
spaace entries on 2026-12-17, when the file was rewritten.

Only the twelve signals that existed then are hashed (signals added later widen the
record array without changing these), each as its own contiguous float64 column.
"""

from __future__ import annotations

import hashlib
import json
import os
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
DATA = Path(__file__).resolve().parent / "data" / "bitexact_case1.json"
SCENARIO = ROOT / "scenarios" / "case1.yaml"
#: the recorded signals of the pre-restructure engine, in their order
SIGNALS_V1 = ("x_sp", "x_sp_issued", "x", "i_d", "i_q", "v_d", "v_q", "p", "q", "omega", "m", "sat")
#: the environment of the fingerprint's interpreter: no CPU-dependent kernel choice
PINNED_ENV = {"OPENBLAS_CORETYPE": "Nehalem", "NUMBA_CPU_NAME": "generic"}
TABLE_FIELDS = ("q", "n_sa", "r_sum", "head", "succ_state", "succ_count", "succ_next", "pool_used")
N_EPISODES = 30
#: supervisory state slots when the file was recorded (rlspaace.slots ST_* 0..29)
N_ST_V1 = 30


def _sha(a: np.ndarray) -> str:
    a = np.ascontiguousarray(a)
    return hashlib.sha256(a.dtype.str.encode() + str(a.shape).encode() + a.tobytes()).hexdigest()


def _trace_hashes(trace) -> dict:
    out = {"t_s": _sha(trace.t_s), "v_node_v": _sha(trace.v_node_v)}
    for inv in trace.inverter_names:
        for name in SIGNALS_V1:
            out[f"{inv}/{name}"] = _sha(trace.signal(inv, name))
    return out


def compute() -> dict:
    """Fingerprint: traces of baseline, spaace, rl-spaace (30-episode tables) and the tables."""
    from rlspaace.engine.simulate import Simulation
    from rlspaace.rl.trainer import train
    from rlspaace.scenario.load import load_scenario
    from rlspaace.sim.build import controller_rows, new_tables, trainer_settings
    from rlspaace.sim.runner import Runner, TrainingEpisodes

    s = load_scenario(SCENARIO)
    episodes = TrainingEpisodes(s)
    tables = new_tables(s)
    settings = trainer_settings(s, N_EPISODES)
    result = train(tables, episodes.run_episode, episodes.sample, s.seed, settings, par=episodes.rows)
    out = {
        "episodes": int(result.episodes),
        "curve_ret": _sha(np.asarray(result.curve["ret"], dtype=np.float64)),
        "tables": {f: _sha(getattr(tables, f)) for f in TABLE_FIELDS},
    }
    run = s.evaluation_run()
    plant, _ = Runner(s).plant(run)
    for c in ("baseline", "spaace", "rl-spaace"):
        sim = Simulation(
            plant,
            run.terms().actions,
            record_interval_s=s.simulation.record_interval_effective_s,
            record_nodes=True,
            controllers=controller_rows(s, c),
            tables=tables if c == "rl-spaace" else None,
        )
        tr = sim.run(s.simulation.t_end_s)
        sim.finish()
        out[c] = _trace_hashes(tr)
        # the columns that existed then (later slots, e.g. ST_QUIET_RUN of issue 18, widen it)
        out[c]["sup_st"] = _sha(sim.sup_st[..., :N_ST_V1])
    return out


def compute_pinned() -> dict:
    """compute() in a fresh interpreter with PINNED_ENV (both are read when numpy and numba
    load, so they cannot be set in a running one)."""
    import os
    import subprocess

    env = {**os.environ, **PINNED_ENV}
    out = subprocess.run([sys.executable, "-m", "tests.bitexact"], cwd=ROOT, env=env, capture_output=True, text=True)
    if out.returncode != 0:
        raise RuntimeError(f"fingerprint interpreter failed:\n{out.stderr[-2000:]}")
    return json.loads(out.stdout)


if __name__ == "__main__":
    if any(os.environ.get(k) != v for k, v in PINNED_ENV.items()):
        sys.exit(f"run with {PINNED_ENV} set (tests.bitexact.compute_pinned does)")
    if sys.argv[1:] == ["write"]:
        DATA.write_text(json.dumps(compute(), indent=1, sort_keys=True) + "\n")
        print(f"wrote {DATA}")
    else:
        print(json.dumps(compute(), indent=1, sort_keys=True))
