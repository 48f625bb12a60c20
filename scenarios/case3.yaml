# Case 3 (paper section IV-C): IBR2 at i_d 1.0 pu; a 10 MW resistive load is energised at
# bus 5 at 0.25 s; S2 and S4 closed. Paper (peak % / S_e): RL-SPAACE 13.9 / 1.46,
# SPAACE 21.3 / 1.87, none 27.0 / 2.34. Both controllers communicate every 50 us.
#
# PLANT CALIBRATION PENDING: blocked by the engine, not by this file. Measured (baseline):
# * the 10 MW load pulls bus 5 to 0.74 pu with a ringing capacitor voltage (v_d down to -0.3
#   pu); the engine feeds the MEASURED capacitor voltage forward unfiltered, so the current
#   loop cancels it within one step and i_d moves 2.3 % (L1 0.2), 5.3 % (L1 0.08),
#   9.2 % (L1 0.04), 19.9 % (L1 0.01, not a credible filter). C 0.02-0.15 pu, transformer x
#   0.03-0.15 pu and PLL gains 10/100 to 200/20000 change it by < 1 point.
# * voltage_feedforward false instead: 111 % (L1 0.2), 160 % (L1 0.08), 76 % (L1 0.3, x 0.2).
# * neither lands within 25 % of 27.0 %. A first-order low-pass on the feed-forward voltage
#   (as PSCAD GFL models commonly have; the engine has none) with tau 0.15 ms, prototyped
#   outside the tree, gives 28.4 % / S_e 1.18 here, 41.5 % in Case 4, and keeps Case 1 at
#   56.9 % / 230 %. That is the calibration this file is waiting for.
# Kept: kP 0.1 pu V / pu A with kI 0.001 read as a time constant (ti 1 ms, ki 100 pu/s) and
# L1 0.2 pu, C 0.074 pu, transformer 0.06 + j0.005 pu: Case 1's calibrated plant (one filter
# design in per unit for both inverters). SPAACE: the paper's m 0.6 / t_pred 100 us;
# 0.8 / 1.2 pu limits absolute are assumed (x_min / x_max not given). With the 0.15 ms
# prototype, tune_spaace picks m 0.8 / t_pred 1.6 ms (the grid's corner), which gives 20.7 %.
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
    filter: {l1_pu: 0.2, r1_pu: 0.003, c_pu: 0.074}
    tracked_variable: i_d
events:
  - {kind: load_energisation, label: load, t_s: 0.25, bus: 5, p_mw: 10.0}
controllers:
  rl_spaace:
    paradigms:
      disturbance: {actions_m: [-0.8, -0.5333333333, -0.2666666667, 0.0, 0.2666666667, 0.5333333333, 0.8],
                    e_range: [-0.3, 0.3], de_dt_range_per_s: [-2000.0, 2000.0], normalise_by: setpoint}
  spaace: {m: 0.6, t_pred_s: 1.0e-4, x_min_pu: 0.8, x_max_pu: 1.2, limits_relative: false}
training:
  distributions:
    - {kind: load_energisation, bus: 5, p_min_mw: 1.0, p_max_mw: 10.0, operating_point_pu: 1.0}
  max_episodes: 1500            # 6-12 s wall on the 0.15 ms prototype plant (episodes end when settled)
  patience_episodes: 400
  settle_time_s: 0.001          # plant starts in exact steady state: no settling run needed
  episode_length_s: 0.05        # the prototype transient settles in 21-30 ms
