"""The compiled steps of the single-process loop (fxts_analysis.compiled_loop) are the Python loop, bit for bit."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from fxts_analysis import compiled_loop
from fxts_analysis.closed_loop import run_closed_loop
from fxts_analysis.sweep import loop_settings
from fxts_controller.controller import LowLevelController
from fxts_controller.status import RELAXED, SOLVED

FIELDS = ("x", "u", "u_l", "h", "slack", "qp_status")


def _settings(mode: str, x0: tuple[float, ...], **controller: object):
    base = loop_settings("paper1", mode=mode, x0=x0, duration_s=0.6, controller=dict(controller))
    return base


def _same(a, b) -> None:
    for name in FIELDS:
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    assert [(p.i, p.status, p.u_m, p.z_target.tolist()) for p in a.plans] == \
        [(p.i, p.status, p.u_m, p.z_target.tolist()) for p in b.plans]


@pytest.mark.parametrize(("mode", "x0", "controller"), [
    ("fxt", (-1.0, 0.0, 0.1, 0.3), {}),  # the paper's scenario 1
    ("exponential", (1.2, -0.3, -0.15, 0.6), {}),
    ("off", (0.4, 0.2, 0.2, -0.5), {}),
    ("fxt", (-1.0, 0.0, 0.1, 0.3), {"slack_bound": "assumption3"}),  # the QP's active-set walk (RELAXED)
    ("fxt", (-1.0, 0.0, 0.1, 0.3), {"slack_floor": 10.0, "c_delta": 1.0, "barrier_weights": (1.0, 1.0, 1.0, 1.0)}),
])
def test_compiled_steps_are_bit_identical_to_python(mode: str, x0: tuple[float, ...], controller: dict) -> None:
    s = _settings(mode, x0, **controller)
    a = run_closed_loop(s, compiled=False)
    b = run_closed_loop(s, compiled=True)
    _same(a, b)
    if controller.get("slack_bound") == "assumption3":
        assert {SOLVED, RELAXED} <= set(a.qp_status.tolist())


def test_a_step_the_controller_answers_specially_is_handed_back_to_python() -> None:
    """An implausible state stops the compiled steps before it (nothing written); Python answers it."""
    s = _settings("fxt", (-1.0, 0.0, 0.1, 0.3))
    ctrl = LowLevelController(s.controller)
    arrays = (np.zeros((5, 4)), np.zeros(4), np.zeros(4), np.zeros(4), np.zeros(4), np.zeros(4, dtype=np.int64))
    kernel = compiled_loop.compiled_advance()
    z = (0.0, 0.0, 0.0, 0.0)
    k, x = kernel((2e6, 0.0, 0.0, 0.0), 0, 4, z, 0.0, 1e-4, 25.0, *ctrl.constants, *arrays)
    assert (k, x) == (0, (2e6, 0.0, 0.0, 0.0))
    assert not arrays[1].any()
    k, x = kernel((0.1, 0.0, 0.0, 0.0), 0, 4, z, float("nan"), 1e-4, 25.0, *ctrl.constants, *arrays)
    assert k == 0  # a non-finite u_m too


def test_what_the_compiled_steps_do_not_cover_runs_in_python() -> None:
    moving = _settings("fxt", (-1.0, 0.0, 0.1, 0.3), reference="moving")
    osqp = dataclasses.replace(moving, controller=dataclasses.replace(moving.controller, reference="target",
                                                                       solver="osqp"))
    for s in (moving, osqp):
        assert not compiled_loop.supports(s.controller)
        with pytest.raises(ValueError, match="covers the closed-form QP"):
            run_closed_loop(s, compiled=True)
    assert compiled_loop.supports(_settings("fxt", (0.0, 0.0, 0.0, 0.0)).controller)
