# Case 3 (paper section IV-C): IBR2 at i_d 1.0 pu; a 10 MW resistive load is energised at
# bus 5 at 0.25 s; S2 and S4 closed. Paper (peak % / S_e): RL-SPAACE 13.9 / 1.46,
# SPAACE 21.3 / 1.87, none 27.0 / 2.34. Both controllers communicate every 50 us.
#
# PLANT CALIBRATION: the feed-forward voltage is low-pass filtered, tau 0.15 ms (about 1 kHz),
# as PSCAD grid-following models commonly do; measured baseline 27.8 % / S_e 1.14 (paper 27.0 %).
# Without the filter the measured capacitor voltage is fed forward unfiltered, the current
# loop cancels the disturbance within one step and i_d moves only 2-3 % (L1 0.2 pu; even
# L1 0.01 pu gives < 30 %); voltage_feedforward false overshoots 111-281 %. tau 0.10 /
# 0.15 / 0.20 / 0.30 ms gives 21.6 / 28.4 / 34.1 / 42.3 % (Case 3) and 31.3 / 41.5 / 49.7 /
# 62.2 % (Case 4); 0.15 ms keeps Case 1 at 56.9 % / 230 % (paper 65.7 / 265), so the three
# grid-following cases share one plant.
# Kept: kP 0.1 pu V / pu A with kI 0.001 read as a time constant (ti 1 ms, ki 100 pu/s) and
# L1 0.2 pu, C 0.074 pu, transformer 0.06 + j0.005 pu: Case 1's calibrated plant (one filter
# design in per unit for both inverters). SPAACE: the paper's m 0.6 / t_pred 100 us;
# 0.8 / 1.2 pu limits absolute are assumed (x_min / x_max not given). With the 0.15 ms
# prototype, tune_spaace picked m 0.8 / t_pred 1.6 ms (the old grid's corner), 20.7 %; with the
# grid extended to 102.4 ms it picks 0.8 / 3.2 ms, 20.2 % (results/report.md, spaace-tuned).
format_version: 2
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
    grid_following: {current_kp_pu: 0.1, current_ti_s: 1.0e-3, feedforward_filter_tau_s: 1.5e-4,
                     i_d_pu: 1.0, i_q_pu: 0.0}
    filter: {l1_pu: 0.2, r1_pu: 0.003, c_pu: 0.074}
    tracked_variable: i_d
events:
  - {kind: load_energisation, label: load, t_s: 0.25, bus: 5, p_mw: 10.0}
controllers:
  rl_spaace:
    # Selected on the TRAINING distribution (50 random loads, seed + 2000003, apart from the
    # training and the report's generalisation seeds), never on the evaluation event, as in
    # case4.yaml: mean peak of RL-SPAACE 17.3 % with the paper's reading, 16.8 % without
    # ending learning at a violation, 16.5 % also triggering at 2.5 %; SPAACE (this file's
    # settings) 19.4 %, none 21.0 %.
    violation_terminal: false
    trigger_band: 0.025
    # Predictive trigger (issue 18): the agent sees e + t_pred de/dt, so the 10 MW load is met
    # at its 2nd sample instead of its 4th (clairvoyant brake bound from the 1st / 2nd / 3rd /
    # 4th sample: 19.3 / 20.2 / 21.0 / 21.8 %). Chosen on the training distribution (20
    # random loads per seed, seed + 7000001, seeds 101-105, rounds of 16), never on the
    # evaluation event: mean peak 17.6 % with t_pred 0, 15.0 % with 0.4 ms; 0.8 and 1.2 ms
    # broke small loads (worst random event 41-50 % and 27-43 %: a small load's mid-rise
    # then looks like a large one's onset). docs/results.md, "Predictive trigger".
    trigger_t_pred_s: 4.0e-4
    paradigms:
      disturbance: {actions_m: [-0.8, -0.5333333333, -0.2666666667, 0.0, 0.2666666667, 0.5333333333, 0.8],
                    e_range: [-0.3, 0.3], de_dt_range_per_s: [-2000.0, 2000.0], normalise_by: setpoint}
  spaace: {m: 0.6, t_pred_s: 1.0e-4, x_min_pu: 0.8, x_max_pu: 1.2, limits_relative: false}
training:
  distributions:
    - {kind: load_energisation, bus: 5, p_min_mw: 1.0, p_max_mw: 10.0, operating_point_pu: 1.0}
  max_episodes: 1500            # 6-12 s wall on the 0.15 ms prototype plant (episodes end when settled)
  patience_episodes: 400
  pre_event_s: 0.001          # plant starts in exact steady state: no settling run needed
  post_event_s: 0.05        # the prototype transient settles in 21-30 ms
