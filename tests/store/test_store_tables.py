"""One agent-table format: AgentTables -> /agents/<inverter>/<paradigm> -> AgentTables, exactly."""

import h5py
import numpy as np
import pytest
from store_helpers import ACTIONS, INVERTERS, N_DE, N_E, curve, learn, metas, prov

from rlspaace import store
from rlspaace.rl.tables import AgentTables
from rlspaace.slots import PARADIGM_NAMES


def _successors(t: AgentTables) -> dict:
    return {
        (g, p, s, a): t.successors(g, p, s, a)
        for g in range(t.n_agents)
        for p in range(3)
        for s in range(t.n_states)
        for a in range(t.n_actions)
    }


def test_tables_come_back_exactly(training_h5, trained_tables):
    t0 = trained_tables
    assert t0.pool_used.min() > 100  # a pool shared by three paradigms, grown several times
    t1 = store.read_tables(training_h5, extra_capacity=16)
    for f in ("q", "n_sa", "r_sum"):
        a, b = getattr(t0, f), getattr(t1, f)
        assert a.dtype == b.dtype and np.array_equal(a, b), f
    succ0, succ1 = _successors(t0), _successors(t1)
    assert succ0 == succ1 and sum(len(v) for v in succ0.values()) == t0.pool_used.sum()
    np.testing.assert_array_equal(t1.pool_used, t0.pool_used)
    used = int(t0.pool_used.max())
    for f in ("head", "succ_state", "succ_count", "succ_next"):  # the very pool layout, not just its content
        a, b = getattr(t0, f), getattr(t1, f)
        np.testing.assert_array_equal(a[..., :used] if f != "head" else a, b[..., :used] if f != "head" else b)
    np.testing.assert_array_equal(t1.decision_matrices(), t0.decision_matrices())
    stored = {(d.inverter, d.paradigm): d for d in store.read_decision_matrices(training_h5)}
    for g, inv in enumerate(INVERTERS):
        for p, name in enumerate(PARADIGM_NAMES):
            d = stored[(inv, name)]
            assert d.matrix.shape == (N_E, N_DE) and d.e_range == (-0.3, 1.05)
            np.testing.assert_array_equal(d.matrix.ravel(), t0.decision_matrix(g, p))
            np.testing.assert_array_equal(d.actions_m, ACTIONS[name])
            assert (d.matrix.ravel()[:-3] >= 0).all() and (d.matrix.ravel()[-3:] == -1).all()


def test_reconstructed_tables_keep_learning_bit_for_bit(training_h5, trained_tables):
    t0 = trained_tables
    t1 = store.read_tables(training_h5, extra_capacity=16)
    assert t1.free_capacity() >= 16
    cap_read = t1.pool_capacity
    for k in range(6):  # the same further episodes on both; the reloaded pool has to grow
        for t in (t0, t1):
            t.ensure_capacity(400)
            learn(t, np.random.default_rng(100 + k), 400)
    assert t1.pool_used.max() > cap_read
    for f in ("q", "n_sa", "r_sum", "head", "pool_used"):
        assert np.array_equal(getattr(t0, f), getattr(t1, f)), f
    assert _successors(t0) == _successors(t1)


def test_records_carry_the_meta_and_file_holds_tables_once(training_h5):
    back = store.read_agent_metas(training_h5)
    assert back == metas()
    with h5py.File(training_h5, "r") as f:
        assert set(f) == {"agents", "hyperparameters", "training_curve"}  # no raw second copy
        assert set(f["agents"]) == set(INVERTERS)
        assert set(f["agents/IBR3"]) == set(PARADIGM_NAMES)
        assert f["agents/IBR3/disturbance/q"].shape == (N_E * N_DE, 7)
        assert f["agents/IBR3/increase/q"].shape == (N_E * N_DE, 5)
    rec = store.read_agent(training_h5, "IBR2", "decrease")
    assert rec.q.shape == (20, 5) and rec.transitions.pool_index is not None
    c = store.read_training_curve(training_h5)
    for k, v in curve().items():
        np.testing.assert_array_equal(c[k], v)


def test_records_refuse_what_they_cannot_store(tmp_path, trained_tables):
    t = trained_tables
    with pytest.raises(ValueError, match="missing"):
        store.agent_records(t, metas()[:-1])
    bad = [store.AgentMeta(**{**m.__dict__, "inverter": "a/b"}) if m.agent_index == 0 else m for m in metas()]
    with pytest.raises(ValueError, match="cannot name"):
        store.agent_records(t, bad)
    q = t.q.copy()
    t.q[1, 0, 3, 6] = -1.0  # beyond increase's 5 actions
    with pytest.raises(ValueError, match="beyond its 5 actions"):
        store.agent_records(t, metas())
    t.q[:] = q
    t.q[0, 2, 4, 1] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        store.write_training(
            tmp_path / "t.h5", provenance=prov(), hyperparameters={}, tables=t, agents=metas(), curve=curve()
        )
    assert not (tmp_path / "t.h5").exists()


def test_older_layout_is_refused_clearly(training_h5):
    with h5py.File(training_h5, "r+") as f:  # what format 1 lacked: the pool order
        f.attrs["format_version"] = 1
        f.attrs[store.DIGEST_ATTR] = store.attributes_digest(f)
    with pytest.raises(store.ResultFileError, match="older rlspaace .layout 1.*rlspaace train"):
        store.read_tables(training_h5)


def test_inconsistent_counts_are_a_read_error(training_h5):
    with h5py.File(training_h5, "r+") as f:
        v = f["agents/IBR2/increase/visits"]
        arr = v[()]
        arr[np.nonzero(arr)[0][0], np.nonzero(arr)[1][0]] += 1
        v[...] = arr
    with pytest.raises(store.ResultFileError, match="do not add up"):
        store.read_tables(training_h5)


def test_an_onset_state_is_stored_beside_the_grid_and_comes_back(tmp_path):
    """Tables with onset_state hold n_e * n_de + 1 states: the grid is the decision matrix, the
    onset's greedy action an attribute; read back exactly, and the metas say so (table_fit)."""
    import dataclasses

    from store_helpers import GAMMA

    from rlspaace.export.policy import read_policies
    from rlspaace.rl.model import backup, record_transition
    from rlspaace.sim.table_fit import mismatches

    t0 = AgentTables.allocate(len(INVERTERS), N_E * N_DE + 1, 7, pool_capacity=64)
    t0.ensure_capacity(400)
    learn(t0, np.random.default_rng(5), 300)
    onset, d = N_E * N_DE, PARADIGM_NAMES.index("disturbance")
    for a, s_next in ((2, 3), (2, 4), (5, t0.n_states)):  # the onset visited, terminal included
        record_transition(*t0.arrays()[1:8], 0, d, onset, a, s_next, -0.5)
        backup(*t0.arrays()[:7], 0, d, onset, a, 7, GAMMA)
    plain = metas()
    with_onset = [dataclasses.replace(m, onset_state=True) for m in plain]
    path = tmp_path / "training.h5"
    with pytest.raises(ValueError, match="onset state"):  # metas without it do not fit these tables
        store.write_training(path, provenance=prov(), hyperparameters={}, tables=t0, agents=plain, curve=curve())
    store.write_training(path, provenance=prov(), hyperparameters={}, tables=t0, agents=with_onset, curve=curve())
    t1 = store.read_tables(path)
    for f in ("q", "n_sa", "r_sum"):
        assert np.array_equal(getattr(t0, f), getattr(t1, f)), f
    assert _successors(t0) == _successors(t1)
    assert t1.decision_matrix(0, d)[onset] == t0.decision_matrix(0, d)[onset] >= 0
    stored = {(m.inverter, m.paradigm): m for m in store.read_decision_matrices(path)}
    assert stored[(INVERTERS[0], "disturbance")].matrix.shape == (N_E, N_DE)
    assert store.read_agent_metas(path) == with_onset
    assert any("onset state" in line for line in mismatches(with_onset, plain))
    with pytest.raises(store.ResultFileError, match="onset state"):
        read_policies(path)
