# Case 2 (paper section IV-B): IBR2 and IBR3 i_d 0 -> 1.0 pu together at 0.2 s, S2 S3 S4
# closed, one independent RL-SPAACE agent on each inverter, learning at the same time.
# Paper: peak overshoot 7.7 % (IBR2) and 12.5 % (IBR3), S_e 6.75 and 6.89. The paper
# evaluates neither SPAACE nor the baseline here (spaace: null).
#
# PLANT CALIBRATION PENDING. Assumed: the mismatched PI gains kP/kI (IBR2 0.1/0.001,
# IBR3 0.18/0.0015) are gain and integral time constant; default LCL / transformer.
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
    grid_following: {current_kp_pu: 0.1, current_ti_s: 1.0e-3}
    tracked_variable: i_d
  - name: IBR3                   # bus 6, 0.5 MVA
    grid_following: {current_kp_pu: 0.18, current_ti_s: 1.5e-3}
    tracked_variable: i_d
events:
  - {kind: setpoint_step, label: increase, t_s: 0.2, inverter: IBR2, variable: i_d, value_pu: 1.0}
  - {kind: setpoint_step, label: increase, t_s: 0.2, inverter: IBR3, variable: i_d, value_pu: 1.0}
controllers:
  spaace: null
training:
  distributions:               # each draw steps both supervised inverters together
    - {kind: setpoint_increase, from_pu: 0.0, to_min_pu: 0.1, to_max_pu: 1.1}
    - {kind: setpoint_decrease, from_pu: 1.0, to_min_pu: 0.1, to_max_pu: 1.0}
