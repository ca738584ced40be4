"""Components that fail on purpose, hosted in the container by the composition tests."""

from __future__ import annotations

from fxts_msgs.msg import SegwayState

from fxts_controller.node import ControllerNode

RAISE_AT_STEP = 1500


class RaisingController(ControllerNode):
    """The real controller, until state ``RAISE_AT_STEP``: then a bug."""

    def _on_state(self, state: SegwayState) -> None:
        if state.step == RAISE_AT_STEP:
            msg = f"injected fault at step {state.step}"
            raise RuntimeError(msg)
        super()._on_state(state)
