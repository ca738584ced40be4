"""Plan status codes, mirroring the constants of the planner's ROS message.

``fxts_msgs/msg/PlannerReference.msg`` declares ``STATUS_OPTIMAL=0``, ``STATUS_SHIFTED=1``,
``STATUS_INFEASIBLE=2``; keep the two in step.
"""

from __future__ import annotations

from typing import Final

__all__ = ["INFEASIBLE", "OPTIMAL", "SHIFTED", "STATUS_NAMES"]

OPTIMAL: Final = 0
"""The SOCP was solved for the measured state; the plan is its optimum."""

SHIFTED: Final = 1
"""The SOCP failed; the previous plan shifted by one period (Theorem 1) is valid and returned."""

INFEASIBLE: Final = 2
"""The SOCP failed and no shifted plan is valid; the documented safe default is returned."""

STATUS_NAMES: Final = {OPTIMAL: "OPTIMAL", SHIFTED: "SHIFTED", INFEASIBLE: "INFEASIBLE"}
