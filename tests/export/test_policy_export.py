"""The C99 header compiled with the system compiler returns the Python policy's action on a
dense sweep of states (bin edges, beyond the ranges, inf, NaN); the JSON export validates
against its schema and holds the same matrices; the Python policy is the greedy policy of
the stored tables."""

import dataclasses
import hashlib
import json
import math
import shutil
import subprocess

import numpy as np
import pytest
from typer.testing import CliRunner

from rlspaace import store
from rlspaace.cli.commands import app
from rlspaace.export.policy import read_policies
from rlspaace.rl.model import decision_matrix


def _sweep(lo, hi, n):
    edges = lo + (hi - lo) * np.arange(n + 1) / n
    inner = np.linspace(lo - 0.3 * (hi - lo), hi + 0.3 * (hi - lo), 157)
    near = np.concatenate([np.nextafter(edges, -np.inf), edges, np.nextafter(edges, np.inf)])
    return np.concatenate([inner, near, [np.inf, -np.inf, np.nan, 0.0, 1e300, -1e300]])


def test_python_policy_is_the_greedy_policy_of_the_tables(results):
    pol = read_policies(results["training"])[0]
    t = store.read_tables(results["training"])
    for p, pp in enumerate(pol.paradigms):
        n_s, n_a = pp.matrix.size, len(pp.actions_m)
        dm = decision_matrix(t.q[0, p, :n_s, :n_a], t.n_sa[0, p, :n_s, :n_a] > 0)
        np.testing.assert_array_equal(dm, pp.matrix.reshape(-1))
    assert (pol.paradigms[0].matrix >= 0).sum() > 10  # 12 episodes visited states


@pytest.mark.skipif(shutil.which("gcc") is None, reason="no gcc on this machine")
def test_c_header_matches_the_python_policy_on_a_dense_sweep(results, tmp_path):
    out = CliRunner().invoke(app, ["export", str(results["training"]), "--format", "c", "--out", str(tmp_path)])
    assert out.exit_code == 0, out.output
    header = next(tmp_path.glob("*.h"))
    pol = read_policies(results["training"])[0]
    states = []
    for p, pp in enumerate(pol.paradigms):
        n_e, n_de = pp.matrix.shape
        es, ds = _sweep(*pp.e_range, n_e), _sweep(*pp.de_dt_range_per_s, n_de)
        rng = np.random.default_rng(p)
        for e in es:
            for d in rng.choice(ds, 12):
                states.append((p, e, d))
        for d in ds:
            for e in rng.choice(es, 6):
                states.append((p, e, d))
        states += [(p, pol.settle_band, 0.0), (p, -pol.settle_band, 0.0), (p, np.nextafter(pol.settle_band, 1), 0.0)]
    states += [(-1, 0.3, 0.0), (3, 0.3, 0.0)]
    src = tmp_path / "main.c"
    src.write_text(
        f'#include <stdio.h>\n#include <stdlib.h>\n#include "{header.name}"\n'
        "int main(void) { int p; char e[64], d[64];\n"
        '  while (scanf("%d %63s %63s", &p, e, d) == 3) {\n'
        "    double ev = strtod(e, NULL), dv = strtod(d, NULL);\n"
        '    printf("%d %.17g\\n", rlspaace_IBR1_action(p, ev, dv), rlspaace_IBR1_m(p, ev, dv)); }\n'
        "  return 0; }\n"
    )
    exe = tmp_path / "policy"
    subprocess.run(
        ["gcc", "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-pedantic", "-o", str(exe), str(src)],
        check=True,
        cwd=tmp_path,
        capture_output=True,
    )
    text = "\n".join(
        f"{p} {float(e).hex() if math.isfinite(e) else repr(float(e))} "
        f"{float(d).hex() if math.isfinite(d) else repr(float(d))}"
        for p, e, d in states
    )
    res = subprocess.run([str(exe)], input=text, capture_output=True, text=True, check=True).stdout.split("\n")
    assert len(states) > 5000
    for (p, e, d), line in zip(states, res):
        a, m = line.split()
        if p not in (0, 1, 2):
            assert int(a) == -1 and float(m) == 0.0
            continue
        want = pol.action_index(p, e, d)
        assert int(a) == want, (p, e, d)
        assert float(m) == pol.paradigms[p].actions_m[want]


@pytest.mark.skipif(shutil.which("gcc") is None, reason="no gcc on this machine")
@pytest.mark.parametrize("fn, ctype", [("action", "int"), ("m", "double")])
def test_c_header_builds_in_a_program_that_calls_one_function(results, tmp_path, fn, ctype):
    # a deployment calls one of the functions; an unused static one would fail -Werror
    out = CliRunner().invoke(app, ["export", str(results["training"]), "--format", "c", "--out", str(tmp_path)])
    assert out.exit_code == 0, out.output
    header = next(tmp_path.glob("*.h"))
    src = tmp_path / "one.c"
    src.write_text(
        f'#include "{header.name}"\nint main(void) {{ {ctype} r = rlspaace_IBR1_{fn}(0, 0.5, -3.0); return r < 0; }}\n'
    )
    res = subprocess.run(
        ["gcc", "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-pedantic", "-o", str(tmp_path / "one"), str(src)],
        cwd=tmp_path,
        capture_output=True,
        text=True,
    )
    assert res.returncode == 0, res.stderr


def test_exports_name_the_source_by_file_name_and_sha256(results, tmp_path):
    src = results["training"]
    digest = hashlib.sha256(src.read_bytes()).hexdigest()
    r = CliRunner()
    for fmt in ("c", "json"):
        out = r.invoke(app, ["export", str(src), "--format", fmt, "--out", str(tmp_path)])
        assert out.exit_code == 0, out.output
    text = next(tmp_path.glob("*.h")).read_text()
    assert f"training.h5 (sha256 {digest})" in text
    assert str(src.parent) not in text and str(tmp_path) not in text
    doc = json.loads((tmp_path / "case1_policy.json").read_text())
    assert doc["source"] == {"file": "training.h5", "sha256": digest}
    assert str(src.parent) not in json.dumps(doc)


def test_inverter_names_equal_after_sanitising_are_refused(results, tmp_path, monkeypatch):
    pol = read_policies(results["training"])[0]
    twins = [dataclasses.replace(pol, inverter="IBR-1"), dataclasses.replace(pol, inverter="IBR_1")]
    monkeypatch.setattr("rlspaace.export.policy.read_policies", lambda path: twins)
    out = CliRunner().invoke(app, ["export", str(results["training"]), "--format", "c", "--out", str(tmp_path)])
    assert out.exit_code == 2, out.output
    assert "IBR-1" in out.output and "IBR_1" in out.output and "Traceback" not in out.output
    assert not list(tmp_path.glob("*.h"))
    # distinct after sanitising: accepted
    monkeypatch.setattr(
        "rlspaace.export.policy.read_policies", lambda path: [twins[0], dataclasses.replace(pol, inverter="IBR2")]
    )
    out = CliRunner().invoke(app, ["export", str(results["training"]), "--format", "c", "--out", str(tmp_path)])
    assert out.exit_code == 0, out.output


def test_json_export_validates_and_holds_the_same_policy(results, tmp_path):
    jsonschema = pytest.importorskip("jsonschema")
    out = CliRunner().invoke(app, ["export", str(results["training"]), "--format", "json", "--out", str(tmp_path)])
    assert out.exit_code == 0, out.output
    doc = json.loads((tmp_path / "case1_policy.json").read_text())
    schema = json.loads((tmp_path / "rlspaace-policy.schema.json").read_text())
    jsonschema.validate(doc, schema)
    pol = read_policies(results["training"])[0]
    for pp, jp in zip(pol.paradigms, doc["policies"][0]["paradigms"]):
        np.testing.assert_array_equal(np.array(jp["decision_matrix"]), pp.matrix)
        assert jp["actions_m"] == list(pp.actions_m) and jp["default_action"] == pp.default_action
    bad = json.loads(json.dumps(doc))
    bad["policies"][0]["paradigms"][0]["decision_matrix"][0][0] = 99
    assert not jsonschema.Draft202012Validator(schema).is_valid(bad)
