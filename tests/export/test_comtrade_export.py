"""COMTRADE export read back by an independent reader (the `comtrade` package): every
channel equals the HDF5 samples in primary units within half a quantisation step, the
bases are the textbook ones, the trigger is the event instant."""

import math

import numpy as np
import pytest
from typer.testing import CliRunner

from rlspaace import store
from rlspaace.cli.commands import app
from rlspaace.scenario.load import load_scenario

comtrade = pytest.importorskip("comtrade")

from tests.export.conftest import CASE1  # noqa: E402


@pytest.mark.parametrize("revision,ascii_dat", [("1999", False), ("2013", True)])
def test_every_channel_reads_back_within_the_quantisation(results, tmp_path, revision, ascii_dat):
    args = [
        "export",
        str(results["simulation"]),
        "--format",
        "comtrade",
        "--run",
        "spaace",
        "--out",
        str(tmp_path),
        "--revision",
        revision,
    ] + (["--ascii"] if ascii_dat else [])
    out = CliRunner().invoke(app, args)
    assert out.exit_code == 0, out.output
    cfg = next(tmp_path.glob("*.cfg"))
    rec = comtrade.Comtrade(ignore_warnings=True)
    rec.load(str(cfg), str(cfg.with_suffix(".dat")))
    assert rec.rev_year == revision
    run = store.read_run(results["simulation"], "spaace")
    s = load_scenario(CASE1)
    inv = s.inverter("IBR1")
    i_base = math.sqrt(2.0) * inv.rating_mva * 1e6 / (math.sqrt(3.0) * inv.v_lv_kv * 1e3)  # peak phase A
    v_base = math.sqrt(2.0 / 3.0) * inv.v_lv_kv * 1e3  # peak phase V
    factor = {
        "i_d": i_base,
        "i_q": i_base,
        "i_abc_max": i_base,
        "x": i_base,
        "x_sp": i_base,
        "x_sp_issued": i_base,
        "x_ref": i_base,
        "error": i_base,
        "v_d": v_base,
        "v_q": v_base,
        "p": inv.rating_mva * 1e6,
        "q": inv.rating_mva * 1e6,
        "omega": 1.0,
        "m": 1.0,
        "sat": 1.0,
        "i_a": i_base,
        "i_b": i_base,
        "i_c": i_base,
    }
    ids = list(rec.analog_channel_ids)
    assert len(ids) == len(run.signals) == 24
    # the phase waveforms: MV bus voltages (V) and converter currents (A), instantaneous
    assert {"IBR1_v_pcc_a", "IBR1_v_pcc_b", "IBR1_v_pcc_c", "IBR1_i_a", "IBR1_i_b", "IBR1_i_c"} <= set(ids)
    cfg_lines = cfg.read_text().splitlines()
    np.testing.assert_allclose(np.asarray(rec.time) + run.time_s[0], run.time_s, atol=1e-9)
    for key, sig in run.signals.items():
        name = key.replace("/", "_")
        j = ids.index(name)
        a = float(cfg_lines[2 + j].split(",")[5])
        got = np.asarray(rec.analog[j])
        f = factor.get(key.split("/")[1])
        if f is None:  # v_pcc*, v_pcc_a..c: the MV bus base of bus 1 (12.47 kV)
            f = math.sqrt(2.0 / 3.0) * 12.47e3
        want = np.asarray(sig.data) * f
        # half a quantisation step, plus the reader's float32 arithmetic (a * sample + b in float32)
        tol = 0.5 * a + 4 * np.finfo(np.float32).eps * (np.max(np.abs(want)) + a)
        assert np.max(np.abs(got - want)) <= tol, name
    # the step to 1.0 pu reaches the primary current of the base
    i_d = np.asarray(rec.analog[ids.index("IBR1_x_sp")])
    assert i_d.max() == pytest.approx(i_base, rel=1e-4)
    assert rec.trigger_time == pytest.approx(0.2 - run.time_s[0], abs=1e-6)
    assert rec.frequency == 60.0


def test_missing_run_and_training_file_are_user_errors(results, tmp_path):
    r = CliRunner()
    out = r.invoke(app, ["export", str(results["simulation"]), "--format", "comtrade", "--run", "dqn"])
    assert out.exit_code == 2 and "has no run 'dqn'" in out.output
    out = r.invoke(app, ["export", str(results["training"]), "--format", "comtrade", "--out", str(tmp_path)])
    assert out.exit_code == 2 and "error:" in out.output
    out = r.invoke(app, ["export", str(results["simulation"]), "--format", "pdf"])
    assert out.exit_code == 2 and "unknown export format" in out.output
