"""Scenario -> plant, events and supplementary-controller settings (the one translation point).

Everything here is plain mapping from the validated scenario to engine objects; numerics
live in rlspaace.emt, rlspaace.control and rlspaace.rl.
"""

from __future__ import annotations

import numpy as np

from rlspaace.slots import DIST_SCALE_FIXED, DIST_SCALE_SETPOINT, SPAACE_KEYWORDS, make_par
from rlspaace.emt.plant import InverterControl, InverterSpec, Plant
from rlspaace.engine.simulate import SetpointEvent, SwitchEvent
from rlspaace.network.assemble import InverterSite, ShuntEvent, assemble
from rlspaace.network.cigre_mv_na import cigre_mv_na
from rlspaace.rl.tables import AgentTables
from rlspaace.scenario.schema import PARADIGMS, Scenario

CONTROLLERS = ("baseline", "spaace", "rl-spaace")
_KIND = {"baseline": "baseline", "spaace": "spaace", "rl-spaace": "rl_spaace"}
#: Name of the switchable shunt that training episodes re-use for random loads and faults.
TRAINING_SHUNT = "training-shunt"


def network_of(s: Scenario):
    sysd = s.system
    return cigre_mv_na(
        load_scale=sysd.load_scale,
        load_overrides={b: (o.p_mw, o.q_mvar) for b, o in sysd.load_overrides.items()},
        grid_voltage_pu=sysd.grid_voltage_pu,
    )


def _site(inv) -> InverterSite:
    return InverterSite(
        name=inv.name, bus=int(inv.bus), rating_mva=float(inv.rating_mva), switch=inv.switch,
        v_lv_kv=inv.v_lv_kv, l1_pu=inv.filter.l1_pu, r1_pu=inv.filter.r1_pu, c_pu=inv.filter.c_pu,
        xfmr_x_pu=inv.transformer.x_pu, xfmr_r_pu=inv.transformer.r_pu,
    )


def _control(inv, initial: dict[str, float] | None = None) -> InverterControl:
    c = inv.control
    init = initial or {}
    if inv.mode == "grid_following":
        return InverterControl(
            mode="grid_following", v_dc_kv=inv.v_dc_kv, current_kp_pu=c.current_kp_pu,
            current_ki_pu_per_s=c.current_ki_pu_per_s, voltage_feedforward=c.voltage_feedforward,
            feedforward_filter_tau_s=c.feedforward_filter_tau_s,
            decoupling=c.decoupling, current_limit_pu=c.current_limit_pu, modulation_limit=c.modulation_limit,
            pll_kp_rad_per_s_per_pu=c.pll_kp_rad_per_s_per_pu, pll_ki_rad_per_s2_per_pu=c.pll_ki_rad_per_s2_per_pu,
            i_d_pu=init.get("i_d", c.i_d_pu), i_q_pu=init.get("i_q", c.i_q_pu), tracked=inv.tracked_variable,
        )
    return InverterControl(
        mode="grid_forming", v_dc_kv=inv.v_dc_kv, current_kp_pu=c.current_kp_pu,
        current_ki_pu_per_s=c.current_ki_pu_per_s, current_limit_pu=c.current_limit_pu,
        modulation_limit=c.modulation_limit, voltage_kp_d_pu=c.voltage_kp_d_pu,
        voltage_ki_d_pu_per_s=c.voltage_ki_d_pu_per_s, voltage_kp_q_pu=c.voltage_kp_q_pu,
        voltage_ki_q_pu_per_s=c.voltage_ki_q_pu_per_s, v_d_pu=init.get("v_d", c.v_d_pu),
        v_q_pu=init.get("v_q", c.v_q_pu), tracked=inv.tracked_variable,
    )


def shunt_resistance_ohm(p_mw: float, v_ll_kv: float) -> float:
    """Per-phase resistance of a grounded-wye resistive load drawing p_mw at v_ll_kv."""
    return (v_ll_kv * 1e3) ** 2 / (p_mw * 1e6)


def _event_shunts(s: Scenario, net) -> list[ShuntEvent]:
    out = []
    for i, ev in enumerate(s.events):
        if ev.kind == "load_energisation":
            out.append(ShuntEvent(f"event{i}", ev.bus, shunt_resistance_ohm(ev.p_mw, net.v_base_kv(ev.bus))))
        elif ev.kind == "fault":
            mask = (True, True, True) if ev.fault_type == "three_phase" else tuple(p == ev.phase for p in "abc")
            out.append(ShuntEvent(f"event{i}", ev.bus, ev.resistance_ohm, mask))
    return out


def build_plant(s: Scenario, initial: dict[str, dict[str, float]] | None = None,
                training_shunt: tuple[int, tuple[bool, bool, bool]] | None = None) -> Plant:
    """The scenario's plant. `initial` overrides initial set points per inverter;
    `training_shunt` (bus, phase mask) adds a switchable shunt whose resistance episodes set."""
    net = network_of(s)
    switches = {k: s.system.switches.is_closed(k) for k in ("S1", "S2", "S3", "S4")}
    specs = [InverterSpec(_site(inv), _control(inv, (initial or {}).get(inv.name))) for inv in s.inverters]
    shunts = _event_shunts(s, net)
    if training_shunt is not None:
        shunts.append(ShuntEvent(TRAINING_SHUNT, training_shunt[0], 1.0, training_shunt[1]))
    asm = assemble(net, switches, [sp.site for sp in specs], shunts)
    return Plant(asm, specs, s.simulation.dt_s, net.f_hz)


def evaluation_events(s: Scenario) -> list:
    """Engine events of the scenario: set point steps and switch operations."""
    out = []
    for i, ev in enumerate(s.events):
        if ev.kind == "setpoint_step":
            out.append(SetpointEvent(ev.t_s, ev.inverter, ev.variable, ev.value_pu))
        else:
            out.append(SwitchEvent(ev.t_s, f"event{i}", True))
            later = ev.t_off_s if ev.kind == "load_energisation" else ev.clear_t_s
            if later is not None:
                out.append(SwitchEvent(later, f"event{i}", False))
    return out


def agent_index(s: Scenario) -> dict[str, int]:
    """Agent row of every supervised inverter (one independent agent each)."""
    return {inv.name: k for k, inv in enumerate(s.supervised_inverters)}


def controller_rows(s: Scenario, controller: str, spaace_override: dict | None = None) -> np.ndarray:
    """One decide() settings row per inverter for `controller` (baseline / spaace / rl-spaace)."""
    if controller not in CONTROLLERS:
        raise ValueError(controller)
    sim = s.simulation
    rl = s.controllers.rl_spaace
    sp = s.controllers.spaace
    agents = agent_index(s)
    rows = []
    for inv in s.inverters:
        kind = _KIND[controller] if inv.supplementary else "baseline"
        comm = sim.comm_interval_s
        kw = dict.fromkeys(SPAACE_KEYWORDS)  # unused unless SPAACE
        if kind == "spaace":
            if sp is None:
                raise ValueError("the scenario has no SPAACE settings (controllers.spaace is null)")
            settings = {"m": sp.m, "t_pred_s": sp.t_pred_s, **(spaace_override or {})}
            comm = sp.comm_interval_s or comm
            kw = dict(spaace_m=settings["m"], spaace_t_pred_s=settings["t_pred_s"],
                      spaace_relative=sp.limits_relative, spaace_x_min=sp.x_min_pu, spaace_x_max=sp.x_max_pu)
        pars = [getattr(rl.paradigms, p) for p in PARADIGMS]
        rows.append(make_par(
            kind, agent=agents.get(inv.name, 0), comm_interval_s=comm,
            delay_intervals=0,  # ideal command channel: the scenario has no delay setting yet
            settle_band=rl.settle_band, trigger_band=rl.trigger_band, settle_count=rl.settle_hold_decisions,
            limit_band=rl.limit_band,
            limit_of_step=rl.limit_reference == "setpoint_or_step", pass_in_band=rl.pass_through_in_band,
            violation_terminal=rl.violation_terminal,
            dist_scale_mode=DIST_SCALE_SETPOINT if rl.paradigms.disturbance.normalise_by == "setpoint"
            else DIST_SCALE_FIXED,
            lam=rl.penalty_lambda, gamma=rl.gamma, violation_reward=rl.violation_reward,
            n_e=rl.n_e_bins, n_de=rl.n_de_bins,
            e_range=tuple(tuple(p.e_range) for p in pars),
            de_range_per_s=tuple(tuple(p.de_dt_range_per_s) for p in pars),
            m_values=tuple(tuple(p.actions_m) for p in pars),
            action_of_scale=tuple(p.action_reference == "scale" for p in pars), **kw,
        ))
    return np.array(rows)


def new_tables(s: Scenario) -> AgentTables:
    rl = s.controllers.rl_spaace
    n_a = max(len(getattr(rl.paradigms, p).actions_m) for p in PARADIGMS)
    return AgentTables.allocate(max(1, len(s.supervised_inverters)), rl.n_e_bins * rl.n_de_bins, n_a)

