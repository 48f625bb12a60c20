"""par/st layout: slots are distinct, settings land where the kernels read them."""

import numpy as np
import pytest

from rlspaace.control import layout as L


def test_slots_are_distinct_and_in_range():
    p_slots = [v for k, v in vars(L).items() if k.startswith("P_") and k != "P_PARADIGM_BASE"]
    assert len(set(p_slots)) == len(p_slots) and max(p_slots) < L.P_PARADIGM_BASE
    st_slots = [v for k, v in vars(L).items() if k.startswith("ST_")]
    assert sorted(st_slots) == list(range(L.N_ST))


def test_make_par_defaults_follow_design():
    par = L.make_par("rl_spaace")
    assert par[L.P_KIND] == L.KIND_RL_SPAACE
    np.testing.assert_allclose(L.m_values(par, L.PARADIGM_INCREASE), [0, 0.2375, 0.475, 0.7125, 0.95])
    np.testing.assert_allclose(L.m_values(par, L.PARADIGM_DECREASE), np.linspace(0, 1.75, 5))
    np.testing.assert_allclose(L.m_values(par, L.PARADIGM_DISTURBANCE), np.linspace(-0.8, 0.8, 7))
    signs = [par[L.paradigm_slot(p, L.PB_SIGN)] for p in range(3)]
    assert signs == [-1, 1, 1]
    # default (never-visited) action is m = 0: index 0, 0 and 3
    assert [par[L.paradigm_slot(p, L.PB_DEFAULT_ACTION)] for p in range(3)] == [0, 0, 3]
    assert L.n_states(par) == 2500 and L.n_actions_max(par) == 7
    assert par[L.P_LAMBDA] == 0.1 and par[L.P_LIMIT_BAND] == 0.2


def test_make_par_rejects_bad_settings_with_reason():
    with pytest.raises(ValueError, match="valid:.*rl_spaace"):
        L.make_par("rl-spaace")
    with pytest.raises(ValueError, match="settle_band < trigger_band"):
        L.make_par(settle_band=0.1, trigger_band=0.05)
    with pytest.raises(ValueError, match="lo < hi"):
        L.make_par(e_range=((1, -1), (-1, 1), (-1, 1)))
    with pytest.raises(ValueError, match="m values"):
        L.make_par(m_values=((), (0.0,), (0.0,)))


def test_new_state_rows():
    st = L.new_state(3)
    assert st.shape == (3, L.N_ST)
    assert np.all(st[:, L.ST_STATE] == -1) and np.all(st[:, L.ST_PARADIGM] == L.PARADIGM_NONE)
