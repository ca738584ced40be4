"""The compiled steps of the single-process loop (fxts_analysis.compiled_loop) are the Python loop, bit for bit."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from fxts_analysis import compiled_loop
from fxts_analysis.closed_loop import run_closed_loop
from fxts_analysis.sweep import loop_settings
from fxts_controller.controller import LowLevelController
from fxts_controller.status import BAD_INPUT, RELAXED, SOLVED

pytestmark = pytest.mark.skipif(not compiled_loop.available(), reason="numba is not available here")

FIELDS = ("x", "u", "u_l", "h", "slack", "qp_status")


def _settings(mode: str, x0: tuple[float, ...], scenario: str = "paper1", **controller: object):
    return loop_settings(scenario, mode=mode, x0=x0, duration_s=0.6, controller=dict(controller))


def _same(a, b) -> None:
    for name in FIELDS:
        x, y = getattr(a, name), getattr(b, name)
        assert x.dtype == y.dtype and x.tobytes() == y.tobytes(), name  # the raw bytes: signed zeros too
    assert [(p.i, p.status, p.u_m, p.z_target.tolist()) for p in a.plans] == \
        [(p.i, p.status, p.u_m, p.z_target.tolist()) for p in b.plans]


@pytest.mark.parametrize(("scenario", "mode", "x0", "controller"), [
    ("paper1", "fxt", (-1.0, 0.0, 0.1, 0.3), {}),  # the paper's scenario 1
    ("paper1", "exponential", (1.2, -0.3, -0.15, 0.6), {}),
    ("paper1", "off", (0.4, 0.2, 0.2, -0.5), {}),
    ("paper1", "fxt", (-1.0, 0.0, 0.1, 0.3), {"slack_bound": "assumption3"}),  # the QP's active-set walk (RELAXED)
    ("paper1", "fxt", (-1.0, 0.0, 0.1, 0.3), {"slack_floor": 10.0, "c_delta": 1.0, "barrier_weights": (1.0, 1.0, 1.0, 1.0)}),
    ("robust1", "fxt", (-1.0, 0.0, 0.1, 0.3), {}),  # the robust profile: the moving reference
    ("robust1", "exponential", (1.2, -0.3, -0.15, 0.6), {}),
    ("robust1", "off", (0.4, 0.2, 0.2, -0.5), {}),
    ("robust2", "fxt", (-1.0, 0.0, 0.495, 0.3), {}),
])
def test_compiled_steps_are_bit_identical_to_python(scenario: str, mode: str, x0: tuple[float, ...],
                                                    controller: dict) -> None:
    s = _settings(mode, x0, scenario, **controller)
    a = run_closed_loop(s, compiled=False)
    b = run_closed_loop(s, compiled=True)
    _same(a, b)
    if controller.get("slack_bound") == "assumption3":
        assert {SOLVED, RELAXED} <= set(a.qp_status.tolist())


def test_bad_input_is_answered_inside_the_compiled_period_as_the_controller_answers_it() -> None:
    """An implausible state or a non-finite u_m: the period's kernel answers BAD_INPUT with clip(u_m), as
    LowLevelController.step does, and writes what the plant then does."""
    s = _settings("fxt", (-1.0, 0.0, 0.1, 0.3))
    for moving in (False, True):
        ctrl = LowLevelController(dataclasses.replace(s.controller, reference="moving" if moving else "target"))
        kernel = compiled_loop.compiled_advance()
        for x, u_m in (((2e6, 0.0, 0.0, 0.0), 3.0), ((0.1, 0.0, 0.0, 0.0), float("nan"))):
            arrays = (np.zeros((3, 4)), np.zeros(2), np.zeros(2), np.zeros(2), np.zeros(2), np.zeros(2, dtype=np.int64))
            z = (0.0, 0.0, 0.0, 0.0)
            kernel(x, 0, 1, z, z, u_m, moving, 0, 100_000, 1e-4, 25.0, *ctrl.tables, *arrays)
            want = ctrl.step(x, z, u_m, z, 0.0)
            assert want.status == BAD_INPUT and arrays[5][0] == BAD_INPUT
            assert arrays[1][0] == want.u and np.isnan(arrays[3][0])


def test_a_period_where_a_kernel_raises_runs_again_in_python() -> None:
    """Weights that make (-h)^gamma overflow: the kernel raises (as Python's ** does), the loop runs the
    period step by step in Python, where the controller answers FALLBACK; the results are Python's."""
    s = _settings("fxt", (-1.0, 0.0, 0.1, 0.3), barrier_weights=(1e210, 1.0, 1e210, 1.0))
    a = run_closed_loop(s, compiled=False)
    b = run_closed_loop(s, compiled=True)
    _same(a, b)
    assert 2 in set(a.qp_status.tolist())  # FALLBACK


def test_what_the_compiled_steps_do_not_cover_runs_in_python() -> None:
    base = _settings("fxt", (-1.0, 0.0, 0.1, 0.3))
    osqp = dataclasses.replace(base, controller=dataclasses.replace(base.controller, solver="osqp"))
    assert not compiled_loop.supports(osqp.controller)
    with pytest.raises(ValueError, match="covers the Segway with the closed-form QP"):
        run_closed_loop(osqp, compiled=True)
    moving = dataclasses.replace(base, controller=dataclasses.replace(base.controller, reference="moving"))
    assert compiled_loop.supports(base.controller) and compiled_loop.supports(moving.controller)
