# Scenario 1 of Garg et al. 2021 (Fig. 2, Fig. 3 left and middle); numbers of docs/method.md §5.
# A ROS 2 parameter file: the launcher merges --set overrides into it and passes it to every node.
# `fxts_launch` is for the launcher only (not a node): scenario name and default duration.
fxts_launch:
  name: paper1
  description: "FxT barrier low level under the MPC, x0 = [-1, 0, 0.1, 0.3], T = 0.2 s"
  duration_s: 5.0

segway_sim:
  ros__parameters:
    x0: [-1.0, 0.0, 0.1, 0.3]
    dt: 0.0001
    u_max: 25.0
    mode: lockstep

fxts_planner:
  ros__parameters:
    period_s: 0.2
    horizon: 25
    c: 0.005
    d: 0.6
    x_t_bounds: [10.0, 5.0, 0.3, 31.41592653589793]
    um_max: 15.0

fxts_controller:
  ros__parameters:
    mode: fxt
    period_s: 0.2
    c: 0.005
    d: 0.6
    u_max: 25.0
