"""SPAACE (eq. 4): predictor and switching rule on hand-computed samples, and via decide()."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as hs

from rlspaace import slots as L
from rlspaace.control.spaace import spaace_predict, spaace_setpoint
from rlspaace.control.supplementary import decide
from rlspaace.rl.tables import AgentTables
from tests.rows import row


def twin_setpoint(x_sp, x, x_prev, T, t_pred, m, relative, x_min, x_max):
    x_hat = x + t_pred * (x - x_prev) / T
    lo, hi = (x_min, x_max)
    if relative:
        lo, hi = sorted((x_min * x_sp, x_max * x_sp))
    if x_hat < lo:
        return x_sp * (1 + m)
    if x_hat > hi:
        return x_sp * (1 - m)
    return x_sp


def test_predictor_hand_values():
    # slope 0.1 pu per 100 us = 1000 pu/s; 400 us ahead adds 0.4 pu
    assert spaace_predict(0.5, 0.4, 100e-6, 400e-6) == pytest.approx(0.9, abs=1e-12)
    assert spaace_predict(0.7, 0.7, 100e-6, 400e-6) == 0.7
    # falling response: predicts below the present value
    assert spaace_predict(1.0, 1.1, 100e-6, 200e-6) == pytest.approx(0.8, abs=1e-12)


@pytest.mark.parametrize(
    "x, x_prev, expected",
    [
        (0.5, 0.4, 1.0),  # x_hat 0.9 inside [0.8, 1.2]: unchanged
        (0.9, 0.8, 0.6),  # x_hat 1.3 > 1.2: x_sp (1 - m)
        (0.3, 0.3, 1.4),  # x_hat 0.3 < 0.8: x_sp (1 + m)
        (1.2, 1.2, 1.0),  # x_hat == x_max is not beyond it (strict inequality)
        (0.8, 0.8, 1.0),  # x_hat == x_min likewise
    ],
)
def test_switching_absolute(x, x_prev, expected):
    out = spaace_setpoint(1.0, x, x_prev, 100e-6, 400e-6, 0.4, False, 0.8, 1.2)
    assert out == pytest.approx(expected, abs=1e-12)


def test_switching_relative_to_setpoint():
    # x_sp 0.5: band [0.4, 0.6]; x_hat = 0.55 + 4 * 0.05 = 0.75 > 0.6
    assert spaace_setpoint(0.5, 0.55, 0.5, 100e-6, 400e-6, 0.4, True, 0.8, 1.2) == pytest.approx(0.3)
    # the same sample with absolute limits [0.8, 1.2] is below x_min
    assert spaace_setpoint(0.5, 0.55, 0.5, 100e-6, 400e-6, 0.4, False, 0.8, 1.2) == pytest.approx(0.7)
    # negative set point: band ordered as [-0.6, -0.4]
    assert spaace_setpoint(-0.5, -0.5, -0.5, 100e-6, 400e-6, 0.4, True, 0.8, 1.2) == -0.5


@settings(max_examples=200, deadline=None)
@given(
    x_sp=hs.floats(-2, 2),
    x=hs.floats(-2, 2),
    x_prev=hs.floats(-2, 2),
    t_pred=hs.floats(0, 1e-3),
    m=hs.floats(0, 1),
    relative=hs.booleans(),
)
def test_setpoint_matches_twin(x_sp, x, x_prev, t_pred, m, relative):
    args = (x_sp, x, x_prev, 100e-6, t_pred, m, relative, 0.8, 1.2)
    assert spaace_setpoint(*args) == twin_setpoint(*args)


def test_decide_spaace_uses_previous_measurement():
    par = row("spaace", comm_interval_s=100e-6, spaace_m=0.4, spaace_t_pred_s=400e-6)
    st = L.new_state()
    t = AgentTables.dummy()
    rng = np.random.default_rng(0)
    xs = [0.0, 0.5, 0.9, 1.0, 1.0, 0.3]
    out = [decide(par, st, *t.arrays(), 1.0, x, k * 1e-4, rng, False, 0.0) for k, x in enumerate(xs)]
    expected = [1.0]  # first call only stores x_prev
    for k in range(1, len(xs)):
        expected.append(twin_setpoint(1.0, xs[k], xs[k - 1], 100e-6, 400e-6, 0.4, False, 0.8, 1.2))
    assert out == pytest.approx(expected, abs=1e-12)
    # by hand: x_hat = 2.5, 2.5, 1.4, 1.0, -2.5 against [0.8, 1.2]
    assert expected[1:] == pytest.approx([0.6, 0.6, 0.6, 1.0, 1.4])
    assert st[L.ST_DECISIONS] == 4  # adjusted decisions


def test_baseline_passes_through():
    par = row("baseline")
    st = L.new_state()
    t = AgentTables.dummy()
    rng = np.random.default_rng(0)
    for k, (sp, x) in enumerate([(0.0, 0.0), (1.0, 0.0), (1.0, 1.7), (0.2, 0.9)]):
        assert decide(par, st, *t.arrays(), sp, x, k * 1e-4, rng, True, 0.3) == sp
