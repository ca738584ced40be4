"""The single-process loop's steps between two plans, compiled: one call of a kernel per period.

:func:`fxts_analysis.closed_loop.run_closed_loop` spends almost all of its time in the 2,000 steps of
each period (the controller's barrier QP and the plant's RK4). The nodes already run those steps as
compiled kernels (:mod:`fxts_kernels.segway`), one call each from Python; here the period's loop is a
kernel too, :func:`fxts_kernels.segway.advance`, so that a whole period is one call and the steps run
without Python in between. It is written in the kernel module with the functions it calls and compiled
as it is (:mod:`fxts_kernels.jit`); bit-identical to the Python loop (``tests/performance/test_compiled_loop.py``).

Covered: the Segway with the closed-form QP in every mode, on either barrier reference (the period's
end point, the paper's, or the plan's moving reference of the robust profile), every slack option:
every option a shipped scenario uses, and the plant's realism (``input_delay_s``, ``mismatch_*``,
``disturbance``: :func:`fxts_kernels.segway.advance_true`, as :class:`segway_sim.plant.Plant` steps). Not
covered (run in Python): the OSQP solver, other models. A
step the controller answers specially (bad input, a non-finite QP answer, a relaxed QP) is answered in
the kernel, as the controller's own kernel does; a step where a kernel raises (as Python would: an
overflowing power, an infinite pitch) hands the period back to Python, which runs it step by step.

The compiled code is cached on disk (:func:`fxts_kernels.jit.cache_dir`): a worker process loads it in a
fraction of a second instead of compiling.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from fxts_controller.controller import ControllerSettings
from fxts_kernels import jit, segway

__all__ = ["available", "cache_dir", "compiled_advance", "compiled_advance_true", "supports"]

cache_dir = jit.cache_dir


def available() -> bool:
    """Whether the kernels compile here (numba installed, ``FXTS_KERNELS=python`` not set)."""
    return jit.available()


def supports(settings: ControllerSettings) -> bool:
    """Whether the compiled steps reproduce this controller (see the module docstring)."""
    return settings.solver == "closed_form" and len(settings.barrier_weights) == 4


def compiled_advance() -> Callable[..., Any]:
    """The compiled :func:`fxts_kernels.segway.advance` (loaded from the cache or compiled on first use)."""
    return jit.compiled(segway.advance)


def compiled_advance_true() -> Callable[..., Any]:
    """The compiled :func:`fxts_kernels.segway.advance_true` (the plant's realism), as :func:`compiled_advance`."""
    return jit.compiled(segway.advance_true)
