# What fxts_controller did for one state: published with every VoltageCommand.

uint8 QP_SOLVED=0           # the barrier QP was solved exactly
uint8 QP_RELAXED=1          # the barrier condition could not hold within input bounds; least-violating input used
uint8 QP_FALLBACK=2         # the solver failed; the planner's input alone (saturated) was sent
uint8 QP_STALE_REFERENCE=3  # the reference is older than one period; hold-position fallback used
uint8 QP_BAD_INPUT=4        # non-finite state or reference; a safe finite command was sent
uint8 QP_NO_REFERENCE=5     # no planner reference yet; u = 0 was sent

uint8 MODE_FXT=0
uint8 MODE_EXPONENTIAL=1
uint8 MODE_OFF=2

std_msgs/Header header
uint64 step               # the SegwayState step answered
uint32 period             # i of the reference in use (made at t = i T)
uint8 mode                # one of MODE_*
float64 h                 # barrier h_i(x) = c^2/2 - (x - z)^T W (x - z)/2, W = barrier_weights (mixed units)
float64 dist_to_target    # |x - z_target| (Euclidean, state units)
float64 slack             # QP slack delta (>= 0 relaxes the condition)
float64 u_l               # [V]
float64 u_m               # [V]
float64 u                 # total command [V]
uint8 qp_status           # one of QP_*
float64 solve_time_s      # QP wall-clock time [s]
