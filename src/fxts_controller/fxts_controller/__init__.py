"""ROS-free core of the fxts low-level controller: the fixed-time barrier QP and its solvers."""
