# Example: a 4 MW + 2 Mvar (inductive, constant impedance) load energised at bus 6, next to
# IBR2 at bus 5. Training draws P and Q and the bus (5 or 6).
format_version: 2
name: example-load-pq
description: 4 MW + 2 Mvar load energised at bus 6, IBR2 at bus 5 at i_d 1.0 pu
seed: 13
system:
  switches: {S2: closed, S4: closed}
simulation: {dt_s: 1.0e-5, t_end_s: 0.35, comm_interval_s: 5.0e-5}
inverters:
  - name: IBR2
    grid_following: {current_kp_pu: 0.1, current_ti_s: 1.0e-3, feedforward_filter_tau_s: 1.5e-4, i_d_pu: 1.0}
    filter: {l1_pu: 0.2, r1_pu: 0.003, c_pu: 0.074}
events:
  - {kind: load_energisation, label: load, t_s: 0.25, bus: 6, p_mw: 4.0, q_mvar: 2.0}
controllers:
  rl_spaace: {violation_terminal: false, trigger_band: 0.025}
  spaace: {m: 0.6, t_pred_s: 1.0e-4, x_min_pu: 0.8, x_max_pu: 1.2}
training:
  distributions:
    - {kind: load_energisation, bus: [5, 6], p_min_mw: 1.0, p_max_mw: 8.0, q_min_mvar: 0.0, q_max_mvar: 4.0}
  max_episodes: 1500
  patience_episodes: 400
  post_event_s: 0.05
