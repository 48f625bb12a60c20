"""HDF5 store: round trips, provenance, atomic replacement, the last-scenario pointer.

Agent tables, integrity, the safe reader, paths, locks: tests/store/."""

import hashlib
import math

import h5py
import numpy as np
import pytest

from rlspaace import store
from rlspaace.errors import UserError
from rlspaace.store import AgentRecord, RunRecord, Signal, SparseTransitions, provenance


def _prov(text="name: t\n", seed=7):
    return provenance.collect(
        scenario_text=text, seed=seed, command="rlspaace test", wall_time_start_s=100.0, wall_time_end_s=112.5
    )


def _run(name="rl-spaace/increase", n=50):
    t = np.arange(n) * 1e-4
    x = np.sin(t * 1e3)
    return RunRecord(
        name=name,
        time_s=t,
        signals={
            "IBR1/x": Signal(x, "pu", "measured i_d"),
            "IBR1/x_sp": Signal(np.ones(n), "pu"),
            "IBR1/x_sp_issued": Signal(np.full(n, 0.9), "pu"),
            "IBR1/error": Signal(1 - x, "pu"),
            "IBR1/action_index": Signal(np.arange(n) % 5, "1"),
        },
        attrs={"controller": "rl-spaace", "inverters": ["IBR1"], "t_event_s": 0.2},
    )


def _agent(paradigm="increase", n_e=5, n_de=4, n_a=3, seed=0):
    rng = np.random.default_rng(seed)
    n_s = n_e * n_de
    counts = {
        (int(s), int(a), int(s2)): int(c) for s, a, s2, c in rng.integers(0, [n_s, n_a, n_s, 9], size=(30, 4)) if c
    }
    return AgentRecord(
        inverter="IBR1",
        paradigm=paradigm,
        q=rng.normal(size=(n_s, n_a)),
        actions_m=np.linspace(0, 0.95, n_a),
        visits=rng.integers(0, 10, size=(n_s, n_a)),
        reward_sum=rng.normal(size=(n_s, n_a)),
        transitions=SparseTransitions.from_dict(counts),
        decision_matrix=rng.integers(-1, n_a, size=(n_e, n_de)),
        decision_history={"episode": np.arange(4), "n_changed": np.array([9, 3, 1, 0])},
        training_curve={"episode": np.arange(4), "return": rng.normal(size=4), "epsilon": np.linspace(0.3, 0.1, 4)},
        attrs={"converged": True},
    )


ROWS = [
    {
        "controller": "rl-spaace",
        "inverter": "IBR1",
        "event": "increase",
        "peak_excursion_pct": 12.0,
        "s_e": 8.19,
        "settling_time_s": 0.004,
        "limit_violation_count": 0,
    },
    {
        "controller": "baseline",
        "inverter": "IBR1",
        "event": "increase",
        "peak_excursion_pct": 65.7,
        "s_e": 9.01,
        "settling_time_s": float("nan"),
        "limit_violation_count": 2,
    },
]


def test_round_trip(tmp_path):
    path = tmp_path / "sub" / "training.h5"
    run, agent = _run(), _agent()
    store.save_results(
        path,
        provenance=_prov(),
        kind="training",
        runs=[run],
        agents=[agent],
        metrics=ROWS,
        hyperparameters={"gamma": 0.95, "actions": [0.0, 0.5]},
    )
    back = store.read_run(path, run.name)
    np.testing.assert_array_equal(back.time_s, run.time_s)
    assert set(back.signals) == set(run.signals)
    for k, sig in run.signals.items():
        np.testing.assert_array_equal(back.signals[k].data, sig.data)
        assert back.signals[k].units == sig.units
    assert back.signals["IBR1/x"].description == "measured i_d"
    assert back.attrs["controller"] == "rl-spaace"
    with h5py.File(path) as f:  # every dataset of a run carries units
        f["runs"].visititems(lambda k, o: isinstance(o, h5py.Dataset) and o.attrs["units"])
        assert f.attrs["kind"] == "training" and f["hyperparameters"].attrs["gamma"] == 0.95
    a = store.read_agent(path, "IBR1", "increase")
    for field in ("q", "actions_m", "visits", "reward_sum", "decision_matrix"):
        np.testing.assert_array_equal(getattr(a, field), getattr(agent, field))
    n_s = agent.q.shape[0]
    np.testing.assert_array_equal(a.transitions.to_dense(n_s, 3), agent.transitions.to_dense(n_s, 3))
    np.testing.assert_array_equal(a.decision_history["n_changed"], [9, 3, 1, 0])
    np.testing.assert_allclose(a.training_curve["epsilon"], agent.training_curve["epsilon"])
    assert a.attrs["converged"]
    assert store.list_agents(path) == [("IBR1", "increase")]
    assert store.list_runs(path) == ["rl-spaace"]  # groups nest on "/"
    rows = store.read_metrics(path)
    assert rows[0]["controller"] == "rl-spaace" and rows[0]["s_e"] == 8.19
    assert math.isnan(rows[1]["settling_time_s"]) and rows[1]["limit_violation_count"] == 2


def test_metric_units_are_the_metrics_own(tmp_path):
    """The metric table's units attribute names every column that has a unit, with the unit
    analysis.metrics gives it (one table, no copy in the store), and nothing else."""
    import json

    from rlspaace.analysis.metrics import FIELD_UNITS

    rows = [{"controller": "spaace", "paradigm": "increase", "overshoot_pct": 3.0, "s_e_per_s": 0.1, "reached": 1}]
    path = tmp_path / "m.h5"
    store.save_results(path, provenance=_prov(), kind="evaluation", metrics=rows)
    with h5py.File(path) as f:
        units = json.loads(f["metrics"].attrs["units"])
    assert units == {"overshoot_pct": "%", "s_e_per_s": "pu*sqrt(s)", "reached": "1"}
    assert all(FIELD_UNITS[k] == u for k, u in units.items())


def test_provenance_on_the_file(tmp_path):
    text = "name: t\nseed: 7\n"
    path = store.save_results(tmp_path / "p.h5", provenance=_prov(text), kind="evaluation")
    p = store.read_provenance(path)
    assert p["scenario_text"] == text
    assert p["scenario_sha256"] == hashlib.sha256(text.encode()).hexdigest()
    assert p["seed"] == 7 and p["command"] == "rlspaace test" and p["wall_time_s"] == 12.5
    for key in provenance.REQUIRED_ATTRS + ("numba_version", "git_commit", "format_version"):
        assert key in p
    assert p["numpy_version"] == np.__version__


def test_provenance_is_required(tmp_path):
    with pytest.raises(ValueError, match="provenance lacks"):
        store.save_results(tmp_path / "x.h5", provenance={"seed": 1}, kind="training")
    assert not (tmp_path / "x.h5").exists()


class Boom(Exception):
    pass


def test_exception_mid_write_leaves_old_file_untouched(tmp_path):
    path = tmp_path / "evaluation.h5"
    store.save_results(path, provenance=_prov(), kind="evaluation", runs=[_run()], metrics=ROWS)
    before = path.read_bytes()

    bad = _run("second")
    bad.signals["IBR1/x"] = Signal(np.zeros(3), "pu")  # wrong length: raises inside the write
    with pytest.raises(ValueError, match="samples"):
        store.save_results(path, provenance=_prov(), kind="evaluation", runs=[_run("first"), bad])
    assert path.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["evaluation.h5"]  # no temp file left

    with pytest.raises(Boom):
        with store.atomic_h5(path) as f:
            f.create_dataset("half", data=np.arange(10))
            raise Boom
    assert path.read_bytes() == before
    assert store.list_runs(path) == ["rl-spaace"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["evaluation.h5"]


def test_append_is_atomic_and_keeps_content(tmp_path):
    path = tmp_path / "e.h5"
    store.save_results(path, provenance=_prov(), kind="evaluation", runs=[_run("baseline")], metrics=ROWS[:1])
    store.append_results(path, runs=[_run("spaace")], agents=[_agent("decrease")], metrics=ROWS[1:])
    assert store.list_runs(path) == ["baseline", "spaace"]
    assert [r["controller"] for r in store.read_metrics(path)] == ["rl-spaace", "baseline"]
    before = path.read_bytes()
    bad = _agent("increase")
    bad.visits = np.zeros((2, 2))
    with pytest.raises(ValueError, match="visits"):
        store.append_results(path, runs=[_run("third")], agents=[bad])
    assert path.read_bytes() == before


def test_missing_file_is_a_user_error(tmp_path):
    with pytest.raises(UserError, match="no such result file"):
        store.read_metrics(tmp_path / "none.h5")
    (tmp_path / "junk.h5").write_text("not hdf5")
    with pytest.raises(UserError, match="not an HDF5 file"):
        store.read_provenance(tmp_path / "junk.h5")
    path = store.save_results(tmp_path / "a.h5", provenance=_prov(), kind="training")
    with pytest.raises(UserError, match="no trained agent"):
        store.read_agent(path, "IBR2", "increase")


def test_last_scenario_pointer(tmp_path):
    with pytest.raises(UserError, match="rlspaace train"):
        store.read_last_scenario(tmp_path)
    scen = tmp_path / "case1.yaml"
    scen.write_text("x")
    with pytest.raises(UserError, match="no such result file"):  # the pointer names complete files only
        store.write_last_scenario(
            tmp_path,
            scenario_path=scen,
            scenario_name="case1",
            scenario_sha256="ab" * 32,
            results_file=store.training_file(tmp_path, "case1"),
        )
    assert not (tmp_path / store.LAST_SCENARIO_FILE).exists()
    store.save_results(store.training_file(tmp_path, "case1"), provenance=_prov(), kind="training")
    store.write_last_scenario(
        tmp_path,
        scenario_path=scen,
        scenario_name="case1",
        scenario_sha256="ab" * 32,
        results_file=store.training_file(tmp_path, "case1"),
    )
    last = store.read_last_scenario(tmp_path)
    assert last.scenario_path == str(scen.resolve()) and last.scenario_name == "case1"
    assert last.results_file.endswith("case1/training.h5")
    (tmp_path / store.LAST_SCENARIO_FILE).write_text("{broken")
    with pytest.raises(UserError, match="unreadable"):
        store.read_last_scenario(tmp_path)


def test_sparse_transitions_validation():
    with pytest.raises(ValueError):
        SparseTransitions([1, 2], [0], [1, 2], [1, 1])
    st = SparseTransitions.from_dict({(0, 1, 2): 3, (2, 0, 0): 1})
    dense = st.to_dense(3, 2)
    assert dense[0, 1, 2] == 3 and dense.sum() == 4
