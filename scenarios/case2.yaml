# Case 2 (paper section IV-B): IBR2 and IBR3 i_d 0 -> 1.0 pu together at 0.2 s, S2 S3 S4
# closed, one independent RL-SPAACE agent on each inverter, learning at the same time.
# Paper: peak overshoot 7.7 % (IBR2) and 12.5 % (IBR3), S_e 6.75 and 6.89. The paper
# evaluates neither SPAACE nor the baseline here (spaace: null).
#
# PLANT CALIBRATION (DESIGN.md section 6), the same as Case 1 (no "none" figure to aim at):
# * kP / kI read as PSCAD gain and integral time constant: IBR2 kp 0.1 pu V / pu A, ti 1 ms
#   (ki 100 pu/s); IBR3 kp 0.18, ti 1.5 ms (ki 120 pu/s); per unit on each inverter's rating;
# * feed-forward voltage low-pass filtered with 0.15 ms, as in Cases 1, 3 and 4 (one plant);
# * converter-side inductance L1 = 0.2 pu on both, as Case 1 chose it; C 0.074 pu and
#   transformer 0.06 + j0.005 pu are the schema defaults; CIGRE loads as in Case 1.
# * measured baseline before the feed-forward filter (i_d 0 -> 1.0 pu together): IBR2 54.4 % overshoot, S_e 5.19, settles
#   in 38 ms (Case 1's IBR1 with the same gains and L1: 54.3 %); IBR3 39.6 %, S_e 3.92,
#   22 ms. With the default L1 0.08 pu: IBR2 40.9 %, IBR3 26.4 %.
# MEASURED before the feed-forward filter (2000 episodes, both agents at once, 32 s wall): RL-SPAACE IBR2 7.0 % / S_e 3.65,
#   IBR3 4.7 % / 3.10 (paper 7.7 / 6.75 and 12.5 / 6.89; S_e depends on the sampling).
format_version: 2
name: case2
description: Simultaneous i_d steps at IBR2 and IBR3 with one agent each (paper Case 2)
seed: 2
system:
  switches: {S1: open, S2: closed, S3: closed, S4: closed}
simulation:
  dt_s: 1.0e-5
  t_end_s: 0.3
  comm_interval_s: 1.0e-4
inverters:
  - name: IBR2                   # bus 5, 1 MVA
    grid_following: {current_kp_pu: 0.1, current_ti_s: 1.0e-3, feedforward_filter_tau_s: 1.5e-4}
    filter: {l1_pu: 0.2, r1_pu: 0.003, c_pu: 0.074}
    tracked_variable: i_d
  - name: IBR3                   # bus 6, 0.5 MVA
    grid_following: {current_kp_pu: 0.18, current_ti_s: 1.5e-3, feedforward_filter_tau_s: 1.5e-4}
    filter: {l1_pu: 0.2, r1_pu: 0.003, c_pu: 0.074}
    tracked_variable: i_d
events:
  - {kind: setpoint_step, label: increase, t_s: 0.2, inverter: IBR2, variable: i_d, value_pu: 1.0}
  - {kind: setpoint_step, label: increase, t_s: 0.2, inverter: IBR3, variable: i_d, value_pu: 1.0}
controllers:
  spaace: null
  # as Case 1 (the paper gives none)
  rl_spaace: {penalty_lambda: 0.1, gamma: 0.99, epsilon_start: 0.3, epsilon_end: 0.1,
              limit_reference: setpoint_or_step}
training:
  distributions:               # each draw steps both supervised inverters together
    - {kind: setpoint_increase, from_pu: 0.0, to_min_pu: 0.1, to_max_pu: 1.1}
    - {kind: setpoint_decrease, from_pu: 1.0, to_min_pu: 0.1, to_max_pu: 1.0}
  max_episodes: 2000
  patience_episodes: 50
  pre_event_s: 0.001          # plant starts in exact steady state: no settling run needed
  post_event_s: 0.06        # baseline settles in 22 ms (IBR3) and 38 ms (IBR2) after the step
