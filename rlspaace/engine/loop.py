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
from rlspaace.emt.kernel import first_out_of_bound, damped_step, network_step, stamp

#: Per-inverter plant data: par/conv/cap as Plant.inv_*, pcc int64[n_inv, 3] kernel nodes of
#: the MV bus (phases a, b, c), pcc_v_base_v float64[n_inv] that bus's peak phase base (V).
Inverters = namedtuple("Inverters", ["par", "conv", "cap", "pcc", "pcc_v_base_v"])

#: Supplementary control and its command channel, per inverter k: var (TRACKED index),
#: every (steps between decisions), delay (decisions between decide() and the primary
#: controller), xsp float64[n_inv, 4] secondary set points, issued (last x'_sp), par/st
#: (rlspaace.slots rows), ring float64[n_inv, >= delay + 1] (x'_sp in transit), n_dec
#: int64[n_inv] decisions so far, watch int64[:] st slots whose change at a decision ends
#: the call (STATUS_WATCH) so the caller can look at the state.
Supervision = namedtuple("Supervision", ["var", "every", "delay", "xsp", "issued", "par", "st",
                                         "ring", "n_dec", "watch"])

#: The agent tables in decide() order (rlspaace.rl.tables.AgentTables.arrays()).
Tables = namedtuple("Tables", ["q", "n_sa", "r_sum", "head", "succ_state", "succ_count", "succ_next",
                               "pool_used"])

#: Events sorted by step: kind EV_*, i0 inverter or switch group, i1 TRACKED index, val
#: (set point pu, or 1.0 closed / 0.0 open); next int64[1] first event not yet applied.
Events = namedtuple("Events", ["step", "kind", "i0", "i1", "val", "next"])

#: One row every `every` steps: t[r], inv[r, k, R_*], v[r, :n] (the first n kernel nodes);
#: next int64[1] the next free row; acc float64[n_inv, 3] running i_abc_max, v_pcc min and
#: max since the last record instant.
Recorder = namedtuple("Recorder", ["every", "t", "inv", "v", "next", "acc"])

STATUS_OK = 0
STATUS_DIVERGED = 1
STATUS_SINGULAR = 2
STATUS_WATCH = 3  # a watched st slot changed at a decision of the last step

EV_SETPOINT = 0
EV_GROUP = 1

# recorded per-inverter signals
R_X_SP = 0        # secondary set point of the tracked variable (pu)
R_X_ISSUED = 1    # x'_sp issued by the supplementary controller (pu)
R_X = 2           # measured tracked variable (pu)
R_ID = 3
R_IQ = 4
R_VD = 5
R_VQ = 6
R_P = 7
R_Q = 8
R_OMEGA = 9       # frame angular frequency (rad/s)
R_M = 10          # modulation magnitude
R_SAT = 11        # limit active (0/1)
R_X_REF = 12      # reference of the tracked variable applied to the primary controller (pu)
R_I_ABC_MAX = 13  # largest |phase current| of the converter over the record interval (pu peak)
R_V_PCC = 14      # space-vector magnitude of the MV bus voltage at the record instant (pu peak)
R_V_PCC_MIN = 15  # its minimum over the record interval
R_V_PCC_MAX = 16  # its maximum over the record interval
R_V_PCC_A = 17    # MV bus phase-to-ground voltages a, b, c at the record instant (pu of its peak phase base)
R_I_A = 20        # converter phase currents a, b, c at the record instant (pu of the peak current base)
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


@njit(cache=True)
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


@njit(cache=True)
def run(net, st, inv, sup, tab, ev, rec, rng, learn, epsilon, step0, n_steps, dt_s, damp_first,
        v_bound, i_bound_pu, diag):
    """Advance at most `n_steps` steps from step index `step0`; returns a status code.

    net, st: rlspaace.emt.kernel Net and State; inv, sup, tab, ev, rec: the namedtuples
    above. Every sup.every[k] steps the supplementary controller of inverter k (settings
    sup.par[k], state sup.st[k], tables tab) sees the secondary set point and the measured
    tracked variable and issues x'_sp; it reaches the primary controller sup.delay[k]
    decisions later and is held until the next arrival. learn/epsilon/rng go to decide().

    Events are applied at the start of their step; a switch event re-stamps and
    re-factorises the nodal matrix, and that step is taken as two damped half steps, as is
    step `step0` when damp_first (a start from rest). Every rec.every steps one record row
    is written and the state is checked for NaN or runaway values; on failure diag = [step,
    kind (0 node voltage, 1 inverter current, 2 singular), index, value]. On return
    st.step[0] is the next step to run; a call may end early with STATUS_WATCH. ev.next,
    rec.next, rec.acc, sup.ring and sup.n_dec are updated in place (resumable runs).
    """
    n_inv = inv.par.shape[0]
    n_ev = ev.step.shape[0]
    n_watch = sup.watch.shape[0]
    e_buf = np.zeros(3)
    v_buf = np.zeros(3)
    i_buf = np.zeros(3)
    watch_old = np.zeros(max(n_watch, 1))
    acc = rec.acc
    for step in range(step0, step0 + n_steps):
        t_s = step * dt_s
        refactor = False
        while ev.next[0] < n_ev and ev.step[ev.next[0]] <= step:
            j = ev.next[0]
            if ev.kind[j] == EV_SETPOINT:
                k = ev.i0[j]
                var = ev.i1[j]
                sup.xsp[k, var] = ev.val[j]
                if var != sup.var[k]:
                    _set_ref(st.inv_st[k], var, ev.val[j])
            else:
                st.group_closed[ev.i0[j]] = ev.val[j] != 0.0
                refactor = True
            ev.next[0] += 1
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
            network_step(net, st, t_s)
        woke = False
        for k in range(n_inv):
            cap = inv.cap[k]
            el = inv.conv[k]
            i_peak = 0.0
            for p in range(3):
                v_buf[p] = st.v[cap + p]
                i_buf[p] = st.i_el[el, p]
                i_peak = max(i_peak, abs(i_buf[p]))
            i_peak /= inv.par[k, ic.P_I_BASE_PEAK_A]
            if i_peak > acc[k, ACC_I_MAX] or not (i_peak == i_peak):
                acc[k, ACC_I_MAX] = i_peak
            v_pcc = space_vector_magnitude(st.v[inv.pcc[k, 0]], st.v[inv.pcc[k, 1]],
                                           st.v[inv.pcc[k, 2]]) / inv.pcc_v_base_v[k]
            acc[k, ACC_V_MIN] = min(acc[k, ACC_V_MIN], v_pcc)
            acc[k, ACC_V_MAX] = max(acc[k, ACC_V_MAX], v_pcc)
            ic.control_step(inv.par[k], st.inv_st[k], v_buf, i_buf, dt_s, e_buf)
            for p in range(3):
                st.e_src[el, p] = e_buf[p]
            var = sup.var[k]
            if step % sup.every[k] == 0:
                for w in range(n_watch):
                    watch_old[w] = sup.st[k, sup.watch[w]]
                x_now = _meas(st.inv_st[k], var)
                sup.issued[k] = decide(sup.par[k], sup.st[k], tab.q, tab.n_sa, tab.r_sum, tab.head,
                                       tab.succ_state, tab.succ_count, tab.succ_next, tab.pool_used,
                                       sup.xsp[k, var], x_now, t_s, rng, learn, epsilon)
                _set_ref(st.inv_st[k], var, transmit(sup.ring, sup.n_dec, k, sup.delay[k], sup.issued[k]))
                for w in range(n_watch):
                    if sup.st[k, sup.watch[w]] != watch_old[w]:
                        woke = True
        if step % rec.every == 0:
            r = rec.next[0]
            if r < rec.t.shape[0]:
                rec.t[r] = t_s
                for k in range(n_inv):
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
                    rec.inv[r, k, R_V_PCC] = space_vector_magnitude(st.v[inv.pcc[k, 0]], st.v[inv.pcc[k, 1]],
                                                          st.v[inv.pcc[k, 2]]) / inv.pcc_v_base_v[k]
                    rec.inv[r, k, R_V_PCC_MIN] = acc[k, ACC_V_MIN]
                    rec.inv[r, k, R_V_PCC_MAX] = acc[k, ACC_V_MAX]
                    for p in range(3):  # instantaneous phase waveforms (COMTRADE, oscillography)
                        rec.inv[r, k, R_V_PCC_A + p] = st.v[inv.pcc[k, p]] / inv.pcc_v_base_v[k]
                        rec.inv[r, k, R_I_A + p] = st.i_el[inv.conv[k], p] / inv.par[k, ic.P_I_BASE_PEAK_A]
                if rec.v.shape[1] > 0:
                    rec.v[r, :] = st.v[:rec.v.shape[1]]
                rec.next[0] = r + 1
            reset_acc(acc)
            bad = first_out_of_bound(st.v[:net.n_nodes], v_bound)
            if bad >= 0:
                diag[0] = step
                diag[1] = 0
                diag[2] = bad
                diag[3] = st.v[bad]
                return STATUS_DIVERGED
            for k in range(n_inv):
                s = st.inv_st[k]
                im = math.sqrt(s[ic.S_ID] ** 2 + s[ic.S_IQ] ** 2)
                if not (im <= i_bound_pu):
                    diag[0] = step
                    diag[1] = 1
                    diag[2] = k
                    diag[3] = im
                    return STATUS_DIVERGED
        if woke:
            st.step[0] = step + 1
            return STATUS_WATCH
    st.step[0] = step0 + n_steps
    return STATUS_OK
