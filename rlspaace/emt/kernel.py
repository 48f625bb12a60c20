"""The EMT network step (numba): stamp, factorise on topology change, solve, update.

One step to t_n: source EMFs for t_n, right-hand side from the element histories, one
sparse forward/back substitution, element currents and new histories. Pure physics: the
closed loop around it (primary and supplementary control, events, recording) is
rlspaace.engine.loop.

All arrays come from `rlspaace.emt.plant`; node index `n_nodes` is ground (held at 0 V).
"""

from __future__ import annotations

import math
from collections import namedtuple

import numpy as np
from numba import njit

from rlspaace.emt import inverter_control as ic
from rlspaace.emt.simd import STRIDE, branch_update, c_diag_update, rl_diag_update
from rlspaace.emt.sparse_lu import factor, solve

#: Static network arrays (see plant.py for shapes; cols = simd.element_columns(y, hv, hi), the
#: blocks by columns that the step reads). Element lists by update rule:
#: rl_full / rl_diag (simple RL, coupled or not, incl. sources: u = v_a - v_b + e_src),
#: c_full / c_diag (simple C), tr_el (transformers: u_p = K v on two node triples with
#: K's nonzeros within the Dyn1 pattern, see TRANSFORMER_PATTERN), gen_el (any other
#: incidence); G elements live only in the matrix.
Net = namedtuple(
    "Net",
    [
        "n_nodes",
        "nodes",
        "incidence",
        "y",
        "hv",
        "hi",
        "hb",
        "cols",
        "na",
        "nb",
        "rl_full",
        "rl_diag",
        "c_full",
        "c_diag",
        "tr_el",
        "gen_el",
        "g_on",
        "g_off",
        "group",
        "g_el",
        "g_fixed",
        "l_ptr",
        "l_col",
        "u_ptr",
        "u_col",
        "src_el",
        "src_amp",
        "src_phase",
        "src_emf",
        "emf_dt_s",
        "omega0",
    ],
)

#: Mutable simulation state. rhs holds -sum K^T h for the coming step.
State = namedtuple(
    "State",
    [
        "v",
        "i_el",
        "h_el",
        "e_src",
        "rhs",
        "group_closed",
        "g_work",
        "lu_work",
        "l_val",
        "u_val",
        "d_inv",
        "inv_st",
        "step",
    ],
)


#: The incidence entries (row, column) of a tr_el element that may be nonzero: u_p = sum of
#: K[p, r] v_r over its HV triple (columns 0-2) and LV triple (3-5), both contiguous. A Dyn1
#: transformer's K = [n (I - P) | -I] (P the cyclic shift), a YNyn0's [n I | -I] within it.
TRANSFORMER_PATTERN = ((0, 0), (0, 2), (0, 3), (1, 0), (1, 1), (1, 4), (2, 1), (2, 2), (2, 5))


@njit(cache=True, _nrt=True)  # allocates; called from the count-free loop (explicit, not inherited)
def stamp(net, st):
    """Nodal matrix for the present switch states (fixed part plus switchable G), factorised."""
    g = st.g_work
    g[:, :] = net.g_fixed
    n = net.n_nodes
    for q in range(net.g_el.shape[0]):
        e = net.g_el[q]
        grp = net.group[e]
        if grp < 0:
            continue
        ye = net.g_on[e] if st.group_closed[grp] else net.g_off[e]
        for r in range(6):
            nr = net.nodes[e, r]
            if nr >= n:
                continue
            for c in range(6):
                nc = net.nodes[e, c]
                if nc >= n:
                    continue
                acc = 0.0
                for p in range(3):
                    kp = net.incidence[e, p, r]
                    if kp == 0.0:
                        continue
                    for qq in range(3):
                        acc += kp * ye[p, qq] * net.incidence[e, qq, c]
                g[nr, nc] += acc
    return factor(g, net.l_ptr, net.l_col, st.l_val, net.u_ptr, net.u_col, st.u_val, st.d_inv, st.lu_work, 1e-14)


@njit(cache=True)
def rhs_from_history(net, st):
    """rhs = -sum K^T h over all elements with history (used once at initialisation)."""
    rhs = st.rhs
    rhs[:] = 0.0
    for lst in (net.rl_full, net.rl_diag, net.c_full, net.c_diag, net.tr_el, net.gen_el):
        for q in range(lst.shape[0]):
            e = lst[q]
            for r in range(6):
                acc = 0.0
                for p in range(3):
                    acc += net.incidence[e, p, r] * st.h_el[e, p]
                rhs[net.nodes[e, r]] -= acc


@njit(cache=True)
def backward_euler_history(net, st):
    """Histories for a backward-Euler half step from the present state (i, v).

    Critical damping adjustment: after a discontinuity (a switch, fault or load operation,
    or a start from rest) the trapezoidal rule turns any inconsistency of an algebraic
    node into a sustained two-step oscillation. Two backward-Euler steps of dt/2 damp it;
    they have the very same conductances as a trapezoidal step of dt (Y = (R + 2L/dt)^-1,
    2C/dt), so the factorised matrix is reused. RL: h = Y (2L/dt) i; C: h = -Y u.
    """
    v = st.v
    h = st.h_el
    for lst in (net.rl_full, net.rl_diag, net.tr_el, net.gen_el):
        for q in range(lst.shape[0]):
            e = lst[q]
            for p in range(3):
                acc = 0.0
                for r in range(3):
                    acc += net.hb[e, p, r] * st.i_el[e, r]
                h[e, p] = acc
    for lst in (net.c_full, net.c_diag):
        for q in range(lst.shape[0]):
            e = lst[q]
            a = net.na[e]
            b = net.nb[e]
            for p in range(3):
                acc = 0.0
                for r in range(3):
                    acc -= net.y[e, p, r] * (v[a + r] - v[b + r])
                h[e, p] = acc
    rhs_from_history(net, st)


@njit(cache=True, _nrt=True)  # called from the count-free loop, as stamp
def damped_step(net, st, t_s, dt_s):
    """One step to t_s as two backward-Euler half steps (then trapezoidal histories)."""
    backward_euler_history(net, st)
    network_step(net, st, t_s - 0.5 * dt_s)
    backward_euler_history(net, st)
    network_step(net, st, t_s)


#: steps of the grid EMF table (Net.src_emf): a training episode's (Case 1: 6,100), 196 KB
EMF_TABLE_STEPS = 8192


@njit(inline="always")
def _emf(t_s, omega0, amp, phase, e_src, e3):
    """A grid source's three phase EMFs at t_s from its phasor, into e_src[e3:e3 + 3]."""
    ph = omega0 * t_s + phase
    ca = amp * math.cos(ph)
    sa = amp * math.sin(ph)
    e_src[e3] = ca
    e_src[e3 + 1] = ca * ic.COS_120 + sa * ic.SIN_120  # cos(ph - 120)
    e_src[e3 + 2] = ca * ic.COS_120 - sa * ic.SIN_120  # cos(ph + 120)


@njit(cache=True)
def emf_table(omega0, amp, phase, dt_s, n_steps):
    """_emf of step 0 .. n_steps - 1 (t_s = step dt_s, as the engine's loop computes it), flat."""
    out = np.zeros(3 * n_steps)
    for step in range(n_steps):
        _emf(step * dt_s, omega0, amp, phase, out, 3 * step)
    return out


@njit(inline="always")
def _sources(t_s, step, omega0, src_el, src_amp, src_phase, src_emf, cols, nb, e_src, rhs):
    """Source EMFs at t_s (grid EMFs from their phasors; converter EMFs were set by control)
    and their Norton injections Y e_src into rhs. The first source's EMFs come from its
    table src_emf (the same numbers, kernel.emf_table) at steps 0 <= step < its length; a
    step < 0 (a damped half step) computes them."""
    for s in range(src_el.shape[0]):
        e = src_el[s]
        e3 = 3 * e
        ec = STRIDE * e
        amp = src_amp[s]
        if amp != 0.0:
            if s == 0 and step >= 0 and 3 * step < src_emf.shape[0]:
                k = 3 * step
                e_src[e3] = src_emf[k]
                e_src[e3 + 1] = src_emf[k + 1]
                e_src[e3 + 2] = src_emf[k + 2]
            else:
                _emf(t_s, omega0, amp, src_phase[s], e_src, e3)
        es0 = e_src[e3]
        es1 = e_src[e3 + 1]
        es2 = e_src[e3 + 2]
        b = nb[e]
        rhs[b] += cols[ec] * es0 + cols[ec + 4] * es1 + cols[ec + 8] * es2
        rhs[b + 1] += cols[ec + 1] * es0 + cols[ec + 5] * es1 + cols[ec + 9] * es2
        rhs[b + 2] += cols[ec + 2] * es0 + cols[ec + 6] * es1 + cols[ec + 10] * es2


@njit(inline="always")
def _branch(cols, h, cur, e3, ec, u0, u1, u2):
    """One 3-phase branch of a coupled element at branch voltage u: i = Y u + h into cur,
    h' = Hv u + Hi i into h; returns h' (the lines', transformers' and general elements' one
    update, each sum in one fixed order; 4-wide vectors over the phases, simd.branch_update,
    on the blocks by columns: cols, element e's at simd.STRIDE e)."""
    i0, i1, i2, g0, g1, g2 = branch_update(cols, ec, u0, u1, u2, h[e3], h[e3 + 1], h[e3 + 2])
    cur[e3] = i0
    cur[e3 + 1] = i1
    cur[e3 + 2] = i2
    h[e3] = g0
    h[e3 + 1] = g1
    h[e3 + 2] = g2
    return g0, g1, g2


@njit(inline="always")
def _rl_full(lst, na, nb, cols, v, e_src, h, cur, rhs):
    """Coupled RL (lines): i = Y u + h, h' = Hv u + Hi i, -K^T h' into rhs."""
    for q in range(lst.shape[0]):
        e = lst[q]
        e3 = 3 * e
        a = na[e]
        b = nb[e]
        u0 = v[a] - v[b] + e_src[e3]
        u1 = v[a + 1] - v[b + 1] + e_src[e3 + 1]
        u2 = v[a + 2] - v[b + 2] + e_src[e3 + 2]
        g0, g1, g2 = _branch(cols, h, cur, e3, STRIDE * e, u0, u1, u2)
        rhs[a] -= g0
        rhs[a + 1] -= g1
        rhs[a + 2] -= g2
        rhs[b] += g0
        rhs[b + 1] += g1
        rhs[b + 2] += g2


@njit(inline="always")
def _rl_diag(lst, gnd, na, nb, cols, v, e_src, h, cur, rhs):
    """Uncoupled RL (loads, sources, filter inductors): three scalar laws, as vector lanes."""
    for q in range(lst.shape[0]):
        e = lst[q]
        b = nb[e]
        # to ground: v[gnd] = 0 exactly, and the ground rows of rhs are never read
        rl_diag_update(cols, STRIDE * e, v, na[e], b, b == gnd, e_src, 3 * e, h, cur, rhs)


@njit(inline="always")
def _c_full(lst, na, nb, cols, v, h, cur, rhs):
    """Coupled shunt C: i = Y u + h, h' = -(Y u + i) = h - 2 i."""
    for q in range(lst.shape[0]):
        e = lst[q]
        e3 = 3 * e
        ec = STRIDE * e
        a = na[e]
        b = nb[e]
        u0 = v[a] - v[b]
        u1 = v[a + 1] - v[b + 1]
        u2 = v[a + 2] - v[b + 2]
        i0 = cols[ec] * u0 + cols[ec + 4] * u1 + cols[ec + 8] * u2 + h[e3]
        i1 = cols[ec + 1] * u0 + cols[ec + 5] * u1 + cols[ec + 9] * u2 + h[e3 + 1]
        i2 = cols[ec + 2] * u0 + cols[ec + 6] * u1 + cols[ec + 10] * u2 + h[e3 + 2]
        cur[e3] = i0
        cur[e3 + 1] = i1
        cur[e3 + 2] = i2
        g0 = h[e3] - 2.0 * i0
        g1 = h[e3 + 1] - 2.0 * i1
        g2 = h[e3 + 2] - 2.0 * i2
        h[e3] = g0
        h[e3 + 1] = g1
        h[e3 + 2] = g2
        rhs[a] -= g0
        rhs[a + 1] -= g1
        rhs[a + 2] -= g2
        rhs[b] += g0
        rhs[b + 1] += g1
        rhs[b + 2] += g2


@njit(inline="always")
def _c_diag(lst, gnd, na, nb, cols, v, e_src, h, cur, rhs):
    """Uncoupled shunt C: three scalar laws, as vector lanes (as in _rl_diag)."""
    for q in range(lst.shape[0]):
        e = lst[q]
        b = nb[e]
        c_diag_update(cols, STRIDE * e, v, na[e], b, b == gnd, e_src, 3 * e, h, cur, rhs)


@njit(inline="always")
def _general(lst, nodes, kk, cols, v, e_src, h, cur, rhs):
    """General incidence (Dyn transformers), RL law: u = K v + e_src."""
    for q in range(lst.shape[0]):
        e = lst[q]
        e3 = 3 * e
        e6 = 6 * e
        e18 = 18 * e
        u0 = e_src[e3]
        u1 = e_src[e3 + 1]
        u2 = e_src[e3 + 2]
        for r in range(6):
            vr = v[nodes[e6 + r]]
            u0 += kk[e18 + r] * vr
            u1 += kk[e18 + 6 + r] * vr
            u2 += kk[e18 + 12 + r] * vr
        g0, g1, g2 = _branch(cols, h, cur, e3, STRIDE * e, u0, u1, u2)
        for r in range(6):
            rhs[nodes[e6 + r]] -= kk[e18 + r] * g0 + kk[e18 + 6 + r] * g1 + kk[e18 + 12 + r] * g2


@njit(inline="always")
def _transformer(lst, na, nb, kk, cols, v, e_src, h, cur, rhs):
    """Transformers (TRANSFORMER_PATTERN): _general's arithmetic without its products with
    K's zeros. Each u_p and each node's K^T h' term sums the nonzero terms in _general's
    order; a skipped term is a signed zero, and adding one to a sum changes no bit (u starts
    at e_src, +0 or nonzero, and no sum of them is -0)."""
    for q in range(lst.shape[0]):
        e = lst[q]
        e3 = 3 * e
        e18 = 18 * e
        a = na[e]
        b = nb[e]
        va0 = v[a]
        va1 = v[a + 1]
        va2 = v[a + 2]
        u0 = e_src[e3] + kk[e18] * va0 + kk[e18 + 2] * va2 + kk[e18 + 3] * v[b]
        u1 = e_src[e3 + 1] + kk[e18 + 6] * va0 + kk[e18 + 7] * va1 + kk[e18 + 10] * v[b + 1]
        u2 = e_src[e3 + 2] + kk[e18 + 13] * va1 + kk[e18 + 14] * va2 + kk[e18 + 17] * v[b + 2]
        g0, g1, g2 = _branch(cols, h, cur, e3, STRIDE * e, u0, u1, u2)
        rhs[a] -= kk[e18] * g0 + kk[e18 + 6] * g1
        rhs[a + 1] -= kk[e18 + 7] * g1 + kk[e18 + 13] * g2
        rhs[a + 2] -= kk[e18 + 2] * g0 + kk[e18 + 14] * g2
        rhs[b] -= kk[e18 + 3] * g0
        rhs[b + 1] -= kk[e18 + 10] * g1
        rhs[b + 2] -= kk[e18 + 17] * g2


@njit(inline="always")
def flat(a):
    """A 1-D view of the C-contiguous array a (the step kernels index flat arrays)."""
    return a.reshape(a.size)


@njit(inline="always")
def step_inline(
    t_s,
    step,
    omega0,
    cols,
    na,
    nb,
    nodes,
    kk,
    src_el,
    src_amp,
    src_phase,
    src_emf,
    rl_full,
    rl_diag,
    c_full,
    c_diag,
    tr_el,
    gen_el,
    l_ptr,
    l_col,
    u_ptr,
    u_col,
    v,
    rhs,
    e_src,
    h,
    cur,
    l_val,
    u_val,
    d_inv,
):
    """network_step on the Net / State arrays themselves (same names, kk = incidence,
    h = h_el, cur = i_el), every multi-index array as its flat view (element e's blocks by
    columns and their diagonals at simd.STRIDE e in cols, its phases at 3 e, its nodes at
    6 e, its incidence at 18 e).

    Inlined into the engine's reference-count-free step loop (rlspaace.engine.loop._steps):
    as a call, pushing its 30 arrays (7 words each) cost ~7 % of a training step. The node
    count n is v's length less the three ground rows."""
    n = v.shape[0] - 3
    _sources(t_s, step, omega0, src_el, src_amp, src_phase, src_emf, cols, nb, e_src, rhs)
    solve(l_ptr, l_col, l_val, u_ptr, u_col, u_val, d_inv, rhs, v)  # leaves rhs[:n] = 0
    for k in range(n, n + 3):  # ground: held at 0 V, its rhs rows unused
        v[k] = 0.0
        rhs[k] = 0.0
    _rl_full(rl_full, na, nb, cols, v, e_src, h, cur, rhs)
    _rl_diag(rl_diag, n, na, nb, cols, v, e_src, h, cur, rhs)
    _c_full(c_full, na, nb, cols, v, h, cur, rhs)
    _c_diag(c_diag, n, na, nb, cols, v, e_src, h, cur, rhs)
    _transformer(tr_el, na, nb, kk, cols, v, e_src, h, cur, rhs)
    _general(gen_el, nodes, kk, cols, v, e_src, h, cur, rhs)


@njit(cache=True, _nrt=False)
def step_arrays(
    t_s,
    step,
    omega0,
    cols,
    na,
    nb,
    nodes,
    kk,
    src_el,
    src_amp,
    src_phase,
    src_emf,
    rl_full,
    rl_diag,
    c_full,
    c_diag,
    tr_el,
    gen_el,
    l_ptr,
    l_col,
    u_ptr,
    u_col,
    v,
    rhs,
    e_src,
    h,
    cur,
    l_val,
    u_val,
    d_inv,
):
    """step_inline as a call without numba's reference counting (_nrt=False; it allocates
    nothing): with it, each of its ~25 array arguments cost an atomic incref / decref pair
    per step."""
    step_inline(
        t_s,
        step,
        omega0,
        cols,
        na,
        nb,
        nodes,
        kk,
        src_el,
        src_amp,
        src_phase,
        src_emf,
        rl_full,
        rl_diag,
        c_full,
        c_diag,
        tr_el,
        gen_el,
        l_ptr,
        l_col,
        u_ptr,
        u_col,
        v,
        rhs,
        e_src,
        h,
        cur,
        l_val,
        u_val,
        d_inv,
    )


@njit(cache=True)
def network_step(net, st, t_s):
    """Advance the network one step to t_s: st.v, st.i_el, next st.h_el and st.rhs.

    Sources at t_s, one block forward/back substitution, then every element's current and
    next history by its update rule (uncoupled elements as three scalar laws).
    """
    step_arrays(
        t_s,
        -1,  # no step index: the grid EMF from its phasor (damped half steps)
        net.omega0,
        flat(net.cols),
        net.na,
        net.nb,
        flat(net.nodes),
        flat(net.incidence),
        net.src_el,
        net.src_amp,
        net.src_phase,
        net.src_emf,
        net.rl_full,
        net.rl_diag,
        net.c_full,
        net.c_diag,
        net.tr_el,
        net.gen_el,
        net.l_ptr,
        net.l_col,
        net.u_ptr,
        net.u_col,
        st.v,
        st.rhs,
        flat(st.e_src),
        flat(st.h_el),
        flat(st.i_el),
        flat(st.l_val),
        flat(st.u_val),
        flat(st.d_inv),
    )


@njit(cache=True)
def first_out_of_bound(x, bound):
    """Index of the first |x[k]| beyond bound[k] or NaN, -1 if none (divergence check)."""
    for k in range(x.shape[0]):
        if not (abs(x[k]) <= bound[k]):  # also catches NaN
            return k
    return -1
