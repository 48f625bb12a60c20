"""The closed-loop time-step loop (numba): network step, primary control, decide(), record.

Per step n (t_n = n dt): events due at n, the network step to t_n (rlspaace.emt.kernel),
primary control of every inverter (its EMF is applied at t_{n+1}), every communication
interval the supplementary controller's decision (rlspaace.control.supplementary.decide)
through the command channel's transport delay, and every record interval one record row.

`run` advances a bounded number of steps and returns to its caller, which decides between
calls whether to go on (the engine holds no stopping rule of its own).
"""

from __future__ import annotations

import math
from collections import namedtuple

import numpy as np
from numba import njit

from rlspaace.control.supplementary import decide, external_act
from rlspaace.emt import inverter_control as ic
from rlspaace.emt.kernel import damped_step, first_out_of_bound, flat, stamp, step_inline

#: Per-inverter plant data: par/conv/cap as Plant.inv_*, pcc int64[n_inv, 3] kernel nodes of
#: the MV bus (phases a, b, c), pcc_v_base_v float64[n_inv] that bus's peak phase base (V).
Inverters = namedtuple("Inverters", ["par", "conv", "cap", "pcc", "pcc_v_base_v"])

#: Supplementary control and its command channel, per inverter k: var (TRACKED index),
#: every (steps between decisions), delay (decisions between decide() and the primary
#: controller), xsp float64[n_inv, 4] secondary set points, issued (last x'_sp), par/st
#: (rlspaace.slots rows), ring float64[n_inv, >= delay + 1] (x'_sp in transit), n_dec
#: int64[n_inv] decisions so far, watch int64[:] st slots whose change at a decision ends
#: the call (STATUS_WATCH) so the caller can look at the state.
Supervision = namedtuple(
    "Supervision", ["var", "every", "delay", "xsp", "issued", "par", "st", "ring", "n_dec", "watch"]
)

#: The agent tables in decide() order (rlspaace.rl.tables.AgentTables.arrays()).
Tables = namedtuple("Tables", ["q", "n_sa", "r_sum", "head", "succ_state", "succ_count", "succ_next", "pool_used"])

#: Events sorted by step: kind EV_*, i0 inverter or switch group, i1 TRACKED index, val
#: (set point pu, or 1.0 closed / 0.0 open); next int64[1] first event not yet applied.
Events = namedtuple("Events", ["step", "kind", "i0", "i1", "val", "next"])

#: One row every `every` steps: t[r], inv[r, k, R_*], v[r, :n] (the first n kernel nodes);
#: next int64[1] the next free row; acc float64[n_inv, 3] running i_abc_max, v_pcc min and
#: max since the last record instant.
Recorder = namedtuple("Recorder", ["every", "t", "inv", "v", "next", "acc"])

#: How decide() runs in one call: rng its random numbers (epsilon-greedy), learn (record
#: transitions, back up, explore) or evaluate, epsilon the exploration rate.
Learning = namedtuple("Learning", ["rng", "learn", "epsilon"])

#: The steps of one call: from step index step0 at most n_steps steps of dt_s; damp_first
#: takes step step0 as two damped half steps (a start from rest).
Span = namedtuple("Span", ["step0", "n_steps", "dt_s", "damp_first"])

#: The divergence check: v_bound float64[n_nodes] node voltage bounds (V), i_bound_pu the
#: inverter current bound (pu), diag float64[4] the diagnosis written on failure.
Guard = namedtuple("Guard", ["v_bound", "i_bound_pu", "diag"])

#: The inverter current bound of every run (pu): a current this far beyond any rating is a
#: runaway, never a transient
I_BOUND_PU = 50.0

STATUS_OK = 0
STATUS_DIVERGED = 1
STATUS_SINGULAR = 2
STATUS_WATCH = 3  # a watched st slot changed at a decision of the last step

EV_SETPOINT = 0
EV_GROUP = 1

# recorded per-inverter signals
R_X_SP = 0  # secondary set point of the tracked variable (pu)
R_X_ISSUED = 1  # x'_sp issued by the supplementary controller (pu)
R_X = 2  # measured tracked variable (pu)
R_ID = 3
R_IQ = 4
R_VD = 5
R_VQ = 6
R_P = 7
R_Q = 8
R_OMEGA = 9  # frame angular frequency (rad/s)
R_M = 10  # modulation magnitude
R_SAT = 11  # limit active (0/1)
R_X_REF = 12  # reference of the tracked variable applied to the primary controller (pu)
R_I_ABC_MAX = 13  # largest |phase current| of the converter over the record interval (pu peak)
R_V_PCC = 14  # space-vector magnitude of the MV bus voltage at the record instant (pu peak)
R_V_PCC_MIN = 15  # its minimum over the record interval
R_V_PCC_MAX = 16  # its maximum over the record interval
R_V_PCC_A = 17  # MV bus phase-to-ground voltages a, b, c at the record instant (pu of its peak phase base)
R_I_A = 20  # converter phase currents a, b, c at the record instant (pu of the peak current base)
N_REC = 23

ACC_I_MAX = 0
ACC_V_MIN = 1
ACC_V_MAX = 2


@njit(cache=True)
def _meas(inv_st_k, var):
    if var == 0:
        return inv_st_k[ic.S_ID]
    elif var == 1:
        return inv_st_k[ic.S_IQ]
    elif var == 2:
        return inv_st_k[ic.S_VD]
    return inv_st_k[ic.S_VQ]


@njit(cache=True)
def _ref(inv_st_k, var):
    if var == 0:
        return inv_st_k[ic.S_REF_ID]
    elif var == 1:
        return inv_st_k[ic.S_REF_IQ]
    elif var == 2:
        return inv_st_k[ic.S_REF_VD]
    return inv_st_k[ic.S_REF_VQ]


@njit(cache=True)
def _set_ref(inv_st_k, var, value):
    if var == 0:
        inv_st_k[ic.S_REF_ID] = value
    elif var == 1:
        inv_st_k[ic.S_REF_IQ] = value
    elif var == 2:
        inv_st_k[ic.S_REF_VD] = value
    else:
        inv_st_k[ic.S_REF_VQ] = value


@njit(cache=True)
def space_vector_magnitude(a, b, c):
    """|v_alpha + j v_beta| of the amplitude-invariant Clarke transform (zero sequence dropped)."""
    alpha = (2.0 * a - b - c) / 3.0
    beta = (b - c) / ic.SQRT3
    return math.sqrt(alpha * alpha + beta * beta)


@njit(cache=True, _nrt=False)
def reset_acc(acc):
    """Start a new record interval: no current seen, v_pcc min/max empty."""
    for k in range(acc.shape[0]):
        acc[k, ACC_I_MAX] = 0.0
        acc[k, ACC_V_MIN] = np.inf
        acc[k, ACC_V_MAX] = -np.inf


@njit(cache=True)
def transmit(ring, n_dec, k, delay, x_issued):
    """The command channel of inverter k: push x_issued, return what arrives now.

    With delay d the value issued d decisions ago arrives (the ring starts filled with the
    initial set point); d = 0 passes x_issued through untouched.
    """
    n = n_dec[k]
    n_dec[k] = n + 1
    if delay == 0:
        return x_issued
    size = delay + 1
    ring[k, n % size] = x_issued
    return ring[k, (n + 1) % size]  # written at decision n - d (or the initial fill)


@njit(cache=True)
def put_on_channel(inv_st, issued, ring, n_dec, k, var, delay, x_issued):
    """Replace what inverter k's last decide() put on its command channel by x_issued.

    Called between steps, right after a decision step: the primary controller reads the
    reference only from the next step on, so this equals decide() having returned x_issued.
    """
    issued[k] = x_issued
    if delay == 0:
        _set_ref(inv_st[k], var, x_issued)
    else:
        ring[k, (n_dec[k] - 1) % (delay + 1)] = x_issued


@njit(cache=True)
def act_external(par, st, m, inv_st, issued, ring, n_dec, k, var, delay):
    """external_act on inverter k's rows, its x'_sp put on the channel (one call from Python)."""
    x = external_act(par[k], st[k], m)
    put_on_channel(inv_st, issued, ring, n_dec, k, var, delay, x)
    return x


@njit(inline="always")
def _apply_events(step, ev_step, ev_kind, ev_i0, ev_i1, ev_val, ev_next, xsp, var, inv_st, group_closed):
    """Apply every event due at `step`; True if a switch changed (re-stamp and damp)."""
    refactor = False
    n_ev = ev_step.shape[0]
    while ev_next[0] < n_ev and ev_step[ev_next[0]] <= step:
        j = ev_next[0]
        if ev_kind[j] == EV_SETPOINT:
            k = ev_i0[j]
            vj = ev_i1[j]
            xsp[k, vj] = ev_val[j]
            if vj != var[k]:
                _set_ref(inv_st[k], vj, ev_val[j])
        else:
            group_closed[ev_i0[j]] = ev_val[j] != 0.0
            refactor = True
        ev_next[0] += 1
    return refactor


@njit(inline="always")
def _primary(k, dt_s, par, conv, cap, pcc, pcc_v_base_v, v, cur, e_src, inv_st, acc, v_buf, i_buf, e_buf):
    """Inverter k's measurements (cur, e_src flat) at t_n (record-interval extremes into acc) and its
    primary control, whose EMF the network applies at t_{n+1}."""
    c0 = cap[k]
    el = conv[k]
    i_peak = 0.0
    for p in range(3):
        v_buf[p] = v[c0 + p]
        i_buf[p] = cur[3 * el + p]
        i_peak = max(i_peak, abs(i_buf[p]))
    i_peak /= par[k, ic.P_I_BASE_PEAK_A]
    if i_peak > acc[k, ACC_I_MAX] or not (i_peak == i_peak):
        acc[k, ACC_I_MAX] = i_peak
    v_pcc = space_vector_magnitude(v[pcc[k, 0]], v[pcc[k, 1]], v[pcc[k, 2]]) / pcc_v_base_v[k]
    acc[k, ACC_V_MIN] = min(acc[k, ACC_V_MIN], v_pcc)
    acc[k, ACC_V_MAX] = max(acc[k, ACC_V_MAX], v_pcc)
    ic.control_step(par[k], inv_st[k], v_buf, i_buf, dt_s, e_buf)
    for p in range(3):
        e_src[3 * el + p] = e_buf[p]


@njit(inline="always")
def _save_watched(st, k, watch, old):
    """Inverter k's watched st slots into old (before its decision)."""
    for w in range(watch.shape[0]):
        old[w] = st[k, watch[w]]


@njit(inline="always")
def _issue(k, x_issued, sup, inv_st, watch_old):
    """Inverter k's decision x'_sp on the command channel; True if decide() changed a
    watched st slot."""
    var = sup.var[k]
    sup.issued[k] = x_issued
    _set_ref(inv_st[k], var, transmit(sup.ring, sup.n_dec, k, sup.delay[k], x_issued))
    woke = False
    for w in range(sup.watch.shape[0]):
        if sup.st[k, sup.watch[w]] != watch_old[w]:
            woke = True
    return woke


@njit(inline="always")
def _measured(inv_st, k, var):
    """Inverter k's measured tracked variable (pu)."""
    return _meas(inv_st[k], var)


@njit(inline="always")
def _record_row(t_s, inv, sup, rec, st, acc):
    """One record row at t_s, if the recorder has room (a lean run has none)."""
    r = rec.next[0]
    if r >= rec.t.shape[0]:
        return
    rec.t[r] = t_s
    for k in range(inv.par.shape[0]):
        s = st.inv_st[k]
        var = sup.var[k]
        rec.inv[r, k, R_X_SP] = sup.xsp[k, var]
        rec.inv[r, k, R_X_ISSUED] = sup.issued[k]
        rec.inv[r, k, R_X] = _meas(s, var)
        rec.inv[r, k, R_ID] = s[ic.S_ID]
        rec.inv[r, k, R_IQ] = s[ic.S_IQ]
        rec.inv[r, k, R_VD] = s[ic.S_VD]
        rec.inv[r, k, R_VQ] = s[ic.S_VQ]
        rec.inv[r, k, R_P] = s[ic.S_P]
        rec.inv[r, k, R_Q] = s[ic.S_Q]
        rec.inv[r, k, R_OMEGA] = s[ic.S_OMEGA]
        rec.inv[r, k, R_M] = s[ic.S_M]
        rec.inv[r, k, R_SAT] = s[ic.S_SAT]
        rec.inv[r, k, R_X_REF] = _ref(s, var)
        rec.inv[r, k, R_I_ABC_MAX] = acc[k, ACC_I_MAX]
        rec.inv[r, k, R_V_PCC] = (
            space_vector_magnitude(st.v[inv.pcc[k, 0]], st.v[inv.pcc[k, 1]], st.v[inv.pcc[k, 2]]) / inv.pcc_v_base_v[k]
        )
        rec.inv[r, k, R_V_PCC_MIN] = acc[k, ACC_V_MIN]
        rec.inv[r, k, R_V_PCC_MAX] = acc[k, ACC_V_MAX]
        for p in range(3):  # instantaneous phase waveforms (COMTRADE, oscillography)
            rec.inv[r, k, R_V_PCC_A + p] = st.v[inv.pcc[k, p]] / inv.pcc_v_base_v[k]
            rec.inv[r, k, R_I_A + p] = st.i_el[inv.conv[k], p] / inv.par[k, ic.P_I_BASE_PEAK_A]
    for j in range(rec.v.shape[1]):  # (a slice assignment would allocate for its overlap check)
        rec.v[r, j] = st.v[j]
    rec.next[0] = r + 1


@njit(cache=True, _nrt=False)
def _diverged(step, n, v, v_bound, inv_st, i_bound_pu, diag):
    """True (diag filled) if a node voltage or an inverter current is NaN or out of bound."""
    bad = first_out_of_bound(v[:n], v_bound)
    if bad >= 0:
        diag[0] = step
        diag[1] = 0
        diag[2] = bad
        diag[3] = v[bad]
        return True
    for k in range(inv_st.shape[0]):
        s = inv_st[k]
        im = math.sqrt(s[ic.S_ID] ** 2 + s[ic.S_IQ] ** 2)
        if not (im <= i_bound_pu):
            diag[0] = step
            diag[1] = 1
            diag[2] = k
            diag[3] = im
            return True
    return False


@njit(cache=True, nogil=True)
def run(net, st, inv, sup, tab, ev, rec, learning, span, guard):
    """Advance at most `span.n_steps` steps from step index `span.step0`; returns a status code.

    net, st: rlspaace.emt.kernel Net and State; inv, sup, tab, ev, rec, learning, span,
    guard: the namedtuples above. Every sup.every[k] steps the supplementary controller of inverter k (settings
    sup.par[k], state sup.st[k], tables tab) sees the secondary set point and the measured
    tracked variable and issues x'_sp; it reaches the primary controller sup.delay[k]
    decisions later and is held until the next arrival. learning goes to decide().

    Events are applied at the start of their step; a switch event re-stamps and
    re-factorises the nodal matrix, and that step is taken as two damped half steps, as is
    step `step0` when damp_first (a start from rest). Every rec.every steps one record row
    is written and the state is checked for NaN or runaway values (guard); on failure diag = [step,
    kind (0 node voltage, 1 inverter current, 2 singular), index, value]. On return
    st.step[0] is the next step to run; a call may end early with STATUS_WATCH. ev.next,
    rec.next, rec.acc, sup.ring and sup.n_dec are updated in place (resumable runs).
    """
    n_inv = inv.par.shape[0]
    work = np.zeros(9 + max(sup.watch.shape[0], 1))
    to_dec = np.empty(n_inv, dtype=np.int64)
    return _steps(net, st, inv, sup, tab, ev, rec, learning, span, guard, work, to_dec)


@njit(cache=True, _nrt=False)
def _steps(net, st, inv, sup, tab, ev, rec, learning, span, guard, work, to_dec):
    """run's loop, compiled without numba's reference counting: it allocates nothing (its
    buffers work float64[>= 10] and to_dec int64[n_inv] come from run), nor do its callees
    (decide() included), which inherit the setting. So no step pays an atomic count pair,
    and the network step, primary control and recording are inlined (as calls, their ~45
    array arguments were pushed, 7 words each, on every step)."""
    # every array of the per-step path, unpacked once (multi-index arrays as flat views:
    # see kernel.step_inline)
    rng, learn, epsilon = learning
    step0, n_steps, dt_s, damp_first = span
    v_bound, i_bound_pu, diag = guard
    n = net.n_nodes
    omega0 = net.omega0
    cols, na, nb = flat(net.cols), net.na, net.nb
    nodes, kk = flat(net.nodes), flat(net.incidence)
    src_el, src_amp, src_phase, src_emf = net.src_el, net.src_amp, net.src_phase, net.src_emf
    emf_table_fits = dt_s == net.emf_dt_s  # the table's steps are the plant's
    rl_full, rl_diag, c_full, c_diag = net.rl_full, net.rl_diag, net.c_full, net.c_diag
    tr_el, gen_el = net.tr_el, net.gen_el
    l_ptr, l_col, u_ptr, u_col = net.l_ptr, net.l_col, net.u_ptr, net.u_col
    v, rhs, e_src, h, cur = st.v, st.rhs, flat(st.e_src), flat(st.h_el), flat(st.i_el)
    l_val, u_val, d_inv = flat(st.l_val), flat(st.u_val), flat(st.d_inv)
    inv_st, group_closed = st.inv_st, st.group_closed
    par, conv, cap, pcc, pcc_v_base_v = inv.par, inv.conv, inv.cap, inv.pcc, inv.pcc_v_base_v
    every, xsp, var = sup.every, sup.xsp, sup.var
    sup_par, sup_st, watch = sup.par, sup.st, sup.watch
    q_tab, n_sa, r_sum, head, succ_state, succ_count, succ_next, pool_used = tab
    ev_step, ev_kind, ev_i0, ev_i1, ev_val, ev_next = ev.step, ev.kind, ev.i0, ev.i1, ev.val, ev.next
    rec_every = rec.every
    acc = rec.acc
    n_inv = par.shape[0]
    e_buf = work[0:3]
    v_buf = work[3:6]
    i_buf = work[6:9]
    watch_old = work[9:]
    # steps to the next decision / record instant (step % every == 0), counted down: two
    # integer divisions per step cost more than the rest of the bookkeeping
    for k in range(n_inv):
        to_dec[k] = (every[k] - step0 % every[k]) % every[k]
    to_rec = (rec_every - step0 % rec_every) % rec_every
    for step in range(step0, step0 + n_steps):
        t_s = step * dt_s
        refactor = _apply_events(step, ev_step, ev_kind, ev_i0, ev_i1, ev_val, ev_next, xsp, var, inv_st, group_closed)
        if refactor:
            bad = stamp(net, st)
            if bad >= 0:
                diag[0] = step
                diag[1] = 2
                diag[2] = bad
                return STATUS_SINGULAR
        if refactor or (damp_first and step == step0):
            damped_step(net, st, t_s, dt_s)
        else:
            step_inline(
                t_s,
                step if emf_table_fits else -1,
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
        woke = False
        for k in range(n_inv):
            _primary(k, dt_s, par, conv, cap, pcc, pcc_v_base_v, v, cur, e_src, inv_st, acc, v_buf, i_buf, e_buf)
            if to_dec[k] == 0:
                to_dec[k] = every[k]
                _save_watched(sup_st, k, watch, watch_old)
                x_issued = decide(
                    sup_par[k],
                    sup_st[k],
                    q_tab,
                    n_sa,
                    r_sum,
                    head,
                    succ_state,
                    succ_count,
                    succ_next,
                    pool_used,
                    xsp[k, var[k]],
                    _measured(inv_st, k, var[k]),
                    t_s,
                    rng,
                    learn,
                    epsilon,
                )
                woke |= _issue(k, x_issued, sup, inv_st, watch_old)
            to_dec[k] -= 1
        if to_rec == 0:
            to_rec = rec_every
            _record_row(t_s, inv, sup, rec, st, acc)
            reset_acc(acc)
            if _diverged(step, n, v, v_bound, inv_st, i_bound_pu, diag):
                return STATUS_DIVERGED
        to_rec -= 1
        if woke:
            st.step[0] = step + 1
            return STATUS_WATCH
    st.step[0] = step0 + n_steps
    return STATUS_OK
