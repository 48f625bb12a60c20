# Example: IBR1's i_d ramps 0 -> 1.0 pu over 5 ms (the secondary controller's set point
# moves once per communication interval), then steps down to 0.4 pu from a staircase start.
format_version: 2
name: example-ramp
description: IBR1 i_d ramp 0 -> 1.0 pu over 5 ms, then a step to 0.4 pu
seed: 17
system:
  switches: {S1: closed, S4: closed}
simulation: {dt_s: 1.0e-5, t_end_s: 0.3, comm_interval_s: 1.0e-4}
inverters:
  - name: IBR1
    grid_following: {current_kp_pu: 0.1, current_ti_s: 1.0e-3, feedforward_filter_tau_s: 1.5e-4}
    filter: {l1_pu: 0.2, r1_pu: 0.003, c_pu: 0.074}
events:
  - {kind: setpoint_ramp, label: ramp-up, t_s: 0.2, inverter: IBR1, variable: i_d, value_pu: 1.0, duration_s: 0.005}
  - {kind: setpoint_step, label: step-down, t_s: 0.25, inverter: IBR1, variable: i_d, value_pu: 0.4}
controllers:
  spaace: {m: 0.4, t_pred_s: 4.0e-4, x_min_pu: 0.8, x_max_pu: 1.2, limits_relative: true}
  rl_spaace: {limit_reference: setpoint_or_step}
training:
  distributions:
    - {kind: setpoint_increase, from_pu: 0.0, to_min_pu: 0.1, to_max_pu: 1.1}
    # a staircase: the decrease starts anywhere in 0.7 .. 1.0 pu
    - {kind: setpoint_decrease, from_pu: 0.7, from_max_pu: 1.0, to_min_pu: 0.1, to_max_pu: 0.6}
  max_episodes: 1000
  post_event_s: 0.06
