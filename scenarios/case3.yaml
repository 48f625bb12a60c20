# Case 3 (paper section IV-C): IBR2 at i_d 1.0 pu; a 10 MW resistive load is energised at
# bus 5 at 0.25 s; S2 and S4 closed. Paper (peak % / S_e): RL-SPAACE 13.9 / 1.46,
# SPAACE 21.3 / 1.87, none 27.0 / 2.34. Both controllers communicate every 50 us.
#
# PLANT CALIBRATION PENDING. Assumed: kP 0.1 with kI 0.001 read as a time constant; default
# LCL / transformer. The paper gives SPAACE m 0.6 and t_pred 100 us but not x_min / x_max:
# 0.8 / 1.2 pu absolute are assumed (as in Cases 1 and 5).
name: case3
description: Resistive load energisation at IBR2's bus (paper Case 3)
seed: 3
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
  - {kind: load_energisation, label: load, t_s: 0.25, bus: 5, p_mw: 10.0}
controllers:
  spaace: {m: 0.6, t_pred_s: 1.0e-4, x_min_pu: 0.8, x_max_pu: 1.2, limits_relative: false}
training:
  distributions:
    - {kind: load_energisation, bus: 5, p_min_mw: 1.0, p_max_mw: 10.0, operating_point_pu: 1.0}
  settle_time_s: 0.25
  episode_length_s: 0.35
