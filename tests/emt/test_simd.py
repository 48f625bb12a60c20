"""The 4-wide branch update (rlspaace.emt.simd) gives the scalar sums bit for bit."""

import numba
import numpy as np

from rlspaace.emt.simd import (
    STRIDE,
    branch_update,
    c_diag_update,
    element_columns,
    mul_block,
    rl_diag_update,
    sub_block,
)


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
    cols = element_columns(y, hv, hi).reshape(-1)
    for e in range(n):
        u = rng.normal(size=3) * 1e4
        h = rng.normal(size=3)
        want = _scalar(y[e], hv[e], hi[e], u, h)
        assert _compiled(cols, np.uint32(STRIDE * e), u, h) == want
        assert branch_update(cols, STRIDE * e, *u, *h) == want  # the plain Python twin (NUMBA_DISABLE_JIT)


@numba.njit
def _diag_compiled(rl, cols, c, v, a, b, grounded, e_src, e3, h, cur, rhs):
    if rl:
        rl_diag_update(cols, c, v, a, b, grounded, e_src, e3, h, cur, rhs)
    else:
        c_diag_update(cols, c, v, a, b, grounded, e_src, e3, h, cur, rhs)


def test_diagonal_updates_are_the_scalar_laws_bit_for_bit():
    rng = np.random.default_rng(5)
    n_el, n_nodes = 12, 30
    y, hv, hi = (np.einsum("ep,pq->epq", rng.normal(size=(n_el, 3)), np.eye(3)) for _ in range(3))
    cols = element_columns(y, hv, hi).reshape(-1)
    for rl in (True, False):
        for e in range(n_el):
            a, b = 3 * int(rng.integers(0, 9)), 3 * int(rng.integers(0, 10))
            grounded = b == 27
            arrays = [rng.normal(size=n_nodes + 3), rng.normal(size=3 * n_el), rng.normal(size=3 * n_el)]
            arrays += [np.zeros(3 * n_el), rng.normal(size=n_nodes + 3)]
            want = [x.copy() for x in arrays]
            (rl_diag_update if rl else c_diag_update)(
                cols, STRIDE * e, want[0], a, b, grounded, *want[1:2], 3 * e, *want[2:]
            )
            got = [x.copy() for x in arrays]
            _diag_compiled(
                rl, cols, np.int64(STRIDE * e), got[0], np.uint32(a), np.uint32(b), grounded, got[1], 3 * e, *got[2:]
            )
            assert all(np.array_equal(g, w) for g, w in zip(got, want))


@numba.njit
def _blocks_compiled(vals, c, s, x):
    return sub_block(vals, c, s[0], s[1], s[2], x[0], x[1], x[2]), mul_block(vals, c, x[0], x[1], x[2])


def test_block_products_are_the_solves_scalar_sums_bit_for_bit():
    rng = np.random.default_rng(7)
    blocks = rng.normal(size=(20, 3, 3)) * 10.0 ** rng.integers(-8, 8, size=(20, 1, 1))
    vals = np.zeros((20, 3, 4))
    vals[:, :, :3] = np.transpose(blocks, (0, 2, 1))  # sparse_lu.factor's layout
    vals = vals.reshape(-1)
    for q in range(20):
        s, x = rng.normal(size=3), rng.normal(size=3) * 1e3
        m = blocks[q]
        want_sub = tuple(s[p] - (m[p, 0] * x[0] + m[p, 1] * x[1] + m[p, 2] * x[2]) for p in range(3))
        want_mul = tuple(m[p, 0] * x[0] + m[p, 1] * x[1] + m[p, 2] * x[2] for p in range(3))
        assert _blocks_compiled(vals, 12 * q, s, x) == (want_sub, want_mul)
        assert (sub_block(vals, 12 * q, *s, *x), mul_block(vals, 12 * q, *x)) == (want_sub, want_mul)
