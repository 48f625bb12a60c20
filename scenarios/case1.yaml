# Case 1 (paper section IV-A): IBR1 i_d set point 0 -> 1.0 pu at 0.2 s, then 1.0 -> 0.2 pu
# at 0.25 s; S1 and S4 closed. Paper results (peak % / S_e): increase RL-SPAACE 12 / 8.19,
# SPAACE 44.3 / 6.86, none 65.7 / 9.01; decrease 37 / 6.10, 248 / 7.23, 265 / 7.21.
#
# PLANT CALIBRATION (DESIGN.md section 6):
# * the paper's "kP 0.1, kI 0.001" is read as a PSCAD gain and integral time constant:
#   current_kp_pu 0.1 pu V / pu A, current_ti_s 1 ms (ki = 100 pu/s);
# * converter-side inductance L1 = 0.2 pu (the paper's filter is unknown). Unfiltered
#   feed-forward: with the typical 0.08 pu the baseline overshoot is 40.6 %, with 0.15 pu
#   50.0 %, with 0.2 pu 54.3 % / 218 % undershoot; 0.25 pu does not settle in time.
# * feed-forward voltage low-pass filtered, tau 0.15 ms (needed by Cases 3 and 4, whose
#   disturbances an unfiltered feed-forward cancels within one step): 56.9 % overshoot
#   (paper 65.7 %) and 230 % undershoot (paper 265 %), both within 25 %, settling 44 ms
#   inside the 50 ms between the paper's events.
# * filter C 0.074 pu and transformer 0.06 + j0.005 pu are the schema defaults;
# Calibration target: the baseline ("none") lands near 65.7 % overshoot and 265 % undershoot.
format_version: 2
name: case1
description: IBR1 grid-following i_d step increase then decrease (paper Case 1)
seed: 1
system:
  network: cigre_mv_na
  switches: {S1: closed, S2: open, S3: open, S4: closed}
  load_scale: 1.0
  grid_voltage_pu: 1.03
simulation:
  dt_s: 1.0e-5
  t_end_s: 0.3
  comm_interval_s: 1.0e-4        # RL-SPAACE and SPAACE, 100 us
inverters:
  - name: IBR1                   # bus 1, 6 MVA
    mode: grid_following
    grid_following:
      current_kp_pu: 0.1
      current_ti_s: 1.0e-3
      feedforward_filter_tau_s: 1.5e-4   # see the calibration note above
      i_d_pu: 0.0
      i_q_pu: 0.0
    filter: {l1_pu: 0.2, r1_pu: 0.003, c_pu: 0.074}
    tracked_variable: i_d
events:
  - {kind: setpoint_step, label: increase, t_s: 0.2, inverter: IBR1, variable: i_d, value_pu: 1.0}
  - {kind: setpoint_step, label: decrease, t_s: 0.25, inverter: IBR1, variable: i_d, value_pu: 0.2}
controllers:
  # limits relative to x_sp: at the 1.0 pu set point they are the paper's 0.8 / 1.2 pu; absolute
  # limits would hold x'_sp at (1+m) x_sp forever after the step down to 0.2 pu
  spaace: {m: 0.4, t_pred_s: 4.0e-4, x_min_pu: 0.8, x_max_pu: 1.2, limits_relative: true}
  # gamma 0.99 (the paper gives none): with 0.95 the discounted cost of holding x'_sp off the
  # set point forever (-|e|/(1-gamma)) is below that of settling through the oscillation, and
  # the learned policy parks the response 0.09 pu off the 0.2 pu target.
  # limit band on max(|x_sp|, |step|): read literally (0.2 x_sp) the step down to 0.2 pu allows
  # only 0.04 pu of undershoot, which releasing any held x'_sp crosses; the agent then learns
  # to park x'_sp above the target for good (seen: x settles at 0.29 pu). DESIGN.md reads the
  # limit as a band beyond the target; this keeps that and scales it with the step.
  # e ranges cover the baseline's excursions (57 % overshoot is e_norm -0.57; the 230 %
  # undershoot at 0.2 pu is e_norm +0.58): the defaults (-0.3 / +0.3 edges) clip them into the
  # edge bins. de/dt over +-2000 /s: the fastest normalised rate of this loop is ~1500 /s.
  # Measured: decrease 142 % -> 115 %, increase 12.4 % -> 8.8 %.
  # decrease actions in step units (action_reference: scale): x' = x_sp + m |step|. Eq. 1's
  # (1 + m) x_sp gives the same normalised state a different offset for every target (m 0.4375
  # is 4.4 step sizes for 1.0 -> 0.9 pu, 0.11 for 1.0 -> 0.2 pu), so the table averaged over
  # targets and left the deep steps unbraked. Selected on 50 training-distribution decreases
  # (seed + 2_000_003, not the evaluation event), seeds 1-4: mean undershoot 8.0 % of the step
  # (7.4 / 8.3 / 8.8 / 7.5) against 9.7 % with eq. 1 (7.8 / 12.9 / 8.3 / 9.8). Increases start
  # at 0 pu, where both readings are identical.
  rl_spaace:
    paradigms:
      increase: {actions_m: [0.0, 0.2375, 0.475, 0.7125, 0.95], e_range: [-0.7, 1.05],
                 de_dt_range_per_s: [-2000.0, 2000.0], normalise_by: step_size}
      decrease: {action_reference: scale, actions_m: [0.0, 0.4375, 0.875, 1.3125, 1.75], e_range: [-1.05, 0.7],
                 de_dt_range_per_s: [-2000.0, 2000.0], normalise_by: step_size}
    penalty_lambda: 0.1
    gamma: 0.99
    epsilon_start: 0.3
    epsilon_end: 0.1
    limit_reference: setpoint_or_step
training:
  distributions:
    - {kind: setpoint_increase, from_pu: 0.0, to_min_pu: 0.1, to_max_pu: 1.1}
    - {kind: setpoint_decrease, from_pu: 1.0, to_min_pu: 0.1, to_max_pu: 1.0}
  max_episodes: 2000
  patience_episodes: 50
  pre_event_s: 0.001          # plant starts in exact steady state: no settling run needed
  post_event_s: 0.06
