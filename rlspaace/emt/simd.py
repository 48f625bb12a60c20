"""The network step's 3 x 3 arithmetic in 4-wide vectors (numba intrinsics, AVX2 on x86-64).

numba's SLP vectorizer leaves the step's 3 x 3 products scalar (it cannot prove the arrays
disjoint), and the step is bound by its instruction count, not its latency. Here the
coupled branch update i = Y u + h, h' = Hv u + Hi i (branch_update), the uncoupled
elements' three scalar laws (rl_diag_update, c_diag_update) and the solve's block products
(sub_block, mul_block) are vectors over the three phases: with a block stored by columns
(Y[p, r] at column r, lane p, padded to 4), lane p computes ((Y[p, 0] u0 + Y[p, 1] u1) +
Y[p, 2] u2) + h_p, the very operations and order of the scalar sum, so every bit is the
scalar code's (no fused multiply-add: plain IEEE fmul / fadd). Each kernel is a plain
Python function computing the same sums (what runs under NUMBA_DISABLE_JIT) with an
overload that calls the intrinsic when compiled.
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


#: doubles per element in element_columns' layout
STRIDE = 48


def element_columns(y: np.ndarray, hv: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """[n, 4, 3, 4]: each element's blocks Y, Hv, Hi by columns (out[e, j, r, p] = Y / Hv / Hi
    [e, p, r]), then their diagonals (out[e, 3, j, p] = Y / Hv / Hi [e, p, p]), zero-padded
    to 4 lanes: element e's at STRIDE e of the flat array."""
    out = np.zeros((y.shape[0], 4, 3, 4))
    for j, m in enumerate((y, hv, hi)):
        out[:, j, :, :3] = np.transpose(m, (0, 2, 1))
        out[:, 3, j, :3] = np.diagonal(m, axis1=1, axis2=2)
    return out


def branch_update(cols, c, u0, u1, u2, h0, h1, h2):
    """(i0, i1, i2, g0, g1, g2) of one 3-phase branch at branch voltage u with history h:
    i = Y u + h, g = h' = Hv u + Hi i, from the element's blocks by columns in the flat
    array cols (element_columns): Y's column r at c + 4 r, Hv's at c + 12 + 4 r, Hi's at
    c + 24 + 4 r."""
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


def _ptr(context, builder, aryty, ary, idx):
    """Pointer to element idx (an integer of any width) of a 1-D array."""
    if idx.type.width < 64:
        idx = builder.zext(idx, _I64)
    return builder.gep(context.make_array(aryty)(context, builder, ary).data, [idx])


def _load3(builder, ptr):
    """<x0, x1, x2, 0> from three doubles at ptr."""
    v = ir.Constant(_V4, [0.0] * 4)
    for p in range(3):
        x = builder.load(builder.gep(ptr, [ir.Constant(_I64, p)]), typ=_F64)
        v = builder.insert_element(v, x, ir.Constant(_I32, p))
    return v


def _store3(builder, ptr, v):
    """Lanes 0-2 of v into three doubles at ptr."""
    for p in range(3):
        builder.store(builder.extract_element(v, ir.Constant(_I32, p)), builder.gep(ptr, [ir.Constant(_I64, p)]))


def _diag_codegen(rl):
    """IR of one uncoupled element (three scalar laws as lanes): RL (rl) or C."""

    def codegen(context, builder, signature, args):
        cols, c, v, a, b, grounded, e_src, e3, h, cur, rhs = args
        ty = signature.args
        c = builder.zext(c, _I64) if c.type.width < 64 else c
        dg = _ptr(context, builder, ty[0], cols, builder.add(c, ir.Constant(_I64, 36)))
        yd, hvd, hid = (builder.load(builder.gep(dg, [ir.Constant(_I64, 4 * j)]), typ=_V4, align=8) for j in range(3))
        va = _load3(builder, _ptr(context, builder, ty[2], v, a))
        pb = _ptr(context, builder, ty[2], v, b)
        vb = _load3(builder, pb)
        u = builder.select(grounded, va, builder.fsub(va, vb))  # grounded: v_a alone, as the scalar law
        if rl:
            u = builder.fadd(u, _load3(builder, _ptr(context, builder, ty[6], e_src, e3)))
        ph = _ptr(context, builder, ty[8], h, e3)
        hh = _load3(builder, ph)
        i = builder.fadd(builder.fmul(yd, u), hh)
        _store3(builder, _ptr(context, builder, ty[9], cur, e3), i)
        if rl:
            g = builder.fadd(builder.fmul(hvd, u), builder.fmul(hid, i))
        else:
            g = builder.fsub(hh, builder.fmul(ir.Constant(_V4, [2.0] * 4), i))
        _store3(builder, ph, g)
        pa = _ptr(context, builder, ty[10], rhs, a)
        _store3(builder, pa, builder.fsub(_load3(builder, pa), g))
        with builder.if_then(builder.not_(grounded)):
            pr = _ptr(context, builder, ty[10], rhs, b)
            _store3(builder, pr, builder.fadd(_load3(builder, pr), g))
        return context.get_dummy_value()

    return codegen


def _diag_signature(cols, c, v, a, b, grounded, e_src, e3, h, cur, rhs):
    return types.void(cols, c, v, a, b, grounded, e_src, e3, h, cur, rhs)


@intrinsic
def _rl_diag4(typingctx, cols, c, v, a, b, grounded, e_src, e3, h, cur, rhs):
    return _diag_signature(cols, c, v, a, b, grounded, e_src, e3, h, cur, rhs), _diag_codegen(True)


@intrinsic
def _c_diag4(typingctx, cols, c, v, a, b, grounded, e_src, e3, h, cur, rhs):
    return _diag_signature(cols, c, v, a, b, grounded, e_src, e3, h, cur, rhs), _diag_codegen(False)


def rl_diag_update(cols, c, v, a, b, grounded, e_src, e3, h, cur, rhs):
    """One uncoupled RL element (loads, sources, filter inductors), its three scalar laws as
    lanes: u = v_a - v_b + e_src (v_a + e_src if grounded), i = y u + h, h' = hv u + hi i,
    rhs_a -= h', rhs_b += h' (not if grounded); y, hv, hi the diagonals at c + 36, 40, 44."""
    for p in range(3):
        u = v[a + p] + e_src[e3 + p] if grounded else v[a + p] - v[b + p] + e_src[e3 + p]
        i = cols[c + 36 + p] * u + h[e3 + p]
        cur[e3 + p] = i
        g = cols[c + 40 + p] * u + cols[c + 44 + p] * i
        h[e3 + p] = g
        rhs[a + p] -= g
        if not grounded:
            rhs[b + p] += g


def c_diag_update(cols, c, v, a, b, grounded, e_src, e3, h, cur, rhs):
    """One uncoupled C element as lanes: i = y u + h, h' = h - 2 i (e_src unused)."""
    for p in range(3):
        u = v[a + p] if grounded else v[a + p] - v[b + p]
        i = cols[c + 36 + p] * u + h[e3 + p]
        cur[e3 + p] = i
        g = h[e3 + p] - 2.0 * i
        h[e3 + p] = g
        rhs[a + p] -= g
        if not grounded:
            rhs[b + p] += g


@overload(rl_diag_update)
def _rl_diag_update_compiled(cols, c, v, a, b, grounded, e_src, e3, h, cur, rhs):
    def impl(cols, c, v, a, b, grounded, e_src, e3, h, cur, rhs):
        _rl_diag4(cols, c, v, a, b, grounded, e_src, e3, h, cur, rhs)

    return impl


@overload(c_diag_update)
def _c_diag_update_compiled(cols, c, v, a, b, grounded, e_src, e3, h, cur, rhs):
    def impl(cols, c, v, a, b, grounded, e_src, e3, h, cur, rhs):
        _c_diag4(cols, c, v, a, b, grounded, e_src, e3, h, cur, rhs)

    return impl


def _splat3(builder, s0, s1, s2):
    return [_splat(builder, x) for x in (s0, s1, s2)]


def _vec3(builder, s0, s1, s2):
    v = ir.Constant(_V4, [0.0] * 4)
    for p, x in enumerate((s0, s1, s2)):
        v = builder.insert_element(v, x, ir.Constant(_I32, p))
    return v


def _lanes3(context, builder, rettype, v):
    return context.make_tuple(builder, rettype, [builder.extract_element(v, ir.Constant(_I32, p)) for p in range(3)])


@intrinsic
def _sub_block4(typingctx, vals, c, s0, s1, s2, x0, x1, x2):
    sig = types.UniTuple(types.float64, 3)(vals, c, s0, s1, s2, x0, x1, x2)

    def codegen(context, builder, signature, args):
        vals_a, c, s0, s1, s2, x0, x1, x2 = args
        cols = _columns_at(builder, _ptr(context, builder, signature.args[0], vals_a, c), ir.Constant(_I64, 0), 0)
        m = _dot3(builder, cols, _splat3(builder, x0, x1, x2))
        return _lanes3(context, builder, signature.return_type, builder.fsub(_vec3(builder, s0, s1, s2), m))

    return sig, codegen


@intrinsic
def _mul_block4(typingctx, vals, c, x0, x1, x2):
    sig = types.UniTuple(types.float64, 3)(vals, c, x0, x1, x2)

    def codegen(context, builder, signature, args):
        vals_a, c, x0, x1, x2 = args
        cols = _columns_at(builder, _ptr(context, builder, signature.args[0], vals_a, c), ir.Constant(_I64, 0), 0)
        return _lanes3(context, builder, signature.return_type, _dot3(builder, cols, _splat3(builder, x0, x1, x2)))

    return sig, codegen


def sub_block(vals, c, s0, s1, s2, x0, x1, x2):
    """s - B x for the 3 x 3 block B by columns at c of the flat vals (column r at c + 4 r):
    lane p is s_p - ((B[p, 0] x0 + B[p, 1] x1) + B[p, 2] x2), the solve's scalar order."""
    s = (s0, s1, s2)
    return tuple(s[p] - (vals[c + p] * x0 + vals[c + 4 + p] * x1 + vals[c + 8 + p] * x2) for p in range(3))


def mul_block(vals, c, x0, x1, x2):
    """B x for the 3 x 3 block B by columns at c (lane p: (B[p, 0] x0 + B[p, 1] x1) + B[p, 2] x2)."""
    return tuple(vals[c + p] * x0 + vals[c + 4 + p] * x1 + vals[c + 8 + p] * x2 for p in range(3))


@overload(sub_block)
def _sub_block_compiled(vals, c, s0, s1, s2, x0, x1, x2):
    def impl(vals, c, s0, s1, s2, x0, x1, x2):
        return _sub_block4(vals, c, s0, s1, s2, x0, x1, x2)

    return impl


@overload(mul_block)
def _mul_block_compiled(vals, c, x0, x1, x2):
    def impl(vals, c, x0, x1, x2):
        return _mul_block4(vals, c, x0, x1, x2)

    return impl
