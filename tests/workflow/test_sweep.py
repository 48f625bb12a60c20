"""`rlspaace sweep`: grid x seeds into one HDF5 table, clear errors for bad paths and
values, and a sweep stopped halfway resumes without redoing finished points."""

from pathlib import Path

import pytest
import yaml

from rlspaace import store
from rlspaace.errors import Interrupted, UserError
from rlspaace.scenario.load import load_scenario
from rlspaace.studies import sweep as S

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
        S.sweep(base, params=params, out_dir=tmp_path, controllers=["baseline", "spaace"], progress=stop_after_first)
    half = store.read_sweep(tmp_path / "sweep.h5")
    assert half["finished"] == {(0, base.seed)}
    with pytest.raises(UserError, match="--resume"):
        S.sweep(base, params=params, out_dir=tmp_path, controllers=["baseline", "spaace"])
    res = S.sweep(
        base, params=params, out_dir=tmp_path, controllers=["baseline", "spaace"], resume=True, progress=seen.append
    )
    assert res["skipped"] == 1 and res["kept"] == 0 and [x["point"] for x in seen[1:]] == [1]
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


# -- issue 21 -------------------------------------------------------------------------------------
def test_resume_with_changed_values_runs_the_new_points_and_keeps_the_old(tmp_path):
    # the probe: 1e-4,2e-4 then 1e-4,3e-4 --resume said "skipped 2" and 3e-4 never ran
    base = load_scenario(CASE1)
    S.sweep(
        base, params=[S.parse_param("simulation.comm_interval_s=5e-5,1e-4")], out_dir=tmp_path, controllers=["baseline"]
    )
    seen = []
    res = S.sweep(
        base,
        params=[S.parse_param("simulation.comm_interval_s=5e-5,2e-4")],
        out_dir=tmp_path,
        controllers=["baseline"],
        resume=True,
        progress=seen.append,
    )
    assert res["skipped"] == 1 and res["kept"] == 1 and [x["simulation.comm_interval_s"] for x in seen] == [2e-4]
    full = store.read_sweep(tmp_path / "sweep.h5")
    by_point = {}
    for r in full["rows"]:
        by_point.setdefault(int(r["point"]), set()).add(r["param:simulation.comm_interval_s"])
    assert sorted(v for vals in by_point.values() for v in vals) == [5e-5, 1e-4, 2e-4]
    assert all(len(v) == 1 for v in by_point.values())  # one value per point index
    for i, vals in by_point.items():  # each point's text is its own value's
        assert {yaml.safe_load(full["point_texts"][i])["simulation"]["comm_interval_s"]} == vals
    with pytest.raises(UserError, match="same parameters"):
        S.sweep(
            base,
            params=[S.parse_param("simulation.dt_s=1e-5")],
            out_dir=tmp_path,
            controllers=["baseline"],
            resume=True,
        )


def test_a_swept_seed_is_the_seed_of_the_point(tmp_path):
    base = load_scenario(CASE1)
    S.sweep(base, params=[S.parse_param("seed=1,2")], out_dir=tmp_path, controllers=["baseline"])
    full = store.read_sweep(tmp_path / "sweep.h5")
    seeds = {int(r["point"]): int(r["seed"]) for r in full["rows"]}
    assert {seeds[i]: float(r["param:seed"]) for i in seeds for r in full["rows"] if int(r["point"]) == i} == {
        1: 1.0,
        2: 2.0,
    }
    assert {i: "seed: 2" in t for i, t in full["point_texts"].items()} == {0: False, 1: True}
    with pytest.raises(UserError, match="seed"):
        S.point_seed(1, {"seed": -3}, 0)


def test_a_string_axis_is_plotted(tmp_path):
    base = load_scenario(CASE1)
    res = S.sweep(
        base,
        params=[S.parse_param("controllers.rl_spaace.limit_reference=setpoint,setpoint_or_step")],
        out_dir=tmp_path,
        controllers=["baseline"],
    )
    assert Path(res["figure"]).stat().st_size > 0


def test_an_unknown_metric_is_refused_before_any_run(tmp_path):
    base = load_scenario(CASE1)
    with pytest.raises(UserError, match="not a numeric metric"):
        S.sweep(
            base,
            params=[S.parse_param("simulation.comm_interval_s=1e-4")],
            out_dir=tmp_path,
            controllers=["baseline"],
            metric="peak_percent",
        )
    assert not (tmp_path / "sweep.h5").exists()


def test_a_sweep_on_2_workers_gives_the_rows_of_one_process(tmp_path):
    """`sweep --workers 2`: this process runs every second point beside one worker
    (parallel.task_pool); the rows and finished runs are those of one process."""
    pytest.importorskip("distributed")
    base = load_scenario(CASE1)
    params = [S.parse_param("simulation.comm_interval_s=5e-5,1e-4,2e-4")]
    got = {}
    for tag, workers in (("one", None), ("two", 2)):
        S.sweep(base, params=params, out_dir=tmp_path / tag, controllers=["baseline", "spaace"], workers=workers)
        got[tag] = store.read_sweep(tmp_path / tag / "sweep.h5")
    assert got["two"]["finished"] == got["one"]["finished"] == {(k, base.seed) for k in range(3)}
    key = lambda r: (r["point"], r["controller"], r["event"])  # noqa: E731
    one, two = (sorted(got[t]["rows"], key=key) for t in ("one", "two"))
    assert len(one) == 12 and [key(r) for r in one] == [key(r) for r in two]
    assert [r["peak_excursion_pct"] for r in one] == [r["peak_excursion_pct"] for r in two]
