# Case 4 (paper section IV-D): IBR2 at i_d 1.0 pu; a three-phase fault through 0.01 ohm at
# bus 5 at 0.25 s; topology of Case 3 (S2, S4 closed). Paper (peak % / S_e): RL-SPAACE
# 28.7 / 2.48, SPAACE 34.9 / 2.49, none 48.3 / 4.84. 50 us communication.
#
# PLANT CALIBRATION: the feed-forward voltage is low-pass filtered, tau 0.15 ms (about 1 kHz),
# as PSCAD grid-following models commonly do; measured baseline 40.6 % / S_e 2.21 (paper
# 48.3 %, -16 %). Without the filter bus 5 (and the capacitor) collapses to 0.005 pu and
# the unfiltered feed-forward cancels the collapse within a step: i_d moves 3.4 % (L1 0.2),
# 7.6 % (0.08), 13.2 % (0.04), 28.2 % (0.01); C, x and PLL gains change it by < 1 point;
# voltage_feedforward false gives 179-358 %. tau 0.10 / 0.15 / 0.20 / 0.30 ms gives
# 31.3 / 41.5 / 49.7 / 62.2 %; 0.15 ms is shared with Cases 1 and 3. No fault clearing: the
# peak is at 0.65 ms and the paper does not say the fault clears (window 100 ms).
# Kept: Case 1's plant (kP 0.1 pu, ti 1 ms; L1 0.2 pu, C 0.074 pu, transformer 0.06 + j0.005).
# Disturbance e range widened to +-0.5 (the prototype's excursion is 0.41 pu).
# SPAACE: m 0.8 / t_pred 1.6 ms, from tune_spaace on the training distribution with the 0.15 ms
# prototype (mean peak 26.5 %; the corner of the grid). Without the filter nothing is to be
# tuned: every grid point gives the baseline's 2.8 % mean.
# With the t_pred grid extended to 102.4 ms tune_spaace now picks m 0.8 / 6.4 ms (31.6 % on
# this event); the case file keeps 1.6 ms, the setting chosen before the grid grew.
format_version: 2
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
    grid_following: {current_kp_pu: 0.1, current_ti_s: 1.0e-3, feedforward_filter_tau_s: 1.5e-4,
                     i_d_pu: 1.0, i_q_pu: 0.0}
    filter: {l1_pu: 0.2, r1_pu: 0.003, c_pu: 0.074}
    tracked_variable: i_d
events:
  - {kind: fault, label: fault, t_s: 0.25, bus: 5, fault_type: three_phase, resistance_ohm: 0.01}
controllers:
  rl_spaace:
    # Selected on the TRAINING distribution (50 random faults, seed + 2000003, apart from the
    # training and the report's generalisation seeds), never on the evaluation event: mean
    # peak of RL-SPAACE 32.6 % with the paper's reading (a violation ends learning), 31.4 %
    # without that, 29.9 % also triggering at 2.5 % (30.1 % with gamma 0.95); tuned SPAACE
    # 28.1 %, none 35.9 %. The 20 % band is crossed in every severe fault, and ending the
    # transient there left the agent without a policy for the rest of the rise (seen: it
    # released x'_sp mid-rise in never-visited states).
    violation_terminal: false
    trigger_band: 0.025
    # Predictive trigger (issue 18): the agent sees e + t_pred de/dt, so the 0.01 ohm fault is
    # met at its 1st sample instead of its 3rd (clairvoyant brake bound from the 1st / 2nd /
    # 3rd sample: 31.6 / 32.5 / 33.3 %; SPAACE acts at the 2nd, 32.5 %). Chosen on the training
    # distribution (20 random faults per seed, seed + 7000001, seeds 101-105, rounds of 16),
    # never on the evaluation event: mean peak 28.57 % (t_pred 0), 27.97 (0.4 ms: acts at the
    # 2nd sample), 28.44 (0.6 ms), 27.94 (0.8 ms), 28.8 (1.0 ms, 3 seeds), 31.1 (1.2 ms, 3 seeds).
    # docs/results.md, "Predictive trigger".
    trigger_t_pred_s: 8.0e-4
    paradigms:
      disturbance: {actions_m: [-0.8, -0.5333333333, -0.2666666667, 0.0, 0.2666666667, 0.5333333333, 0.8],
                    e_range: [-0.5, 0.5], de_dt_range_per_s: [-2000.0, 2000.0], normalise_by: setpoint}
  spaace: {m: 0.8, t_pred_s: 1.6e-3, x_min_pu: 0.8, x_max_pu: 1.2, limits_relative: false}
training:
  distributions:
    - {kind: fault, bus: 5, fault_type: three_phase, resistance_min_ohm: 0.01, resistance_max_ohm: 10.0, operating_point_pu: 1.0}
  # 4000 episodes (16 s): on 50 training-distribution faults (seed + 2_000_003) the mean peak
  # goes 29.9 % -> 29.0 % (28.0 % with seed 5); 8000 gave 29.0 %, no further gain
  max_episodes: 4000
  patience_episodes: 400
  pre_event_s: 0.001          # plant starts in exact steady state: no settling run needed
  post_event_s: 0.05        # the prototype transient settles in 21-30 ms
  # the fault's ring-down triggers new transients 0.5-4 ms after the first one settled, and the
  # evaluation runs through them: an episode runs 5 ms on after its transients ended and learns
  # those too (issue 18). Chosen on the training distribution (20 random faults per seed, seed +
  # 7000001, seeds 101-105, rounds of 16), never on the evaluation event: mean peak 27.94 ->
  # 27.29 % (paired -0.64 +- 0.27 s.e.), mean S_e 1.77 -> 1.67; training ~2.3x longer.
  end_hold_s: 0.005
