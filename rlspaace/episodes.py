"""Training episodes on the EMT plant: sample an event, run it, let the agents learn.

One `EpisodeRunner` per scenario keeps a built plant per kind of training event and
its steady state, so an episode costs only its own EMT steps. It satisfies the
trainer's `run_episode(tables, event, rng, epsilon, learn)` contract.
"""

from __future__ import annotations

import numpy as np

from rlspaace.build import TRAINING_SHUNT, build_plant, controller_rows, shunt_resistance_ohm
from rlspaace.engine.simulate import SetpointEvent, Simulation, SwitchEvent
from rlspaace.metrics import event_metrics, paradigm_for
from rlspaace.rl.trainer import EpisodeStats, TransientsEnded
from rlspaace.scenario.schema import Scenario

#: Time from the start of a training episode to its event. The plant starts in exact
#: discrete steady state, so no settling run is needed: a few communication intervals
#: let the controllers see the pre-event state.
PRE_EVENT_S = 1e-3


class EpisodeRunner:
    """Builds, caches and runs the plants of a scenario's training distributions."""

    def __init__(self, s: Scenario):
        self.s = s
        self.rows = controller_rows(s, "rl-spaace")
        self.supervised = [inv.name for inv in s.supervised_inverters]
        self._plants: dict[tuple, object] = {}
        tr = s.training
        self.t_event_s = min(tr.settle_time_s, PRE_EVENT_S)
        self.t_end_s = self.t_event_s + tr.episode_length_s
        self.weights = np.array([d.weight for d in tr.distributions], dtype=float)
        self.weights /= self.weights.sum()

    # -- sampling ------------------------------------------------------------------------
    def sample(self, rng: np.random.Generator) -> dict:
        """One training event drawn from the scenario's distributions."""
        j = int(rng.choice(len(self.weights), p=self.weights))
        d = self.s.training.distributions[j]
        if d.kind in ("setpoint_increase", "setpoint_decrease"):
            names = d.inverters or self.supervised
            return {"dist": j, "kind": d.kind, "from_pu": d.from_pu, "inverters": list(names),
                    "to_pu": [float(rng.uniform(d.to_min_pu, d.to_max_pu)) for _ in names]}
        if d.kind == "load_energisation":
            return {"dist": j, "kind": d.kind, "p_mw": float(rng.uniform(d.p_min_mw, d.p_max_mw))}
        return {"dist": j, "kind": d.kind,
                "resistance_ohm": float(rng.uniform(d.resistance_min_ohm, d.resistance_max_ohm))}

    # -- plants ----------------------------------------------------------------------------
    def _plant(self, ev: dict):
        d = self.s.training.distributions[ev["dist"]]
        if d.kind in ("setpoint_increase", "setpoint_decrease"):
            key = (d.kind, d.from_pu)
            init = {n: {self.s.inverter(n).tracked_variable: d.from_pu} for n in ev["inverters"]}
            shunt = None
        else:
            key = (ev["dist"],)
            init = {n: {self.s.inverter(n).tracked_variable: d.operating_point_pu} for n in self.supervised}
            mask = (True, True, True) if d.kind == "load_energisation" or d.fault_type == "three_phase" \
                else (True, False, False)
            shunt = (d.bus, mask)
        if key not in self._plants:
            plant = build_plant(self.s, initial=init, training_shunt=shunt)
            self._plants[key] = (plant, plant.initial_state())
        return self._plants[key]

    def simulation(self, ev: dict, tables, rows=None, record_interval_s=None) -> Simulation:
        """A ready-to-run simulation of training event `ev` (steady state copied from cache)."""
        plant, st0 = self._plant(ev)
        d = self.s.training.distributions[ev["dist"]]
        if d.kind in ("setpoint_increase", "setpoint_decrease"):
            events = [SetpointEvent(self.t_event_s, n, self.s.inverter(n).tracked_variable, v)
                      for n, v in zip(ev["inverters"], ev["to_pu"])]
        else:
            r = (shunt_resistance_ohm(ev["p_mw"], plant.asm.bus_v_base_kv[d.bus]) if d.kind == "load_energisation"
                 else ev["resistance_ohm"])
            plant.set_shunt_resistance(TRAINING_SHUNT, r)
            events = [SwitchEvent(self.t_event_s, TRAINING_SHUNT, True)]
        sim = Simulation(plant, events, record_interval_s=record_interval_s or self.s.simulation.comm_interval_s,
                         record_nodes=False, controllers=self.rows if rows is None else rows, tables=tables,
                         initial_state=st0)
        return sim

    def run_episode(self, tables, ev: dict, rng: np.random.Generator, epsilon: float, learn: bool) -> EpisodeStats:
        sim = self.simulation(ev, tables)
        sim.run(self.t_end_s, rng=rng, learn=learn, epsilon=epsilon, stop=TransientsEnded() if learn else None)
        sim.finish()
        return EpisodeStats.from_state(sim.sup_st)

    def event_metrics(self, ev: dict, tables, rows) -> list:
        """Metrics of one greedy run of training event `ev`, one per supervised inverter.

        `peak` is the step-relative peak % for set point steps (comparable across random
        step sizes) and the %-of-pre-event-value excursion for disturbances."""
        tr = self.simulation(ev, tables, rows=rows).run(self.t_end_s)
        out = []
        for inv in self.s.supervised_inverters:
            x, x_sp = tr.signal(inv.name, "x"), tr.signal(inv.name, "x_sp")
            pre, post = float(x_sp[tr.t_s < self.t_event_s][-1]), float(x_sp[-1])
            par = paradigm_for(pre, post) if ev["kind"].startswith("setpoint") else "disturbance"
            m = event_metrics(tr.t_s, x, x_sp, t_event_s=self.t_event_s, window_s=self.t_end_s - self.t_event_s,
                              paradigm=par, comm_interval_s=self.s.simulation.comm_interval_s)
            peak = m.peak_excursion_step_pct if par != "disturbance" else m.peak_excursion_pct
            out.append({"inverter": inv.name, "paradigm": par, "peak": peak, "s_e": m.s_e})
        return out
