"""Scenario -> plant, controller settings rows and agent tables (the one translation point).

Plain mapping from the validated scenario to engine objects; event translation lives with
each event model (rlspaace.scenario.events), numerics in rlspaace.emt, control, rl, engine.
"""

from __future__ import annotations

import numpy as np

from rlspaace.emt.assemble import InverterSite, assemble
from rlspaace.emt.plant import InverterControl, Plant, PlantInverter
from rlspaace.rl.tables import AgentTables
from rlspaace.rl.trainer import TrainerSettings
from rlspaace.scenario.schema import PARADIGMS, Scenario
from rlspaace.sim.controllers import CONTROLLERS, controller, rl_spaace_keywords
from rlspaace.slots import SPAACE_KEYWORDS, make_par


def network_of(s: Scenario):
    """The scenario's network data (the chosen network's builder with the scenario's options)."""
    sysd = s.system
    return sysd.definition.build(
        load_scale=sysd.load_scale,
        load_overrides={b: (o.p_mw, o.q_mvar) for b, o in sysd.load_overrides.items()},
        grid_voltage_pu=sysd.grid_voltage_pu,
        grid_sc_mva=sysd.grid_sc_mva,
        grid_x_over_r=sysd.grid_x_over_r,
    )


def _site(inv) -> InverterSite:
    return InverterSite(
        name=inv.name,
        bus=int(inv.bus),
        rating_mva=float(inv.rating_mva),
        switch=inv.switch,
        v_lv_kv=inv.v_lv_kv,
        l1_pu=inv.filter.l1_pu,
        r1_pu=inv.filter.r1_pu,
        c_pu=inv.filter.c_pu,
        xfmr_x_pu=inv.transformer.x_pu,
        xfmr_r_pu=inv.transformer.r_pu,
    )


def _control(inv, initial_pu: float | None = None) -> InverterControl:
    c = inv.control
    init = {} if initial_pu is None else {inv.tracked_variable: float(initial_pu)}
    if inv.mode == "grid_following":
        return InverterControl(
            mode="grid_following",
            v_dc_kv=inv.v_dc_kv,
            current_kp_pu=c.current_kp_pu,
            current_ki_pu_per_s=c.current_ki_pu_per_s,
            voltage_feedforward=c.voltage_feedforward,
            feedforward_filter_tau_s=c.feedforward_filter_tau_s,
            decoupling=c.decoupling,
            current_limit_pu=c.current_limit_pu,
            modulation_limit=c.modulation_limit,
            pll_kp_rad_per_s_per_pu=c.pll_kp_rad_per_s_per_pu,
            pll_ki_rad_per_s2_per_pu=c.pll_ki_rad_per_s2_per_pu,
            i_d_pu=init.get("i_d", c.i_d_pu),
            i_q_pu=init.get("i_q", c.i_q_pu),
            tracked=inv.tracked_variable,
        )
    return InverterControl(
        mode="grid_forming",
        v_dc_kv=inv.v_dc_kv,
        current_kp_pu=c.current_kp_pu,
        current_ki_pu_per_s=c.current_ki_pu_per_s,
        current_limit_pu=c.current_limit_pu,
        modulation_limit=c.modulation_limit,
        voltage_kp_d_pu=c.voltage_kp_d_pu,
        voltage_ki_d_pu_per_s=c.voltage_ki_d_pu_per_s,
        voltage_kp_q_pu=c.voltage_kp_q_pu,
        voltage_ki_q_pu_per_s=c.voltage_ki_q_pu_per_s,
        v_d_pu=init.get("v_d", c.v_d_pu),
        v_q_pu=init.get("v_q", c.v_q_pu),
        tracked=inv.tracked_variable,
    )


def switch_states(s: Scenario) -> dict[str, bool]:
    """Closed state of the grid switch and of every inverter's switch."""
    names = [s.system.grid_switch] + [inv.switch for inv in s.inverters]
    return {n: s.system.is_closed(n) for n in names}


def build_plant(s: Scenario, initial_pu: dict[str, float] | None = None, shunts=()) -> Plant:
    """The scenario's plant. `initial_pu` overrides inverters' tracked set points at t = 0;
    `shunts` are the switchable fault and load shunts of a run (rlspaace.scenario.runs.Run)."""
    net = network_of(s)
    initial_pu = initial_pu or {}
    specs = [PlantInverter(_site(inv), _control(inv, initial_pu.get(inv.name))) for inv in s.inverters]
    asm = assemble(net, switch_states(s), [sp.site for sp in specs], list(shunts), grid_switch=s.system.grid_switch)
    return Plant(asm, specs, s.simulation.dt_s, net.f_hz)


def agent_index(s: Scenario) -> dict[str, int]:
    """Agent row of every supervised inverter (one independent agent each)."""
    return {inv.name: k for k, inv in enumerate(s.supervised_inverters)}


def controller_rows(s: Scenario, name: str, spaace_override: dict | None = None) -> np.ndarray:
    """One decide() settings row per inverter for controller `name` (rlspaace.sim.controllers;
    spaace-tuned: SPAACE with the tuned (m, t_pred_s) given as `spaace_override`)."""
    if name not in CONTROLLERS:
        raise ValueError(name)
    entry = controller(name)
    if entry.needs_tuning and not spaace_override:
        raise ValueError(f"{name} needs its tuned setting as spaace_override (rlspaace.workflows.tuning)")
    agents = agent_index(s)
    rows = []
    for inv in s.inverters:
        rl = s.rl_spaace_of(inv.name)
        comm = s.comm_interval_of(inv.name)
        kind = entry.kernel_kind if inv.supplementary else "baseline"
        if inv.supplementary:
            kw, comm = entry.row_keywords(s, inv, comm, spaace_override)
        else:
            kw = dict.fromkeys(SPAACE_KEYWORDS)  # only a SPAACE row carries SPAACE settings
        rows.append(
            make_par(
                kind,
                agent=agents.get(inv.name, 0),
                comm_interval_s=comm,
                delay_intervals=inv.delay_intervals,
                **kw,
                **rl_spaace_keywords(rl),
            )
        )
    return np.array(rows)


def table_shape(s: Scenario) -> tuple[int, int, int]:
    """(agents, states, actions) of the scenario's RL-SPAACE tables: one agent per supervised
    inverter, n_e_bins * n_de_bins states (+ 1 with onset_state), the largest action count of
    any paradigm."""
    sup = s.supervised_inverters
    rls = [s.rl_spaace_of(inv.name) for inv in sup] or [s.controllers.rl_spaace]
    n_a = max(len(getattr(rl.paradigms, p).actions_m) for rl in rls for p in PARADIGMS)
    return max(1, len(sup)), rls[0].n_e_bins * rls[0].n_de_bins + int(rls[0].onset_state), n_a


def new_tables(s: Scenario) -> AgentTables:
    return AgentTables.allocate(*table_shape(s))


def trainer_settings(s: Scenario, max_episodes: int | None = None) -> TrainerSettings:
    """The trainer's settings of the scenario (the one scenario -> engine translation of them);
    `max_episodes` overrides the budget."""
    rl = s.controllers.rl_spaace
    tr = s.training
    # pool headroom: at most one new successor entry per decision of every agent
    comm = min(s.comm_interval_of(inv.name) for inv in s.supervised_inverters)
    n_dec = int(round(tr.t_end_s / comm)) * max(1, len(s.supervised_inverters))
    return TrainerSettings(
        n_episodes=max_episodes or tr.max_episodes,
        max_decisions_per_episode=n_dec + 16,
        epsilon_start=rl.epsilon_start,
        epsilon_end=rl.epsilon_end,
        decay_episodes=rl.epsilon_decay_episodes,
        patience=tr.patience_episodes,
        change_tolerance=tr.convergence_tolerance_states,
        round_episodes=tr.round_episodes,
        backup_sweeps=tr.backup_sweeps,
        planning=tr.planning,
        plan_residual=tr.plan_residual,
        plan_max_sweeps=tr.plan_max_sweeps,
        validation_every_episodes=tr.validation_every_episodes,
        validation_patience=tr.validation_patience,
        validation_min_gain_pct=tr.validation_min_gain_pct,
    )
