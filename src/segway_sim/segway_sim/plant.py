"""The plant as one object: state, saturation and the realism of :mod:`segway_sim.realism` (ROS-free).

The node (:mod:`segway_sim.node`) and the single-process loop (``fxts_analysis.closed_loop``) step the
same :class:`Plant`, so that they integrate the same numbers with every knob on. :meth:`Plant.step`
takes the command for step ``k`` and integrates step ``k``: the command goes through the input delay,
is saturated to ``u_max`` (the result is :attr:`Plant.u_applied`, what the plant reports as applied),
and is held over ``dt`` with the disturbance of step ``k`` on the plant's true model. With every knob
off it is the nominal :func:`~fxts_kernels.segway.rk4_step`, as before the knobs existed.
"""

from __future__ import annotations

from typing import Any

from fxts_kernels import jit, segway

from segway_sim.realism import MISMATCH, Disturbance, InputDelay, describe, true_coefficients
from segway_sim.settings import PlantSettings

__all__ = ["Plant"]

State = tuple[float, float, float, float]


class Plant:
    """The Segway the controller drives: ``x``, the step ``k``, and :meth:`step`."""

    def __init__(self, settings: PlantSettings, *, compiled: bool | None = None) -> None:
        """``compiled``: the kernels compiled (True), in Python (False), or compiled where numba is (None)."""
        s = settings
        self.settings = s
        use = jit.available() if compiled is None else compiled
        self._rk4 = jit.compiled(segway.rk4_step) if use else segway.rk4_step
        self._dt = s.dt
        self.u_max = s.u_max
        """The saturation [V] (the node's ``u_max`` may change while it runs)."""
        self.delay = InputDelay(s.input_delay_steps)
        self.coefficients = true_coefficients({n: getattr(s, f"mismatch_{n}") for n in MISMATCH})
        self.disturbance = Disturbance(kind=s.disturbance, bound=s.disturbance_bound, value=s.disturbance_value,
                                       steps=s.disturbance_steps, hold_s=s.disturbance_hold_s,
                                       seed=s.disturbance_seed, dt=s.dt)
        self._true_model = self.coefficients != segway.NOMINAL_COEFFS or s.disturbance != "none"
        # Only a plant that needs it loads the true model's kernel (the nominal one is the paper's).
        true_rk4 = segway.rk4_step_true
        self._rk4_true = jit.compiled(true_rk4) if use and self._true_model else true_rk4
        self.x: State = (0.0, 0.0, 0.0, 0.0)
        self.k = 0
        self.u_applied = 0.0
        """The input held over the last step (delayed and saturated), volts."""
        self.saturated = False
        """Whether that input was saturated to ``u_max``."""
        self.reset()

    @property
    def true_model(self) -> bool:
        """Whether the plant integrates its true model (a mismatch factor other than 1, a disturbance)."""
        return self._true_model

    @property
    def realistic(self) -> bool:
        """Whether any knob is on (the plant is then not the controller's model exactly)."""
        return self._true_model or self.delay.steps > 0

    def reset(self, x: State | None = None, *, k: int = 0) -> None:
        """State ``x`` (default ``x0``) at step ``k``; the commands in flight are dropped."""
        self.x = tuple(float(v) for v in (self.settings.x0 if x is None else x))  # type: ignore[assignment]
        self.k = k
        self.u_applied = 0.0
        self.saturated = False
        self.delay.reset()

    def restore(self, x: State, k: int) -> None:
        """State ``x`` at step ``k``, the commands in flight kept (a loop that stepped elsewhere hands back)."""
        self.x = tuple(float(v) for v in x)  # type: ignore[assignment]
        self.k = k

    def reposition(self, x: State) -> None:
        """Move to ``x`` at once (the step goes on); the commands in flight are dropped."""
        self.x = tuple(float(v) for v in x)  # type: ignore[assignment]
        self.delay.reset()

    def step(self, u: float) -> State:
        """Integrate step ``k`` answering command ``u`` (V); returns and holds ``x_{k+1}``."""
        if self.delay.steps:
            u = self.delay.push(u)
        u_max = self.u_max
        self.saturated = u > u_max or u < -u_max
        if self.saturated:
            u = u_max if u > 0 else -u_max
        self.u_applied = u
        if self._true_model:
            dv, dom = self.disturbance.at(self.k)
            self.x = self._rk4_true(self.x, u, self._dt, self.coefficients, dv, dom)
        else:
            self.x = self._rk4(self.x, u, self._dt)
        self.k += 1
        return self.x

    def describe(self) -> dict[str, Any]:
        """The plant's true values (``summary.json``'s ``plant``: :func:`segway_sim.realism.describe`)."""
        return describe(self.settings)
