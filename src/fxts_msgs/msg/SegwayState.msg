# State of the 4-state planar Segway, published by segway_sim once per integration step.
# Units are SI (REP 103); header.stamp is simulation time of this state (t = step * dt).

std_msgs/Header header
uint64 step          # integration step index k; this is x_k = x(k * dt)
float64 p            # position [m]
float64 v            # velocity [m/s]
float64 theta        # pitch angle [rad]
float64 omega        # pitch rate [rad/s]
float64 u_applied    # voltage applied over the step that ended in this state, after saturation [V]
bool lockstep        # true: the plant waits for the VoltageCommand answering this step
