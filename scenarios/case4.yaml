# Case 4 (paper section IV-D): IBR2 at i_d 1.0 pu; a three-phase fault through 0.01 ohm at
# bus 5 at 0.25 s; topology of Case 3 (S2, S4 closed). Paper (peak % / S_e): RL-SPAACE
# 28.7 / 2.48, SPAACE 34.9 / 2.49, none 48.3 / 4.84. 50 us communication.
#
# PLANT CALIBRATION PENDING. Assumed: kI read as a time constant; default LCL / transformer.
# The paper neither says when the fault clears (here: never, within the run) nor gives the
# SPAACE settings for this case ("tuned"): Case 3's m 0.6 / t_pred 100 us are the starting
# point; `rlspaace tune spaace scenarios/case4.yaml` searches them on this scenario.
name: case4
description: Three-phase fault at IBR2's bus (paper Case 4)
seed: 4
system:
  switches: {S1: open, S2: closed, S3: open, S4: closed}
simulation:
  dt_s: 1.0e-5
  t_end_s: 0.35
  comm_interval_s: 5.0e-5
inverters:
  - name: IBR2
    grid_following: {current_kp_pu: 0.1, current_ti_s: 1.0e-3, i_d_pu: 1.0, i_q_pu: 0.0}
    tracked_variable: i_d
events:
  - {kind: fault, label: fault, t_s: 0.25, bus: 5, fault_type: three_phase, resistance_ohm: 0.01}
controllers:
  spaace: {m: 0.6, t_pred_s: 1.0e-4, x_min_pu: 0.8, x_max_pu: 1.2, limits_relative: false}
training:
  distributions:
    - {kind: fault, bus: 5, fault_type: three_phase, resistance_min_ohm: 0.01, resistance_max_ohm: 10.0, operating_point_pu: 1.0}
  settle_time_s: 0.25
  episode_length_s: 0.35
