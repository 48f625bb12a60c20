# Example: two inverters of our own under RL-SPAACE, 1 MVA at bus 5 and 2 MVA at bus 10
# (feeder 1's second branch), each with its own agent, stepped together in training.
format_version: 2
name: example-two-agents
description: Two grid-following inverters at buses 5 and 10, one RL-SPAACE agent each
seed: 14
simulation: {dt_s: 1.0e-5, t_end_s: 0.3, comm_interval_s: 1.0e-4}
inverters:
  - name: PV5
    bus: 5
    rating_mva: 1.0
    grid_following: {current_kp_pu: 0.1, current_ti_s: 1.0e-3, feedforward_filter_tau_s: 1.5e-4}
    filter: {l1_pu: 0.2, r1_pu: 0.003, c_pu: 0.074}
  - name: BESS10
    bus: 10
    rating_mva: 2.0
    grid_following: {current_kp_pu: 0.18, current_ti_s: 1.5e-3, feedforward_filter_tau_s: 1.5e-4}
    filter: {l1_pu: 0.2, r1_pu: 0.003, c_pu: 0.074}
events:
  - {kind: setpoint_step, label: pv-up, t_s: 0.2, inverter: PV5, variable: i_d, value_pu: 1.0}
  - {kind: setpoint_step, label: bess-up, t_s: 0.2, inverter: BESS10, variable: i_d, value_pu: 0.8}
controllers:
  spaace: {m: 0.4, t_pred_s: 4.0e-4, x_min_pu: 0.8, x_max_pu: 1.2, limits_relative: true}
  rl_spaace: {limit_reference: setpoint_or_step}
training:
  distributions:
    - {kind: setpoint_increase, from_pu: 0.0, to_min_pu: 0.1, to_max_pu: 1.1}
  max_episodes: 1000
  post_event_s: 0.06
