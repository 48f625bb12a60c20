"""The 4-wide branch update (rlspaace.emt.simd) gives the scalar sums bit for bit."""

import numba
import numpy as np

from rlspaace.emt.simd import branch_update, columns


@numba.njit
def _compiled(cols, c, u, h):
    return branch_update(cols, c, u[0], u[1], u[2], h[0], h[1], h[2])


def _scalar(y, hv, hi, u, h):
    """The scalar update as kernel._branch wrote it before (row by row, left to right)."""
    i = [y[p, 0] * u[0] + y[p, 1] * u[1] + y[p, 2] * u[2] + h[p] for p in range(3)]
    g = [
        hv[p, 0] * u[0] + hv[p, 1] * u[1] + hv[p, 2] * u[2] + hi[p, 0] * i[0] + hi[p, 1] * i[1] + hi[p, 2] * i[2]
        for p in range(3)
    ]
    return tuple(i + g)


def test_branch_update_is_the_scalar_update_bit_for_bit():
    rng = np.random.default_rng(3)
    n = 40
    y, hv, hi = (rng.normal(size=(n, 3, 3)) * 10.0 ** rng.integers(-6, 6, size=(n, 1, 1)) for _ in range(3))
    cols = columns(y, hv, hi).reshape(-1)
    for e in range(n):
        u = rng.normal(size=3) * 1e4
        h = rng.normal(size=3)
        want = _scalar(y[e], hv[e], hi[e], u, h)
        assert _compiled(cols, np.uint32(36 * e), u, h) == want
        assert branch_update(cols, 36 * e, *u, *h) == want  # the plain Python twin (NUMBA_DISABLE_JIT)
