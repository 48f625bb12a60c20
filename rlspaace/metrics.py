"""Transient-response metrics (DESIGN.md section 3). Pure numpy, no plant knowledge.

Conventions (all metrics use the *secondary* set point ``x_sp``, never the issued ``x'_sp``):

* The event window is ``[t_event_s, t_event_s + window_s)``.
* ``x_sp_before`` is the set point at the last sample before the event, ``target`` the set
  point at the event; ``step = target - x_sp_before``. ``x_pre`` is the measured value at
  the last sample before the event (the first sample if the event is at the start).
* ``peak_excursion_pct`` is the paper's convention:
  increase ``100 (max x - target) / |target|``; decrease ``100 (target - min x) / |target|``
  (the paper's 265 % for 1.0 -> 0.2 pu is relative to 0.2); disturbance: the largest
  ``|x - x_pre|`` relative to ``|x_pre|``. Overshoot that does not happen is 0, not negative.
* ``peak_excursion_step_pct`` is the textbook convention: the same excursion relative to
  ``|step|`` for steps; for a disturbance (no step) it is NaN.
* ``settling_time_s``: time from the event until ``|x - target|`` stays within
  ``settle_band`` times ``|step|`` (steps) or ``|target|`` (disturbances) to the end of the
  window. NaN if the last sample is outside the band (not settled in the window).
* ``rise_time_s`` (steps only): time between the first crossings of 10 % and 90 % of the
  way from ``x_sp_before`` to ``target``, linearly interpolated. NaN if 90 % is never reached.
* ``s_e``: ``sqrt(sum e_k^2)`` over the error samples at the communication interval in the
  window (``e = x_sp - x``). Absolute values depend on the sampling; compare ratios.
* ``iae``: trapezoidal integral of ``|e|`` over the window, pu*s.
* limit violations: samples beyond ``limit_band * |target|`` past the target (above for an
  increase, below for a decrease, either side for a disturbance); the large error during the
  rise of a step is not a violation. ``limit_violation_count`` counts separate excursions,
  ``limit_violation_time_s`` their total duration.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

PARADIGMS = ("increase", "decrease", "disturbance")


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

    def as_dict(self) -> dict:
        return asdict(self)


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
) -> EventMetrics:
    """Metrics of one event's response; see the module docstring for the definitions.

    ``t_s``, ``x``, ``x_sp``: equal-length 1-D arrays, ``t_s`` strictly increasing.
    ``comm_interval_s``: sampling of ``s_e`` (None: every sample in the window).
    """
    if paradigm not in PARADIGMS:
        raise ValueError(f"paradigm must be one of {PARADIGMS}, received {paradigm!r}")
    t = np.asarray(t_s, dtype=np.float64)
    x = np.asarray(x, dtype=np.float64)
    x_sp = np.asarray(x_sp, dtype=np.float64)
    if not (t.ndim == x.ndim == x_sp.ndim == 1 and t.size == x.size == x_sp.size):
        raise ValueError(f"t_s, x, x_sp must be 1-D of equal length, received {t.shape}, {x.shape}, {x_sp.shape}")
    if window_s <= 0:
        raise ValueError(f"window_s must be positive, received {window_s!r}")
    tol = 1e-9 * max(1.0, abs(t_event_s))
    in_win = (t >= t_event_s - tol) & (t < t_event_s + window_s - tol)
    idx = np.flatnonzero(in_win)
    if idx.size < 2:
        raise ValueError(f"fewer than two samples in the window [{t_event_s}, {t_event_s + window_s})")
    k0 = int(idx[0])
    pre = k0 - 1 if k0 > 0 else k0
    tw, xw, spw = t[idx], x[idx], x_sp[idx]
    target = float(spw[0])
    x_sp_before = float(x_sp[pre])
    x_pre = float(x[pre])
    step = target - x_sp_before
    e = spw - xw

    if paradigm == "increase":
        kp = int(np.argmax(xw))
        excursion = max(0.0, float(xw[kp] - target))
    elif paradigm == "decrease":
        kp = int(np.argmin(xw))
        excursion = max(0.0, float(target - xw[kp]))
    else:
        kp = int(np.argmax(np.abs(xw - x_pre)))
        excursion = float(abs(xw[kp] - x_pre))
    if paradigm == "disturbance":
        peak_pct = 100.0 * _safe_ratio(excursion, abs(x_pre))
        peak_step_pct = float("nan")
        band_ref = abs(target)
    else:
        peak_pct = 100.0 * _safe_ratio(excursion, abs(target))
        peak_step_pct = 100.0 * _safe_ratio(excursion, abs(step))
        band_ref = abs(step)

    # settling
    band = settle_band * band_ref
    outside = np.abs(xw - target) > band
    if not outside.any():
        settling = 0.0
    elif outside[-1]:
        settling = float("nan")
    else:
        last_out = int(np.flatnonzero(outside)[-1])
        settling = float(tw[last_out + 1] - t_event_s)

    # rise
    rise = float("nan")
    if paradigm != "disturbance" and step != 0:
        rising = step > 0
        t10 = _first_crossing(tw, xw, x_sp_before + 0.1 * step, rising)
        t90 = _first_crossing(tw, xw, x_sp_before + 0.9 * step, rising)
        rise = t90 - t10

    # s_e at the communication interval
    if comm_interval_s is None:
        e_k = e
    else:
        times = t_event_s + comm_interval_s * np.arange(int(np.floor(window_s / comm_interval_s + 1e-9)))
        pick = np.clip(np.searchsorted(tw, times - 1e-9 * comm_interval_s), 0, tw.size - 1)
        e_k = e[pick]
    s_e = float(np.sqrt(np.sum(e_k * e_k)))
    iae = float(np.trapezoid(np.abs(e), tw)) if hasattr(np, "trapezoid") else float(np.trapz(np.abs(e), tw))

    # limit band beyond the target
    lim = limit_band * abs(target) if paradigm != "disturbance" or target != 0 else limit_band * abs(x_pre)
    if paradigm == "increase":
        viol = xw - spw > lim
    elif paradigm == "decrease":
        viol = spw - xw > lim
    else:
        viol = np.abs(xw - spw) > lim
    dt_w = np.diff(tw, append=tw[-1] + (tw[-1] - tw[-2]))
    return EventMetrics(
        paradigm=paradigm,
        target=target,
        step=step,
        x_pre=x_pre,
        peak_value=float(xw[kp]),
        t_peak_s=float(tw[kp] - t_event_s),
        peak_excursion_pct=peak_pct,
        peak_excursion_step_pct=peak_step_pct,
        s_e=s_e,
        settling_time_s=settling,
        rise_time_s=rise,
        iae=iae,
        limit_violation_count=_runs(viol),
        limit_violation_time_s=float(np.sum(dt_w[viol])),
        n_samples=int(idx.size),
    )


def paradigm_for(x_sp_before: float, target: float, rel_tol: float = 1e-9) -> str:
    """Paradigm of an event from the set point before and after it."""
    if abs(target - x_sp_before) <= rel_tol * max(1.0, abs(target)):
        return "disturbance"
    return "increase" if target > x_sp_before else "decrease"
