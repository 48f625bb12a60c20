# Case 5 (paper section IV-E): islanded (only S2 closed), grid-forming IBR2 with v_d 0.1 pu;
# v_q reference 0 -> 0.9 pu at 0.2 s. Paper peak overshoot: RL-SPAACE 24.4 %, SPAACE 37.7 %,
# none 42.2 %. RL-SPAACE communicates every 100 us, SPAACE every 10 us.
#
# PLANT CALIBRATION (DESIGN.md section 6):
# * gains read as PSCAD gain and integral time constant, per unit on IBR2's rating
#   (1 MVA, 480 V): voltage loop d kP 0.01 pu A / pu V, ti 0.5 ms (ki 20 pu/s);
#   q kP 0.01, ti 0.3 ms (ki 33.3 pu/s); current loop kP 1.0 pu V / pu A, ti 3 ms
#   (ki 333 pu/s). Read literally as integral gains (0.0005 pu/s) the voltage loop would
#   never reach its reference in the run. Voltage feed-forward and omega*L1 / omega*C
#   decoupling are on (engine default for grid-forming, not a schema option).
# * with kP only 0.01 the outer voltage loop is C/w0 s^2 + (kP + G_load) s + kI: its damping
#   comes almost entirely from the load conductance G_load, so the load, not the capacitor,
#   decides the overshoot. Measured baseline v_q overshoot (0 -> 0.9 pu):
#     C 0.2 pu: load 0.5 MW 0.2 %, 0.2 MW 6.4 %, 0.1 MW 15.5 %, 0.05 MW 26.2 %
#     C 0.5 pu: 0.5 MW 0.4 %, 0.2 MW 11.9 %, 0.1 MW 27.7 %, 0.07 MW 34.4 %, 0.06 MW 36.8 %,
#               0.05 MW 39.3 % (peak |i| 0.91 pu, settles in 184 ms)
#     C 0.8 pu: 0.1 MW 34.6 % but the current hits the 1.2 pu limit (capacitor current alone
#               is w C v = 0.72 pu at 0.9 pu): too large a capacitor for the rating.
#     C 0.2 pu: 0.03 MW 34.4 %, 0.025 MW 37.1 %, 0.02 MW 40.1 % (does not settle in 0.2 s)
#   Chosen: the "enlarged" filter capacitor C = 0.2 pu (2.7x the typical 0.074 pu; the paper
#   gives no value) and a light resistive load of 0.025 MW at bus 5; all CIGRE loads are
#   scaled to zero (they far exceed IBR2's 1 MVA). Baseline 37.1 % (paper 42.2 %, -12 %),
#   settling 180 ms, peak |i| 0.48 pu (limit 1.2 pu): well within the 1 MVA rating, also at
#   a 1.1 pu step (0.57 pu). The light load is forced by the paper's kP 0.01: a 0.5 MW load damps the
#   step to 0.2 % overshoot whatever the capacitor.
#   Why C 0.2 and not C 0.5 + 0.05 MW (39.3 %): with C 0.5 the voltage loop is slower
#   (peak at 22 ms but the integrator dominates the rise) and SPAACE with the paper's
#   500 us horizon makes it worse (49.9 % absolute limits, 43.6 % relative); with C 0.2 the
#   paper's SPAACE helps (31.8 %), as in the paper (checked first on a 0.5 pu step of the
#   training distribution: C 0.2 / 0.03 MW none 34.4 %, SPAACE 30.7 %; C 0.5 none 39.3 %,
#   SPAACE 81 % absolute / 43.6 % relative limits).
#   The energised feeder-1 cables (S4 open) add about 0.12 pu of charging susceptance that
#   the omega*C decoupling does not know about, and the weak d loop lets v_d swing
#   -0.23 .. 0.86 pu during the q step (strong d-q coupling).
# MEASURED (2000 episodes, 54 s wall): none 37.1 % / S_e 7.71, SPAACE (paper settings, 10 us)
#   31.8 % / 6.71, RL-SPAACE (100 us) 4.0 % / 6.40 (paper 42.2 / 37.7 / 24.4 %).
# * t_end 0.4 s: the lightly damped response needs ~0.18 s to settle (paper run length unknown).
# * L1 0.08 pu, transformer 0.06 + j0.005 pu: schema defaults. Steady start at v_d 0.1,
#   v_q 0 is exact (i 0.04 / 0.03 pu, far from the current and modulation limits).
format_version: 2
name: case5
description: Islanded grid-forming IBR2, v_q reference step (paper Case 5)
seed: 5
system:
  switches: {S1: open, S2: closed, S3: open, S4: open}
  load_scale: 0.0
  load_overrides:
    5: {p_mw: 0.025, q_mvar: 0.0}   # 2.5 % of IBR2's rating, resistive
simulation:
  dt_s: 1.0e-5
  t_end_s: 0.4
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
  # the paper's settings; limits relative to x_sp (as Case 1): read as absolute pu, a step to
  # 0.5 pu keeps x_hat below 0.8 for good and SPAACE holds x'_sp at 1.4 x_sp (81 % overshoot)
  spaace: {m: 0.4, t_pred_s: 5.0e-4, x_min_pu: 0.8, x_max_pu: 1.2, limits_relative: true, comm_interval_s: 1.0e-5}
  # as Case 1 (the paper gives none): gamma 0.99 so settling beats parking x'_sp off target
  rl_spaace:
    penalty_lambda: 0.1
    gamma: 0.99
    epsilon_start: 0.3
    epsilon_end: 0.1
    limit_reference: setpoint_or_step
    # 1 ms inside the 2 % band (default 10 decisions) ends the episode while the slow voltage
    # loop is still wound up (it then overshoots 33 %): hold 30 ms, half the ~65 ms period
    settle_hold_decisions: 300
    paradigms:
      # the voltage loop is ~30x slower than Case 1's current loop: the baseline's normalised
      # de/dt spans -57 .. +138 1/s, i.e. 2-3 of the default 100 bins over +-5000 1/s; with
      # those the agent parked x'_sp at 0.76 x_sp (v_q stuck at 0.68 pu). +-300 1/s resolves it.
      increase: {actions_m: [0.0, 0.2375, 0.475, 0.7125, 0.95], e_range: [-0.3, 1.05],
                 de_dt_range_per_s: [-300.0, 300.0], normalise_by: step_size}
training:
  distributions:               # grid-forming v_q steps up to 1.1 pu (DESIGN.md section 5)
    - {kind: setpoint_increase, from_pu: 0.0, to_min_pu: 0.1, to_max_pu: 1.1}
  max_episodes: 2000
  patience_episodes: 50
  pre_event_s: 0.001          # plant starts in exact steady state: no settling run needed
  post_event_s: 0.1         # baseline peak at 33 ms after the step, period ~65 ms
