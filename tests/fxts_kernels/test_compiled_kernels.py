"""The kernels compiled are the kernels in Python, bit for bit (float.hex of every output).

What the nodes run: :meth:`LowLevelController.step` and :func:`segway_sim.integrator.rk4_step` on the
compiled kernels, against the same controller on the plain ones (``compiled=False``) and
:func:`fxts_kernels.segway.rk4_step`, step by step along closed-loop runs of each mode and each barrier
reference, and on the inputs the controller answers specially: bad input, a relaxed QP, saturation,
a non-finite QP answer, a power that overflows, an infinite pitch.
"""

from __future__ import annotations

import math
import os
import random
import subprocess
import sys
import types
from pathlib import Path

import numpy as np
import pytest
from fxts_analysis.sweep import loop_settings
from fxts_controller.controller import PLAUSIBLE_ABS, ControllerSettings, LowLevelController
from fxts_controller.fxt_params import FxtParams
from fxts_controller.status import FALLBACK, RELAXED, SOLVED
from fxts_kernels import jit, segway
from fxts_planner.mpc import MpcPlanner
from segway_sim.integrator import rk4_step
from segway_sim.model import linearization

pytestmark = pytest.mark.skipif(not jit.available(), reason="numba is not available here: nothing is compiled")

NS_PER_S = 1_000_000_000


def _bits(res: tuple) -> tuple:
    """Every field of a ControlResult but the solve time, exactly (float.hex; the status as it is)."""
    u, u_l, u_m, h, slack, status, _ = res
    return (float(u).hex(), float(u_l).hex(), float(u_m).hex(), float(h).hex(), float(slack).hex(), status)


def _pair(settings: ControllerSettings) -> tuple[LowLevelController, LowLevelController]:
    plain, fast = LowLevelController(settings, compiled=False), LowLevelController(settings, compiled=True)
    assert not plain.compiled and fast.compiled
    return plain, fast


@pytest.mark.parametrize("reference", ["target", "moving"])
@pytest.mark.parametrize("mode", ["fxt", "exponential", "off"])
def test_every_step_of_a_closed_loop_run_is_bit_identical(mode: str, reference: str) -> None:
    """0.6 s of scenario 1 (three periods, the MPC at each boundary) from a state off the plan: at every
    step both controllers answer the same (x, z_i, u_m, z_reset, t_s) and both RK4s the same (x, u)."""
    s = loop_settings("paper1", mode=mode, x0=(-1.0, 0.02, 0.12, 0.25), duration_s=0.6,
                      controller={"reference": reference})
    plain, fast = _pair(s.controller)
    a, b = linearization()
    planner = MpcPlanner(s.planner, a, b)
    dt, n, u_max = s.plant.dt, s.steps_per_period, s.plant.u_max
    dt_ns = round(dt * NS_PER_S)
    x = tuple(float(v) for v in s.plant.x0)
    statuses, acted = set(), 0
    for k in range(round(s.duration_s / dt)):
        if k % n == 0:
            plan = planner.solve(np.array(x))
            z_target = tuple(float(v) for v in plan.z_target)
            z_reset = tuple(float(v) for v in plan.z_reset)
            u_m, plan_ns = float(plan.u_m), k * dt_ns
        t_s = (k * dt_ns - plan_ns) / NS_PER_S
        want = plain.step(x, z_target, u_m, z_reset, t_s)
        got = fast.step(x, z_target, u_m, z_reset, t_s)
        assert _bits(got) == _bits(want), (k, got, want)
        statuses.add(want.status)
        acted += want.u_l != 0.0
        u = min(u_max, max(-u_max, want.u))
        x_plain = segway.rk4_step(x, u, dt)
        x_fast = rk4_step(x, u, dt)
        assert [v.hex() for v in x_fast] == [v.hex() for v in x_plain], k
        x = x_plain
    assert statuses == {SOLVED}
    assert (acted > 0) == (mode != "off"), acted  # the QP acted: not the planner's input passed through


@pytest.mark.parametrize("controller", [
    {},
    {"reference": "moving", "slack_floor": 10.0},
    {"slack_bound": "assumption3", "barrier_weights": (1.0, 1.0, 1.0, 1.0)},  # the active-set walk, RELAXED
    {"c_delta": 1.0, "w_delta": 1.0, "mode": "exponential"},
    {"fxt": FxtParams(alpha_rule="paper"), "w_delta": 1.0, "c_delta": 10.0},
])
def test_random_steps_across_the_qps_active_sets_are_bit_identical(controller: dict) -> None:
    """2,000 states, targets and planner inputs across D_i and beyond (inputs that saturate, slacks at
    their bound, the walk's every segment), each answered by both controllers."""
    plain, fast = _pair(ControllerSettings(**controller))
    rng = random.Random(17)
    statuses, saturated = set(), 0
    for _ in range(2000):
        x = tuple(rng.uniform(-0.4, 0.4) * w for w in (1.0, 2.0, 1.0, 5.0))
        z = tuple(rng.uniform(-0.4, 0.4) * w for w in (1.0, 2.0, 1.0, 5.0))
        z_reset = tuple(zi + rng.gauss(0.0, 0.01) for zi in z)
        u_m = rng.choice((0.0, rng.uniform(-15.0, 15.0), rng.uniform(-40.0, 40.0)))
        t_s = rng.uniform(0.0, 0.25)
        want = plain.step(x, z, u_m, z_reset, t_s)
        assert _bits(fast.step(x, z, u_m, z_reset, t_s)) == _bits(want), (x, z, u_m, z_reset, t_s)
        statuses.add(want.status)
        saturated += abs(want.u) == 25.0
    assert SOLVED in statuses and saturated > 0
    if controller.get("slack_bound") == "assumption3":
        assert RELAXED in statuses


EDGE_TARGET = [
    ((math.nan, 0, 0, 0), (0.0,) * 4, 3.0),
    ((0.0,) * 4, (0, math.inf, 0, 0), 30.0),
    ((0.0,) * 4, (0.0,) * 4, math.nan),
    ((0.0,) * 4, (0.0,) * 4, -math.inf),
    ((1e308, 1e308, 0, 0), (0.0,) * 4, 7.0),
    ((0, 0, PLAUSIBLE_ABS, 0), (0.0,) * 4, -2.0),
    ((math.nextafter(PLAUSIBLE_ABS, 0.0), 0.0, 0.0, 0.0), (0.0,) * 4, 0.0),
    ((0.0, 0.0, 0.0), (0.0,) * 4, 1.0),  # not a state
    ((0.0,) * 4, (0.0,) * 4, "1.0"),  # not a number
    (np.array([0.01, 0.0, -0.02, 0.1]), np.array([0.0, 0.0, 0.0, 0.0]), np.float64(2.0)),  # a node's arrays
    ((0.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 0.0), -0.0),
    ((0.2, 0.0, 0.0, 0.0), (0.0,) * 4, 40.0),  # saturated
]


@pytest.mark.parametrize("mode", ["fxt", "exponential", "off"])
@pytest.mark.parametrize(("x", "z", "u_m"), EDGE_TARGET)
def test_inputs_the_controller_answers_specially_are_answered_alike(mode: str, x, z, u_m) -> None:
    plain, fast = _pair(ControllerSettings(mode=mode))
    want, got = plain.step(x, z, u_m), fast.step(x, z, u_m)
    assert _bits(got) == _bits(want)
    assert math.isfinite(got.u) and abs(got.u) <= 25.0


@pytest.mark.parametrize(("z_reset", "u_m", "t_s"), [
    ((math.nan, 0.0, 0.0, 0.0), 1.0, 0.1),
    ((0.0, 0.0, math.inf, 0.0), 1.0, 0.1),
    ((0.0, 0.0, 0.0), 1.0, 0.1),
    ((0.0, -PLAUSIBLE_ABS, 0.0, 0.0), 1.0, 0.1),
    ((0.0, 0.0, 0.0, 0.0), math.nan, 0.1),
    ((0.0, 0.0, 0.0, 0.0), 1.0, math.nan),
    ((0.0, 0.0, 0.0, 0.0), 1.0, 1e5),  # e^{lambda t} beyond double precision: bad input, not an overflow
    ((0.0, 0.0, 0.0, 0.0), 1.0, -1e3),
    ((1e5, 0.0, 0.0, 0.0), 1.0, 150.0),  # z(t) itself implausible
    ((0.0, 0.0, 0.0, 0.0), 1.0, "0.1"),
    (np.array([-1.0, 0.0, 0.1, 0.3]), np.float64(-0.7), np.float64(0.05)),
])
def test_moving_reference_edge_cases_are_answered_alike(z_reset, u_m, t_s) -> None:
    plain, fast = _pair(ControllerSettings(reference="moving"))
    x = (-1.0, 0.0, 0.1, 0.3)
    want, got = plain.step(x, x, u_m, z_reset, t_s), fast.step(x, x, u_m, z_reset, t_s)
    assert _bits(got) == _bits(want)


def test_a_relaxed_qp_a_non_finite_answer_and_an_overflowing_power_are_answered_alike() -> None:
    """h = 0 with L_g h = 0 is RELAXED; weights that make h = -inf give a non-finite QP answer (FALLBACK);
    weights that make (-h)^gamma overflow raise in Python and, explicitly, compiled (FALLBACK, h = nan)."""
    theorem = ControllerSettings(fxt=FxtParams(alpha_rule="paper"), w_delta=1.0, c_delta=10.0,
                                 barrier_weights=(1.0, 1.0, 1.0, 1.0))
    cases = [
        (theorem, (0.005, 0.5, 0.0, 0.0), (0.0, 0.5, 0.0, 0.0), 3.0, RELAXED),
        (ControllerSettings(barrier_weights=(1e305, 1.0, 1.0, 1.0)), (1e5, 0.0, 0.0, 0.0), (0.0,) * 4, 3.0, FALLBACK),
        (ControllerSettings(barrier_weights=(1e200, 1.0, 1.0, 1.0)), (1e3, 0.0, 0.0, 0.0), (0.0,) * 4, 3.0, FALLBACK),
    ]
    for settings, x, z, u_m, status in cases:
        plain, fast = _pair(settings)
        want, got = plain.step(x, z, u_m), fast.step(x, z, u_m)
        assert want.status == status, want
        assert _bits(got) == _bits(want)
    assert math.isnan(want.h)  # the overflow: answered by step()'s own fallback in both


def test_rk4_is_bit_identical_and_fails_alike() -> None:
    rng = random.Random(3)
    for _ in range(2000):
        x = (rng.uniform(-5, 5), rng.uniform(-5, 5), rng.uniform(-4, 4), rng.uniform(-30, 30))
        u, dt = rng.uniform(-25, 25), rng.choice((1e-4, 1e-3, 0.05))
        assert [v.hex() for v in rk4_step(x, u, dt)] == [v.hex() for v in segway.rk4_step(x, u, dt)]
    for x, dt in (((0.0, 0.0, math.inf, 0.0), 1e-4), ((0.0, 0.0, 1.7e308, 1e308), 1.0)):  # pitch inf, or in a stage
        with pytest.raises(ValueError, match="math domain error"):
            segway.rk4_step(x, 0.0, dt)
        with pytest.raises(ValueError, match="math domain error"):
            rk4_step(x, 0.0, dt)
    nan_pitch = (0.0, 0.0, math.nan, 0.0)  # nan propagates in both, as math.cos(nan) does
    assert all(math.isnan(v) for v in rk4_step(nan_pitch, 0.0, 1e-4)[1:])
    assert all(math.isnan(v) for v in segway.rk4_step(nan_pitch, 0.0, 1e-4)[1:])


def test_the_estimators_prediction_is_bit_identical_and_its_step_is_the_plants() -> None:
    import numpy as np  # noqa: PLC0415

    predict, jacobian = jit.compiled(segway.ekf_predict), jit.compiled(segway.rk4_jacobian)
    rng = random.Random(5)
    for _ in range(500):
        x = (rng.uniform(-5, 5), rng.uniform(-5, 5), rng.uniform(-1.2, 1.2), rng.uniform(-30, 30))
        u, dt = rng.uniform(-40, 40), rng.choice((1e-4, 1e-3))
        a = np.array([[rng.gauss(0, 1) for _ in range(4)] for _ in range(4)])
        p0 = np.ascontiguousarray(a @ a.T)  # a covariance
        q = np.array([rng.uniform(0, 1e-6) for _ in range(4)])
        p_py, p_nb = p0.copy(), p0.copy()
        x_py, x_nb = segway.ekf_predict(x, p_py, u, dt, 25.0, q), predict(x, p_nb, u, dt, 25.0, q)
        assert [v.hex() for v in x_nb] == [v.hex() for v in x_py]
        assert p_nb.tobytes() == p_py.tobytes()
        clipped = max(-25.0, min(25.0, u))
        assert x_py == segway.rk4_step(x, clipped, dt)  # the plant's own step, its saturation too
        nxt, rows = jacobian(x, clipped, dt)
        assert nxt == x_py and [[v.hex() for v in r] for r in rows] == [
            [v.hex() for v in r] for r in segway.rk4_jacobian(x, clipped, dt)[1]]
        f = np.array(rows)
        np.testing.assert_allclose(p_py, f @ p0 @ f.T + np.diag(q), rtol=1e-12, atol=1e-15)


def test_the_kernels_are_the_plain_functions_and_compiled_from_them() -> None:
    """The module's names stay Python functions; the compiled entries are numba applied to exactly them."""
    for fn in (segway.rk4_step, segway.control_target, segway.control_moving, segway.advance, segway.dynamics):
        assert isinstance(fn, types.FunctionType)
    for fn in (segway.rk4_step, segway.control_target, segway.control_moving, segway.advance):
        assert jit.compiled(fn).py_func is fn
    assert rk4_step is jit.compiled(segway.rk4_step)
    with pytest.raises(TypeError):  # a type the entry does not declare is refused, not compiled for
        rk4_step([0.0, 0.0, 0.0, 0.0], 0.0, 1e-4)
    with pytest.raises(ValueError, match="not a kernel entry"):
        jit.compiled(segway.dynamics)


def test_switched_off_the_same_functions_run_in_python_and_numba_is_not_imported() -> None:
    code = ("import sys; from segway_sim.integrator import rk4_step; from fxts_kernels import segway; "
            "from fxts_controller.controller import LowLevelController as C; c = C(); "
            "print(rk4_step is segway.rk4_step, c.compiled, 'numba' in sys.modules)")
    for env in ({"FXTS_KERNELS": "python"}, {"NUMBA_DISABLE_JIT": "1"}):
        cp = subprocess.run([sys.executable, "-c", code], env={**os.environ, **env}, capture_output=True,
                            text=True, timeout=120, check=False)
        assert cp.returncode == 0, cp.stderr
        imported = "True" if "NUMBA_DISABLE_JIT" in env else "False"  # numba's own switch needs numba read
        assert cp.stdout.split() == ["True", "False", imported], cp.stdout


def test_an_edited_kernel_gets_a_cache_of_its_own(tmp_path, monkeypatch) -> None:
    """The cache directory's name is a digest of the compiled sources: one byte more, another directory."""
    here = jit.cache_dir()
    copy = tmp_path / "segway.py"
    copy.write_bytes(Path(segway.__file__).read_bytes() + b"\n")
    monkeypatch.setattr(segway, "__file__", str(copy))
    assert jit.cache_dir() != here
    assert jit.cache_dir().parent == here.parent
