# Case 5 (paper section IV-E): islanded (only S2 closed), grid-forming IBR2 with v_d 0.1 pu;
# v_q reference 0 -> 0.9 pu at 0.2 s. Paper peak overshoot: RL-SPAACE 24.4 %, SPAACE 37.7 %,
# none 42.2 %. RL-SPAACE communicates every 100 us, SPAACE every 10 us.
#
# PLANT CALIBRATION PENDING. Assumed:
# * gains as gain and integral time constant: voltage loop d kP 0.01 / ti 0.5 ms,
#   q kP 0.01 / ti 0.3 ms; current loop kP 1.0 / ti 3 ms;
# * the "enlarged" filter capacitor is c_pu 0.2 (paper gives no value);
# * the load: the CIGRE loads far exceed IBR2's 1 MVA, so every CIGRE load is scaled to
#   zero and a single 0.5 MW / 0.1 Mvar load is placed at bus 5 (0.51 MVA, within rating
#   even at 1.1 pu voltage); line charging of the energised cables remains.
name: case5
description: Islanded grid-forming IBR2, v_q reference step (paper Case 5)
seed: 5
system:
  switches: {S1: open, S2: closed, S3: open, S4: open}
  load_scale: 0.0
  load_overrides:
    5: {p_mw: 0.5, q_mvar: 0.1}
simulation:
  dt_s: 1.0e-5
  t_end_s: 0.3
  comm_interval_s: 1.0e-4        # RL-SPAACE
  record_interval_s: 1.0e-5
inverters:
  - name: IBR2
    mode: grid_forming
    filter: {l1_pu: 0.08, r1_pu: 0.003, c_pu: 0.2}
    grid_forming:
      f_hz: 60.0
      v_d_pu: 0.1
      v_q_pu: 0.0
      voltage_kp_d_pu: 0.01
      voltage_ti_d_s: 5.0e-4
      voltage_kp_q_pu: 0.01
      voltage_ti_q_s: 3.0e-4
      current_kp_pu: 1.0
      current_ti_s: 3.0e-3
    tracked_variable: v_q
events:
  - {kind: setpoint_step, label: increase, t_s: 0.2, inverter: IBR2, variable: v_q, value_pu: 0.9}
controllers:
  spaace: {m: 0.4, t_pred_s: 5.0e-4, x_min_pu: 0.8, x_max_pu: 1.2, limits_relative: false, comm_interval_s: 1.0e-5}
training:
  distributions:
    - {kind: setpoint_increase, from_pu: 0.0, to_min_pu: 0.1, to_max_pu: 1.1}
