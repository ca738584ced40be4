"""Status codes of one low-level control step; the values match the ROS message's constants.

The four the step itself returns are the kernels' (:mod:`fxts_kernels.segway`, which computes them); the
node adds the two about the reference."""

from __future__ import annotations

from fxts_kernels import segway

__all__ = ["BAD_INPUT", "FALLBACK", "NAMES", "NO_REFERENCE", "RELAXED", "SOLVED", "STALE_REFERENCE"]

SOLVED = segway.SOLVED
"""The QP was feasible and solved exactly (a positive slack is part of the design, not a failure)."""
RELAXED = segway.RELAXED
"""The barrier constraint could not hold inside the bounds; the least-violating point was returned."""
FALLBACK = segway.FALLBACK
"""The solver failed or produced a non-finite result; ``u = clip(u_m)`` was returned."""
STALE_REFERENCE = 3
"""The planner's reference is too old (set by the node, never by the core)."""
BAD_INPUT = segway.BAD_INPUT
"""A state, target or planner input was not finite, or a state or target entry was implausibly
large (``controller.PLAUSIBLE_ABS``); a safe finite command was returned."""
NO_REFERENCE = 5
"""No reference has arrived yet (set by the node, never by the core)."""

NAMES = {
    SOLVED: "SOLVED",
    RELAXED: "RELAXED",
    FALLBACK: "FALLBACK",
    STALE_REFERENCE: "STALE_REFERENCE",
    BAD_INPUT: "BAD_INPUT",
    NO_REFERENCE: "NO_REFERENCE",
}
