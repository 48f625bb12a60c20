"""One compiled call that steps N plants one communication interval each, or starts them (numba).

Per plant i with todo[i] == DO_STEP it does what SetpointEnv.step does, in the same order:
read the return, answer an awaited decision with the action's m
(rlspaace.engine.loop.act_external), advance the interval through the engine's own loop
(rlspaace.engine.loop.run's, engine.loop._steps, with the plant's own scratch buffers; no
recording), then the reward, termination, truncation and
observation. With todo[i] == DO_START it does what SetpointEnv.start does after building
the simulation: advance whole intervals until the first awaited decision or the run's end,
then the observation (the caller sets the reward and flags autoreset gives). A plant with
DO_NOTHING is left alone. The plants' arguments are those of Simulation.advance plus the
engine loop's two scratch buffers, one tuple per plant, each in a PlantBox (one numba
StructRef) in a typed List.

A plant's step runs without numba's reference counting (_nrt=False, as the engine's own
loop engine.loop._steps, which it calls): counting cost a pair of atomic operations on each
of the tuple's ~75 arrays per plant and step (the typed List's iterator hands out an owned
item), ~460 of them per interval. The box has one meminfo, so iterating the List counts one
reference, and _plant reads the box's tuple through _borrowed without counting any.
"""

from __future__ import annotations

from numba import njit, types
from numba.core import cgutils, errors
from numba.core.runtime.nrtdynmod import _meminfo_struct_type
from numba.experimental import structref
from numba.extending import intrinsic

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


@structref.register
class PlantBoxType(types.StructRef):
    def preprocess_fields(self, fields):
        return tuple((name, types.unliteral(t)) for name, t in fields)


class PlantBox(structref.StructRefProxy):
    """One tuple (a plant's engine arguments, or step_batch's context) behind one meminfo."""


structref.define_proxy(PlantBox, PlantBoxType, ["args"])


@intrinsic
def _borrowed(typingctx, box):
    """box.args without a reference (the box's payload read in place); for _nrt=False code
    only, which never releases what it reads."""
    sig = box.field_dict["args"](box)

    def codegen(context, builder, sig, args):
        if context.enable_nrt:  # a counted caller would release what it never took
            raise errors.NumbaError("_borrowed is for _nrt=False functions only")
        meminfo = cgutils.create_struct_proxy(sig.args[0])(context, builder, value=args[0]).meminfo
        mi = builder.bitcast(meminfo, _meminfo_struct_type.as_pointer())
        data = builder.load(cgutils.gep_inbounds(builder, mi, 0, 3))  # NRT_MemInfo.data
        payload_type = sig.args[0].get_data_type()
        ptr = builder.bitcast(data, context.get_value_type(payload_type).as_pointer())
        return cgutils.create_struct_proxy(payload_type)(context, builder, ref=ptr).args

    return sig, codegen


@njit(cache=True)
def box(args):
    """A PlantBox of the tuple args."""
    return PlantBox(args)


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
    """One Simulation.advance(n_steps) of `plant` from step step0 (engine.loop.run with the
    plant's own scratch buffers, zeroed as run's are); the engine's status code."""
    net, state, inv, sup, tab, ev, rec, diag, dt_s, v_bound, from_rest, work, to_dec = plant
    for j in range(work.shape[0]):
        work[j] = 0.0
    return K._steps(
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
        work,
        to_dec,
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
    """plants[i] = a PlantBox of plant (typed List.__setitem__ without resolving the tuple's
    type per call)."""
    plants[i] = PlantBox(plant)


#: _plant's results beside the engine's status (written to status[i])
LEFT, STEPPED, ENDED, STARTED, FAILED = 0, 1, 2, 3, 4


@njit(cache=True, _nrt=False)
def _plant(pbox, i, cbox):
    """step_batch's work on plant i (the plant in pbox, step_batch's context in cbox): LEFT,
    STEPPED, ENDED (stepped and its run ended), STARTED or FAILED (the engine's code in
    status[i])."""
    agent, todo, actions, m_table, m_count, m_lo, m_hi, obs_lo, obs_hi, out, rng = _borrowed(cbox)
    k, var, delay, steps_per_interval, learn, discrete = agent
    step_next, n_end, obs, reward, terminated, truncated, done, status = out
    plant = _borrowed(pbox)
    do = todo[i]
    todo[i] = DO_STEP
    if do == DO_NOTHING:
        return LEFT
    state, sup = plant[1], plant[3]
    st = sup.st[k]
    if do == DO_START:
        code, step_next[i] = _start(plant, k, steps_per_interval, step_next[i], n_end[i], rng, learn)
        status[i] = code
        done[i] = False
        observe(st, obs_lo, obs_hi, obs[i])
        return FAILED if _failed(code) else STARTED
    ret0 = st[ST_RETURN]
    if st[ST_STATE] >= 0.0:  # awaits the agent's m (Simulation.awaits_action)
        _act(sup, state, k, var, delay, discrete, actions[i], m_table, m_count, m_lo, m_hi)
    code = _interval(plant, step_next[i], steps_per_interval, rng, learn)
    status[i] = code
    if _failed(code):
        return FAILED
    step_next[i] = state.step[0]
    reward[i] = st[ST_RETURN] - ret0
    ended = st[ST_ACTIVE] == 0.0 and not st[ST_STATE] >= 0.0
    reason = st[ST_TERMINAL_REASON]
    terminated[i] = ended and (reason == REASON_SETTLED or reason == REASON_VIOLATION)
    truncated[i] = (not terminated[i]) and step_next[i] - 1 >= n_end[i]
    done[i] = terminated[i] or truncated[i]
    observe(st, obs_lo, obs_hi, obs[i])
    return ENDED if done[i] else STEPPED


@njit(cache=True)
def step_batch(plants, ctx):
    """Step (todo[i] == DO_STEP) or start (DO_START) every plant i; the number of stepped
    plants whose run ended (terminated or truncated), or -1 - i if plant i's engine failed
    (the first such i). A step writes obs[i] (float64, clipped), reward[i], terminated[i],
    truncated[i], done[i] (either) and status[i] (the engine's code); a start obs[i],
    status[i] and done[i] = False.

    plants[i] = PlantBox((net, state, inverters, sup, tables, events, recorder, diag, dt_s,
    v_bound, from_rest, work, to_dec)): Simulation.advance's arguments and engine.loop.run's
    scratch buffers (work float64[9 + max(len(sup.watch), 1)], to_dec int64[n_inv]); ctx =
    PlantBox((agent, todo, actions, m_table, m_count, m_lo, m_hi, obs_lo, obs_hi, out, rng)):
    agent = (k, var, delay, steps_per_interval, learn, discrete): the agent inverter's index,
    tracked variable and channel delay, the interval's steps, learning, the action kind;
    out = (step_next, n_end, obs, reward, terminated, truncated, done, status): step_next[i]
    is the plant's next step (Simulation.step), advanced here, n_end[i] its last; rng the
    engine's generator. discrete: actions[i] indexes m_table[paradigm] (an index beyond the
    paradigm's m_count takes its last m); otherwise actions[i] is m, clipped to [m_lo, m_hi]
    of the paradigm. todo[i] is DO_STEP afterwards, for every plant.
    """
    failed = -1
    n_done = 0
    i = -1
    for pbox in plants:  # iterated: one reference counted per box
        i += 1
        r = _plant(pbox, i, ctx)
        if r == ENDED:
            n_done += 1
        elif r == FAILED and failed < 0:
            failed = i
    return n_done if failed < 0 else -1 - failed
