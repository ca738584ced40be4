"""The whole stack in one process: plant, low-level controller and planner, no ROS.

Exactly the lockstep protocol of docs/protocol.md with the messages replaced by function calls:
at every boundary step ``k = i n`` (``n = T / dt``) the planner solves from ``x_k``; on every
step the controller answers ``x_k`` with the plan's ``z_target`` and ``u_m`` (and its ``z_reset``
and the time since the plan's state, which only the moving-reference barrier uses); the plant applies
the saturated command for one ``dt``. Used by the regression tests and the sweeps, and as the
reference the ROS graph must reproduce.

The controller's step and the plant are the nodes' own (:meth:`LowLevelController.step`,
:class:`segway_sim.plant.Plant`, with its input delay, true model and disturbance: the kernels of
:mod:`fxts_kernels.segway`, compiled where numba is installed). By default the steps between two
plans go further: one call of the compiled kernel :func:`fxts_kernels.segway.advance` runs the whole
period (:mod:`fxts_analysis.compiled_loop`; with the plant's realism, ``advance_true``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt
from fxts_controller.controller import ControllerSettings, LowLevelController
from fxts_planner.mpc import MpcPlanner, MpcSettings
from segway_sim.model import linearization
from segway_sim.plant import Plant
from segway_sim.settings import PlantSettings

from fxts_analysis import compiled_loop

__all__ = ["LoopResult", "LoopSettings", "PeriodRecord", "run_closed_loop"]

NS_PER_S = 1_000_000_000

FloatArray = npt.NDArray[np.float64]
State = tuple[float, float, float, float]


@dataclass(frozen=True)
class LoopSettings:
    """One closed-loop experiment: the three nodes' settings and its length."""

    plant: PlantSettings = field(default_factory=PlantSettings)
    controller: ControllerSettings = field(default_factory=ControllerSettings)
    planner: MpcSettings = field(default_factory=MpcSettings)
    duration_s: float = 5.0
    """Simulated time [s]; a whole number of periods is typical but not required."""

    def validate(self) -> LoopSettings:
        """Raise ValueError when the three settings disagree; return self."""
        self.plant.validate()
        self.controller.validate()
        self.planner.validate()
        t_c, t_p = self.controller.fxt.period_s, self.planner.period_s
        if t_c != t_p:
            msg = f"fxts_controller.period_s ({t_c}) must equal fxts_planner.period_s ({t_p})"
            raise ValueError(msg)
        for name in ("c", "d"):
            a, b = getattr(self.controller.fxt, name), getattr(self.planner, name)
            if a != b:
                msg = f"fxts_controller.{name} ({a}) must equal fxts_planner.{name} ({b})"
                raise ValueError(msg)
        n = t_p / self.plant.dt
        if abs(n - round(n)) > 1e-9 * n:
            msg = f"period_s ({t_p}) must be a whole multiple of segway_sim.dt ({self.plant.dt})"
            raise ValueError(msg)
        if not (math.isfinite(self.duration_s) and self.duration_s > 0):
            msg = f"duration must be > 0 s (got {self.duration_s})"
            raise ValueError(msg)
        return self

    @property
    def steps_per_period(self) -> int:
        """``n = T / dt``."""
        return round(self.planner.period_s / self.plant.dt)


@dataclass(frozen=True)
class PeriodRecord:
    """The plan made at ``t = i T`` from ``x(iT)``."""

    i: int
    status: int
    feasible: bool
    z_reset: FloatArray
    z_target: FloatArray
    u_m: float


@dataclass
class LoopResult:
    """Trajectory of a closed-loop run (row k is step k).

    ``u`` is the controller's command answering ``x_k`` (saturated to the plant's ``u_max``), ``u_applied``
    the input the plant held over step k: the same but with an input delay (then the command of step
    ``k - d``, 0 V for ``k < d``).
    """

    settings: LoopSettings
    t: FloatArray
    x: FloatArray
    u: FloatArray
    u_l: FloatArray
    h: FloatArray
    slack: FloatArray
    qp_status: npt.NDArray[np.int64]
    plans: list[PeriodRecord]
    u_applied: FloatArray


def run_closed_loop(settings: LoopSettings, *, planner: MpcPlanner | None = None,
                    compiled: bool | None = None) -> LoopResult:
    """Run the stack for ``settings.duration_s``; ``planner`` may be passed to reuse its build.

    ``compiled``: ``True``, each period's steps in one call of the compiled kernel (bit-identical and
    about 20 times faster than Python, docs/performance.md); ``False``, everything in Python (the plain
    kernels, what runs where numba is not installed); ``None`` (default), compiled when numba is
    available and the compiled steps cover the controller (:func:`compiled_loop.supports`), else Python.
    The plant's realism (input delay, mismatch, disturbance) runs compiled too
    (:func:`fxts_kernels.segway.advance_true`, bit-identical to :class:`segway_sim.plant.Plant`).
    """
    s = settings.validate()
    if planner is None:
        a, b = linearization()
        planner = MpcPlanner(s.planner, a, b)
    planner.reset()
    if compiled is None:
        compiled = compiled_loop.supports(s.controller) and compiled_loop.available()
    if compiled and not compiled_loop.supports(s.controller):
        msg = "the compiled loop covers the Segway with the closed-form QP only (not solver=osqp)"
        raise ValueError(msg)
    if compiled and not compiled_loop.available():
        msg = "the compiled loop needs numba (not installed here, or FXTS_KERNELS=python)"
        raise ValueError(msg)
    ctrl = LowLevelController(s.controller, compiled=compiled)
    # The node's plant (input delay, saturation, true model); its kernels compiled with the loop's.
    plant = Plant(s.plant, compiled=compiled)
    dt = s.plant.dt
    n = s.steps_per_period
    steps = round(s.duration_s / dt)
    u_max = s.plant.u_max
    xs = np.empty((steps + 1, 4))
    us = np.zeros(steps)
    uls = np.zeros(steps)
    hs = np.zeros(steps)
    slacks = np.zeros(steps)
    stats = np.zeros(steps, dtype=np.int64)
    applied = np.zeros(steps)
    arrays = (xs, us, uls, hs, slacks, stats)
    plans: list[PeriodRecord] = []
    x = plant.x
    xs[0] = x
    # Time inside the period as the graph's controller computes it from the state's stamp
    # (integer nanoseconds), so that the moving reference is bit-identical in both.
    dt_ns = round(dt * NS_PER_S)

    def python_steps(x: State, k0: int, k1: int, plan: PeriodRecord, plan_ns: int) -> State:
        step = ctrl.step
        z_target = tuple(float(v) for v in plan.z_target)
        z_reset = tuple(float(v) for v in plan.z_reset)
        u_m = plan.u_m
        plant_step = plant.step
        for k in range(k0, k1):
            res = step(x, z_target, u_m, z_reset, (k * dt_ns - plan_ns) / NS_PER_S)
            u = min(u_max, max(-u_max, res.u))
            us[k] = u
            uls[k] = res.u_l
            hs[k] = res.h
            slacks[k] = res.slack
            stats[k] = res.status
            x = plant_step(u)
            applied[k] = plant.u_applied
            xs[k + 1] = x
        return x

    advance = python_steps
    if compiled:
        realistic = s.plant.realistic
        kernel = compiled_loop.compiled_advance_true() if realistic else compiled_loop.compiled_advance()
        tables = ctrl.tables
        moving = ctrl.moving
        # The plant's realism as the kernel takes it: the true model, the disturbance of every step,
        # and the input delay's commands in flight (handed over each period, the plant keeps them).
        true_model = (plant.true_model, plant.coefficients, plant.disturbance.table(steps)) if realistic else ()
        head = np.zeros(1, dtype=np.int64)

        def compiled_steps(x: State, k0: int, k1: int, plan: PeriodRecord, plan_ns: int) -> State:
            z_target = tuple(float(v) for v in plan.z_target)
            z_reset = tuple(float(v) for v in plan.z_reset)
            fifo = np.array(plant.delay.values(), dtype=float)
            head[0] = 0
            realism = (*true_model, fifo, head, applied) if realistic else ()
            try:
                x1: State = kernel(x, k0, k1, z_target, z_reset, plan.u_m, moving, plan_ns, dt_ns, dt, u_max,
                                   *tables, *arrays, *realism)
            except Exception:  # noqa: BLE001 - a kernel raised (as Python would): the period again, step by step
                plant.restore(x, k0)  # the commands in flight as they were before the period
                return python_steps(x, k0, k1, plan, plan_ns)
            if realistic:
                at = int(head[0])
                plant.delay.load([*fifo[at:], *fifo[:at]])
            else:
                applied[k0:k1] = us[k0:k1]  # the nominal plant: the command is the input applied
            plant.restore(x1, k1)
            return x1

        advance = compiled_steps
    for k0 in range(0, steps, n):
        plans.append(_plan(planner, x, k0 // n))
        x = advance(x, k0, min(k0 + n, steps), plans[-1], k0 * dt_ns)
    # The plan made at the final boundary (if the run ends on one) is part of the record, so
    # that the last period's target can be checked against x(NT) and its feasibility reported.
    if steps % n == 0:
        plans.append(_plan(planner, x, steps // n))
    t = np.arange(steps + 1) * dt
    return LoopResult(s, t, xs, us, uls, hs, slacks, stats, plans, applied)


def _plan(planner: MpcPlanner, x: State, i: int) -> PeriodRecord:
    plan = planner.solve(np.array(x))
    return PeriodRecord(i, plan.status, plan.feasible, np.array(plan.z_reset), np.array(plan.z_target),
                        float(plan.u_m))
