"""fxts_estimator: the state estimator of the Segway, an extended Kalman filter free of ROS (``ekf.py``)."""
