# Example: a single-line-to-ground fault on phase b at IBR2's bus, Case 4's plant.
# The training distribution draws the faulted phase (a, b or c) and the resistance, so the
# table also learns the phases the evaluation event does not use.
format_version: 2
name: example-slg-fault
description: SLG fault (phase b, 1 ohm) at bus 5 with IBR2 at i_d 1.0 pu
seed: 11
system:
  switches: {S2: closed, S4: closed}
simulation: {dt_s: 1.0e-5, t_end_s: 0.35, comm_interval_s: 5.0e-5}
inverters:
  - name: IBR2
    grid_following: {current_kp_pu: 0.1, current_ti_s: 1.0e-3, feedforward_filter_tau_s: 1.5e-4, i_d_pu: 1.0}
    filter: {l1_pu: 0.2, r1_pu: 0.003, c_pu: 0.074}
events:
  - {kind: fault, label: slg-b, t_s: 0.25, bus: 5, fault_type: single_line_to_ground, phases: b, resistance_ohm: 1.0}
controllers:
  rl_spaace: {violation_terminal: false, trigger_band: 0.025}
  spaace: {m: 0.8, t_pred_s: 1.6e-3, x_min_pu: 0.8, x_max_pu: 1.2}
training:
  distributions:
    - {kind: fault, bus: 5, fault_type: single_line_to_ground, resistance_min_ohm: 0.1, resistance_max_ohm: 10.0}
  max_episodes: 1500
  patience_episodes: 400
  post_event_s: 0.05
