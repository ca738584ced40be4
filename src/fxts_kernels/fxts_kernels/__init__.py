"""The numerical step of fxts (no ROS): the kernels (:mod:`fxts_kernels.segway`) and numba for them (:mod:`fxts_kernels.jit`)."""
