# The planner's output at t = i*T: the reference reset and the target for the next period.
# The controller uses it on [iT, (i+1)T): target z_{i+1} = z_target, feed-forward u_m.

uint8 STATUS_OPTIMAL=0      # the SOCP was solved for the measured state
uint8 STATUS_SHIFTED=1      # infeasible; the previous plan shifted one period (Theorem 1) is used
uint8 STATUS_INFEASIBLE=2   # infeasible and no valid shift; the documented safe default is used

std_msgs/Header header
uint32 period             # i: the plan was made at t = i * period_s from the state of step `step`
uint64 step               # the SegwayState step the plan was computed from
float64 period_s          # T [s]
float64[4] z_reset        # z*_{i|i}, the reference reset [p m, v m/s, theta rad, omega rad/s]
float64[4] z_target       # z*_{i+1|i} = Abar z_reset + Bbar u_m, the target at (i+1)T
float64 u_m               # v*_{i|i}, the planner's input held over the period [V]
bool feasible             # true when the SOCP was feasible for the measured state
uint8 status              # one of STATUS_*
string reason             # human-readable reason when status != STATUS_OPTIMAL
float64 cost              # optimal cost (NaN when not solved)
float64 solve_time_s      # wall-clock time of the solve [s]
uint32 horizon            # N
float64[] plan_z          # predicted z*_{i..i+N|i}, (N+1) x 4, row-major
float64[] plan_v          # predicted v*_{i..i+N-1|i}, N values [V]
