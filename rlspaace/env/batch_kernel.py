"""One compiled call that steps N plants one communication interval each, or starts them (numba).

Per plant i with todo[i] == DO_STEP it does what SetpointEnv.step does, in the same order:
read the return, answer an awaited decision with the action's m
(rlspaace.engine.loop.act_external), advance the interval through the engine's own loop
(rlspaace.engine.loop.run, no recording), then the reward, termination, truncation and
observation. With todo[i] == DO_START it does what SetpointEnv.start does after building
the simulation: advance whole intervals until the first awaited decision or the run's end,
then the observation (the caller sets the reward and flags autoreset gives). A plant with
DO_NOTHING is left alone. The plants' arguments are those of Simulation.advance, one tuple
per plant in a numba typed List.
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

#: engine.loop.run itself (the same Python function), inlined into step_batch so numba can
#: prune the reference counts of the ~60 arrays it unpacks from the plant on every call
_run = njit(inline="always")(K.run.py_func)

DO_NOTHING = 0
DO_STEP = 1
DO_START = 2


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


@njit(inline="always")
def _interval(plant, step0, n_steps, rng, learn):
    """One Simulation.advance(n_steps) of `plant` from step step0; the engine's status code."""
    net, state, inv, sup, tab, ev, rec, diag, dt_s, v_bound, from_rest = plant
    return _run(
        net,
        state,
        inv,
        sup,
        tab,
        ev,
        rec,
        K.Learning(rng, learn, 0.0),
        K.Span(step0, n_steps, dt_s, from_rest and step0 == 1),
        K.Guard(v_bound, K.I_BOUND_PU, diag),
    )


@njit(cache=True)
def _failed(code):
    return code != K.STATUS_OK and code != K.STATUS_WATCH


@njit(inline="always")
def _start(plant, k, steps_per_interval, step_next, n_end, rng, learn):
    """SetpointEnv.start's advance to the first awaited decision; the last status code."""
    st = plant[3].st[k]
    state = plant[1]
    code = K.STATUS_OK
    while not st[ST_STATE] >= 0.0 and not step_next - 1 >= n_end:
        code = _interval(plant, step_next, steps_per_interval, rng, learn)
        if _failed(code):
            return code, step_next
        step_next = state.step[0]
    return code, step_next


@njit(inline="always")
def _act(sup, state, k, var, delay, discrete, action, m_table, m_count, m_lo, m_hi):
    """Answer inverter k's awaited decision with `action`'s m (SetpointEnv._m_of, act_external)."""
    p = int(sup.st[k, ST_PARADIGM])
    if discrete:
        a = int(action)
        m = m_table[p, min(max(a, 0), m_count[p] - 1)]
    else:
        m = _clip(action, m_lo[p], m_hi[p])
    K.act_external(sup.par, sup.st, m, state.inv_st, sup.issued, sup.ring, sup.n_dec, k, var, delay)


@njit(cache=True)
def put(plants, i, plant):
    """plants[i] = plant (typed List.__setitem__ without resolving the tuple's type per call)."""
    plants[i] = plant


@njit(cache=True)
def step_batch(plants, ctx):
    """Step (todo[i] == DO_STEP) or start (DO_START) every plant i; the number of stepped
    plants whose run ended (terminated or truncated), or -1 - i if plant i's engine failed
    (the first such i). A step writes obs[i] (float64, clipped), reward[i], terminated[i],
    truncated[i], done[i] (either) and status[i] (the engine's code); a start obs[i],
    status[i] and done[i] = False.

    plants[i] = (net, state, inverters, sup, tables, events, recorder, diag, dt_s, v_bound,
    from_rest); ctx[0] = (agent, todo, actions, m_table, m_count, m_lo, m_hi, obs_lo, obs_hi,
    out, rng) (a typed List, so a call unboxes no array): agent = (k, var, delay,
    steps_per_interval, learn, discrete): the agent inverter's index, tracked variable and
    channel delay, the interval's steps, learning, the action kind; out = (step_next, n_end,
    obs, reward, terminated, truncated, done, status): step_next[i] is the plant's next step
    (Simulation.step), advanced here, n_end[i] its last; rng the engine's generator.
    discrete: actions[i] indexes m_table[paradigm] (an index beyond the paradigm's m_count
    takes its last m); otherwise actions[i] is m, clipped to [m_lo, m_hi] of the paradigm.
    todo[i] is DO_STEP afterwards, for every plant.
    """
    agent, todo, actions, m_table, m_count, m_lo, m_hi, obs_lo, obs_hi, out, rng = ctx[0]
    k, var, delay, steps_per_interval, learn, discrete = agent
    step_next, n_end, obs, reward, terminated, truncated, done, status = out
    failed = -1
    n_done = 0
    i = -1
    # iterated, not indexed: plants[i] costs a reference-count pair per array (~75, 1.4 us)
    for plant in plants:
        i += 1
        do = todo[i]
        todo[i] = DO_STEP
        if do == DO_NOTHING:
            continue
        state, sup = plant[1], plant[3]
        st = sup.st[k]
        if do == DO_START:
            code, step_next[i] = _start(plant, k, steps_per_interval, step_next[i], n_end[i], rng, learn)
            status[i] = code
            if _failed(code) and failed < 0:
                failed = i
            done[i] = False
            observe(st, obs_lo, obs_hi, obs[i])
            continue
        ret0 = st[ST_RETURN]
        if st[ST_STATE] >= 0.0:  # awaits the agent's m (Simulation.awaits_action)
            _act(sup, state, k, var, delay, discrete, actions[i], m_table, m_count, m_lo, m_hi)
        code = _interval(plant, step_next[i], steps_per_interval, rng, learn)
        status[i] = code
        if _failed(code):
            if failed < 0:
                failed = i
            continue
        step_next[i] = state.step[0]
        reward[i] = st[ST_RETURN] - ret0
        ended = st[ST_ACTIVE] == 0.0 and not st[ST_STATE] >= 0.0
        reason = st[ST_TERMINAL_REASON]
        terminated[i] = ended and (reason == REASON_SETTLED or reason == REASON_VIOLATION)
        truncated[i] = (not terminated[i]) and step_next[i] - 1 >= n_end[i]
        done[i] = terminated[i] or truncated[i]
        n_done += done[i]
        observe(st, obs_lo, obs_hi, obs[i])
    return n_done if failed < 0 else -1 - failed
