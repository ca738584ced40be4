# ROBUST PROFILE, scenario 2: the paper's scenario 2 (base: paper2) with three labelled DEVIATIONS
# from the paper. The same three lines are in robust1.yaml: one configuration for both scenarios.
# The paper's configuration stays paper2.yaml; docs/reproduction.md reports both.
#   fxts_controller.reference = moving: the barrier measures the error to the plan's reference z(t)
#     inside the period (z(T) = z_i), not to the end point z_i from the start.
#   fxts_controller.slack_floor = 10: the slack enters as delta max(|h|, 10 c^2/2), a floor that
#     keeps the QP's gain finite as h -> 0- (no chattering under the 10 kHz hold).
#   fxts_planner.reset_weight_c2 = 10: the MPC pays (10 / c^2) ||z_0 - x||^2 for moving the reset
#     away from the measured state, instead of parking it on the edge of the reset cone.
fxts_launch:
  base: paper2
  name: robust2
  description: "ROBUST PROFILE (deviates from the paper): scenario 2 with a moving-reference barrier, slack_floor 10 and reset_weight_c2 10"

fxts_planner:
  ros__parameters:
    reset_weight_c2: 10.0

fxts_controller:
  ros__parameters:
    reference: moving
    slack_floor: 10.0
