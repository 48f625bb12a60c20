"""The coupled branch update in 4-wide vectors (numba intrinsic, AVX2 on x86-64).

numba's SLP vectorizer leaves the step's 3 x 3 products scalar (it cannot prove the arrays
disjoint), and the step is bound by its instruction count, not its latency. Here the
update i = Y u + h, h' = Hv u + Hi i of one element is written as vectors over the three
phases: with Y stored by columns (columns(): Y[e, p, r] at [e, 0, r, p], padded to 4), lane p computes
((Y[p, 0] u0 + Y[p, 1] u1) + Y[p, 2] u2) + h_p, the very operations and order of the
scalar sum, so every bit is the scalar code's (no fused multiply-add: plain IEEE fmul /
fadd). Under NUMBA_DISABLE_JIT the plain Python function computes the same sums.
"""

from __future__ import annotations

import numpy as np
from llvmlite import ir
from numba import types
from numba.extending import intrinsic, overload

_F64 = ir.DoubleType()
_V4 = ir.VectorType(_F64, 4)
_I32 = ir.IntType(32)
_I64 = ir.IntType(64)


def columns(*blocks: np.ndarray) -> np.ndarray:
    """[n, len(blocks), 3, 4]: each element's [3, 3] blocks by columns, zero-padded to 4
    (out[e, j, r, p] = blocks[j][e, p, r])."""
    out = np.zeros((blocks[0].shape[0], len(blocks), 3, 4))
    for j, m in enumerate(blocks):
        out[:, j, :, :3] = np.transpose(m, (0, 2, 1))
    return out


def branch_update(cols, c, u0, u1, u2, h0, h1, h2):
    """(i0, i1, i2, g0, g1, g2) of one 3-phase branch at branch voltage u with history h:
    i = Y u + h, g = h' = Hv u + Hi i, from the element's blocks by columns in the flat
    array cols (columns(y, hv, hi)): Y's column r at c + 4 r, Hv's at c + 12 + 4 r, Hi's
    at c + 24 + 4 r."""
    h = (h0, h1, h2)
    i = [cols[c + p] * u0 + cols[c + 4 + p] * u1 + cols[c + 8 + p] * u2 + h[p] for p in range(3)]
    g = [
        cols[c + 12 + p] * u0
        + cols[c + 16 + p] * u1
        + cols[c + 20 + p] * u2
        + cols[c + 24 + p] * i[0]
        + cols[c + 28 + p] * i[1]
        + cols[c + 32 + p] * i[2]
        for p in range(3)
    ]
    return i[0], i[1], i[2], g[0], g[1], g[2]


def _splat(builder, x, lane=None):
    """x broadcast to 4 lanes (a scalar, or lane `lane` of a vector)."""
    if lane is None:
        x = builder.insert_element(ir.Constant(_V4, ir.Undefined), x, ir.Constant(_I32, 0))
        lane = 0
    return builder.shuffle_vector(x, ir.Constant(_V4, ir.Undefined), ir.Constant(ir.VectorType(_I32, 4), [lane] * 4))


def _columns_at(builder, data, c, first):
    """Three 4-wide columns of a flat float64 array (data pointer) at c + first + 4 r."""
    return [
        builder.load(builder.gep(data, [builder.add(c, ir.Constant(_I64, first + 4 * r))]), typ=_V4, align=8)
        for r in range(3)
    ]


def _dot3(builder, cols, x):
    """((cols[0] x0 + cols[1] x1) + cols[2] x2), x broadcast vectors."""
    s = builder.fmul(cols[0], x[0])
    s = builder.fadd(s, builder.fmul(cols[1], x[1]))
    return builder.fadd(s, builder.fmul(cols[2], x[2]))


@intrinsic
def _branch4(typingctx, cols, c, u0, u1, u2, h0, h1, h2):
    sig = types.UniTuple(types.float64, 6)(cols, c, u0, u1, u2, h0, h1, h2)

    def codegen(context, builder, signature, args):
        cols_a, c, u0, u1, u2, h0, h1, h2 = args
        if c.type.width < 64:
            c = builder.zext(c, _I64) if not signature.args[1].signed else builder.sext(c, _I64)
        data = context.make_array(signature.args[0])(context, builder, cols_a).data
        y = _columns_at(builder, data, c, 0)
        hv = _columns_at(builder, data, c, 12)
        hi = _columns_at(builder, data, c, 24)
        u = [_splat(builder, x) for x in (u0, u1, u2)]
        h = ir.Constant(_V4, [0.0] * 4)
        for p, hp in enumerate((h0, h1, h2)):
            h = builder.insert_element(h, hp, ir.Constant(_I32, p))
        i = builder.fadd(_dot3(builder, y, u), h)
        g = builder.fadd(_dot3(builder, hv, u), builder.fmul(hi[0], _splat(builder, i, 0)))
        g = builder.fadd(g, builder.fmul(hi[1], _splat(builder, i, 1)))
        g = builder.fadd(g, builder.fmul(hi[2], _splat(builder, i, 2)))
        lanes = [builder.extract_element(v, ir.Constant(_I32, p)) for v in (i, g) for p in range(3)]
        return context.make_tuple(builder, signature.return_type, lanes)

    return sig, codegen


@overload(branch_update)
def _branch_update_compiled(cols, c, u0, u1, u2, h0, h1, h2):
    def impl(cols, c, u0, u1, u2, h0, h1, h2):
        return _branch4(cols, c, u0, u1, u2, h0, h1, h2)

    return impl
