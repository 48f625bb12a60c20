"""Discretisation edges and clipping against a searchsorted twin."""

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as hs

from rlspaace.rl.discretise import bin_index, state_index


def twin_bin(v, lo, hi, n):
    if math.isnan(v):
        return 0
    edges = np.linspace(lo, hi, n + 1)
    return int(np.clip(np.searchsorted(edges, v, side="right") - 1, 0, n - 1))


def test_edges_and_clipping_by_hand():
    # 25 bins over [-1, 1.5]: width 0.1
    assert bin_index(-1.0, -1.0, 1.5, 25) == 0
    assert bin_index(-5.0, -1.0, 1.5, 25) == 0  # clipped low
    assert bin_index(-0.95, -1.0, 1.5, 25) == 0
    assert bin_index(-0.85, -1.0, 1.5, 25) == 1
    assert bin_index(0.0, -1.0, 1.5, 25) == 10  # 1.0 / 0.1
    assert bin_index(1.4999999, -1.0, 1.5, 25) == 24
    assert bin_index(1.5, -1.0, 1.5, 25) == 24  # upper edge belongs to the last bin
    assert bin_index(1e9, -1.0, 1.5, 25) == 24
    assert bin_index(float("nan"), -1.0, 1.5, 25) == 0
    assert bin_index(float("inf"), -1.0, 1.5, 25) == 24
    assert bin_index(float("-inf"), -1.0, 1.5, 25) == 0


def test_state_index_layout():
    # s = ie * n_de + ide; corners of the grid
    assert state_index(-9, -9e9, -1, 1, -100, 100, 25, 100) == 0
    assert state_index(9, 9e9, -1, 1, -100, 100, 25, 100) == 2499
    assert state_index(9, -9e9, -1, 1, -100, 100, 25, 100) == 24 * 100
    assert state_index(-9, 0.5, -1, 1, -100, 100, 25, 100) == 50


@settings(max_examples=300, deadline=None)
@given(
    v=hs.floats(-10, 10, allow_nan=False),
    lo=hs.floats(-5, 0),
    width=hs.floats(0.01, 10),
    n=hs.integers(1, 120),
)
def test_bin_matches_twin_away_from_edges(v, lo, width, n):
    hi = lo + width
    edges = np.linspace(lo, hi, n + 1)
    # within rounding of an edge the two formulas may legitimately disagree by one bin
    if np.min(np.abs(edges[1:-1] - v), initial=np.inf) < 1e-9 * width:
        return
    assert bin_index(v, lo, hi, n) == twin_bin(v, lo, hi, n)
