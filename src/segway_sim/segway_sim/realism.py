"""How the plant departs from the model the controller and the planner use (ROS-free, plain data).

Three knobs, each off by default (then the plant is :mod:`segway_sim.model` exactly, bit for bit):

* an input delay of a whole number ``d`` of integration steps: the command received for step ``k``
  is applied over step ``k + d``; over the first ``d`` steps, before any command is due, the plant
  applies 0 V (:class:`InputDelay`);
* model mismatch: the coefficients of the published equations scaled in five physical groups
  (:data:`MISMATCH`, :func:`true_coefficients`); the controller and the planner keep the nominal
  model;
* a bounded disturbance: accelerations ``(a_v, a_omega)`` added to ``v'`` (m/s^2, a horizontal force
  per unit mass) and ``omega'`` (rad/s^2, a pitch torque per unit inertia), constant, in steps, or
  seeded uniform noise, never beyond the stated bound (:class:`Disturbance`).

:class:`segway_sim.plant.Plant` puts them together for the node and the single-process loop.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from fxts_kernels.segway import NOMINAL_COEFFS

__all__ = [
    "COEFF_NAMES", "DISTURBANCES", "FIELDS", "MISMATCH", "MISMATCH_RANGE", "NOISE_BLOCK", "Disturbance", "InputDelay",
    "describe", "true_coefficients", "validate",
]

MISMATCH = {
    "input_gain": (0, 3, 7, 9),
    "damping": (1, 4, 8, 10),
    "gravity": (2, 11),
    "centripetal": (5, 12),
    "inertia": (6, 13),
}
"""Each factor ``mismatch_<name>`` of segway_sim and the coefficients (indices of
:data:`~fxts_kernels.segway.NOMINAL_COEFFS`) it scales: the input's (motor torque per volt), the
velocity's (back EMF and friction), gravity's (the ``sin(theta)`` terms), the ``omega^2`` terms, and
the mass-matrix constant of both denominators (24.7)."""
MISMATCH_RANGE = (0.1, 10.0)
"""Limits of a factor (the denominators ``cos(theta) - 24.7 f`` stay away from 0 on it)."""
COEFF_NAMES = (
    "v_u_cos", "v_v_cos", "v_gravity", "v_u", "v_v", "v_omega2", "v_denominator",
    "omega_u_cos", "omega_v_cos", "omega_u", "omega_v", "omega_gravity", "omega_omega2", "omega_denominator",
)
"""The names of the 14 coefficients, in :data:`~fxts_kernels.segway.NOMINAL_COEFFS` order (as in the summary)."""
DISTURBANCES = ("none", "constant", "steps", "noise")
FIELDS = ("input_delay_s", *(f"mismatch_{n}" for n in MISMATCH), "disturbance", "disturbance_bound",
          "disturbance_value", "disturbance_steps", "disturbance_hold_s", "disturbance_seed")
"""The realism parameters of segway_sim (fields of ``PlantSettings`` of the same names)."""
NOISE_BLOCK = 4096
"""Noise values drawn at a time: block ``b`` comes from the generator seeded ``[seed, b]``, so that any step's
value is known without drawing the ones before it (the plant keeps one block)."""


def true_coefficients(factors: Mapping[str, float]) -> tuple[float, ...]:
    """The 14 coefficients of the plant's equations: the nominal ones times their group's factor."""
    kc = list(NOMINAL_COEFFS)
    for name, idx in MISMATCH.items():
        f = float(factors.get(name, 1.0))
        for i in idx:
            kc[i] = NOMINAL_COEFFS[i] * f
    return tuple(kc)


class InputDelay:
    """A FIFO of ``steps`` commands: :meth:`push` takes step k's command and returns step ``k - steps``'s
    (0 V while fewer than ``steps`` commands have come)."""

    def __init__(self, steps: int) -> None:
        self.steps = steps
        self._fifo: deque[float] = deque()
        self.reset()

    def reset(self) -> None:
        """Forget the commands in flight (the next ``steps`` pushes return 0 V)."""
        self._fifo = deque([0.0] * self.steps)

    def values(self) -> list[float]:
        """The commands in flight, the next one out first."""
        return list(self._fifo)

    def load(self, values: Sequence[float]) -> None:
        """Set the commands in flight (as :meth:`values` gives them)."""
        self._fifo = deque(float(v) for v in values)

    def push(self, u: float) -> float:
        fifo = self._fifo
        fifo.append(u)
        return fifo.popleft()


class Disturbance:
    """The disturbance ``(a_v, a_omega)`` of step ``k`` (held over the step), a function of ``k`` alone."""

    def __init__(self, *, kind: str, bound: Sequence[float], value: Sequence[float], steps: Sequence[float],
                 hold_s: float, seed: int, dt: float) -> None:
        self.kind = kind
        self.bound = (float(bound[0]), float(bound[1]))
        self._value = (float(value[0]), float(value[1]))
        dt_ns = round(dt * 1e9)
        self._dt_ns = dt_ns
        rows = [steps[i : i + 3] for i in range(0, len(steps), 3)]
        self._switch_ns = [round(float(r[0]) * 1e9) for r in rows]
        self._switch_values = [(float(r[1]), float(r[2])) for r in rows]
        self._hold_steps = max(1, round(hold_s / dt))
        self._seed = int(seed)
        self._block = -1
        self._draws: list[tuple[float, float]] = []

    def at(self, k: int) -> tuple[float, float]:
        """The disturbance over step ``k`` (from ``t = k dt`` to ``(k + 1) dt``)."""
        kind = self.kind
        if kind == "constant":
            return self._value
        if kind == "steps":
            t_ns = k * self._dt_ns
            out = (0.0, 0.0)
            for t_j, v_j in zip(self._switch_ns, self._switch_values, strict=True):
                if t_ns < t_j:
                    break
                out = v_j
            return out
        if kind == "noise":
            j = k // self._hold_steps
            block, row = divmod(j, NOISE_BLOCK)
            if block != self._block:
                rng = np.random.default_rng([self._seed, block])
                draws = rng.uniform(-1.0, 1.0, size=(NOISE_BLOCK, 2)) * np.array(self.bound)
                self._draws = [(a, b) for a, b in draws.tolist()]
                self._block = block
            return self._draws[row]
        return (0.0, 0.0)

    def table(self, steps: int) -> np.ndarray:
        """The disturbance of steps ``0 .. steps-1``, shape (steps, 2) (for the compiled loop)."""
        out = np.zeros((steps, 2))
        if self.kind != "none":
            for k in range(steps):
                out[k] = self.at(k)
        return out

    def describe(self) -> dict[str, Any]:
        """What the summary states about it."""
        out: dict[str, Any] = {"kind": self.kind, "bound": list(self.bound)}
        if self.kind == "constant":
            out["value"] = list(self._value)
        elif self.kind == "steps":
            out["steps"] = [[t / 1e9, *v] for t, v in zip(self._switch_ns, self._switch_values, strict=True)]
        elif self.kind == "noise":
            out.update(hold_s=self._hold_steps * self._dt_ns / 1e9, seed=self._seed, distribution="uniform")
        return out


def _finite(name: str, value: float) -> None:
    if not math.isfinite(value):
        msg = f"segway_sim.{name} must be finite (got {value})"
        raise ValueError(msg)


def validate(s: Any) -> None:
    """Raise ValueError naming the parameter and the rule for the realism fields of ``PlantSettings`` ``s``."""
    _finite("input_delay_s", s.input_delay_s)
    if s.input_delay_s < 0:
        msg = f"segway_sim.input_delay_s must be >= 0 s (got {s.input_delay_s})"
        raise ValueError(msg)
    n = s.input_delay_s / s.dt
    if abs(n - round(n)) > 1e-9 * max(1.0, n):
        msg = (f"segway_sim.input_delay_s must be a whole number of steps of dt = {s.dt} s "
               f"(got {s.input_delay_s} s, {n:.6g} steps)")
        raise ValueError(msg)
    lo, hi = MISMATCH_RANGE
    for name in MISMATCH:
        f = getattr(s, f"mismatch_{name}")
        if not (math.isfinite(f) and lo <= f <= hi):
            msg = f"segway_sim.mismatch_{name} must be a factor in [{lo}, {hi}] (got {f}; 1.0: the nominal model)"
            raise ValueError(msg)
    if s.disturbance not in DISTURBANCES:
        msg = f"segway_sim.disturbance must be one of {', '.join(DISTURBANCES)} (got {s.disturbance!r})"
        raise ValueError(msg)
    for name in ("disturbance_bound", "disturbance_value"):
        v = getattr(s, name)
        if len(v) != 2 or not all(math.isfinite(x) for x in v):
            msg = f"segway_sim.{name} must be 2 finite numbers [a_v m/s^2, a_omega rad/s^2] (got {list(v)})"
            raise ValueError(msg)
    bound = s.disturbance_bound
    if min(bound) < 0:
        msg = f"segway_sim.disturbance_bound must be >= 0 (got {list(bound)})"
        raise ValueError(msg)
    _finite("disturbance_hold_s", s.disturbance_hold_s)
    hold = s.disturbance_hold_s / s.dt
    # The hold's rule only binds noise: any dt stays valid with the disturbance off.
    whole = hold >= 1 - 1e-9 and abs(hold - round(hold)) <= 1e-9 * hold
    if s.disturbance_hold_s <= 0 or (s.disturbance == "noise" and not whole):
        msg = (f"segway_sim.disturbance_hold_s must be a whole number (>= 1) of steps of dt = {s.dt} s "
               f"(got {s.disturbance_hold_s})")
        raise ValueError(msg)
    if not (isinstance(s.disturbance_seed, int) and s.disturbance_seed >= 0):
        msg = f"segway_sim.disturbance_seed must be an integer >= 0 (got {s.disturbance_seed!r})"
        raise ValueError(msg)
    rows = s.disturbance_steps
    if len(rows) % 3 or not all(math.isfinite(x) for x in rows):
        msg = f"segway_sim.disturbance_steps must be finite triples [t_s, a_v, a_omega, ...] (got {list(rows)})"
        raise ValueError(msg)
    times = list(rows[0::3])
    if any(t < 0 for t in times) or any(b <= a for a, b in zip(times, times[1:], strict=False)):
        msg = f"segway_sim.disturbance_steps times must be >= 0 s and increasing (got {times})"
        raise ValueError(msg)
    kind = s.disturbance
    values = {"constant": [tuple(s.disturbance_value)],
              "steps": [tuple(rows[i + 1 : i + 3]) for i in range(0, len(rows), 3)]}.get(kind, [])
    if kind == "steps" and not values:
        msg = "segway_sim.disturbance is steps but disturbance_steps is empty (give [t_s, a_v, a_omega, ...])"
        raise ValueError(msg)
    if kind == "noise" and max(bound) == 0:
        msg = "segway_sim.disturbance is noise but disturbance_bound is [0, 0] (give the noise's bound)"
        raise ValueError(msg)
    for a_v, a_om in values:
        if abs(a_v) > bound[0] or abs(a_om) > bound[1]:
            msg = (f"segway_sim.disturbance {kind}: value [{a_v}, {a_om}] exceeds disturbance_bound {list(bound)} "
                   "(every profile stays within its stated bound)")
            raise ValueError(msg)


def describe(s: Any) -> dict[str, Any]:
    """The plant's true values for ``PlantSettings`` ``s`` (``summary.json``'s ``plant``)."""
    coeffs = true_coefficients({n: getattr(s, f"mismatch_{n}") for n in MISMATCH})
    dist = Disturbance(kind=s.disturbance, bound=s.disturbance_bound, value=s.disturbance_value,
                       steps=s.disturbance_steps, hold_s=s.disturbance_hold_s, seed=s.disturbance_seed, dt=s.dt)
    return {
        "realistic": bool(s.realistic),
        "input_delay_s": s.input_delay_s,
        "input_delay_steps": s.input_delay_steps,
        "mismatch": {n: getattr(s, f"mismatch_{n}") for n in MISMATCH},
        "coefficients": dict(zip(COEFF_NAMES, coeffs, strict=True)),
        "nominal_coefficients": dict(zip(COEFF_NAMES, NOMINAL_COEFFS, strict=True)),
        "disturbance": dist.describe(),
    }
