# Case 1b (paper section IV-A, Table II): Case 1 with SPAACE communicating every 10 us,
# m 0.6, t_pred 800 us. Paper: SPAACE 20.3 % overshoot, S_e 5.19 for the increase.
#
# PLANT CALIBRATION: the Case 1 plant (case1.yaml: kI read as a 1 ms integral time constant,
# L1 = 0.2 pu, feed-forward filtered with 0.15 ms); SPAACE limits relative to x_sp as in case1.yaml. Only SPAACE is compared
# here (the paper's Table II). RL-SPAACE keeps the 100 us interval (simulation.comm_interval_s);
# waveforms are recorded at 10 us so SPAACE's faster set point updates are visible.
format_version: 2
name: case1b
description: Case 1 with SPAACE at a 10 us communication interval (paper Table II)
seed: 1
system:
  switches: {S1: closed, S2: open, S3: open, S4: closed}
simulation:
  dt_s: 1.0e-5
  t_end_s: 0.3
  comm_interval_s: 1.0e-4
  record_interval_s: 1.0e-5
inverters:
  - name: IBR1
    mode: grid_following
    grid_following: {current_kp_pu: 0.1, current_ti_s: 1.0e-3, feedforward_filter_tau_s: 1.5e-4,
                     i_d_pu: 0.0, i_q_pu: 0.0}
    filter: {l1_pu: 0.2, r1_pu: 0.003, c_pu: 0.074}
    tracked_variable: i_d
events:
  - {kind: setpoint_step, label: increase, t_s: 0.2, inverter: IBR1, variable: i_d, value_pu: 1.0}
  - {kind: setpoint_step, label: decrease, t_s: 0.25, inverter: IBR1, variable: i_d, value_pu: 0.2}
controllers:
  spaace: {m: 0.6, t_pred_s: 8.0e-4, x_min_pu: 0.8, x_max_pu: 1.2, limits_relative: true, comm_interval_s: 1.0e-5}
training:
  distributions:
    - {kind: setpoint_increase, from_pu: 0.0, to_min_pu: 0.1, to_max_pu: 1.1}
    - {kind: setpoint_decrease, from_pu: 1.0, to_min_pu: 0.1, to_max_pu: 1.0}
