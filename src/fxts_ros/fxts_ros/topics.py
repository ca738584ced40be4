"""Default topic names of the fxts graph (remappable with ``--ros-args -r``).

Our own topics are relative, so ``-r __ns:=/robot1`` moves them; ``/clock`` and ``/diagnostics``
keep their ROS-wide absolute names.
"""

STATE = "segway/state"
BOUNDARY_STATE = "segway/boundary_state"
"""The state at each planning instant: all a planner needs (and all that crosses to one on another host)."""
IMU = "segway/imu"
"""The sensor's IMU (``sensor_msgs/Imu``: the pitch rate), once per sensor period."""
JOINT_STATES = "segway/joint_states"
"""The sensor's wheel encoders (``sensor_msgs/JointState``), once per sensor period."""
STATE_ESTIMATE = "segway/state_estimate"
"""The estimator's state (``SegwayState``), once per step: what the controller reads in place of the true state."""
BOUNDARY_STATE_ESTIMATE = "segway/boundary_state_estimate"
"""The estimate at each planning instant: what the planner reads in place of ``segway/boundary_state``."""
STATE_COVARIANCE = "segway/state_estimate_covariance"
"""The estimate's covariance (``fxts_msgs/StateCovariance``), with every corrected estimate."""
REPOSITION = "segway/reposition"
"""The state the plant was moved to (segway_sim's reset and reposition services), stamped with its step."""
TF = "tf"
"""The robot's transforms (``tf2_msgs/TFMessage``: world -> base_link -> the wheels), from segway_frames;
relative like ours, so a namespaced run has its own tree (``/robot1/tf``), as ROS 2's multi-robot stacks do."""
ROBOT_DESCRIPTION = "robot_description"
"""The robot's URDF (``std_msgs/String``, transient local), as robot_state_publisher publishes it."""
VOLTAGE = "segway/voltage"
REFERENCE = "fxts/reference"
CONTROLLER_STATUS = "fxts/controller_status"
CLOCK = "/clock"
DIAGNOSTICS = "/diagnostics"
