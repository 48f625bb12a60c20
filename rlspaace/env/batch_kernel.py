"""One compiled call that steps N plants one communication interval each (numba).

Per plant i it does what SetpointEnv.step does, in the same order: read the return, answer
an awaited decision with the action's m (rlspaace.engine.loop.act_external), advance the
interval through the engine's own loop (rlspaace.engine.loop.run, no recording), then the
reward, termination, truncation and observation. The plants' arguments are those of
Simulation.advance, one tuple per plant in a numba typed List.
"""

from __future__ import annotations

from numba import njit

from rlspaace.engine import loop as K
from rlspaace.slots import (
    REASON_SETTLED,
    REASON_VIOLATION,
    ST_ACTIVE,
    ST_DE_NORM_PER_S,
    ST_E_NORM,
    ST_PARADIGM,
    ST_RETURN,
    ST_STATE,
    ST_TERMINAL_REASON,
    ST_X_PREV,
    ST_X_SP_PREV,
)


@njit(cache=True)
def _clip(v, lo, hi):
    return min(max(v, lo), hi)


@njit(cache=True)
def observe(st, obs_lo, obs_hi, out):
    """SetpointEnv._obs64 of one inverter's controller row `st`, clipped, into out[5]."""
    active = st[ST_ACTIVE] != 0.0 or st[ST_STATE] >= 0.0
    out[0] = _clip(st[ST_E_NORM] if active else 0.0, obs_lo[0], obs_hi[0])
    out[1] = _clip(st[ST_DE_NORM_PER_S] if active else 0.0, obs_lo[1], obs_hi[1])
    out[2] = _clip(st[ST_X_PREV], obs_lo[2], obs_hi[2])
    out[3] = _clip(st[ST_X_SP_PREV], obs_lo[3], obs_hi[3])
    out[4] = _clip(st[ST_PARADIGM] if active else -1.0, obs_lo[4], obs_hi[4])


@njit(cache=True)
def step_batch(
    plants,
    live,
    k,
    var,
    delay,
    steps_per_interval,
    step_next,
    n_end,
    learn,
    rng,
    discrete,
    actions,
    m_table,
    m_count,
    m_lo,
    m_hi,
    obs_lo,
    obs_hi,
    obs,
    reward,
    terminated,
    truncated,
    status,
):
    """Step every plant i with live[i] one interval under actions[i]; writes obs[i] (float64,
    clipped), reward[i], terminated[i], truncated[i] and status[i] (the engine's code).

    plants[i] = (net, state, inverters, sup, tables, events, recorder, diag, dt_s, v_bound);
    step_next[i] is the plant's next step (Simulation.step), advanced here;
    k, var, delay: the agent inverter's index, tracked variable and channel delay. discrete:
    actions[i] indexes m_table[paradigm] (an index beyond the paradigm's m_count takes its
    last m); otherwise actions[i] is m, clipped to [m_lo, m_hi] of the paradigm.
    """
    for i in range(len(plants)):
        if not live[i]:
            continue
        net, state, inv, sup, tab, ev, rec, diag, dt_s, v_bound = plants[i]
        st = sup.st[k]
        ret0 = st[ST_RETURN]
        if st[ST_STATE] >= 0.0:  # awaits the agent's m (Simulation.awaits_action)
            p = int(st[ST_PARADIGM])
            if discrete:
                a = int(actions[i])
                m = m_table[p, min(max(a, 0), m_count[p] - 1)]
            else:
                m = _clip(actions[i], m_lo[p], m_hi[p])
            K.act_external(sup.par, sup.st, m, state.inv_st, sup.issued, sup.ring, sup.n_dec, k, var, delay)
        code = K.run(
            net,
            state,
            inv,
            sup,
            tab,
            ev,
            rec,
            K.Learning(rng, learn, 0.0),
            K.Span(step_next[i], steps_per_interval, dt_s, False),
            K.Guard(v_bound, K.I_BOUND_PU, diag),
        )
        status[i] = code
        if code != K.STATUS_OK and code != K.STATUS_WATCH:
            continue
        step_next[i] = state.step[0]
        reward[i] = st[ST_RETURN] - ret0
        ended = st[ST_ACTIVE] == 0.0 and not st[ST_STATE] >= 0.0
        reason = st[ST_TERMINAL_REASON]
        terminated[i] = ended and (reason == REASON_SETTLED or reason == REASON_VIOLATION)
        truncated[i] = (not terminated[i]) and step_next[i] - 1 >= n_end[i]
        observe(st, obs_lo, obs_hi, obs[i])
