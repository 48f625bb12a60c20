"""Block-sparse LU of the nodal conductance matrix (3 x 3 blocks: one bus, three phases).

The block pattern (which buses couple) is fixed for a run: switches and faults change
values, not structure (an open switch keeps its small off-conductance). So the ordering
and the fill pattern are computed once in Python, the numeric factorisation runs in
numba whenever the topology changes, and every time step does one block forward and one
block back substitution. G is symmetric positive definite for a passive network with a
path to ground, so no pivoting is needed; a vanishing pivot means a floating node and
is reported. 3 x 3 blocks keep the inner loops short, independent and free of indices.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from rlspaace.emt.simd import mul_block, sub_block


def minimum_degree_order(pattern: np.ndarray) -> np.ndarray:
    """Greedy minimum-degree elimination order of a symmetric boolean pattern."""
    n = pattern.shape[0]
    adj = [set(np.flatnonzero(pattern[i])) - {i} for i in range(n)]
    alive = set(range(n))
    order = []
    while alive:
        # ties broken by index so the order, and with it every bit of the result, is reproducible
        k = min(alive, key=lambda i: (len(adj[i]), i))
        nb = adj[k]
        for a in nb:
            adj[a] |= nb - {a}
            adj[a].discard(k)
        alive.remove(k)
        order.append(k)
    return np.array(order, dtype=np.int64)


@dataclass(frozen=True)
class LUPattern:
    """Row-compressed block patterns: strict-lower L blocks and strict-upper U blocks."""

    l_ptr: np.ndarray
    l_col: np.ndarray
    u_ptr: np.ndarray
    u_col: np.ndarray

    @property
    def n_blocks(self) -> int:
        return len(self.l_ptr) - 1

    @property
    def nnz(self) -> int:
        """Scalar nonzeros stored (off-diagonal blocks plus the inverted diagonal blocks)."""
        return 9 * (len(self.l_col) + len(self.u_col) + self.n_blocks)


def symbolic(block_pattern: np.ndarray) -> LUPattern:
    """Block fill pattern of LU without pivoting for an already ordered symmetric pattern."""
    n = block_pattern.shape[0]
    p = block_pattern.copy().astype(bool)
    for k in range(n):
        rows = np.flatnonzero(p[k + 1 :, k]) + k + 1
        cols = np.flatnonzero(p[k, k + 1 :]) + k + 1
        if len(rows) and len(cols):
            p[np.ix_(rows, cols)] = True
    l_ptr, l_col, u_ptr, u_col = [0], [], [0], []
    for i in range(n):
        l_col.extend(np.flatnonzero(p[i, :i]))
        u_col.extend(np.flatnonzero(p[i, i + 1 :]) + i + 1)
        l_ptr.append(len(l_col))
        u_ptr.append(len(u_col))
    as_i = lambda x: np.array(x, dtype=np.int64)  # noqa: E731
    return LUPattern(as_i(l_ptr), as_i(l_col), as_i(u_ptr), as_i(u_col))


@njit(cache=True)
def _inv3(a, out):
    """Inverse of a 3 x 3 matrix; returns the determinant (0: singular)."""
    c00 = a[1, 1] * a[2, 2] - a[1, 2] * a[2, 1]
    c01 = a[1, 2] * a[2, 0] - a[1, 0] * a[2, 2]
    c02 = a[1, 0] * a[2, 1] - a[1, 1] * a[2, 0]
    det = a[0, 0] * c00 + a[0, 1] * c01 + a[0, 2] * c02
    if det == 0.0:
        return 0.0
    r = 1.0 / det
    out[0, 0] = c00 * r
    out[1, 0] = c01 * r
    out[2, 0] = c02 * r
    out[0, 1] = (a[0, 2] * a[2, 1] - a[0, 1] * a[2, 2]) * r
    out[1, 1] = (a[0, 0] * a[2, 2] - a[0, 2] * a[2, 0]) * r
    out[2, 1] = (a[0, 1] * a[2, 0] - a[0, 0] * a[2, 1]) * r
    out[0, 2] = (a[0, 1] * a[1, 2] - a[0, 2] * a[1, 1]) * r
    out[1, 2] = (a[0, 2] * a[1, 0] - a[0, 0] * a[1, 2]) * r
    out[2, 2] = (a[0, 0] * a[1, 1] - a[0, 1] * a[1, 0]) * r
    return det


@njit(cache=True)
def factor(g, l_ptr, l_col, l_val, u_ptr, u_col, u_val, d_inv, work, pivot_tol):
    """Block LU of the ordered dense matrix `g` into the fixed block pattern.

    l_val (nL,3,4) = A_IK A_KK^-1, u_val (nU,3,4) = Schur-updated A_KJ, d_inv (nb,3,4) the
    inverted diagonal blocks, each block stored by columns and padded to 4 (l_val[q, r, p]
    = block[p, r]: simd's layout, which the solve reads as 4-wide columns). Returns -1 on
    success, else the scalar index of a node in the first block whose pivot block is
    singular: det <= (pivot_tol * max|g|)^3. (A small pivot by itself is no fault: a
    stiff switch next to a weak source leaves a
    small, accurate Schur complement.)
    """
    nb = d_inv.shape[0]
    work[:, :] = g
    gmax = 0.0
    for i in range(g.shape[0]):
        gmax = max(gmax, abs(g[i, i]))
    thresh = (pivot_tol * gmax) ** 3
    inv = np.empty((3, 3))
    lik = np.empty((3, 3))
    for kb in range(nb):
        k0 = 3 * kb
        akk = work[k0 : k0 + 3, k0 : k0 + 3]
        det = _inv3(akk, inv)
        if not (det > thresh):
            return k0
        d_inv[kb, :, :3] = inv.T
        for ib in range(kb + 1, nb):
            i0 = 3 * ib
            nz = False
            for a in range(3):
                for b in range(3):
                    if work[i0 + a, k0 + b] != 0.0:
                        nz = True
            if not nz:
                continue
            for a in range(3):
                for b in range(3):
                    s = 0.0
                    for c in range(3):
                        s += work[i0 + a, k0 + c] * inv[c, b]
                    lik[a, b] = s
            for a in range(3):
                for b in range(3):
                    work[i0 + a, k0 + b] = lik[a, b]
            for jb in range(kb + 1, nb):
                j0 = 3 * jb
                for a in range(3):
                    for b in range(3):
                        s = 0.0
                        for c in range(3):
                            s += lik[a, c] * work[k0 + c, j0 + b]
                        work[i0 + a, j0 + b] -= s
    for ib in range(nb):
        i0 = 3 * ib
        for q in range(l_ptr[ib], l_ptr[ib + 1]):
            j0 = 3 * l_col[q]
            l_val[q, :, :3] = work[i0 : i0 + 3, j0 : j0 + 3].T
        for q in range(u_ptr[ib], u_ptr[ib + 1]):
            j0 = 3 * u_col[q]
            u_val[q, :, :3] = work[i0 : i0 + 3, j0 : j0 + 3].T
    return -1


@njit(inline="always")
def solve(l_ptr, l_col, l_val, u_ptr, u_col, u_val, d_inv, b, x):
    """x = G^-1 b with the stored block factors (flat views of l_val, u_val, d_inv: block
    q by columns at 12 q); b is consumed (zero on return). Each block product is 4-wide
    vector lanes in the scalar sum's order (simd.sub_block, mul_block).

    The network step refills b from zero right after the solve: zeroing each block as it
    is read keeps those stores off the step's critical path (a separate zeroing pass
    after the solve cost ~10 % of a step)."""
    nb = d_inv.shape[0] // 12
    for ib in range(nb):
        i0 = 3 * ib
        s0 = b[i0]
        s1 = b[i0 + 1]
        s2 = b[i0 + 2]
        b[i0] = 0.0
        b[i0 + 1] = 0.0
        b[i0 + 2] = 0.0
        for q in range(l_ptr[ib], l_ptr[ib + 1]):
            j0 = 3 * l_col[q]
            s0, s1, s2 = sub_block(l_val, 12 * q, s0, s1, s2, x[j0], x[j0 + 1], x[j0 + 2])
        x[i0] = s0
        x[i0 + 1] = s1
        x[i0 + 2] = s2
    for kb in range(nb):
        # counted down through a uint32, which LLVM proves non-negative (a range(nb - 1,
        # -1, -1) index kept numba's negative-index fix-up on each of the block's accesses)
        ib = np.uint32(nb - 1 - kb)
        i0 = 3 * ib
        s0 = x[i0]
        s1 = x[i0 + 1]
        s2 = x[i0 + 2]
        for q in range(u_ptr[ib], u_ptr[ib + 1]):
            j0 = 3 * u_col[q]
            s0, s1, s2 = sub_block(u_val, 12 * q, s0, s1, s2, x[j0], x[j0 + 1], x[j0 + 2])
        x[i0], x[i0 + 1], x[i0 + 2] = mul_block(d_inv, 12 * ib, s0, s1, s2)
