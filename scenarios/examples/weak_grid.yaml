# Example: Case 1's step on a weak grid: 100 MVA short-circuit power at the 115 kV bus
# (X/R 10) instead of 5000 MVA.
format_version: 2
name: example-weak-grid
description: IBR1 i_d step 0 -> 1.0 pu with a 100 MVA grid
seed: 15
system:
  switches: {S1: closed, S4: closed}
  grid_sc_mva: 100.0
  grid_x_over_r: 10.0
simulation: {dt_s: 1.0e-5, t_end_s: 0.3, comm_interval_s: 1.0e-4}
inverters:
  - name: IBR1
    grid_following: {current_kp_pu: 0.1, current_ti_s: 1.0e-3, feedforward_filter_tau_s: 1.5e-4}
    filter: {l1_pu: 0.2, r1_pu: 0.003, c_pu: 0.074}
events:
  - {kind: setpoint_step, label: increase, t_s: 0.2, inverter: IBR1, variable: i_d, value_pu: 1.0}
controllers:
  spaace: {m: 0.4, t_pred_s: 4.0e-4, x_min_pu: 0.8, x_max_pu: 1.2, limits_relative: true}
  rl_spaace: {limit_reference: setpoint_or_step}
training:
  distributions:
    - {kind: setpoint_increase, from_pu: 0.0, to_min_pu: 0.1, to_max_pu: 1.1}
  max_episodes: 1000
  post_event_s: 0.06
