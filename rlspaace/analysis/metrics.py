"""Transient-response metrics (../shared/DESIGN.md section 3; every field defined in docs/metrics.md).

Pure numpy, no plant knowledge. Conventions (all metrics use the *secondary* set point
``x_sp``; the issued ``x'_sp`` only enters the actuator-effort fields):

* The event window is ``[t_event_s, t_event_s + window_s)``.
* ``x_sp_before`` is the set point at the last sample before the event, ``target`` the set
  point at the event; ``step = target - x_sp_before``. ``x_pre`` is the measured value at
  the last sample before the event (the first sample if the event is at the start).
* Paper convention: excursions relative to ``|target|`` for steps (the paper's 265 % for
  1.0 -> 0.2 pu is relative to 0.2) and to ``|x_pre|`` for disturbances. Step convention
  (the ``*_step_pct`` fields): relative to ``|step|``; NaN for a disturbance.
* Vanishing reference: a reference below :data:`REFERENCE_FLOOR_PU` is replaced by the
  inverter's rating (1 pu), and ``pct_reference`` / ``step_pct_reference`` say which one
  was used ("target", "x_pre", "step" or "rating"): a load energised while i_d holds 0 pu
  measured |x_pre| = 1.5e-15 and gave 1.4e15 %. The settle and limit bands of a
  disturbance use the same reference.
* Not reached: a step whose response neither reaches its target nor enters the settle band
  in the window has ``reached`` 0 and no peak, overshoot, undershoot or rebound (NaN; the
  table prints "not reached"), never a "peak 0.0 %".
* ``peak_excursion_pct``: increase ``max x - target``, decrease ``target - min x``,
  disturbance the largest ``|x - x_pre|``; an excursion that does not happen is 0.
* ``overshoot_pct`` / ``undershoot_pct``: the largest ``x - target`` / ``target - x`` from
  the first sample at or beyond the target on (the whole window for a disturbance); 0 if
  it never gets there (``t_cross_s`` NaN then).
* ``rebound_pct``: the largest ``|x - target|`` after the first entry into the settle band
  (after having been outside it), if the response leaves the band again; else 0; NaN if it
  never enters.
* ``late_rebound_pct``: the largest ``|x - target|`` after the response first *settled*, i.e.
  stayed within the settle band for ``REBOUND_HOLD_S``: a passage through the band on the way
  to the first overshoot or undershoot does not count. 0 if it never leaves the band again
  after that; NaN if it never stays in the band that long.
* ``settling_time_s``: time from the event until ``|x - target|`` stays within
  ``settle_band`` times ``|step|`` (steps) or ``|target|`` (disturbances) to the end of the
  window. NaN if the last sample is outside the band (not settled in the window).
* ``rise_time_s`` (steps only): 10 % to 90 % of the way from ``x_sp_before`` to ``target``,
  first crossings, linearly interpolated. NaN if 90 % is never reached.
* ``s_e``: ``sqrt(sum e_k^2)`` over the error samples at the communication interval
  (``e = x_sp - x``); depends on the sampling. ``s_e_per_s``: ``sqrt(integral e^2 dt)`` by the
  trapezoidal rule over the same samples, pu*sqrt(s), comparable across intervals.
* ``iae``: trapezoidal integral of ``|e|`` over the window, pu*s.
* limit violations: samples beyond ``limit_band * |target|`` past the target (above for an
  increase, below for a decrease, either side for a disturbance); the large error during the
  rise of a step is not a violation. ``limit_violation_count`` counts separate excursions,
  ``limit_violation_time_s`` their total duration (each sample holds to the next).
* Actuator effort: ``u = x'_sp - x_sp`` at the controller's decision instants (the recorded
  samples at ``t = j * comm_interval_s``); ``actuator_moves`` counts ``|u_k - u_{k-1}| >
  MOVE_TOL_PU`` from the last decision before the event on, ``actuator_travel_pu`` is
  ``sum |u_k - u_{k-1}|``. A step of ``x_sp`` that ``x'_sp`` follows leaves ``u`` unchanged.
* Optional signals (keyword arrays, sampled with ``t_s``): a field whose signal is not
  given is NaN.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

PARADIGMS = ("increase", "decrease", "disturbance")
MOVE_TOL_PU = 1e-9  # |change of x'_sp - x_sp| above which a decision counts as a move (float noise is ~1e-16)
_GRID_TOL = 1e-6  # a sample is a decision instant if t / comm_interval_s is this close to an integer
#: smallest reference of a relative metric, pu of the inverter's rating: below it the rating
#: (1 pu) is the reference (5 % of rating: below the smallest set point change a study commands)
REFERENCE_FLOOR_PU = 0.05
RATING_PU = 1.0

NAN = float("nan")


@dataclass(frozen=True)
class EventMetrics:
    paradigm: str
    target: float
    step: float
    x_pre: float
    peak_value: float
    t_peak_s: float
    peak_excursion_pct: float
    peak_excursion_step_pct: float
    s_e: float
    settling_time_s: float
    rise_time_s: float
    iae: float
    limit_violation_count: int
    limit_violation_time_s: float
    n_samples: int
    # issue 10: what happened after the target was reached, the controller's effort, the limits
    t_cross_s: float = NAN
    overshoot_pct: float = NAN
    undershoot_pct: float = NAN
    overshoot_step_pct: float = NAN
    undershoot_step_pct: float = NAN
    rebound_pct: float = NAN
    rebound_step_pct: float = NAN
    late_rebound_pct: float = NAN
    late_rebound_step_pct: float = NAN
    s_e_per_s: float = NAN
    actuator_moves: float = NAN  # a whole number, NaN without x'_sp
    actuator_travel_pu: float = NAN
    saturation_time_frac: float = NAN
    max_current_pu: float = NAN
    pcc_voltage_min_pu: float = NAN
    pcc_voltage_max_pu: float = NAN
    # issue 21: which reference the relative fields used, and whether a step got to its target
    pct_reference: str = ""
    step_pct_reference: str = ""
    reached: int = 1

    def as_dict(self) -> dict:
        return asdict(self)


FIELD_UNITS = {  # unit of every EventMetrics field (docs/metrics.md lists the same)
    "paradigm": "",
    "target": "pu",
    "step": "pu",
    "x_pre": "pu",
    "peak_value": "pu",
    "t_peak_s": "s",
    "peak_excursion_pct": "%",
    "peak_excursion_step_pct": "%",
    "s_e": "pu",
    "settling_time_s": "s",
    "rise_time_s": "s",
    "iae": "pu*s",
    "limit_violation_count": "1",
    "limit_violation_time_s": "s",
    "n_samples": "1",
    "t_cross_s": "s",
    "overshoot_pct": "%",
    "undershoot_pct": "%",
    "overshoot_step_pct": "%",
    "undershoot_step_pct": "%",
    "rebound_pct": "%",
    "rebound_step_pct": "%",
    "late_rebound_pct": "%",
    "late_rebound_step_pct": "%",
    "s_e_per_s": "pu*sqrt(s)",
    "actuator_moves": "1",
    "actuator_travel_pu": "pu",
    "saturation_time_frac": "1",
    "max_current_pu": "pu",
    "pcc_voltage_min_pu": "pu",
    "pcc_voltage_max_pu": "pu",
    "pct_reference": "",
    "step_pct_reference": "",
    "reached": "1",
}


def _first_crossing(t: np.ndarray, y: np.ndarray, level: float, rising: bool) -> float:
    """Linearly interpolated time at which ``y`` first reaches ``level``; NaN if never."""
    reached = y >= level if rising else y <= level
    idx = np.flatnonzero(reached)
    if idx.size == 0:
        return float("nan")
    k = int(idx[0])
    if k == 0:
        return float(t[0])
    y0, y1 = y[k - 1], y[k]
    frac = (level - y0) / (y1 - y0) if y1 != y0 else 1.0
    return float(t[k - 1] + frac * (t[k] - t[k - 1]))


def _runs(mask: np.ndarray) -> int:
    """Number of contiguous True runs."""
    if mask.size == 0:
        return 0
    m = mask.astype(np.int8)
    return int(m[0] + np.count_nonzero(np.diff(m) == 1))


def _safe_ratio(num: float, den: float) -> float:
    return float(num / den) if den != 0 else float("nan")


def _pct(num: float, den: float) -> float:
    """100 num / den; NaN stays NaN, a zero reference gives NaN."""
    return 100.0 * _safe_ratio(num, den)


def _reference(value: float, name: str) -> tuple[float, str]:
    """|value| and ``name``, or the rating and "rating" when |value| is below the floor."""
    ref = abs(value)
    return (ref, name) if ref >= REFERENCE_FLOOR_PU else (RATING_PU, "rating")


def _after_crossing(tw, xw, target: float, paradigm: str, t_event_s: float) -> tuple[float, float, float]:
    """(t_cross_s, overshoot, undershoot) in pu: the largest excursions beyond the target on each
    side from the first sample at or beyond it; a disturbance starts at its target (k = 0)."""
    if paradigm == "disturbance":
        k = 0
    else:
        reached = np.flatnonzero(xw >= target if paradigm == "increase" else xw <= target)
        if reached.size == 0:
            return NAN, 0.0, 0.0
        k = int(reached[0])
    rest = xw[k:]
    return float(tw[k] - t_event_s), max(0.0, float(np.max(rest - target))), max(0.0, float(np.max(target - rest)))


def _rebound(xw, target: float, band: float) -> float:
    """Largest |x - target| after the first entry into the band (pu); 0 if it stays in, NaN if it never enters."""
    dev = np.abs(xw - target)
    outside = dev > band
    if not outside.any():
        return 0.0
    first_out = int(np.flatnonzero(outside)[0])
    inside_after = np.flatnonzero(~outside[first_out:])
    if inside_after.size == 0:
        return NAN
    k_in = first_out + int(inside_after[0])
    later = outside[k_in:]
    return float(np.max(dev[k_in:])) if later.any() else 0.0


#: how long the response must stay inside the settle band before a later exit is a late rebound
REBOUND_HOLD_S = 1e-3


def _late_rebound(tw, xw, target: float, band: float, hold_s: float = REBOUND_HOLD_S) -> float:
    """Largest |x - target| after the first stay of `hold_s` inside the band (pu); 0 if it never
    leaves the band after that, NaN if no stay is that long (never settled)."""
    dev = np.abs(xw - target)
    inside = dev <= band
    start = None
    for k in range(inside.size):
        if not inside[k]:
            start = None
        elif start is None:
            start = k
        if start is not None and tw[k] - tw[start] >= hold_s - 1e-12:
            rest = dev[k:]
            return float(np.max(rest)) if np.any(rest > band) else 0.0
    return NAN


def _comm_picks(tw, t_event_s: float, window_s: float, comm_interval_s: float | None) -> np.ndarray:
    """Indices into the window of the samples at t_event_s + j * comm_interval_s (S_e's sampling)."""
    if comm_interval_s is None:
        return np.arange(tw.size)
    times = t_event_s + comm_interval_s * np.arange(int(np.floor(window_s / comm_interval_s + 1e-9)))
    return np.clip(np.searchsorted(tw, times - 1e-9 * comm_interval_s), 0, tw.size - 1)


def _actuator(t, x_sp, issued, k0: int, k_end: int, comm_interval_s: float | None) -> tuple[int, float]:
    """(moves, travel_pu) of u = x'_sp - x_sp over the decisions in samples [k0, k_end), counted from the
    last decision before k0. Decisions are the samples at t = j * comm_interval_s (the kernel decides at
    step % sup_every == 0 and holds x'_sp in between; between a set point event and the next decision
    x'_sp lags x_sp, which is not a move), or every sample without comm_interval_s."""
    if comm_interval_s is None:
        on_grid = np.ones(t.size, dtype=bool)
    else:
        r = t / comm_interval_s
        on_grid = np.abs(r - np.round(r)) <= _GRID_TOL
    dec = np.flatnonzero(on_grid[:k_end])
    in_win = dec[dec >= k0]
    if in_win.size == 0:
        raise ValueError(
            f"no sample of the window lies on the decision grid t = j * {comm_interval_s} s: "
            "record x'_sp at (a multiple of) the communication interval"
        )
    before = dec[dec < k0]
    use = np.concatenate((before[-1:], in_win))
    du = np.abs(np.diff(issued[use] - x_sp[use]))
    return int(np.count_nonzero(du > MOVE_TOL_PU)), float(np.sum(du))


def _optional(name: str, a, n: int) -> np.ndarray | None:
    if a is None:
        return None
    a = np.asarray(a, dtype=np.float64)
    if a.shape != (n,):
        raise ValueError(f"{name} must be 1-D with one value per sample of t_s ({n}), received shape {a.shape}")
    return a


def event_metrics(
    t_s: np.ndarray,
    x: np.ndarray,
    x_sp: np.ndarray,
    *,
    t_event_s: float,
    window_s: float,
    paradigm: str,
    comm_interval_s: float | None = None,
    settle_band: float = 0.02,
    limit_band: float = 0.2,
    x_sp_issued: np.ndarray | None = None,
    saturation: np.ndarray | None = None,
    i_max_pu: np.ndarray | None = None,
    v_pcc_pu: np.ndarray | None = None,
    v_pcc_min_pu: np.ndarray | None = None,
    v_pcc_max_pu: np.ndarray | None = None,
    target_pu: float | None = None,
) -> EventMetrics:
    """Metrics of one event's response; see the module docstring and docs/metrics.md.

    ``t_s``, ``x``, ``x_sp``: equal-length 1-D arrays, ``t_s`` strictly increasing.
    ``comm_interval_s``: sampling of ``s_e``, ``s_e_per_s`` and the actuator decisions (None:
    every sample). Optional signals, one value per sample of ``t_s`` (None: that field is NaN):
    ``x_sp_issued`` the issued x'_sp (pu) -> actuator_moves, actuator_travel_pu;
    ``saturation`` 1 in modulation or current limit, 0 otherwise (a fraction in [0, 1] of the
    sample interval is accepted) -> saturation_time_frac; ``i_max_pu`` the largest phase
    current magnitude since the previous sample -> max_current_pu; ``v_pcc_pu`` the PCC
    voltage magnitude and/or ``v_pcc_min_pu`` / ``v_pcc_max_pu`` its running min / max since
    the previous sample -> pcc_voltage_min_pu, pcc_voltage_max_pu. ``target_pu``: the set
    point the response is judged against when it is not x_sp at the event (a ramp's end value).
    """
    t, x, x_sp, opt = _checked(
        t_s,
        x,
        x_sp,
        paradigm,
        window_s,
        comm_interval_s,
        {
            "x_sp_issued": x_sp_issued,
            "saturation": saturation,
            "i_max_pu": i_max_pu,
            "v_pcc_pu": v_pcc_pu,
            "v_pcc_min_pu": v_pcc_min_pu,
            "v_pcc_max_pu": v_pcc_max_pu,
        },
    )
    idx = _window(t, t_event_s, window_s)
    k0 = int(idx[0])
    pre = k0 - 1 if k0 > 0 else k0
    tw, xw, spw = t[idx], x[idx], x_sp[idx]
    target = float(spw[0]) if target_pu is None else float(target_pu)
    x_sp_before = float(x_sp[pre])
    x_pre = float(x[pre])
    step = target - x_sp_before
    e = spw - xw

    kp, excursion = _peak(paradigm, xw, target, x_pre)
    disturbance = paradigm == "disturbance"
    # the paper's reference for every *_pct (the rating when it vanishes)
    paper_ref, paper_name = _reference(x_pre, "x_pre") if disturbance else _reference(target, "target")
    # NaN makes every *_step_pct NaN for a disturbance
    step_ref, step_name = (NAN, "") if disturbance else _reference(step, "step")
    band = settle_band * (_reference(target, "target")[0] if disturbance else abs(step))
    # s_e at the communication interval; its time integral (trapezoidal) does not depend on the interval
    pick = _comm_picks(tw, t_event_s, window_s, comm_interval_s)
    e_k = e[pick]
    viol = _violations(paradigm, xw, spw, target, x_pre, limit_band)
    dt_w = np.diff(tw, append=tw[-1] + (tw[-1] - tw[-2]))
    t_cross, over, under = _after_crossing(tw, xw, target, paradigm, t_event_s)
    rebound = _rebound(xw, target, band)
    late = _late_rebound(tw, xw, target, band)
    reached = disturbance or math.isfinite(t_cross) or bool(np.any(np.abs(xw - target) <= band))
    if not reached:  # no peak for a response that never got there
        excursion = over = under = rebound = late = NAN
    moves, travel = NAN, NAN
    if opt["x_sp_issued"] is not None:
        moves, travel = _actuator(t, x_sp, opt["x_sp_issued"], k0, int(idx[-1]) + 1, comm_interval_s)
    lows = [opt[k][idx] for k in ("v_pcc_pu", "v_pcc_min_pu") if opt[k] is not None]
    highs = [opt[k][idx] for k in ("v_pcc_pu", "v_pcc_max_pu") if opt[k] is not None]
    return EventMetrics(
        paradigm=paradigm,
        target=target,
        step=step,
        x_pre=x_pre,
        peak_value=float(xw[kp]),
        t_peak_s=float(tw[kp] - t_event_s),
        peak_excursion_pct=_pct(excursion, paper_ref),
        peak_excursion_step_pct=_pct(excursion, step_ref),
        s_e=float(np.sqrt(np.sum(e_k * e_k))),
        settling_time_s=_settling(tw, xw, target, band, t_event_s),
        rise_time_s=_rise(paradigm, tw, xw, x_sp_before, step),
        iae=_trapezoid(np.abs(e), tw),
        limit_violation_count=_runs(viol),
        limit_violation_time_s=float(np.sum(dt_w[viol])),
        n_samples=int(idx.size),
        t_cross_s=t_cross,
        overshoot_pct=_pct(over, paper_ref),
        undershoot_pct=_pct(under, paper_ref),
        overshoot_step_pct=_pct(over, step_ref),
        undershoot_step_pct=_pct(under, step_ref),
        rebound_pct=_pct(rebound, paper_ref),
        rebound_step_pct=_pct(rebound, step_ref),
        late_rebound_pct=_pct(late, paper_ref),
        late_rebound_step_pct=_pct(late, step_ref),
        s_e_per_s=float(np.sqrt(_trapezoid(e_k * e_k, tw[pick]))) if pick.size > 1 else NAN,
        actuator_moves=moves,
        actuator_travel_pu=travel,
        saturation_time_frac=_saturation_frac(opt["saturation"], idx, dt_w),
        max_current_pu=float(np.max(opt["i_max_pu"][idx])) if opt["i_max_pu"] is not None else NAN,
        pcc_voltage_min_pu=float(min(np.min(a) for a in lows)) if lows else NAN,
        pcc_voltage_max_pu=float(max(np.max(a) for a in highs)) if highs else NAN,
        pct_reference=paper_name,
        step_pct_reference=step_name,
        reached=int(reached),
    )


def _checked(t_s, x, x_sp, paradigm: str, window_s: float, comm_interval_s: float | None, optional: dict):
    """The inputs as float64 arrays (t, x, x_sp, optional signals by name), or a ValueError."""
    if paradigm not in PARADIGMS:
        raise ValueError(f"paradigm must be one of {PARADIGMS}, received {paradigm!r}")
    t = np.asarray(t_s, dtype=np.float64)
    x = np.asarray(x, dtype=np.float64)
    x_sp = np.asarray(x_sp, dtype=np.float64)
    if not (t.ndim == x.ndim == x_sp.ndim == 1 and t.size == x.size == x_sp.size):
        raise ValueError(f"t_s, x, x_sp must be 1-D of equal length, received {t.shape}, {x.shape}, {x_sp.shape}")
    if window_s <= 0:
        raise ValueError(f"window_s must be positive, received {window_s!r}")
    if comm_interval_s is not None and not comm_interval_s > 0:
        raise ValueError(f"comm_interval_s must be positive or None, received {comm_interval_s!r}")
    return t, x, x_sp, {name: _optional(name, a, t.size) for name, a in optional.items()}


def _window(t: np.ndarray, t_event_s: float, window_s: float) -> np.ndarray:
    """Indices of the samples in [t_event_s, t_event_s + window_s), at least two."""
    tol = 1e-9 * max(1.0, abs(t_event_s))
    idx = np.flatnonzero((t >= t_event_s - tol) & (t < t_event_s + window_s - tol))
    if idx.size < 2:
        raise ValueError(f"fewer than two samples in the window [{t_event_s}, {t_event_s + window_s})")
    return idx


def _peak(paradigm: str, xw: np.ndarray, target: float, x_pre: float) -> tuple[int, float]:
    """(index, excursion) of the peak: beyond the target for a step, from x_pre for a disturbance."""
    if paradigm == "increase":
        kp = int(np.argmax(xw))
        return kp, max(0.0, float(xw[kp] - target))
    if paradigm == "decrease":
        kp = int(np.argmin(xw))
        return kp, max(0.0, float(target - xw[kp]))
    kp = int(np.argmax(np.abs(xw - x_pre)))
    return kp, float(abs(xw[kp] - x_pre))


def _settling(tw: np.ndarray, xw: np.ndarray, target: float, band: float, t_event_s: float) -> float:
    """Time after the event from which x stays within `band` of the target (NaN: never)."""
    outside = np.abs(xw - target) > band
    if not outside.any():
        return 0.0
    if outside[-1]:
        return float("nan")
    last_out = int(np.flatnonzero(outside)[-1])
    return float(tw[last_out + 1] - t_event_s)


def _rise(paradigm: str, tw: np.ndarray, xw: np.ndarray, x_sp_before: float, step: float) -> float:
    """10 % to 90 % of the step (NaN for a disturbance or no step)."""
    if paradigm == "disturbance" or step == 0:
        return float("nan")
    rising = step > 0
    t10 = _first_crossing(tw, xw, x_sp_before + 0.1 * step, rising)
    t90 = _first_crossing(tw, xw, x_sp_before + 0.9 * step, rising)
    return t90 - t10


def _violations(
    paradigm: str, xw: np.ndarray, spw: np.ndarray, target: float, x_pre: float, limit_band: float
) -> np.ndarray:
    """Samples beyond the limit band past the target (both sides for a disturbance)."""
    lim = limit_band * (_reference(target, "target")[0] if paradigm == "disturbance" else abs(target))
    if paradigm == "increase":
        return xw - spw > lim
    if paradigm == "decrease":
        return spw - xw > lim
    return np.abs(xw - spw) > lim


def _saturation_frac(saturation: np.ndarray | None, idx: np.ndarray, dt_w: np.ndarray) -> float:
    """Time fraction of the window in a modulation or current limit (NaN without the signal)."""
    if saturation is None:
        return NAN
    s = saturation[idx]
    if not np.all((s >= 0.0) & (s <= 1.0)):  # also rejects NaN
        bad = s[~((s >= 0.0) & (s <= 1.0))][0]
        raise ValueError(f"saturation must be a 0/1 flag (or a fraction in [0, 1]), received {bad!r}")
    return float(np.sum(dt_w * s) / np.sum(dt_w))


def _trapezoid(y: np.ndarray, t: np.ndarray) -> float:
    return float(np.trapezoid(y, t)) if hasattr(np, "trapezoid") else float(np.trapz(y, t))


def paradigm_for(x_sp_before: float, target: float, rel_tol: float = 1e-9) -> str:
    """Paradigm of an event from the set point before and after it."""
    if abs(target - x_sp_before) <= rel_tol * max(1.0, abs(target)):
        return "disturbance"
    return "increase" if target > x_sp_before else "decrease"
