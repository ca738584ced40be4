"""The whole stack in one process with a sensor and an estimator between the plant and the nodes (no ROS).

As :func:`fxts_analysis.closed_loop.run_closed_loop`, but the controller and the planner read the
estimate ``xhat_k`` where that loop gives them the true ``x_k``; the graph's order of a step: the plant's
state ``x_k`` out, the sensor's reading of it when ``k dt`` is a sensor instant, the estimator's
prediction over step k-1 with the command applied then and its correction by that reading (``xhat_k``),
the planner on a boundary, the controller's answer to ``xhat_k``, the plant's step with it. Everything
in Python (the compiled steps cover the exact state only), so about ten times slower than that loop.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from fxts_controller.controller import LowLevelController
from fxts_estimator.ekf import Ekf, EkfSettings
from fxts_kernels import segway
from fxts_planner.mpc import MpcPlanner
from segway_sim.model import linearization
from segway_sim.sensor import SensorModel, SensorSettings

from fxts_analysis.closed_loop import NS_PER_S, LoopSettings, PeriodRecord, _plan

__all__ = ["EstimatedResult", "run_estimated_loop"]

FloatArray = npt.NDArray[np.float64]


@dataclass
class EstimatedResult:
    """A run with the estimator in the loop (row k is step k)."""

    t: FloatArray
    x: FloatArray
    """The true states."""
    xhat: FloatArray
    """The estimates the controller answered."""
    p: FloatArray
    """The estimate's covariance at each step, shape (steps + 1, 4, 4)."""
    u: FloatArray
    """The commands applied (saturated)."""
    measured: npt.NDArray[np.bool_]
    """Whether step k had a reading."""
    plans: list[PeriodRecord]

    def nees(self) -> FloatArray:
        """``e_k^T P_k^-1 e_k`` of every step."""
        e = self.x - self.xhat
        return np.einsum("ki,ki->k", e, np.linalg.solve(self.p, e[..., None])[..., 0])


def run_estimated_loop(settings: LoopSettings, sensor: SensorSettings, estimator: EkfSettings) -> EstimatedResult:
    """Run for ``settings.duration_s`` with ``sensor`` reading the plant and ``estimator`` feeding the nodes."""
    s = settings.validate()
    sensor.validate().check_step(s.plant.dt)
    if estimator.dt != s.plant.dt or estimator.u_max != s.plant.u_max:
        msg = (f"the estimator's dt and u_max ({estimator.dt}, {estimator.u_max}) must be the plant's "
               f"({s.plant.dt}, {s.plant.u_max})")
        raise ValueError(msg)
    a, b = linearization()
    planner = MpcPlanner(s.planner, a, b)
    planner.reset()
    ctrl = LowLevelController(s.controller, compiled=False)
    ekf = Ekf(estimator)
    meter = SensorModel(sensor)
    dt, n, u_max = s.plant.dt, s.steps_per_period, s.plant.u_max
    dt_ns = round(dt * NS_PER_S)
    every = sensor.period_ns // dt_ns
    steps = round(s.duration_s / dt)
    xs = np.empty((steps + 1, 4))
    xh = np.empty((steps + 1, 4))
    ps = np.empty((steps + 1, 4, 4))
    us = np.zeros(steps)
    measured = np.zeros(steps + 1, dtype=bool)
    plans: list[PeriodRecord] = []
    x = tuple(float(v) for v in s.plant.x0)
    plan: PeriodRecord | None = None
    for k in range(steps + 1):
        if k > 0:
            ekf.predict(us[k - 1])
        if k % every == 0:
            ekf.update(meter.measure(x))
            measured[k] = True
        xs[k], xh[k], ps[k] = x, ekf.x, ekf.p
        if k % n == 0:
            plan = _plan(planner, ekf.x, k // n)
            plans.append(plan)
        if k == steps:
            break
        assert plan is not None
        res = ctrl.step(ekf.x, tuple(float(v) for v in plan.z_target), plan.u_m,
                        tuple(float(v) for v in plan.z_reset), (k * dt_ns - (k // n) * n * dt_ns) / NS_PER_S)
        u = min(u_max, max(-u_max, res.u))
        us[k] = u
        x = segway.rk4_step(x, u, dt)  # type: ignore[arg-type]
    return EstimatedResult(np.arange(steps + 1) * dt, xs, xh, ps, us, measured, plans)
