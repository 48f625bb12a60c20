# Example: the European CIGRE MV network (20 kV, 50 Hz) with a 1 MVA grid-following inverter
# at bus 5 stepping its i_d. The inverter's LV side stays 480 V; its transformer steps up to 20 kV.
format_version: 2
name: example-cigre-eu
description: CIGRE MV European network, 1 MVA inverter at bus 5, i_d step 0 -> 1.0 pu
seed: 18
system:
  network: cigre_mv_eu
simulation: {dt_s: 1.0e-5, t_end_s: 0.3, comm_interval_s: 1.0e-4}
inverters:
  - name: INV5
    bus: 5
    rating_mva: 1.0
    grid_following: {current_kp_pu: 0.1, current_ti_s: 1.0e-3, feedforward_filter_tau_s: 1.5e-4,
                     pll_kp_rad_per_s_per_pu: 50.0}
    filter: {l1_pu: 0.2, r1_pu: 0.003, c_pu: 0.074}
events:
  - {kind: setpoint_step, label: increase, t_s: 0.2, inverter: INV5, variable: i_d, value_pu: 1.0}
controllers:
  spaace: {m: 0.4, t_pred_s: 4.0e-4, x_min_pu: 0.8, x_max_pu: 1.2, limits_relative: true}
  rl_spaace: {limit_reference: setpoint_or_step}
training:
  distributions:
    - {kind: setpoint_increase, from_pu: 0.0, to_min_pu: 0.1, to_max_pu: 1.1}
  max_episodes: 1000
  post_event_s: 0.06
