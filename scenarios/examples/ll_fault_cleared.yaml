# Example: a line-to-line fault (phases b-c, 0.5 ohm) at bus 5, cleared after 100 ms.
format_version: 2
name: example-ll-fault
description: LL fault b-c at bus 5 cleared after 100 ms, IBR2 at i_d 1.0 pu
seed: 12
system:
  switches: {S2: closed, S4: closed}
simulation: {dt_s: 1.0e-5, t_end_s: 0.45, comm_interval_s: 5.0e-5}
inverters:
  - name: IBR2
    grid_following: {current_kp_pu: 0.1, current_ti_s: 1.0e-3, feedforward_filter_tau_s: 1.5e-4, i_d_pu: 1.0}
    filter: {l1_pu: 0.2, r1_pu: 0.003, c_pu: 0.074}
events:
  - {kind: fault, label: ll-bc, t_s: 0.25, bus: 5, fault_type: line_to_line, phases: bc, resistance_ohm: 0.5,
     clear_after_s: 0.1}
controllers:
  rl_spaace: {violation_terminal: false, trigger_band: 0.025}
  spaace: {m: 0.8, t_pred_s: 1.6e-3, x_min_pu: 0.8, x_max_pu: 1.2}
training:
  distributions:
    # type, phases and clearing time drawn per episode
    - {kind: fault, bus: 5, fault_type: [line_to_line, double_line_to_ground], resistance_min_ohm: 0.1,
       resistance_max_ohm: 10.0, clear_after_min_s: 0.01, clear_after_max_s: 0.04}
  max_episodes: 1500
  patience_episodes: 400
  post_event_s: 0.06
