# Scenario 2 of Garg et al. 2021 (Fig. 3 right): theta(0) = 0.495 near the edge of X_T
# (|theta| <= 0.5); FxT returns to X_T before 1T, the exponential baseline does not.
# Numbers of docs/method.md §5 (the rest of x0 from the MATLAB default). Compare with
#   launch.py run --scenario paper2 --set fxts_controller.mode=exponential --out DIR2
fxts_launch:
  name: paper2
  description: "FxT vs exponential from theta(0) = 0.495, T = 0.25 s, d = 1.0, c = 0.04"
  duration_s: 2.0

segway_sim:
  ros__parameters:
    x0: [-1.0, 0.0, 0.495, 0.3]
    dt: 0.0001
    u_max: 25.0
    mode: lockstep

fxts_planner:
  ros__parameters:
    period_s: 0.25
    horizon: 25
    c: 0.04
    d: 1.0
    x_t_bounds: [10.0, 5.0, 0.5, 31.41592653589793]
    um_max: 15.0

fxts_controller:
  ros__parameters:
    mode: fxt
    period_s: 0.25
    c: 0.04
    d: 1.0
    u_max: 25.0
