"""par/st slots: distinct, settings land where the kernels read them, no hidden defaults."""

import numpy as np
import pytest

from rlspaace import slots as L
from tests.rows import row, schema_keywords


def test_slots_are_distinct_and_in_range():
    p_slots = [v for k, v in vars(L).items() if k.startswith("P_") and k != "P_PARADIGM_BASE"]
    assert len(set(p_slots)) == len(p_slots) and max(p_slots) < L.P_PARADIGM_BASE
    st_slots = [v for k, v in vars(L).items() if k.startswith("ST_")]
    assert sorted(st_slots) == list(range(L.N_ST))


def test_schema_defaults_follow_design():
    par = row("rl_spaace")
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
    assert par[L.P_GAMMA] == 0.99 and par[L.P_DELAY_INTERVALS] == 0


def test_make_par_has_no_defaults_for_settings():
    """Every RL-SPAACE / SPAACE setting must be given: the schema is the one source of defaults."""
    kw = schema_keywords()
    for name in kw:
        partial = {k: v for k, v in kw.items() if k != name}
        with pytest.raises(TypeError, match=name):
            L.make_par("rl_spaace", **partial)
    with pytest.raises(TypeError):
        L.make_par("rl_spaace", 1e-4, **{k: v for k, v in kw.items() if k != "comm_interval_s"})


def test_spaace_settings_needed_only_by_spaace():
    none = dict.fromkeys(L.SPAACE_KEYWORDS)
    assert row("baseline", **none)[L.P_SPAACE_M] == 0.0
    assert row("rl_spaace", **none)[L.P_KIND] == L.KIND_RL_SPAACE
    with pytest.raises(ValueError, match="SPAACE controller needs spaace_m"):
        row("spaace", **none)
    assert row("spaace", spaace_m=0.3)[L.P_SPAACE_M] == 0.3


def test_delay_intervals_slot_and_validation():
    assert row("baseline", delay_intervals=3)[L.P_DELAY_INTERVALS] == 3.0
    for bad in (-1, 1.5):
        with pytest.raises(ValueError, match="delay_intervals a whole number >= 0"):
            row("baseline", delay_intervals=bad)


def test_make_par_rejects_bad_settings_with_reason():
    with pytest.raises(ValueError, match="valid:.*rl_spaace"):
        row("rl-spaace")
    with pytest.raises(ValueError, match="settle_band < trigger_band"):
        row("baseline", settle_band=0.1, trigger_band=0.05)
    with pytest.raises(ValueError, match="lo < hi"):
        row("baseline", e_range=((1, -1), (-1, 1), (-1, 1)))
    with pytest.raises(ValueError, match="m values"):
        row("baseline", m_values=((), (0.0,), (0.0,)))


def test_new_state_rows():
    st = L.new_state(3)
    assert st.shape == (3, L.N_ST)
    assert np.all(st[:, L.ST_STATE] == -1) and np.all(st[:, L.ST_PARADIGM] == L.PARADIGM_NONE)
