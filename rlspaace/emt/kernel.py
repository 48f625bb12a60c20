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

from numba import njit

from rlspaace.emt import inverter_control as ic
from rlspaace.emt.sparse_lu import factor, solve

#: Static network arrays (see plant.py for shapes). Element lists by update rule:
#: rl_full / rl_diag (simple RL, coupled or not, incl. sources: u = v_a - v_b + e_src),
#: c_full / c_diag (simple C), gen_el (general incidence, e.g. Dyn1 transformers);
#: G elements live only in the matrix.
Net = namedtuple("Net", [
    "n_nodes", "nodes", "incidence", "y", "hv", "hi", "hb", "na", "nb",
    "rl_full", "rl_diag", "c_full", "c_diag", "gen_el",
    "g_on", "g_off", "group", "g_el", "g_fixed",
    "l_ptr", "l_col", "u_ptr", "u_col",
    "src_el", "src_amp", "src_phase", "omega0",
])

#: Mutable simulation state. rhs holds -sum K^T h for the coming step.
State = namedtuple("State", [
    "v", "i_el", "h_el", "e_src", "rhs", "group_closed", "g_work", "lu_work",
    "l_val", "u_val", "d_inv", "inv_st", "step",
])

@njit(cache=True)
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
    return factor(g, net.l_ptr, net.l_col, st.l_val, net.u_ptr, net.u_col, st.u_val, st.d_inv,
                  st.lu_work, 1e-14)


@njit(cache=True)
def rhs_from_history(net, st):
    """rhs = -sum K^T h over all elements with history (used once at initialisation)."""
    rhs = st.rhs
    rhs[:] = 0.0
    for lst in (net.rl_full, net.rl_diag, net.c_full, net.c_diag, net.gen_el):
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
    for lst in (net.rl_full, net.rl_diag, net.gen_el):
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


@njit(cache=True)
def damped_step(net, st, t_s, dt_s):
    """One step to t_s as two backward-Euler half steps (then trapezoidal histories)."""
    backward_euler_history(net, st)
    network_step(net, st, t_s - 0.5 * dt_s)
    backward_euler_history(net, st)
    network_step(net, st, t_s)


@njit(cache=True)
def network_step(net, st, t_s):
    """Advance the network one step to t_s: st.v, st.i_el, next st.h_el and st.rhs.

    Hot loops index arrays directly (no per-element views: a view costs reference-count
    traffic) and treat uncoupled (diagonal) elements with three scalar laws.
    """
    n = net.n_nodes
    v = st.v
    rhs = st.rhs
    y = net.y
    hv = net.hv
    hi = net.hi
    na = net.na
    nb = net.nb
    e_src = st.e_src
    h = st.h_el
    cur = st.i_el
    # sources at t_n: grid EMFs from their phasors, converter EMFs already set by control
    src_el = net.src_el
    for s in range(src_el.shape[0]):
        e = src_el[s]
        amp = net.src_amp[s]
        if amp != 0.0:
            ph = net.omega0 * t_s + net.src_phase[s]
            ca = amp * math.cos(ph)
            sa = amp * math.sin(ph)
            e_src[e, 0] = ca
            e_src[e, 1] = ca * ic.COS_120 + sa * ic.SIN_120  # cos(ph - 120)
            e_src[e, 2] = ca * ic.COS_120 - sa * ic.SIN_120  # cos(ph + 120)
        es0 = e_src[e, 0]
        es1 = e_src[e, 1]
        es2 = e_src[e, 2]
        b = nb[e]
        rhs[b] += y[e, 0, 0] * es0 + y[e, 0, 1] * es1 + y[e, 0, 2] * es2
        rhs[b + 1] += y[e, 1, 0] * es0 + y[e, 1, 1] * es1 + y[e, 1, 2] * es2
        rhs[b + 2] += y[e, 2, 0] * es0 + y[e, 2, 1] * es1 + y[e, 2, 2] * es2
    solve(net.l_ptr, net.l_col, st.l_val, net.u_ptr, net.u_col, st.u_val, st.d_inv, rhs, v)
    v[n] = 0.0
    v[n + 1] = 0.0
    v[n + 2] = 0.0
    rhs[:] = 0.0
    # coupled RL (lines): h' = Hv u + Hi i
    lst = net.rl_full
    for q in range(lst.shape[0]):
        e = lst[q]
        a = na[e]
        b = nb[e]
        u0 = v[a] - v[b] + e_src[e, 0]
        u1 = v[a + 1] - v[b + 1] + e_src[e, 1]
        u2 = v[a + 2] - v[b + 2] + e_src[e, 2]
        i0 = y[e, 0, 0] * u0 + y[e, 0, 1] * u1 + y[e, 0, 2] * u2 + h[e, 0]
        i1 = y[e, 1, 0] * u0 + y[e, 1, 1] * u1 + y[e, 1, 2] * u2 + h[e, 1]
        i2 = y[e, 2, 0] * u0 + y[e, 2, 1] * u1 + y[e, 2, 2] * u2 + h[e, 2]
        cur[e, 0] = i0
        cur[e, 1] = i1
        cur[e, 2] = i2
        g0 = (hv[e, 0, 0] * u0 + hv[e, 0, 1] * u1 + hv[e, 0, 2] * u2
              + hi[e, 0, 0] * i0 + hi[e, 0, 1] * i1 + hi[e, 0, 2] * i2)
        g1 = (hv[e, 1, 0] * u0 + hv[e, 1, 1] * u1 + hv[e, 1, 2] * u2
              + hi[e, 1, 0] * i0 + hi[e, 1, 1] * i1 + hi[e, 1, 2] * i2)
        g2 = (hv[e, 2, 0] * u0 + hv[e, 2, 1] * u1 + hv[e, 2, 2] * u2
              + hi[e, 2, 0] * i0 + hi[e, 2, 1] * i1 + hi[e, 2, 2] * i2)
        h[e, 0] = g0
        h[e, 1] = g1
        h[e, 2] = g2
        rhs[a] -= g0
        rhs[a + 1] -= g1
        rhs[a + 2] -= g2
        rhs[b] += g0
        rhs[b + 1] += g1
        rhs[b + 2] += g2
    # uncoupled RL (loads, sources, filter inductors): three scalar laws
    lst = net.rl_diag
    for q in range(lst.shape[0]):
        e = lst[q]
        a = na[e]
        b = nb[e]
        for p in range(3):
            u = v[a + p] - v[b + p] + e_src[e, p]
            i = y[e, p, p] * u + h[e, p]
            cur[e, p] = i
            g = hv[e, p, p] * u + hi[e, p, p] * i
            h[e, p] = g
            rhs[a + p] -= g
            rhs[b + p] += g
    # coupled shunt C: h' = -(Y u + i) = h - 2 i
    lst = net.c_full
    for q in range(lst.shape[0]):
        e = lst[q]
        a = na[e]
        b = nb[e]
        u0 = v[a] - v[b]
        u1 = v[a + 1] - v[b + 1]
        u2 = v[a + 2] - v[b + 2]
        i0 = y[e, 0, 0] * u0 + y[e, 0, 1] * u1 + y[e, 0, 2] * u2 + h[e, 0]
        i1 = y[e, 1, 0] * u0 + y[e, 1, 1] * u1 + y[e, 1, 2] * u2 + h[e, 1]
        i2 = y[e, 2, 0] * u0 + y[e, 2, 1] * u1 + y[e, 2, 2] * u2 + h[e, 2]
        cur[e, 0] = i0
        cur[e, 1] = i1
        cur[e, 2] = i2
        g0 = h[e, 0] - 2.0 * i0
        g1 = h[e, 1] - 2.0 * i1
        g2 = h[e, 2] - 2.0 * i2
        h[e, 0] = g0
        h[e, 1] = g1
        h[e, 2] = g2
        rhs[a] -= g0
        rhs[a + 1] -= g1
        rhs[a + 2] -= g2
        rhs[b] += g0
        rhs[b + 1] += g1
        rhs[b + 2] += g2
    # uncoupled shunt C
    lst = net.c_diag
    for q in range(lst.shape[0]):
        e = lst[q]
        a = na[e]
        b = nb[e]
        for p in range(3):
            i = y[e, p, p] * (v[a + p] - v[b + p]) + h[e, p]
            cur[e, p] = i
            g = h[e, p] - 2.0 * i
            h[e, p] = g
            rhs[a + p] -= g
            rhs[b + p] += g
    # general incidence (transformers), RL law
    lst = net.gen_el
    nodes = net.nodes
    kk = net.incidence
    for q in range(lst.shape[0]):
        e = lst[q]
        u0 = e_src[e, 0]
        u1 = e_src[e, 1]
        u2 = e_src[e, 2]
        for r in range(6):
            vr = v[nodes[e, r]]
            u0 += kk[e, 0, r] * vr
            u1 += kk[e, 1, r] * vr
            u2 += kk[e, 2, r] * vr
        i0 = y[e, 0, 0] * u0 + y[e, 0, 1] * u1 + y[e, 0, 2] * u2 + h[e, 0]
        i1 = y[e, 1, 0] * u0 + y[e, 1, 1] * u1 + y[e, 1, 2] * u2 + h[e, 1]
        i2 = y[e, 2, 0] * u0 + y[e, 2, 1] * u1 + y[e, 2, 2] * u2 + h[e, 2]
        cur[e, 0] = i0
        cur[e, 1] = i1
        cur[e, 2] = i2
        g0 = (hv[e, 0, 0] * u0 + hv[e, 0, 1] * u1 + hv[e, 0, 2] * u2
              + hi[e, 0, 0] * i0 + hi[e, 0, 1] * i1 + hi[e, 0, 2] * i2)
        g1 = (hv[e, 1, 0] * u0 + hv[e, 1, 1] * u1 + hv[e, 1, 2] * u2
              + hi[e, 1, 0] * i0 + hi[e, 1, 1] * i1 + hi[e, 1, 2] * i2)
        g2 = (hv[e, 2, 0] * u0 + hv[e, 2, 1] * u1 + hv[e, 2, 2] * u2
              + hi[e, 2, 0] * i0 + hi[e, 2, 1] * i1 + hi[e, 2, 2] * i2)
        h[e, 0] = g0
        h[e, 1] = g1
        h[e, 2] = g2
        for r in range(6):
            rhs[nodes[e, r]] -= kk[e, 0, r] * g0 + kk[e, 1, r] * g1 + kk[e, 2, r] * g2


@njit(cache=True)
def first_out_of_bound(x, bound):
    """Index of the first |x[k]| beyond bound[k] or NaN, -1 if none (divergence check)."""
    for k in range(x.shape[0]):
        if not (abs(x[k]) <= bound[k]):  # also catches NaN
            return k
    return -1
