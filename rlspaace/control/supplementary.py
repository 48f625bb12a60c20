"""The supplementary controller entry point, called once per communication interval.

    x_sp_issued = decide(par, st,
                         q, n_sa, r_sum, head, succ_state, succ_count, succ_next, pool_used,
                         x_sp, x, t_s, rng, learn, epsilon)

    par     float64[N_PAR]   settings of this inverter (slots.make_par); par[P_KIND] selects
                             baseline / SPAACE / RL-SPAACE, par[P_AGENT] the agent row
    st      float64[N_ST]    mutable state of this inverter (slots.new_state), updated in place
    q ... pool_used          agent tables (rl.model docstring; AgentTables.arrays() order);
                             read only by RL-SPAACE, pass AgentTables.dummy() arrays otherwise
    x_sp    float            set point from the secondary controller (pu)
    x       float            measured controlled variable (pu)
    t_s     float            simulation time (s), used for bookkeeping only
    rng     np.random.Generator   drawn from only when learn and epsilon > 0
    learn   bool             True: epsilon-greedy, model update, eq. 3 backup; a violation is
                             terminal. False: greedy among tried actions, tables untouched
    epsilon float            exploration probability (ignored when learn is False)
    returns float            x'_sp to hand to the primary controller (pu)

Contract: call exactly every par[P_COMM_INTERVAL_S] seconds (the predictor and de/dt use
that interval), with the same st for the whole run, and call end_run(st) once afterwards.
The first call only stores x_sp and x and returns x_sp. decide never allocates and never
raises: problems go to st[ST_ERROR] (first error wins) and x_sp is passed through.
"""

from __future__ import annotations

import numba
import numpy as np

from rlspaace.control.paradigm import STATUS_ACTIVE, STATUS_IDLE, classify, in_settle_band, observed_e_norm
from rlspaace.control.spaace import spaace_setpoint
from rlspaace.rl.discretise import state_index
from rlspaace.rl.model import backup, choose_action, decision_matrix, record_transition
from rlspaace.rl.tables import AgentTables
from rlspaace.slots import (
    ERR_BAD_KIND,
    ERR_NONE,
    ERR_NONFINITE,
    ERR_TABLE_SHAPE,
    KIND_BASELINE,
    KIND_EXTERNAL,
    KIND_RL_SPAACE,
    KIND_SPAACE,
    P_AGENT,
    P_COMM_INTERVAL_S,
    P_GAMMA,
    P_KIND,
    P_LAMBDA,
    P_N_DE,
    P_N_E,
    P_ONSET_STATE,
    P_PARADIGM_BASE,
    P_PASS_IN_BAND,
    P_SPAACE_M,
    P_SPAACE_RELATIVE,
    P_SPAACE_T_PRED_S,
    P_SPAACE_X_MAX,
    P_SPAACE_X_MIN,
    P_VIOLATION_REWARD,
    PARADIGM_DISTURBANCE,
    PB_ACTION_OF_SCALE,
    PB_DE_HI,
    PB_DE_LO,
    PB_DEFAULT_ACTION,
    PB_E_HI,
    PB_E_LO,
    PB_M0,
    PB_N_ACTIONS,
    PB_SIGN,
    PB_SIZE,
    REASON_TRUNCATED,
    ST_ACTIVE,
    ST_DE_NORM_PER_S,
    ST_DECISIONS,
    ST_E_NORM,
    ST_ERROR,
    ST_EXPLORATORY,
    ST_HAS_PENDING,
    ST_INITIALISED,
    ST_M_PREV,
    ST_N_UPDATES,
    ST_PARADIGM,
    ST_PEND_ACTION,
    ST_PEND_DM,
    ST_PEND_STATE,
    ST_RETURN,
    ST_SCALE,
    ST_STATE,
    ST_T_LAST_S,
    ST_TERMINAL_REASON,
    ST_VIOLATED,
    ST_X_PREV,
    ST_X_SP_ISSUED,
    ST_X_SP_PREV,
)

__all__ = ["decide", "end_run", "external_act", "decision_matrix", "AgentTables"]


@numba.njit(cache=True)
def _set_error(st, code):
    if st[ST_ERROR] == ERR_NONE:
        st[ST_ERROR] = code


@numba.njit(cache=True, inline="always")
def _reward(par, st):
    """Eq. 2 on the new state, credited to the previous decision's (s, a), added to the
    episode's return: the violation reward, else -|e_norm| - lambda |m - m_prev|."""
    if st[ST_VIOLATED] != 0.0:
        r = par[P_VIOLATION_REWARD]
    else:
        r = -abs(st[ST_E_NORM]) - par[P_LAMBDA] * st[ST_PEND_DM]
    st[ST_RETURN] += r
    return r


@numba.njit(cache=True, inline="always")
def _state(par, st, base):
    """The discretised state of the classified transient (paradigm slots at `base`)."""
    return state_index(
        observed_e_norm(par, st),
        st[ST_DE_NORM_PER_S],
        par[base + PB_E_LO],
        par[base + PB_E_HI],
        par[base + PB_DE_LO],
        par[base + PB_DE_HI],
        int(par[P_N_E]),
        int(par[P_N_DE]),
    )


@numba.njit(cache=True, inline="always")
def _scaled_setpoint(par, st, base, m, x_sp):
    """x'_sp of eq. 1 for action m: m in units of the transient's scale (the step size) if
    the paradigm acts on the scale, else the relative (1 +- m) x_sp."""
    if par[base + PB_ACTION_OF_SCALE] != 0.0:
        return x_sp + par[base + PB_SIGN] * m * st[ST_SCALE]
    return (1.0 + par[base + PB_SIGN] * m) * x_sp


@numba.njit(cache=True, inline="always")
def _passes_in_band(par, st):
    """Eq. 1's 'otherwise': with pass-in-band, inside the settle band (on the predicted e for
    a disturbance with trigger_t_pred_s, paradigm.in_settle_band) x'_sp = x_sp, taken as the
    forced default (smallest |m|) action."""
    return par[P_PASS_IN_BAND] != 0.0 and in_settle_band(par, st)


@numba.njit(cache=True, inline="always")
def _pend(st, s, a, m):
    """Action m (index a, -1 if chosen outside the kernel) taken in state s: the pair whose
    reward and successor the next decision sees, and the decision counted."""
    st[ST_PEND_STATE] = s
    st[ST_PEND_ACTION] = a
    st[ST_PEND_DM] = abs(m - st[ST_M_PREV])
    st[ST_M_PREV] = m
    st[ST_HAS_PENDING] = 1.0
    st[ST_DECISIONS] += 1.0


@numba.njit(cache=True)
def _rl_spaace(
    par, st, q, n_sa, r_sum, head, succ_state, succ_count, succ_next, pool_used, x_sp, x, t_s, rng, learn, epsilon
):
    """Eq. 1 with model-based RTDP: classify, reward the pending pair, back it up, act."""
    status = classify(par, st, x_sp, x, t_s, learn)
    if status == STATUS_IDLE:
        st[ST_STATE] = -1.0
        return x_sp

    g = int(par[P_AGENT])
    p = int(st[ST_PARADIGM])
    base = P_PARADIGM_BASE + p * PB_SIZE
    n_a = int(par[base + PB_N_ACTIONS])
    n_grid = int(par[P_N_E]) * int(par[P_N_DE])
    n_s = n_grid + int(par[P_ONSET_STATE])  # the terminal state's index (slots.n_states)
    if g >= q.shape[0] or q.shape[2] != n_s + 1 or n_a > q.shape[3]:
        _set_error(st, ERR_TABLE_SHAPE)
        return x_sp

    if n_s > n_grid and p == PARADIGM_DISTURBANCE and st[ST_HAS_PENDING] == 0.0:
        s = n_grid  # the onset state: the trigger fired at this decision (nothing pending yet)
    else:
        s = _state(par, st, base)
    st[ST_STATE] = s
    terminal = status != STATUS_ACTIVE

    # eq. 2 on the new state, credited to the previous decision's (s, a)
    if st[ST_HAS_PENDING] != 0.0:
        r = _reward(par, st)
        if learn:
            ps = int(st[ST_PEND_STATE])
            pa = int(st[ST_PEND_ACTION])
            s_next = n_s if terminal else s
            err = record_transition(
                n_sa, r_sum, head, succ_state, succ_count, succ_next, pool_used, g, p, ps, pa, s_next, r
            )
            if err != ERR_NONE:
                _set_error(st, err)
            else:
                st[ST_N_UPDATES] += 1.0
                backup(q, n_sa, r_sum, head, succ_state, succ_count, succ_next, g, p, ps, pa, n_a, par[P_GAMMA])
        st[ST_HAS_PENDING] = 0.0
    if terminal:
        return x_sp

    if _passes_in_band(par, st):
        # eq. 1: x'_sp = x_sp once |e| ~ 0. Recorded as the m = 0 action so the values
        # upstream see what really follows (the response may leave the band again).
        a = int(par[base + PB_DEFAULT_ACTION])
        explored = False
    else:
        a, explored = choose_action(q, n_sa, g, p, s, n_a, int(par[base + PB_DEFAULT_ACTION]), rng, learn, epsilon)
    m = par[base + PB_M0 + a]
    _pend(st, s, a, m)
    if explored:
        st[ST_EXPLORATORY] += 1.0
    # m in units of the transient's scale (the step size), if so: the same (e_norm, de_norm)
    # state then asks for the same action whatever the step's target
    return _scaled_setpoint(par, st, base, m, x_sp)


@numba.njit(cache=True)
def _external_observe(par, st, x_sp, x, t_s, learn):
    """KIND_EXTERNAL, first half of eq. 1: classify and reward the pending pair (eq. 2) as
    RL-SPAACE does; the action comes later from external_act. ST_STATE >= 0 means an
    action is awaited for this decision; until it arrives x_sp is issued (baseline)."""
    status = classify(par, st, x_sp, x, t_s, learn)
    if status == STATUS_IDLE:
        st[ST_STATE] = -1.0
        return x_sp
    p = int(st[ST_PARADIGM])
    base = P_PARADIGM_BASE + p * PB_SIZE
    s = _state(par, st, base)
    if st[ST_HAS_PENDING] != 0.0:
        _reward(par, st)  # eq. 2, written once (_reward)
        st[ST_HAS_PENDING] = 0.0
    st[ST_STATE] = -1.0 if status != STATUS_ACTIVE else s
    return x_sp


@numba.njit(cache=True)
def external_act(par, st, m):
    """KIND_EXTERNAL, second half: x'_sp of eq. 1 for the m chosen outside the kernel on
    the decision decide() just classified (ST_STATE >= 0); the caller puts it on the
    command channel before the next step runs. Inside the settle band with pass-in-band
    the default (smallest |m|) action is forced, as for RL-SPAACE. Without an awaited
    decision it returns the last issued x'_sp and changes nothing."""
    if st[ST_STATE] < 0.0:
        return st[ST_X_SP_ISSUED]
    x_sp = st[ST_X_SP_PREV]  # decide() stored this decision's x_sp there
    base = P_PARADIGM_BASE + int(st[ST_PARADIGM]) * PB_SIZE
    if _passes_in_band(par, st):
        m = par[base + PB_M0 + int(par[base + PB_DEFAULT_ACTION])]
    _pend(st, st[ST_STATE], -1.0, m)
    st[ST_STATE] = -1.0  # this decision is answered
    out = _scaled_setpoint(par, st, base, m, x_sp)
    st[ST_X_SP_ISSUED] = out
    return out


# without reference counting (it allocates nothing; rl.model.draw_below for its draws): it
# runs inside the engine's count-free loop, and its ~11 atomic count pairs per decision
# were ~3.5 % of a training step
@numba.njit(cache=True, _nrt=False)
def decide(
    par, st, q, n_sa, r_sum, head, succ_state, succ_count, succ_next, pool_used, x_sp, x, t_s, rng, learn, epsilon
):
    """x'_sp for this communication interval (see the module docstring for the contract)."""
    st[ST_T_LAST_S] = t_s
    if not (np.isfinite(x) and np.isfinite(x_sp)):
        _set_error(st, ERR_NONFINITE)
        st[ST_X_SP_ISSUED] = x_sp
        return x_sp
    if st[ST_INITIALISED] == 0.0:
        st[ST_INITIALISED] = 1.0
        st[ST_X_SP_PREV] = x_sp
        st[ST_X_PREV] = x
        st[ST_X_SP_ISSUED] = x_sp
        return x_sp

    # one branch per kernel kind (slots.KIND_NAMES), written out: numba must see every
    # callee at compile time to type and inline it; a table of kernels would be an
    # indirect call per decision that it cannot inline (docs/extending.md)
    kind = int(par[P_KIND])
    if kind == KIND_BASELINE:
        out = x_sp
    elif kind == KIND_SPAACE:
        out = spaace_setpoint(
            x_sp,
            x,
            st[ST_X_PREV],
            par[P_COMM_INTERVAL_S],
            par[P_SPAACE_T_PRED_S],
            par[P_SPAACE_M],
            par[P_SPAACE_RELATIVE] != 0.0,
            par[P_SPAACE_X_MIN],
            par[P_SPAACE_X_MAX],
        )
        if out != x_sp:
            st[ST_DECISIONS] += 1.0
    elif kind == KIND_RL_SPAACE:
        out = _rl_spaace(
            par,
            st,
            q,
            n_sa,
            r_sum,
            head,
            succ_state,
            succ_count,
            succ_next,
            pool_used,
            x_sp,
            x,
            t_s,
            rng,
            learn,
            epsilon,
        )
    elif kind == KIND_EXTERNAL:
        out = _external_observe(par, st, x_sp, x, t_s, learn)
    else:
        _set_error(st, ERR_BAD_KIND)
        out = x_sp
    st[ST_X_SP_PREV] = x_sp
    st[ST_X_PREV] = x
    st[ST_X_SP_ISSUED] = out
    return out


@numba.njit(cache=True)
def end_run(st):
    """Close the run: a still-active transient is truncated (not terminal, no update)."""
    if st[ST_ACTIVE] != 0.0:
        st[ST_TERMINAL_REASON] = REASON_TRUNCATED
    st[ST_ACTIVE] = 0.0
    st[ST_HAS_PENDING] = 0.0
