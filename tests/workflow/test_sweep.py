"""`rlspaace sweep`: grid x seeds into one HDF5 table, clear errors for bad paths and
values, and a sweep stopped halfway resumes without redoing finished points."""

from pathlib import Path

import pytest

from rlspaace import store
from rlspaace.studies import sweep as S
from rlspaace.errors import Interrupted, UserError
from rlspaace.scenario.load import load_scenario

CASE1 = Path(__file__).resolve().parents[2] / "scenarios" / "case1.yaml"


def test_bad_path_or_value_is_a_user_error_naming_it():
    base = load_scenario(CASE1)
    with pytest.raises(UserError, match="simulation.bogus"):
        S.point_scenario(base.source_text, "case1", "x", 1, {"simulation.bogus": 1.0})
    with pytest.raises(UserError, match="inverters.7"):
        S.point_scenario(base.source_text, "case1", "x", 1, {"inverters.7.rating_mva": 1.0})
    with pytest.raises(UserError, match="comm_interval_s"):
        S.point_scenario(base.source_text, "case1", "x", 1, {"simulation.comm_interval_s": -1.0})
    assert S.parse_param("simulation.comm_interval_s=1e-5,4e-4").values == (1e-5, 4e-4)


def test_sweep_interrupted_halfway_resumes_only_the_rest(tmp_path):
    base = load_scenario(CASE1)
    params = [S.parse_param("simulation.comm_interval_s=5e-5,1e-4")]
    seen = []

    def stop_after_first(info):
        seen.append((info["point"], info["seed"]))
        if len(seen) == 1:
            raise KeyboardInterrupt

    with pytest.raises(Interrupted, match="1 of 2 runs finished.*--resume"):
        S.sweep(base, params=params, out_dir=tmp_path, controllers=["baseline", "spaace"],
                progress=stop_after_first)
    half = store.read_sweep(tmp_path / "sweep.h5")
    assert half["finished"] == {(0, base.seed)}
    with pytest.raises(UserError, match="--resume"):
        S.sweep(base, params=params, out_dir=tmp_path, controllers=["baseline", "spaace"])
    res = S.sweep(base, params=params, out_dir=tmp_path, controllers=["baseline", "spaace"], resume=True,
                  progress=seen.append)
    assert res["skipped"] == 1 and [x["point"] for x in seen[1:]] == [1]
    full = store.read_sweep(tmp_path / "sweep.h5")
    assert full["finished"] == {(0, base.seed), (1, base.seed)}
    rows = full["rows"]
    # point x controller x event: 2 x 2 x 2 rows, each with its parameter value
    assert len(rows) == 8
    assert {r["param:simulation.comm_interval_s"] for r in rows} == {5e-5, 1e-4}
    assert "comm_interval_s: 5.0e-05" in full["point_texts"][0]
    # the comm interval changes SPAACE's response, not the baseline's
    peak = {(r["point"], r["controller"], r["event"]): r["peak_excursion_pct"] for r in rows}
    assert peak[(0, "spaace", "increase")] != peak[(1, "spaace", "increase")]
    assert Path(res["figure"]).stat().st_size > 0
