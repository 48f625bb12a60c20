"""A run: concrete events, initial set points and an end time. Evaluation and training
episodes are both runs; rlspaace.sim.runner builds, simulates and scores them by one path."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rlspaace.scenario.events import Terms


@dataclass(frozen=True)
class Run:
    """What one simulation does. `initial_pu` overrides tracked set points at t = 0."""

    scenario: object  # rlspaace.scenario.schema.Scenario (not typed: no import cycle)
    events: tuple
    t_end_s: float
    initial_pu: tuple[tuple[str, float], ...] = ()
    metric_window_s: float | None = None
    label: str = "evaluation"

    # -- set points ------------------------------------------------------------------------
    def initial_setpoint(self, inverter: str, variable: str) -> float:
        inv = self.scenario.inverter(inverter)
        for name, value in self.initial_pu:
            if name == inverter and variable == inv.tracked_variable:
                return float(value)
        return float(getattr(inv.control, f"{variable}_pu"))

    def setpoint_before(self, inverter: str, variable: str, t_s: float) -> float:
        """The secondary set point of `inverter`.`variable` just before t_s: the initial
        value, then every set point event that has fully happened before t_s (the one place
        this is computed)."""
        value = self.initial_setpoint(inverter, variable)
        for ev in sorted(self.events, key=lambda e: e.t_s):
            if ev.t_s < t_s and ev.targets(inverter, variable):
                if ev.end_s <= t_s:
                    value = float(ev.value_pu)
                else:  # inside a ramp
                    value += (t_s - ev.t_s) / (ev.end_s - ev.t_s) * (float(ev.value_pu) - value)
        return value

    def comm_interval_s(self, inverter: str) -> float:
        return self.scenario.comm_interval_of(inverter)

    # -- engine terms ----------------------------------------------------------------------
    def shunt_name(self, i: int) -> str:
        return f"event{i}"

    def terms(self) -> Terms:
        out = Terms()
        for i, ev in enumerate(self.events):
            out.extend(ev.translate(self, self.shunt_name(i)))
        out.actions.sort(key=lambda a: a.t_s)
        return out

    def structure(self) -> tuple:
        """What decides the plant: initial set points and the shunts' kinds and buses, not
        their values (runs with equal structure share a built plant)."""
        return (
            tuple(sorted(self.initial_pu)),
            tuple(
                (self.shunt_name(i), ev.shunt_key()) for i, ev in enumerate(self.events) if ev.shunt_key() is not None
            ),
        )

    # -- metric windows ----------------------------------------------------------------------
    def windows(self) -> list[tuple[object, float]]:
        """``(event, window_s)`` in time order: an event's window runs from its start to the
        next later event (of any kind), the end of the run or `metric_window_s`, whichever
        comes first."""
        events = sorted(self.events, key=lambda e: e.t_s)
        out = []
        for ev in events:
            end = self.t_end_s
            later = [e.t_s for e in events if e.t_s > ev.t_s]
            if later:
                end = min(end, later[0])
            window = end - ev.t_s
            if self.metric_window_s is not None:
                window = min(window, self.metric_window_s)
            out.append((ev, window))
        return out


class EpisodeSampler:
    """Draws training episodes (runs) from a scenario's distributions with one Generator."""

    def __init__(self, scenario):
        self.scenario = scenario
        tr = scenario.training
        self.t_event_s = tr.pre_event_s
        self.t_end_s = tr.t_end_s
        self.supervised = [inv.name for inv in scenario.supervised_inverters]
        w = np.array([d.weight for d in tr.distributions], dtype=float)
        self.weights = w / w.sum()

    def strata(self, n: int) -> list[int]:
        """Distribution of each of `n` stratified draws: every distribution gets its weight's
        share of n (largest remainders, ties to the earlier one), interleaved in turn, so a
        small validation set still covers each kind of event (a set point decrease as well as
        an increase) instead of as many as the draws happen to give."""
        quota = n * self.weights
        count = np.floor(quota).astype(int)
        for j in np.argsort(-(quota - count), kind="stable")[: n - int(count.sum())]:
            count[j] += 1
        out = []
        while len(out) < n:
            for j in range(len(count)):
                if count[j] > 0:
                    out.append(j)
                    count[j] -= 1
        return out

    def tracked_variable(self, inverter: str) -> str:
        return self.scenario.inverter(inverter).tracked_variable

    def sample(self, rng: np.random.Generator, distribution: int | None = None) -> Run:
        """A run drawn from distribution `distribution`, or from one chosen by weight. The
        choice is drawn either way, so a given distribution leaves the generator's stream as
        it was (a one-distribution scenario draws the same runs)."""
        drawn = int(rng.choice(len(self.weights), p=self.weights))
        j = drawn if distribution is None else int(distribution)
        draw = self.scenario.training.distributions[j].sample(rng, self, j)
        return Run(self.scenario, draw.events, self.t_end_s, initial_pu=draw.initial_pu, label=f"distribution{j}")
