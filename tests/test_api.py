"""The public API: docs/api.md's example runs as written, and `import rlspaace` does no work."""

from __future__ import annotations

import json
import pathlib
import re
import subprocess
import sys

import numpy as np
import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]


def _example() -> str:
    text = (ROOT / "docs" / "api.md").read_text()
    return re.findall(r"```python\n(.*?)```", text, re.S)[0]


def test_the_documented_example_runs(monkeypatch):
    code = _example()
    assert "rlspaace.train(s, seed=3)" in code and "rlspaace.evaluate(s, tables)" in code  # the example
    monkeypatch.chdir(ROOT)  # its path is relative to the checkout
    ns: dict = {}
    exec(compile(code, "docs/api.md", "exec"), ns)
    s, trace, tables, rows = ns["s"], ns["trace"], ns["tables"], ns["rows"]
    assert s.name == "case1"
    assert np.all(np.isfinite(trace.signal("IBR1", "x"))) and trace.t_s[-1] > 0
    assert {r["controller"] for r in rows} == {"baseline", "spaace", "rl-spaace"}
    assert {r["event"] for r in rows} == {r["event"] for r in rows if r["controller"] == "rl-spaace"}
    assert tables.n_sa.sum() > 0  # trained (the determinism of a seed: tests/rl, tests/test_bitexact.py)


def test_simulate_refuses_what_it_cannot_run():
    import rlspaace
    from rlspaace.errors import UserError

    s = rlspaace.load_scenario(ROOT / "scenarios" / "case1.yaml")
    with pytest.raises(UserError, match="needs trained tables"):
        rlspaace.simulate(s, controller="rl_spaace")  # an old spelling is accepted, the tables are not there
    with pytest.raises(UserError, match="compare spaace-tuned"):
        rlspaace.simulate(s, controller="spaace-tuned")
    with pytest.raises(UserError, match="did you mean 'spaace'"):
        rlspaace.simulate(s, controller="spacae")


def test_import_rlspaace_does_no_work():
    """No environment variable set, no source hashed, no submodule loaded by `import rlspaace`."""
    code = (
        "import os, sys, json; before = dict(os.environ); import rlspaace; "
        "print(json.dumps({'env': sorted(set(os.environ.items()) ^ set(before.items())), "
        "'mods': sorted(m for m in sys.modules if m.startswith('rlspaace')), "
        "'numba': 'numba' in sys.modules, 'api': callable(rlspaace.train)}))"
    )
    env = {k: v for k, v in __import__("os").environ.items() if k != "NUMBA_CACHE_DIR"}
    out = json.loads(
        subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, env=env).stdout
    )
    assert out["env"] == [] and out["numba"] is False
    assert out["mods"] == ["rlspaace", "rlspaace.runtime"]
    assert out["api"] is True  # the names resolve on first use


def test_the_numba_cache_is_set_where_numba_first_compiles():
    code = (
        "import os; import rlspaace; assert 'NUMBA_CACHE_DIR' not in os.environ; "
        "import rlspaace.rl.model; from rlspaace import runtime; "
        "assert os.environ['NUMBA_CACHE_DIR'] == runtime.numba_cache_dir(), os.environ['NUMBA_CACHE_DIR']; "
        "import numba.core.config as c; assert c.CACHE_DIR == os.environ['NUMBA_CACHE_DIR']; print('ok')"
    )
    env = {k: v for k, v in __import__("os").environ.items() if k != "NUMBA_CACHE_DIR"}
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    assert r.returncode == 0 and r.stdout.strip() == "ok", r.stderr
