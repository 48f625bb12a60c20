"""draw_below (decide()'s allocation-free epsilon draw) gives numba's rng.integers(0, n),
number for number and with the generator left in the same state."""

import numba
import numpy as np
import pytest

from rlspaace.rl.model import draw_below


@numba.njit
def _integers(rng, n, k):
    out = np.empty(k + 1, dtype=np.int64)
    for i in range(k):
        out[i] = rng.integers(0, n)
    out[k] = rng.integers(0, 1000)  # the generator's state afterwards
    return out


@numba.njit
def _draw_below(rng, n, k):
    out = np.empty(k + 1, dtype=np.int64)
    for i in range(k):
        out[i] = draw_below(rng, n)
    out[k] = rng.integers(0, 1000)
    return out


@pytest.mark.parametrize("n", [1, 2, 3, 5, 7, 100, 2**31, 2**32])
def test_draw_below_is_numbas_integers_draw(n):
    want = _integers(np.random.default_rng(n), n, 20000)
    got = _draw_below(np.random.default_rng(n), n, 20000)
    assert np.array_equal(got, want)
    assert got[:-1].min() >= 0 and got[:-1].max() < n


def test_draw_below_refuses_an_empty_range():
    @numba.njit
    def f(rng):
        return draw_below(rng, 0)

    with pytest.raises(ValueError, match="at least 1"):
        f(np.random.default_rng(0))
