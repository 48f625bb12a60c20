"""Transient classifier of RL-SPAACE (the 'secondary logic' of eq. 1).

Per decision it decides whether a transient is running, which paradigm it belongs to, its
normalisation scale, and whether it ended (settled) or crossed the limit band.

* |x_sp - x_sp_prev| > sp_change_tol starts (or restarts) a transient: INCREASE if the
  change is positive, DECREASE if negative; scale = |change|.
* otherwise an idle, unlocked controller with |x_sp - x_hat| > trigger_band * dscale starts
  DISTURBANCE with scale = dscale, dscale = max(|x_sp|, floor) or floor (dist_scale_mode);
  x_hat = x + t_pred (x - x_prev)/T is SPAACE's predictor (eq. 4) with t_pred =
  trigger_t_pred_s (0: x itself), so a fast disturbance starts in its first sample.
* violation, beyond the target, ref = max(|x_sp|, floor):
  increase x > x_sp + band*ref; decrease x < x_sp - band*ref; disturbance |e| > band*ref.
  While learning it ends the transient (terminal) and locks the controller idle until the
  next set point change; in evaluation the controller stays active.
* settled: |e|/scale <= settle_band for settle_count consecutive decisions (terminal).

The caller (decide) stores x_sp and x as the previous values after this call.
"""

from __future__ import annotations

import numba

from rlspaace.control.spaace import spaace_predict
from rlspaace.slots import (
    DIST_SCALE_FIXED,
    P_COMM_INTERVAL_S,
    P_DIST_SCALE_MODE,
    P_LIMIT_BAND,
    P_LIMIT_OF_STEP,
    P_SCALE_FLOOR,
    P_SETTLE_BAND,
    P_SETTLE_COUNT,
    P_SP_CHANGE_TOL,
    P_TRIGGER_BAND,
    P_TRIGGER_T_PRED_S,
    P_VIOLATION_TERMINAL,
    PARADIGM_DECREASE,
    PARADIGM_DISTURBANCE,
    PARADIGM_INCREASE,
    REASON_RESTARTED,
    REASON_SETTLED,
    REASON_VIOLATION,
    ST_ACTIVE,
    ST_DE_NORM_PER_S,
    ST_E_NORM,
    ST_HAS_PENDING,
    ST_LOCKED,
    ST_M_PREV,
    ST_PARADIGM,
    ST_QUIET_RUN,
    ST_RESTARTS,
    ST_SCALE,
    ST_SETTLE_RUN,
    ST_SETTLED,
    ST_T_START_S,
    ST_TERMINAL_REASON,
    ST_TRANSIENTS,
    ST_VIOLATED,
    ST_VIOLATIONS,
    ST_X_PREV,
    ST_X_SP_PREV,
)

STATUS_IDLE = 0  # no transient: pass x_sp through
STATUS_ACTIVE = 1  # transient running: the agent acts
STATUS_SETTLED = 2  # transient ended by settling at this decision (terminal)
STATUS_VIOLATION_END = 3  # transient ended by a violation while learning (terminal)


@numba.njit(cache=True)
def disturbance_scale(par, x_sp):
    """Normalisation scale of a disturbance transient (pu)."""
    floor = par[P_SCALE_FLOOR]
    if par[P_DIST_SCALE_MODE] == DIST_SCALE_FIXED:
        return floor
    return max(abs(x_sp), floor)


@numba.njit(cache=True, inline="always")
def observed_e_norm(par, st):
    """The e_norm the agent sees: measured, or for a disturbance the predicted e_norm +
    trigger_t_pred_s de_norm/dt (a fast rise that has barely begun is not 'in band')."""
    e = st[ST_E_NORM]
    if st[ST_PARADIGM] == PARADIGM_DISTURBANCE:
        e += par[P_TRIGGER_T_PRED_S] * st[ST_DE_NORM_PER_S]
    return e


@numba.njit(cache=True, inline="always")
def in_settle_band(par, st):
    """|observed e_norm| <= settle_band."""
    return abs(observed_e_norm(par, st)) <= par[P_SETTLE_BAND]


@numba.njit(cache=True)
def is_violation(paradigm, x_sp, x, band, floor):
    """True if x is beyond the limit band on the far side of the target."""
    lim = band * max(abs(x_sp), floor)
    if paradigm == PARADIGM_INCREASE:
        return x > x_sp + lim
    if paradigm == PARADIGM_DECREASE:
        return x < x_sp - lim
    return abs(x_sp - x) > lim


@numba.njit(cache=True)
def start_transient(st, paradigm, scale, t_s):
    """Begin a transient: fresh settle counter, no pending transition, m_prev = 0."""
    st[ST_ACTIVE] = 1.0
    st[ST_LOCKED] = 0.0
    st[ST_PARADIGM] = paradigm
    st[ST_SCALE] = scale
    st[ST_SETTLE_RUN] = 0.0
    st[ST_VIOLATED] = 0.0
    st[ST_HAS_PENDING] = 0.0
    st[ST_M_PREV] = 0.0
    st[ST_T_START_S] = t_s
    st[ST_TRANSIENTS] += 1.0
    st[ST_QUIET_RUN] = 0.0


@numba.njit(cache=True, inline="always")
def _disturbance_starts(par, st, x_sp, x, dscale):
    """|e| > trigger_band, or, with trigger_t_pred_s, the predicted |e| once the response has
    been quiet (predicted |e| within the settle band) for settle_hold_decisions idle
    decisions: a disturbance from steady state is met in its first sample, while the
    ring-down after a transient (small e, steep slope) does not start a new one."""
    band = par[P_TRIGGER_BAND] * dscale
    if abs(x_sp - x) > band:
        return True
    if par[P_TRIGGER_T_PRED_S] == 0.0:
        return False
    x_hat = spaace_predict(x, st[ST_X_PREV], par[P_COMM_INTERVAL_S], par[P_TRIGGER_T_PRED_S])
    armed = st[ST_QUIET_RUN] >= par[P_SETTLE_COUNT]
    if abs(x_sp - x_hat) <= par[P_SETTLE_BAND] * dscale:
        st[ST_QUIET_RUN] += 1.0
    else:
        st[ST_QUIET_RUN] = 0.0
    return armed and abs(x_sp - x_hat) > band


@numba.njit(cache=True)
def classify(par, st, x_sp, x, t_s, learn):
    """Advance the classifier by one decision; returns STATUS_*.

    When the result is not STATUS_IDLE, st holds e_norm = (x_sp - x)/scale and
    de_norm/dt = -(x - x_prev)/(scale T) (x_sp is constant within a transient).
    """
    change = x_sp - st[ST_X_SP_PREV]
    if abs(change) > par[P_SP_CHANGE_TOL]:
        if st[ST_ACTIVE] != 0.0:
            st[ST_RESTARTS] += 1.0
            st[ST_TERMINAL_REASON] = REASON_RESTARTED
        paradigm = PARADIGM_INCREASE if change > 0.0 else PARADIGM_DECREASE
        start_transient(st, paradigm, abs(change), t_s)
    elif st[ST_ACTIVE] == 0.0 and st[ST_LOCKED] == 0.0:
        dscale = disturbance_scale(par, x_sp)
        if _disturbance_starts(par, st, x_sp, x, dscale):
            start_transient(st, PARADIGM_DISTURBANCE, dscale, t_s)
    if st[ST_ACTIVE] == 0.0:
        st[ST_VIOLATED] = 0.0
        return STATUS_IDLE

    scale = st[ST_SCALE]
    e_norm = (x_sp - x) / scale
    st[ST_E_NORM] = e_norm
    st[ST_DE_NORM_PER_S] = -(x - st[ST_X_PREV]) / (scale * par[P_COMM_INTERVAL_S])

    floor = par[P_SCALE_FLOOR]
    if par[P_LIMIT_OF_STEP] != 0.0 and st[ST_PARADIGM] != PARADIGM_DISTURBANCE:
        # a step down to a small set point: 20 % of the target alone is a few hundredths of
        # a pu, which every release of a held x'_sp crosses; measure the band on the step too
        floor = max(floor, scale)
    viol = is_violation(int(st[ST_PARADIGM]), x_sp, x, par[P_LIMIT_BAND], floor)
    if viol and st[ST_VIOLATED] == 0.0:
        st[ST_VIOLATIONS] += 1.0
    st[ST_VIOLATED] = 1.0 if viol else 0.0

    if abs(e_norm) <= par[P_SETTLE_BAND]:
        st[ST_SETTLE_RUN] += 1.0
    else:
        st[ST_SETTLE_RUN] = 0.0

    if viol and learn and par[P_VIOLATION_TERMINAL] != 0.0:
        st[ST_ACTIVE] = 0.0
        st[ST_LOCKED] = 1.0
        st[ST_TERMINAL_REASON] = REASON_VIOLATION
        return STATUS_VIOLATION_END
    if st[ST_SETTLE_RUN] >= par[P_SETTLE_COUNT]:
        st[ST_ACTIVE] = 0.0
        st[ST_SETTLED] += 1.0
        st[ST_TERMINAL_REASON] = REASON_SETTLED
        return STATUS_SETTLED
    return STATUS_ACTIVE
