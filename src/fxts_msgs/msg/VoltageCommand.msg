# Motor voltage command from fxts_controller to segway_sim. Always finite, always within bounds.

std_msgs/Header header
uint64 step          # the SegwayState step this command answers (applied over [k dt, (k+1) dt))
float64 u            # total voltage u = u_l + u_m, saturated to the input set [V]
float64 u_l          # low-level (barrier QP) share [V]
float64 u_m          # planner share, held over the period [V]
