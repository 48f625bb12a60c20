"""Slot layout of the per-inverter supervision vectors `par` (settings) and `st` (state).

Shared by the closed loop (rlspaace.engine), the controllers (rlspaace.control) and the
trainer (rlspaace.rl), so it sits at the bottom of the import graph and imports only numpy.
Both vectors are float64[:] so that one numba signature serves every controller kind;
integer quantities are stored as exact float64 values. The closed loop keeps `par` as a
2-D array (n_inverters, N_PAR) and `st` as (n_inverters, N_ST) and passes row k to `decide`.

Everything the kernels need is named here; nothing else in the tree may hard-code a slot.
Defaults of the settings live in the scenario schema only (rlspaace.scenario.schema).
"""

from __future__ import annotations

import numpy as np

# --- controller kinds ---------------------------------------------------------------------
KIND_BASELINE = 0  # x'_sp = x_sp
KIND_SPAACE = 1  # eq. 4, linear predictor
KIND_RL_SPAACE = 2  # eq. 1, tabular model-based RTDP
KIND_EXTERNAL = 3  # eq. 1 with m chosen outside the kernel (control.supplementary.external_act)

#: every kernel kind by name: the one list (make_par's check and the registry's kernel_kind read it)
KIND_NAMES = {"baseline": KIND_BASELINE, "spaace": KIND_SPAACE, "rl_spaace": KIND_RL_SPAACE, "external": KIND_EXTERNAL}

# --- paradigms (index of the Q-table inside an agent) --------------------------------------
PARADIGM_NONE = -1  # controller inactive
PARADIGM_INCREASE = 0  # set point increase: x'_sp = (1 - m) x_sp
PARADIGM_DECREASE = 1  # set point decrease: x'_sp = (1 + m) x_sp
PARADIGM_DISTURBANCE = 2  # x_sp unchanged, external disturbance: x'_sp = (1 + m) x_sp
N_PARADIGMS = 3
PARADIGM_NAMES = ("increase", "decrease", "disturbance")

# --- disturbance normalisation modes --------------------------------------------------------
DIST_SCALE_SETPOINT = 0  # scale = max(|x_sp|, scale_floor)
DIST_SCALE_FIXED = 1  # scale = scale_floor (an absolute pu value)

# --- terminal reasons (st[ST_TERMINAL_REASON], the most recent one) ------------------------
REASON_NONE = 0  # no transient ended yet, or one is running
REASON_SETTLED = 1  # |e|/scale inside the settle band for settle_count decisions
REASON_VIOLATION = 2  # limit band beyond the target crossed while learning (terminal)
REASON_RESTARTED = 3  # a new set point change arrived during a transient (truncation)
REASON_TRUNCATED = 4  # end of run while a transient was active (set by end_run)

# --- error codes (st[ST_ERROR], first error wins) ------------------------------------------
ERR_NONE = 0
ERR_POOL_FULL = 1  # successor pool had no free entry; that transition was not recorded
ERR_NONFINITE = 2  # x or x_sp was NaN/inf; set point passed through unchanged
ERR_TABLE_SHAPE = 3  # tables too small for this par (agent index, states or actions)
ERR_BAD_KIND = 4

MAX_ACTIONS = 16  # m-value slots reserved per paradigm in `par`

# --- par: scalar settings ------------------------------------------------------------------
P_KIND = 0  # controller kind (KIND_*)
P_AGENT = 1  # row of the agent tables used by this inverter (RL-SPAACE only)
P_COMM_INTERVAL_S = 2  # s, time between two decide() calls (T of eq. 4, dt of de/dt)
P_SPAACE_M = 3  # 1, SPAACE scaling factor m
P_SPAACE_T_PRED_S = 4  # s, SPAACE prediction horizon
P_SPAACE_RELATIVE = 5  # 0: x_min/x_max in pu; 1: x_min = lo_frac x_sp, x_max = hi_frac x_sp
P_SPAACE_X_MIN = 6  # pu (absolute) or fraction of x_sp (relative)
P_SPAACE_X_MAX = 7  # pu (absolute) or fraction of x_sp (relative)
P_SP_CHANGE_TOL = 8  # pu, |x_sp - x_sp_prev| above this is a set point change
P_TRIGGER_BAND = 9  # 1, disturbance starts when |e| > trigger_band * scale
P_SETTLE_BAND = 10  # 1, settled when |e|/scale <= settle_band ...
P_SETTLE_COUNT = 11  # decisions, ... for this many consecutive decisions
P_LIMIT_BAND = 12  # 1, violation band beyond the target, fraction of max(|x_sp|, floor)
P_SCALE_FLOOR = 13  # pu, lower bound of |x_sp| in the disturbance scale and limit band
P_DIST_SCALE_MODE = 14  # DIST_SCALE_*
P_LAMBDA = 15  # 1, penalty on |delta m| in eq. 2
P_GAMMA = 16  # 1, discount factor of eq. 3
P_VIOLATION_REWARD = 17  # reward on a limit violation (-1000 in the paper)
P_N_E = 18  # number of e_norm bins
P_N_DE = 19  # number of de_norm/dt bins
P_LIMIT_OF_STEP = 20  # 1: set point steps measure the limit band on max(|x_sp|, |step|)
P_PASS_IN_BAND = 21  # 1: inside the settle band x'_sp = x_sp (eq. 1 'otherwise'), as forced action m = 0
P_VIOLATION_TERMINAL = 22  # 1: a limit violation ends the transient while learning (paper); 0: reward only
P_DELAY_INTERVALS = 23  # communication intervals between decide() and the primary controller (>= 0)
P_TRIGGER_T_PRED_S = 24  # s, disturbance state, in-band test and trigger on e + t_pred de/dt (0: on e)
P_ONSET_STATE = 25  # 1: a disturbance's first decision has its own state, index n_e * n_de (0: its (e, de/dt) bin)
P_PARADIGM_BASE = 26  # first slot of the per-paradigm blocks

# --- par: per-paradigm block, at P_PARADIGM_BASE + p * PB_SIZE + PB_* -----------------------
PB_E_LO = 0  # 1, lower edge of the e_norm range
PB_E_HI = 1  # 1, upper edge of the e_norm range
PB_DE_LO = 2  # 1/s, lower edge of the de_norm/dt range
PB_DE_HI = 3  # 1/s, upper edge of the de_norm/dt range
PB_SIGN = 4  # x'_sp = (1 + sign * m) x_sp: -1 increase, +1 decrease and disturbance
PB_N_ACTIONS = 5  # number of m values
PB_DEFAULT_ACTION = 6  # action of the greedy policy in a never-visited state (smallest |m|)
PB_ACTION_OF_SCALE = 7  # 1: x'_sp = x_sp + sign * m * scale (m in units of the step); 0: eq. 1
PB_M0 = 8  # first of MAX_ACTIONS m values
PB_SIZE = PB_M0 + MAX_ACTIONS

N_PAR = P_PARADIGM_BASE + N_PARADIGMS * PB_SIZE

# --- st: mutable state ---------------------------------------------------------------------
ST_INITIALISED = 0  # 0 until the first decide() call stored x_sp_prev and x_prev
ST_X_SP_PREV = 1  # pu, x_sp at the previous decision
ST_X_PREV = 2  # pu, x at the previous decision
ST_ACTIVE = 3  # 1 while a transient is being controlled
ST_LOCKED = 4  # 1 after a learning-terminal violation: idle until the next set point change
ST_PARADIGM = 5  # PARADIGM_* of the running (or last) transient
ST_SCALE = 6  # pu, normalisation scale of e of the running transient
ST_SETTLE_RUN = 7  # decisions, consecutive decisions inside the settle band
ST_VIOLATED = 8  # 1 if the current decision is beyond the limit band
ST_E_NORM = 9  # 1, e/scale at the current decision
ST_DE_NORM_PER_S = 10  # 1/s, d(e/scale)/dt at the current decision
ST_STATE = 11  # discrete state index of the current decision (-1 if inactive)
ST_HAS_PENDING = 12  # 1 if (pend_state, pend_action) awaits its successor
ST_PEND_STATE = 13  # state index of the previous decision
ST_PEND_ACTION = 14  # action index of the previous decision
ST_PEND_DM = 15  # 1, |m(pend_action) - m(action before it)|, for the reward of eq. 2
ST_M_PREV = 16  # 1, m of the last issued action (0 at the start of a transient)
ST_X_SP_ISSUED = 17  # pu, the last x'_sp returned
ST_T_START_S = 18  # s, time the running (or last) transient started
ST_T_LAST_S = 19  # s, time of the last decide() call
ST_RETURN = 20  # sum of rewards since the state vector was created
ST_DECISIONS = 21  # RL decisions taken (actions chosen); SPAACE: adjusted decisions
ST_EXPLORATORY = 22  # RL decisions that were epsilon-random
ST_TRANSIENTS = 23  # transients started
ST_SETTLED = 24  # transients ended by settling
ST_VIOLATIONS = 25  # entries into the violation band
ST_RESTARTS = 26  # transients cut short by a new set point change
ST_TERMINAL_REASON = 27  # REASON_* of the most recent transient end
ST_ERROR = 28  # ERR_* (first error wins)
ST_N_UPDATES = 29  # model updates (recorded transitions)
ST_QUIET_RUN = 30  # decisions, consecutive idle decisions with the predicted error in the settle band

N_ST = 31

#: Engine constants that are not scenario settings: a set point change is any move of x_sp
#: above SP_CHANGE_TOL_PU; the disturbance scale and the limit band use |x_sp| no smaller
#: than SCALE_FLOOR_PU.
SP_CHANGE_TOL_PU = 1e-6
SCALE_FLOOR_PU = 0.1

#: make_par's SPAACE keywords: required, None allowed unless kind is SPAACE
SPAACE_KEYWORDS = ("spaace_m", "spaace_t_pred_s", "spaace_relative", "spaace_x_min", "spaace_x_max")


def paradigm_slot(p: int, field: int) -> int:
    """Index in `par` of `field` (PB_*) of paradigm `p`."""
    return P_PARADIGM_BASE + p * PB_SIZE + field


def make_par(
    kind: int | str,
    *,
    comm_interval_s: float,
    delay_intervals: int,
    spaace_m: float | None,
    spaace_t_pred_s: float | None,
    spaace_relative: bool | None,
    spaace_x_min: float | None,
    spaace_x_max: float | None,
    trigger_band: float,
    trigger_t_pred_s: float,
    onset_state: bool,
    settle_band: float,
    settle_count: int,
    limit_band: float,
    limit_of_step: bool,
    pass_in_band: bool,
    violation_terminal: bool,
    dist_scale_mode: int,
    lam: float,
    gamma: float,
    violation_reward: float,
    n_e: int,
    n_de: int,
    e_range: tuple,
    de_range_per_s: tuple,
    m_values: tuple,
    action_of_scale: tuple,
    agent: int = 0,
    sp_change_tol: float = SP_CHANGE_TOL_PU,
    scale_floor: float = SCALE_FLOOR_PU,
) -> np.ndarray:
    """Validated float64 `par` vector of length N_PAR for one inverter.

    Every setting is required (the scenario schema holds the defaults); the SPAACE ones
    (SPAACE_KEYWORDS) may be None for the other kinds. `delay_intervals` is the transport
    delay of the command channel in communication intervals. `e_range`, `de_range_per_s`,
    `m_values` and `action_of_scale` are per paradigm (increase, decrease, disturbance).
    Ranges are of e_norm = e/scale (1) and of d(e_norm)/dt (1/s).
    """
    kind = _kind_number(kind)
    spaace = {
        "spaace_m": spaace_m,
        "spaace_t_pred_s": spaace_t_pred_s,
        "spaace_relative": spaace_relative,
        "spaace_x_min": spaace_x_min,
        "spaace_x_max": spaace_x_max,
    }
    missing = [k for k, v in spaace.items() if v is None]
    if kind == KIND_SPAACE and missing:
        raise ValueError("a SPAACE controller needs " + ", ".join(missing) + " (received None)")
    if missing:  # unused by this kind: stored as zeros
        spaace_m, spaace_t_pred_s, spaace_relative, spaace_x_min, spaace_x_max = 0.0, 0.0, False, 0.0, 0.0
    _check_channel(comm_interval_s, delay_intervals)
    _check_settings(
        {
            "spaace_t_pred_s >= 0": spaace_t_pred_s >= 0,
            "spaace_x_min <= spaace_x_max": spaace_x_min <= spaace_x_max,
            "sp_change_tol > 0": sp_change_tol > 0,
            "0 <= settle_band < trigger_band": 0 <= settle_band < trigger_band,
            "trigger_t_pred_s >= 0": trigger_t_pred_s >= 0,
            "settle_band < limit_band": settle_band < limit_band,
            "settle_count >= 1": settle_count >= 1,
            "scale_floor > 0": scale_floor > 0,
            "0 <= gamma < 1": 0 <= gamma < 1,
            "lam >= 0": lam >= 0,
            "n_e >= 1 and n_de >= 1": n_e >= 1 and n_de >= 1,
            "agent >= 0": agent >= 0,
            "dist_scale_mode in (0, 1)": dist_scale_mode in (DIST_SCALE_SETPOINT, DIST_SCALE_FIXED),
        }
    )
    if not (len(e_range) == len(de_range_per_s) == len(m_values) == len(action_of_scale) == N_PARADIGMS):
        raise ValueError("e_range, de_range_per_s, m_values and action_of_scale need one entry per paradigm")

    par = np.zeros(N_PAR)
    par[P_KIND] = kind
    par[P_AGENT] = agent
    par[P_COMM_INTERVAL_S] = comm_interval_s
    par[P_DELAY_INTERVALS] = int(delay_intervals)
    par[P_SPAACE_M] = spaace_m
    par[P_SPAACE_T_PRED_S] = spaace_t_pred_s
    par[P_SPAACE_RELATIVE] = 1.0 if spaace_relative else 0.0
    par[P_SPAACE_X_MIN] = spaace_x_min
    par[P_SPAACE_X_MAX] = spaace_x_max
    par[P_SP_CHANGE_TOL] = sp_change_tol
    par[P_TRIGGER_BAND] = trigger_band
    par[P_TRIGGER_T_PRED_S] = trigger_t_pred_s
    par[P_ONSET_STATE] = 1.0 if onset_state else 0.0
    par[P_SETTLE_BAND] = settle_band
    par[P_SETTLE_COUNT] = settle_count
    par[P_LIMIT_BAND] = limit_band
    par[P_LIMIT_OF_STEP] = 1.0 if limit_of_step else 0.0
    par[P_PASS_IN_BAND] = 1.0 if pass_in_band else 0.0
    par[P_VIOLATION_TERMINAL] = 1.0 if violation_terminal else 0.0
    par[P_SCALE_FLOOR] = scale_floor
    par[P_DIST_SCALE_MODE] = dist_scale_mode
    par[P_LAMBDA] = lam
    par[P_GAMMA] = gamma
    par[P_VIOLATION_REWARD] = violation_reward
    par[P_N_E] = n_e
    par[P_N_DE] = n_de
    for p in range(N_PARADIGMS):
        _write_paradigm(par, p, e_range[p], de_range_per_s[p], m_values[p], action_of_scale[p])
    return par


def _kind_number(kind: int | str) -> int:
    """KIND_* of a kind number or name (KIND_NAMES), or a ValueError listing the valid ones."""
    if isinstance(kind, str):
        if kind not in KIND_NAMES:
            raise ValueError(f"unknown controller kind {kind!r}; valid: {sorted(KIND_NAMES)}")
        kind = KIND_NAMES[kind]
    if kind not in KIND_NAMES.values():
        raise ValueError(f"kind must be one of {sorted(KIND_NAMES.values())}, got {kind}")
    return kind


def _check_settings(checks: dict[str, bool]) -> None:
    """A ValueError naming every condition (its key) that does not hold."""
    bad = [k for k, ok in checks.items() if not ok]
    if bad:
        raise ValueError("invalid controller settings, need: " + "; ".join(bad))


#: direction of x'_sp per paradigm (increase pulls back, decrease and disturbance push)
_SIGNS = (-1.0, 1.0, 1.0)


def _write_paradigm(par: np.ndarray, p: int, e_range, de_range_per_s, m_values, action_of_scale: bool) -> None:
    """The slots of paradigm `p`: state ranges, sign, actions (checked here)."""
    (e_lo, e_hi), (de_lo, de_hi) = e_range, de_range_per_s
    m = np.asarray(m_values, dtype=np.float64)
    name = PARADIGM_NAMES[p]
    if not (e_lo < e_hi and de_lo < de_hi):
        raise ValueError(f"{name}: ranges need lo < hi, got e {e_range}, de {de_range_per_s}")
    if not (1 <= m.size <= MAX_ACTIONS) or not np.all(np.isfinite(m)):
        raise ValueError(f"{name}: need 1..{MAX_ACTIONS} finite m values, got {m.size}")
    par[paradigm_slot(p, PB_E_LO)] = e_lo
    par[paradigm_slot(p, PB_E_HI)] = e_hi
    par[paradigm_slot(p, PB_DE_LO)] = de_lo
    par[paradigm_slot(p, PB_DE_HI)] = de_hi
    par[paradigm_slot(p, PB_SIGN)] = _SIGNS[p]
    par[paradigm_slot(p, PB_N_ACTIONS)] = m.size
    par[paradigm_slot(p, PB_ACTION_OF_SCALE)] = 1.0 if action_of_scale else 0.0
    # argmin picks the lowest index on ties, like the greedy policy
    par[paradigm_slot(p, PB_DEFAULT_ACTION)] = int(np.argmin(np.abs(m)))
    par[paradigm_slot(p, PB_M0) : paradigm_slot(p, PB_M0) + m.size] = m


def make_baseline_par(*, comm_interval_s: float, delay_intervals: int) -> np.ndarray:
    """`par` of a baseline controller (x'_sp = x_sp): it reads no RL-SPAACE or SPAACE slot."""
    _check_channel(comm_interval_s, delay_intervals)
    par = np.zeros(N_PAR)
    par[P_KIND] = KIND_BASELINE
    par[P_COMM_INTERVAL_S] = comm_interval_s
    par[P_DELAY_INTERVALS] = int(delay_intervals)
    return par


def _check_channel(comm_interval_s: float, delay_intervals: int) -> None:
    bad = []
    if not comm_interval_s > 0:
        bad.append(f"comm_interval_s > 0 (received {comm_interval_s!r})")
    if not (int(delay_intervals) == delay_intervals and delay_intervals >= 0):
        bad.append(f"delay_intervals a whole number >= 0 (received {delay_intervals!r})")
    if bad:
        raise ValueError("invalid controller settings, need: " + "; ".join(bad))


def n_states(par: np.ndarray) -> int:
    """Number of non-terminal states, n_e * n_de (+ 1, the onset state, with onset_state); the
    terminal state has this index."""
    return int(par[P_N_E]) * int(par[P_N_DE]) + int(par[P_ONSET_STATE])


def n_actions_max(par: np.ndarray) -> int:
    """Largest action count over the paradigms: the table width this par needs."""
    return max(int(par[paradigm_slot(p, PB_N_ACTIONS)]) for p in range(N_PARADIGMS))


def m_values(par: np.ndarray, p: int) -> np.ndarray:
    """The m values of paradigm `p` (a copy)."""
    n = int(par[paradigm_slot(p, PB_N_ACTIONS)])
    return par[paradigm_slot(p, PB_M0) : paradigm_slot(p, PB_M0) + n].copy()


def new_state(n_inverters: int | None = None) -> np.ndarray:
    """Fresh `st`: zeros with no pending transition and state index -1.

    With `n_inverters`, a (n_inverters, N_ST) array, one row per inverter.
    """
    shape = (N_ST,) if n_inverters is None else (n_inverters, N_ST)
    st = np.zeros(shape)
    st[..., ST_PARADIGM] = PARADIGM_NONE
    st[..., ST_STATE] = -1
    st[..., ST_PEND_STATE] = -1
    st[..., ST_PEND_ACTION] = -1
    return st
