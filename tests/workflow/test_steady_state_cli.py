"""`rlspaace steady-state`: the start's operating point and its verdict, through the CLI."""

import json
from pathlib import Path

from typer.testing import CliRunner

from rlspaace.cli.commands import app

ROOT = Path(__file__).resolve().parents[2]
CASE1 = ROOT / "scenarios" / "case1.yaml"


def _moved(tmp_path, v_dc_kv: float) -> Path:
    """Case 1 with IBR1 at the feeder end (bus 14) absorbing 1 pu reactive current (current
    limit 2 pu: i_d 1 pu beside i_q -1 pu is beyond the default 1.2 pu, refused at validation)."""
    text = (
        CASE1.read_text()
        .replace(
            "  - name: IBR1                   # bus 1, 6 MVA\n",
            f"  - name: IBR1\n    bus: 14\n    v_dc_kv: {v_dc_kv}\n",
        )
        .replace("      i_q_pu: 0.0", "      i_q_pu: -1.0")
    )
    text = text.replace("      i_d_pu: 0.0", "      i_d_pu: 0.0\n      current_limit_pu: 2.0")
    p = tmp_path / "moved.yaml"
    p.write_text(text)
    return p


def test_feasible_start_json_lists_every_bus_and_inverter():
    r = CliRunner().invoke(app, ["steady-state", str(CASE1), "--json"])
    assert r.exit_code == 0, r.output
    d = json.loads(r.stdout)
    assert d["verdict"] == "ok" and len(d["buses"]) == 15 and d["inverters"][0]["name"] == "IBR1"


def test_pcc_out_of_band_is_warned_in_steady_state_and_in_train(tmp_path):
    p = _moved(tmp_path, 1.2)
    r = CliRunner().invoke(app, ["steady-state", str(p)])
    assert r.exit_code == 0 and "warning" in r.stdout.lower() and "1.1" in r.stdout
    r = CliRunner().invoke(app, ["simulate", str(p), "--results-dir", str(tmp_path)])
    assert r.exit_code == 0, r.output
    assert "warning" in r.stderr and "PCC" in r.stderr


def test_modulation_saturated_start_is_infeasible_and_runs_refuse_with_the_same_words(tmp_path):
    p = _moved(tmp_path, 1.0)
    r = CliRunner().invoke(app, ["steady-state", str(p), "--json"])
    assert r.exit_code == 0
    d = json.loads(r.stdout)
    assert d["verdict"] == "infeasible"
    (f,) = [f for f in d["findings"] if f["level"] == "infeasible"]
    r = CliRunner().invoke(app, ["train", str(p), "--results-dir", str(tmp_path), "--max-episodes", "2"])
    assert r.exit_code == 2 and "Traceback" not in r.output
    assert f["message"] in r.stderr
