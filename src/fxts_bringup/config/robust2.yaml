# ROBUST PROFILE, scenario 2: the paper's scenario 2 (base: paper2) with two labelled DEVIATIONS
# from the paper. The same two lines are in robust1.yaml: one configuration for both scenarios.
# The paper's configuration stays paper2.yaml; docs/reproduction.md reports both.
#   fxts_controller.slack_floor = 20: the slack enters as delta max(|h|, 20 c^2/2), a floor that
#     keeps the QP's gain finite as h -> 0- (no chattering under the 10 kHz hold).
#   fxts_planner.reset_weight_c2 = 0.575: the MPC pays (0.575 / c^2) ||z_0 - x||^2 for moving the
#     reset away from the measured state, instead of parking it on the edge of the reset cone.
fxts_launch:
  base: paper2
  name: robust2
  description: "ROBUST PROFILE (deviates from the paper): scenario 2 with slack_floor 20 and reset_weight_c2 0.575"

fxts_planner:
  ros__parameters:
    reset_weight_c2: 0.575

fxts_controller:
  ros__parameters:
    slack_floor: 20.0
