"""docs/extending.md's worked examples run: the capacitor-bank event kind and the gentle-SPAACE
controller, each added by the edits the document describes to ONE module (made to a copy of
the module's text, in a fresh process) and then run through the ordinary paths; and the
new kernel kind, added by the document's edit list (one new file, three edits) to a copy of
the package, whose rows and compiled decide() then run."""

from __future__ import annotations

import json
import os
import pathlib
import re
import shutil
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parents[1]

SCRIPT = r"""
import importlib, json, sys, types
from pathlib import Path

root = Path(sys.argv[1])
event_block, controller_block = json.loads(Path(sys.argv[2]).read_text())


def patched(path, edits):
    text = path.read_text()
    for old, new in edits:
        assert text.count(old) == 1, (path, old)
        text = text.replace(old, new)
    return text


def install(name, path, text):
    mod = types.ModuleType(name)
    mod.__file__ = str(path)
    sys.modules[name] = mod
    exec(compile(text, str(path), "exec"), mod.__dict__)
    parent, _, leaf = name.rpartition(".")
    setattr(sys.modules[parent], leaf, mod)
    return mod


# the event kind: its model, then the union and EVENT_MODELS (docs/extending.md), in events.py only
import rlspaace.scenario.events as real
install(real.__name__, Path(real.__file__), patched(Path(real.__file__), [
    ("\nEvent = Annotated[", "\n" + event_block + "\n\nEvent = Annotated["),
    ("SetpointStep | SetpointRamp | LoadEnergisation | Fault,",
     "SetpointStep | SetpointRamp | LoadEnergisation | Fault | CapacitorSwitching,"),
    ('    "fault": Fault,\n}', '    "fault": Fault,\n    "capacitor_switching": CapacitorSwitching,\n}'),
]))
import rlspaace.scenario
from rlspaace.scenario import load, runs, schema, training
for m in (training, runs, schema, load, rlspaace.scenario):  # the modules that read the vocabulary
    importlib.reload(m)

# the controller: its row builder and entry, then REGISTRY (docs/extending.md), in controllers.py only
import rlspaace.sim
path = root / "rlspaace" / "sim" / "controllers.py"
install("rlspaace.sim.controllers", path, patched(path, [
    ("\n#: in display order", "\n" + controller_block + "\n\n#: in display order"),
    ("\n)\nCONTROLLERS: tuple", "\n    GENTLE_SPAACE,\n)\nCONTROLLERS: tuple"),
]))

import rlspaace
from rlspaace.errors import ScenarioError
from rlspaace.scenario import parse_scenario
from rlspaace.scenario.runs import Run
from rlspaace.sim.build import controller_rows
from rlspaace.sim.runner import Runner

text = (root / "scenarios" / "case3.yaml").read_text()
text = text.replace("  - {kind: load_energisation, label: load, t_s: 0.25, bus: 5, p_mw: 10.0}",
                    "  - {kind: capacitor_switching, label: bank, t_s: 0.25, bus: 5, q_mvar: 2.0}")
s = parse_scenario(text, "case3-bank.yaml")
out = {"kinds": sorted(rlspaace.scenario.events.EVENT_MODELS)}
rows = rlspaace.evaluate(s, controllers=("baseline", "spaace", "spaace-gentle"))
out["rows"] = [{k: r[k] for k in ("controller", "event", "paradigm", "peak_excursion_pct")} for r in rows]
try:
    parse_scenario(text.replace("t_s: 0.25, bus: 5, q_mvar", "t_s: 0.5, bus: 5, q_mvar"), "late.yaml")
except ScenarioError as exc:
    out["late"] = str(exc)
# a cached plant takes each run's bank (refresh): a second size on the cached plant equals a fresh plant
ev = s.events[0]
bigger = Run(s, (ev.model_copy(update={"q_mvar": 4.0}),), s.simulation.t_end_s)
rows_b = controller_rows(s, "baseline")
cached = Runner(s)
cached.run(s.evaluation_run(), rows_b)
a, _ = cached.run(bigger, rows_b)
b, _ = Runner(s).run(bigger, rows_b)
c, _ = Runner(s).run(s.evaluation_run(), rows_b)
out["refresh_same"] = bool((a.inv == b.inv).all())
out["sizes_differ"] = bool((a.inv != c.inv).any())
print(json.dumps(out))
"""


def _blocks() -> tuple[str, str]:
    text = (ROOT / "docs" / "extending.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", text, re.S)
    event = next(b for b in blocks if "class CapacitorSwitching(_ShuntEvent)" in b)
    controller = next(b for b in blocks if "GENTLE_SPAACE = Controller(" in b)
    return event, controller


def test_the_worked_event_kind_and_controller_run(tmp_path):
    blocks = tmp_path / "blocks.json"
    blocks.write_text(json.dumps(_blocks()))
    r = subprocess.run(
        [sys.executable, "-c", SCRIPT, str(ROOT), str(blocks)], capture_output=True, text=True, cwd=ROOT, timeout=600
    )
    assert r.returncode == 0, r.stderr[-3000:]
    out = json.loads(r.stdout.strip().splitlines()[-1])
    assert "capacitor_switching" in out["kinds"]
    by = {row["controller"]: row for row in out["rows"]}
    assert set(by) == {"baseline", "spaace", "spaace-gentle"}
    assert all(row["event"] == "bank" and row["paradigm"] == "disturbance" for row in out["rows"])
    assert by["baseline"]["peak_excursion_pct"] > 0.1  # the bank is a transient of IBR2's current
    assert by["spaace-gentle"]["peak_excursion_pct"] != by["spaace"]["peak_excursion_pct"]  # its own settings
    assert "t_s = 0.5" in out["late"] and "t_end_s" in out["late"]  # its time rule, from _Event
    assert out["refresh_same"] and out["sizes_differ"]


KIND_SCRIPT = r"""
import json, sys
from pathlib import Path

import numpy as np

copy, root = Path(sys.argv[1]), Path(sys.argv[2])
import rlspaace
from rlspaace.control.supplementary import decide
from rlspaace.rl.tables import AgentTables
from rlspaace.sim.build import controller_rows
from rlspaace.sim.controllers import CONTROLLERS, controller
from rlspaace.slots import ERR_NONE, KIND_BOOST, P_KIND, ST_ERROR, new_state

assert Path(rlspaace.__file__).is_relative_to(copy), rlspaace.__file__
s = rlspaace.load_scenario(root / "scenarios" / "case1.yaml")
rows = controller_rows(s, "boost")
k = [inv.name for inv in s.inverters].index(s.supervised_inverters[0].name)
tables = AgentTables.dummy().arrays()
st, rng = new_state(), np.random.default_rng(0)
decide(rows[k], st, *tables, 1.0, 0.2, 0.0, rng, False, 0.0)  # the first call only stores x_sp and x
out = [decide(rows[k], st, *tables, x_sp, x, 1e-4, rng, False, 0.0) for x_sp, x in ((1.0, 0.2), (0.5, 0.9))]
out = {"kind": float(rows[k][P_KIND]), "boost": KIND_BOOST, "out": out, "error": bool(st[ST_ERROR] != ERR_NONE)}
print(json.dumps({**out, "listed": "boost" in CONTROLLERS, "display": controller("boost").display_name}))
"""


def _kind_blocks() -> dict[str, str]:
    """The new-kernel-kind code blocks of docs/extending.md, by what they hold."""
    text = (ROOT / "docs" / "extending.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", text, re.S)

    def find(needle):
        (b,) = [b for b in blocks if needle in b]
        return "\n".join(line[3:] if line.startswith("   ") else line for line in b.splitlines()) + "\n"

    return {
        "kernel": find("def boost_setpoint"),
        "number": find("KIND_BOOST = 4"),
        "branch": find("elif kind == KIND_BOOST"),
        "entry": find("BOOST = Controller("),
    }


def _edit(path: pathlib.Path, old: str, new: str) -> None:
    text = path.read_text()
    assert text.count(old) == 1, (path, old)
    path.write_text(text.replace(old, new))


def test_a_new_kernel_kind_is_the_documented_edit_list(tmp_path):
    """The doc's list is complete: a copy of the package with one new file and the three
    edits builds the kind's rows through the registry and runs it in the compiled decide()."""
    from rlspaace.slots import KIND_NAMES

    assert "boost" not in KIND_NAMES  # the real tree has no such kind: the copy's edits add it
    b = _kind_blocks()
    pkg = tmp_path / "rlspaace"
    shutil.copytree(ROOT / "rlspaace", pkg, ignore=shutil.ignore_patterns("__pycache__"))
    (pkg / "control" / "boost.py").write_text(b["kernel"])
    _edit(pkg / "slots.py", "\n\n#: every kernel kind by name", "\n" + b["number"] + "\n#: every kernel kind by name")
    _edit(pkg / "slots.py", '"external": KIND_EXTERNAL}', '"external": KIND_EXTERNAL, "boost": KIND_BOOST}')
    sup = pkg / "control" / "supplementary.py"
    spaace_import = "from rlspaace.control.spaace import"
    _edit(sup, spaace_import, "from rlspaace.control.boost import boost_setpoint\n" + spaace_import)
    _edit(sup, "    KIND_BASELINE,\n", "    KIND_BASELINE,\n    KIND_BOOST,\n")
    unknown = "    else:\n        _set_error(st, ERR_BAD_KIND)"
    _edit(sup, unknown, b["branch"] + unknown)
    ctl = pkg / "sim" / "controllers.py"
    _edit(ctl, "\n#: in display order", "\n" + b["entry"] + "\n\n#: in display order")
    _edit(ctl, "\n)\nCONTROLLERS: tuple", "\n    BOOST,\n)\nCONTROLLERS: tuple")
    env = {**os.environ, "PYTHONPATH": str(tmp_path), "NUMBA_CACHE_DIR": str(tmp_path / "numba")}
    r = subprocess.run(
        [sys.executable, "-c", KIND_SCRIPT, str(tmp_path), str(ROOT)],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        env=env,
        timeout=600,
    )
    assert r.returncode == 0, r.stderr[-3000:]
    out = json.loads(r.stdout.strip().splitlines()[-1])
    assert out["listed"] and out["display"] == "pre-emphasis"
    assert out["kind"] == out["boost"] == 4
    assert out["out"] == [1.0 + 0.5 * (1.0 - 0.2), 0.5 + 0.5 * (0.5 - 0.9)] and not out["error"]
