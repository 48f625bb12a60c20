"""Clairvoyant first-peak bound of a disturbance under the strongest brake.

A supplementary controller moves x'_sp only within its action set, and it sees a
disturbance one communication interval after it began at the earliest. Holding the
strongest brake, x'_sp = (1 + m) x_sp with the m that opposes the excursion most, from the
event instant itself (clairvoyant: before any measurement shows the disturbance) lowers the
first lobe of the excursion as far as any x'_sp sequence in the action set can, provided the
current loop's response to its set point still rises over that lobe (a linear loop whose
impulse response is non-negative there). The loop's first peak after a set point step comes
milliseconds after the step; the fault and load peaks of Cases 3 and 4 within a millisecond.
No causal controller with this action set gets the first peak below this figure.
"""

from __future__ import annotations

import numpy as np

from rlspaace.engine.simulate import SetpointEvent
from rlspaace.sim import library as api
from rlspaace.sim.runner import Runner

LOBE_THRESHOLD = 0.01  # of |x_pre|: a lobe starts once the excursion exceeds this


def first_lobe_peak(
    t_s: np.ndarray, x: np.ndarray, x_pre: float, t_event_s: float, sign: float, threshold: float
) -> float:
    """Largest d = sign*(x - x_pre) after t_event_s until d, once above `threshold`, first
    returns to <= 0 (the threshold skips the sub-percent wiggle at the switching instant)."""
    d = sign * (x[t_s >= t_event_s] - x_pre)
    positive = d > threshold
    if not positive.any():
        return 0.0
    start = int(np.argmax(positive))
    back = d[start:] <= 0
    end = start + (int(np.argmax(back)) if back.any() else back.size)
    return float(d[:end].max())


def brake_bounds(s) -> list[dict]:
    """Per supervised inverter and disturbance event: first-lobe peak % of the baseline and
    under the clairvoyant strongest brake, the brake's m and x'_sp."""
    runner = Runner(s)
    run = s.evaluation_run()
    baseline = api.run_scenario(s, "baseline", runner=runner)
    out = []
    for inv in s.supervised_inverters:
        actions = np.asarray(s.rl_spaace_of(inv.name).paradigms.disturbance.actions_m, dtype=float)
        x0 = baseline.signal(inv.name, "x")
        for ev, window_s in run.windows():
            if ev.paradigm(run, inv.name, inv.tracked_variable) != "disturbance":
                continue
            pre = run.setpoint_before(inv.name, inv.tracked_variable, ev.t_s)
            w = (baseline.t_s >= ev.t_s) & (baseline.t_s <= ev.t_s + window_s)
            k = int(np.argmax(np.abs(x0[w] - pre)))
            sign = 1.0 if x0[w][k] >= pre else -1.0
            # the m that pulls x'_sp against the excursion hardest (eq. 1, x_sp > 0)
            m = float(actions.min() if sign * pre > 0 else actions.max())
            brake = [
                SetpointEvent(ev.t_s, inv.name, inv.tracked_variable, (1.0 + m) * pre),
                SetpointEvent(ev.t_s + window_s, inv.name, inv.tracked_variable, pre),
            ]
            braked = api.run_scenario(s, "baseline", extra_actions=brake, runner=runner)
            scale = abs(pre)
            lobe = LOBE_THRESHOLD * scale
            out.append(
                {
                    "inverter": inv.name,
                    "event": ev.display_name,
                    "m": m,
                    "x_sp_brake_pu": (1.0 + m) * pre,
                    "baseline_first_peak_pct": 100 * first_lobe_peak(baseline.t_s, x0, pre, ev.t_s, sign, lobe) / scale,
                    "bound_pct": 100
                    * first_lobe_peak(braked.t_s, braked.signal(inv.name, "x"), pre, ev.t_s, sign, lobe)
                    / scale,
                }
            )
    return out
