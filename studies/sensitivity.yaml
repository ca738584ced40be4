# The sensitivity table of docs/reproduction.md §3: one knob at a time around the controller's
# defaults, scenario 1 over its 25 periods and scenario 2 over 4 periods, the paper's planner.
#   .venv/bin/python launch.py study studies/sensitivity.yaml     # -> runs/study/sensitivity/study.md
name: sensitivity
description: >-
  One knob at a time around the defaults; closed loop on the nonlinear model; max ratio
  ||x(iT) - z_i|| / c over the periods and the first period whose plan was infeasible.
cases:
  - name: sc. 1
    scenario: paper1
    duration_s: 5.0
    metrics: [max_dist_ratio, first_mpc_infeasible_period]
  - name: sc. 2 (4 T)
    scenario: paper2
    duration_s: 1.0
    metrics: [max_dist_ratio, ratio_1T, in_XT_and_feasible_1T]
sets:
  - label: defaults
  - {label: "w_δ 1e-4", controller: {w_delta: 1.0e-4}}
  - {label: "w_δ 1e-2", controller: {w_delta: 1.0e-2}}
  - {label: "w_δ 1e-1", controller: {w_delta: 1.0e-1}}
  - {label: "w_δ 1", controller: {w_delta: 1.0}}
  - {label: "c_δ 1", controller: {c_delta: 1.0}}
  - {label: "c_δ 10", controller: {c_delta: 10.0}}
  - {label: "μ 1.5", controller: {mu: 1.5}}
  - {label: "μ 3", controller: {mu: 3.0}}
  - {label: "k 0.2", controller: {k: 0.2}}
  - {label: "k 0.5", controller: {k: 0.5}}
  - {label: "r 0.9", controller: {r: 0.9}}
  - {label: "time_margin 0.5", controller: {time_margin: 0.5}}
  - {label: "time_margin 0.25", controller: {time_margin: 0.25}}
  - {label: "α rule paper", controller: {alpha_rule: paper}}
  - {label: "W I (paper)", controller: {barrier_weights: [1.0, 1.0, 1.0, 1.0]}}
  - {label: "W (1,10,10,10) (MATLAB)", controller: {barrier_weights: [1.0, 10.0, 10.0, 10.0]}}
  - {label: "W (30,1,30,1)", controller: {barrier_weights: [30.0, 1.0, 30.0, 1.0]}}
  - {label: "W (10,3,10,3)", controller: {barrier_weights: [10.0, 3.0, 10.0, 3.0]}}
  - {label: "slack bound assumption3", controller: {slack_bound: assumption3}}
  - {label: "dt (plant & controller) 1e-3", plant: {dt: 1.0e-3}}
