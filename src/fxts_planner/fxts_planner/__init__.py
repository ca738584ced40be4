"""fxts_planner: the high-level MPC planner of Garg et al. (2021), free of ROS (``mpc.py``)."""
