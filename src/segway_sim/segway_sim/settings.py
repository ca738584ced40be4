"""Settings of the plant node, validated once (ROS-free, so tests and the launcher reuse them)."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from fxts_kernels.segway import PLAUSIBLE_ABS

from segway_sim import realism

__all__ = ["MODES", "PLAUSIBLE_ABS", "PlantSettings"]

MODES = ("lockstep", "realtime")
"""(``PLAUSIBLE_ABS``, the kernels' bound beyond which an entry is no Segway state, is re-exported
for the nodes: every reader of states and plans refuses by that one rule.)"""


@dataclass(frozen=True)
class PlantSettings:
    """What the plant integrates and how it paces itself."""

    x0: tuple[float, float, float, float] = (-1.0, 0.0, 0.1, 0.3)
    """Initial state [p m, v m/s, theta rad, omega rad/s]."""
    dt: float = 1e-4
    """Integration step [s]; a whole number of nanoseconds (default 10 kHz)."""
    u_max: float = 25.0
    """Input saturation |u| <= u_max [V], applied to every command."""
    mode: str = "lockstep"
    """lockstep: wait for the command of each step; realtime: integrate against the wall clock."""
    duration_s: float = 0.0
    """Simulated time after which the plant stops by itself [s]; 0 runs until stopped."""
    command_timeout_s: float = 10.0
    """Lockstep: wall time to wait for a valid command before giving up with an error [s]."""
    command_hold_s: float = 0.05
    """Realtime: longest a command is applied without a newer one [s]; after it, 0 V (never a
    stale voltage: the controller stopped, or was deactivated)."""
    expected_subscribers: int = 0
    """Number of /segway/state subscriptions to wait for (by discovery) before step 0."""
    expected_readers: tuple[str, ...] = ()
    """Nodes that must be among those subscriptions (a foreign subscriber must not stand in for one)."""
    start_timeout_s: float = 30.0
    """Wall time to wait for ``expected_subscribers`` before giving up [s]."""
    period_s: float = 0.2
    """The planning period T [s]: the first state at or after every planning instant ``i T`` (the
    state at ``i T`` itself when T is a multiple of ``dt``, as the scenarios make it) also goes out
    on ``segway/boundary_state``, which is all a planner needs; 0: no boundary states."""
    expected_boundary_readers: tuple[str, ...] = ()
    """Nodes that must subscribe ``segway/boundary_state`` before step 0 (the planner, the recorder)."""
    input_delay_s: float = 0.0
    """Input delay [s], a whole number of steps d: the command for step k is applied over step k + d
    (0 V over the first d steps); what the plant reports as applied is the delayed command."""
    mismatch_input_gain: float = 1.0
    """Model mismatch: the plant's input coefficients (torque per volt) times this factor."""
    mismatch_damping: float = 1.0
    """Model mismatch: the plant's velocity coefficients (back EMF, friction) times this factor."""
    mismatch_gravity: float = 1.0
    """Model mismatch: the plant's gravity coefficients (the sin(theta) terms) times this factor."""
    mismatch_centripetal: float = 1.0
    """Model mismatch: the plant's omega^2 coefficients times this factor."""
    mismatch_inertia: float = 1.0
    """Model mismatch: the mass-matrix constant of the plant's denominators (24.7) times this factor."""
    disturbance: str = "none"
    """none, constant (disturbance_value), steps (disturbance_steps) or noise (seeded, uniform in the bound)."""
    disturbance_bound: tuple[float, float] = (0.0, 0.0)
    """|a_v| [m/s^2] and |a_omega| [rad/s^2] the disturbance never exceeds (added to v' and omega')."""
    disturbance_value: tuple[float, float] = (0.0, 0.0)
    """constant: [a_v m/s^2, a_omega rad/s^2]."""
    disturbance_steps: tuple[float, ...] = ()
    """steps: [t_s, a_v, a_omega, ...], each value from its time on (0 before the first)."""
    disturbance_hold_s: float = 0.01
    """noise: each value is held this long [s], a whole number of steps."""
    disturbance_seed: int = 0
    """noise: the seed; the same seed gives the same disturbance, bit for bit."""

    @property
    def dt_ns(self) -> int:
        """Integration step in integer nanoseconds."""
        return round(self.dt * 1e9)

    @property
    def realistic(self) -> bool:
        """Whether an input delay, a mismatch factor other than 1 or a disturbance is set."""
        return bool(self.input_delay_s or self.disturbance != "none" or any(
            getattr(self, f"mismatch_{n}") != 1.0 for n in realism.MISMATCH))

    @property
    def input_delay_steps(self) -> int:
        """The input delay in steps."""
        return round(self.input_delay_s / self.dt)

    @property
    def period_ns(self) -> int:
        """The planning period in integer nanoseconds (0: no boundary states)."""
        return round(self.period_s * 1e9)

    @property
    def steps(self) -> int:
        """Number of steps of a finite run (0: unbounded)."""
        return round(self.duration_s / self.dt) if self.duration_s > 0 else 0

    def validate(self) -> PlantSettings:
        """Raise ValueError naming the parameter and the rule; return self when valid."""
        if len(self.x0) != 4 or not all(math.isfinite(v) for v in self.x0):
            msg = f"segway_sim.x0 must be 4 finite numbers [p, v, theta, omega] (got {list(self.x0)})"
            raise ValueError(msg)
        if not (math.isfinite(self.dt) and self.dt > 0):
            msg = f"segway_sim.dt must be > 0 s (got {self.dt})"
            raise ValueError(msg)
        if abs(self.dt * 1e9 - self.dt_ns) > 1e-6 or self.dt_ns == 0:
            msg = f"segway_sim.dt must be a whole number of nanoseconds (got {self.dt})"
            raise ValueError(msg)
        if not (math.isfinite(self.u_max) and self.u_max > 0):
            msg = f"segway_sim.u_max must be > 0 V (got {self.u_max})"
            raise ValueError(msg)
        if self.mode not in MODES:
            msg = f"segway_sim.mode must be one of {', '.join(MODES)} (got {self.mode!r})"
            raise ValueError(msg)
        if not (math.isfinite(self.duration_s) and self.duration_s >= 0):
            msg = f"segway_sim.duration_s must be >= 0 s (got {self.duration_s})"
            raise ValueError(msg)
        if self.duration_s > 0 and abs(self.duration_s / self.dt - self.steps) > 1e-6:
            msg = f"segway_sim.duration_s must be a multiple of dt={self.dt} (got {self.duration_s})"
            raise ValueError(msg)
        for name in ("command_timeout_s", "command_hold_s", "start_timeout_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                msg = f"segway_sim.{name} must be > 0 s (got {value})"
                raise ValueError(msg)
        if self.expected_subscribers < 0:
            msg = f"segway_sim.expected_subscribers must be >= 0 (got {self.expected_subscribers})"
            raise ValueError(msg)
        for name in ("expected_readers", "expected_boundary_readers"):
            names = getattr(self, name)
            if not all(isinstance(n, str) and n.strip("/") for n in names):
                msg = f"segway_sim.{name} must be node names (got {list(names)})"
                raise ValueError(msg)
        if not (math.isfinite(self.period_s) and self.period_s >= 0):
            msg = f"segway_sim.period_s must be >= 0 s (got {self.period_s})"
            raise ValueError(msg)
        realism.validate(self)
        return self

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any]) -> PlantSettings:
        """Build and validate from ROS parameter values (unknown keys are ignored)."""
        x0: Sequence[float] = values.get("x0", cls.x0)
        names = ("expected_readers", "expected_boundary_readers")
        arrays = ("disturbance_bound", "disturbance_value", "disturbance_steps")
        kwargs = {k: values[k] for k in cls.__dataclass_fields__ if k in values and k not in ("x0", *names, *arrays)}
        for name in names:
            kwargs[name] = tuple(values.get(name) or ())  # None: declared, never set
        for name in arrays:
            if values.get(name) is not None:
                kwargs[name] = tuple(float(v) for v in values[name])
        return cls(x0=tuple(float(v) for v in x0), **kwargs).validate()  # type: ignore[arg-type]
