"""Default topic names of the fxts graph (remappable with ``--ros-args -r``).

Our own topics are relative, so ``-r __ns:=/robot1`` moves them; ``/clock`` and ``/diagnostics``
keep their ROS-wide absolute names.
"""

STATE = "segway/state"
BOUNDARY_STATE = "segway/boundary_state"
"""The state at each planning instant: all a planner needs (and all that crosses to one on another host)."""
REPOSITION = "segway/reposition"
"""The state the plant was moved to (segway_sim's reset and reposition services), stamped with its step."""
VOLTAGE = "segway/voltage"
REFERENCE = "fxts/reference"
CONTROLLER_STATUS = "fxts/controller_status"
CLOCK = "/clock"
DIAGNOSTICS = "/diagnostics"
