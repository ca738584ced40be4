# REALISTIC ROBOT, scenario 1: the paper's scenario 1 (base: paper1) on a robot that is not the
# controller's model, with these labelled DEVIATIONS from the paper (the same in realistic1 and
# realistic2). The paper's configuration stays paper1.yaml.
#   segway_sim.input_delay_s = 0.001: the motor driver applies each command 1 ms (10 steps) late,
#     the earlier ROS 1 graph's default input delay.
#   segway_sim.mismatch_input_gain = 0.95, mismatch_damping = 1.05: the motor gives 5 % less torque
#     per volt, and back EMF and friction are 5 % higher, than the model says.
#   segway_sensor: wheel encoders of 4096 counts a turn (quantum 2 pi / 4096 rad), Gaussian noise of
#     standard deviation 5.8e-4 rad/s on the wheel rates and the pitch rate (the standard deviation of
#     the ROS 1 graph's uniform noise of +-0.001), readings at 1 kHz.
#   fxts_estimator: the controller and the planner act on the EKF's estimate, not on the true state;
#     its measurement noise is the sensor's (the encoder angle's quantisation as 4.4e-4 rad, quantum /
#     sqrt(12)); its process noise the default, which stands for the delay and the mismatch it does
#     not model.
#   segway_frames (not a deviation: a view): the robot in 3D, its transforms on /tf and its URDF
#     on /robot_description, for Foxglove's 3D panel and rviz.
fxts_launch:
  base: paper1
  name: realistic1
  description: "REALISTIC ROBOT (deviates from the paper): scenario 1 with a 1 ms input delay, a 5 % motor and damping mismatch, encoders and gyro with noise, and an EKF in the loop"
  estimator: true
  frames: true

segway_sim:
  ros__parameters:
    input_delay_s: 0.001
    mismatch_input_gain: 0.95
    mismatch_damping: 1.05

segway_sensor:
  ros__parameters:
    rate_hz: 1000.0
    seed: 1
    encoder_position_quantum: 0.0015339807878856412
    encoder_velocity_std: 5.8e-4
    gyro_std: 5.8e-4

fxts_estimator:
  ros__parameters:
    encoder_position_std: 4.4e-4
    encoder_velocity_std: 5.8e-4
    gyro_std: 5.8e-4
