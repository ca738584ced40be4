"""The single-process loop's steps between two plans, compiled with numba: the same functions, as machine code.

:func:`fxts_analysis.closed_loop.run_closed_loop` spends almost all of its time in the 2,000 steps of
each period (the controller's barrier QP and the plant's RK4, pure Python at about 7 us a step).
This module compiles the project's own functions, not copies of them: ``segway_sim.model.dynamics``,
``segway_sim.integrator.rk4_step``, ``fxts_controller.controller.segway_lie`` and
``qp_coefficients`` and ``fxts_controller.fxt_qp.solve_closed_form`` (with its active-set walk),
each recompiled from its own bytecode with its callees bound to their compiled versions. numba
keeps IEEE double arithmetic as written (no fast-math, no fused multiply-adds) and calls the same
libm for ``sin``, ``cos`` and ``pow``, so a compiled run is bit-identical to the Python one
(``tests/performance/test_compiled_loop.py``). Only :func:`_advance` is written here: the loop over
a period's steps, which in Python is the body of ``run_closed_loop``.

Covered: the Segway model, the closed-form QP and the barrier on the period's end point
(``reference="target"``, the paper's), in every mode. A step the Python controller would answer
specially (a state it finds implausible, a non-finite QP answer) is handed back to Python, which
runs exactly that step with :meth:`LowLevelController.step`. Anything else (the OSQP solver, the
moving reference, another model) runs in Python as before.

Compiling takes 2-4 s; the machine code is cached on disk (``$XDG_CACHE_HOME/fxts/numba`` or
``~/.cache/fxts/numba``), in a directory named by a digest of every source file compiled here, numba's
version and Python's, so that a worker process starts in a fraction of a second and an edited function
is never served stale (numba's own cache checks only the file of each function, not its callees).
"""

from __future__ import annotations

import hashlib
import os
import sys
import types
from pathlib import Path
from collections.abc import Callable
from typing import Any

import numpy as np
from fxts_controller import controller, fxt_qp
from fxts_controller.controller import MODE_CODES, PLAUSIBLE_ABS, ControllerSettings
from fxts_controller.status import SOLVED
from segway_sim import integrator, model

__all__ = ["available", "compiled_advance", "supports"]

_COMPILED: dict[str, Any] = {}
_OFF = MODE_CODES["off"]
_PLAUSIBLE_SQ = PLAUSIBLE_ABS * PLAUSIBLE_ABS  # the controller's own first check


def available() -> bool:
    """Whether numba can be imported here (it is a pinned dependency; a trimmed install may lack it)."""
    try:
        import numba  # noqa: F401, PLC0415
    except ImportError:
        return False
    return True


def supports(settings: ControllerSettings) -> bool:
    """Whether the compiled steps reproduce this controller (see the module docstring)."""
    return settings.solver == "closed_form" and settings.reference == "target" and len(settings.barrier_weights) == 4


def _recompile(fn: Callable[..., Any], **bound: Any) -> Any:
    """``fn`` compiled from its own bytecode, with the global names in ``bound`` rebound (its callees)."""
    import numba  # noqa: PLC0415

    clone = types.FunctionType(fn.__code__, {**fn.__globals__, **bound}, fn.__name__, fn.__defaults__, fn.__closure__)
    return numba.njit(clone, cache=_COMPILED.get("cache", False))


def _values(_cls: object, values: tuple[Any, ...]) -> tuple[Any, ...]:
    """``tuple.__new__(cls, values)`` of the QP's NamedTuple, compiled: the plain tuple."""
    return values


def cache_dir() -> Path:
    """Where the compiled code is kept: one directory per version of what it is compiled from."""
    import numba  # noqa: PLC0415

    digest = hashlib.sha256(f"{numba.__version__} {sys.version}".encode())
    for module in (model, integrator, controller, fxt_qp, sys.modules[__name__]):
        digest.update(Path(module.__file__).read_bytes())  # type: ignore[arg-type]
    root = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return root / "fxts" / "numba" / digest.hexdigest()[:16]


def _advance(x: tuple[float, float, float, float], k0: int, k1: int, z: tuple[float, float, float, float],
             um: float, dt: float, u_max: float, mode: int, half_c2: float, wts: tuple[float, float, float, float],
             demand: tuple[float, float, float, float, float], s_hi: float, w: float, q: float,
             xs: np.ndarray, us: np.ndarray, uls: np.ndarray, hs: np.ndarray, slacks: np.ndarray,
             stats: np.ndarray) -> tuple[int, tuple[float, float, float, float]]:
    """Steps ``k0 .. k1-1`` from ``x`` into the arrays; returns ``(k, x_k)``: ``k = k1``, or the first
    step Python must answer itself (nothing of that step is written)."""
    zp, zv, zth, zom = z
    alpha, gamma1, gamma2, lam, h_floor = demand
    for k in range(k0, k1):
        p, v, th, om = x
        if not (p * p + v * v + th * th + om * om + zp * zp + zv * zv + zth * zth + zom * zom + (um - um)) < _PLAUSIBLE_SQ:
            return k, x
        h, lfh, lgh = segway_lie(p, v, th, om, zp, zv, zth, zom, 0.0, 0.0, 0.0, 0.0, half_c2, wts)
        if mode == _OFF:
            u = min(max(um, -u_max), u_max)
            u_l = 0.0
            slack = 0.0
            status = SOLVED
        else:
            e_slack, b = qp_coefficients(h, lfh, lgh, um, mode, alpha, gamma1, gamma2, lam, h_floor)
            sol = solve_closed_form(lgh, e_slack, b, -u_max - um, u_max - um, s_hi, w, q)
            u_l = sol[0]
            u = um + u_l
            if not (u - u == 0.0):
                return k, x
            if u > u_max:
                u = u_max
            elif u < -u_max:
                u = -u_max
            slack = sol[1]
            status = sol[2]
        u = min(u_max, max(-u_max, u))
        us[k] = u
        uls[k] = u_l
        hs[k] = h
        slacks[k] = slack
        stats[k] = status
        x = rk4_step(x, u, dt)
        xs[k + 1, 0] = x[0]
        xs[k + 1, 1] = x[1]
        xs[k + 1, 2] = x[2]
        xs[k + 1, 3] = x[3]
    return k1, x


def _build() -> Any:
    import numba  # noqa: PLC0415

    where = cache_dir()
    try:
        where.mkdir(parents=True, exist_ok=True)
        (where / ".writable").touch()
    except OSError:  # no writable cache: compile in every process
        _COMPILED["cache"] = False
    else:
        numba.config.CACHE_DIR = str(where)  # read when each function below is set up for caching
        _COMPILED["cache"] = True
    dynamics = _recompile(model.dynamics)
    rk4 = _recompile(integrator.rk4_step, dynamics=dynamics)
    new = _recompile(_values)
    at = _recompile(fxt_qp._at)
    walk = _recompile(fxt_qp._walk, _at=at, _new=new, QpSolution=0)
    solve = _recompile(fxt_qp.solve_closed_form, _walk=walk, _new=new, QpSolution=0)
    lie = _recompile(controller.segway_lie, dynamics=dynamics)
    coeffs = _recompile(controller.qp_coefficients)
    return _recompile(_advance, segway_lie=lie, qp_coefficients=coeffs, solve_closed_form=solve, rk4_step=rk4)


def compiled_advance() -> Any:
    """The compiled :func:`_advance` (built on first use, then kept for the process)."""
    if "advance" not in _COMPILED:
        _COMPILED["advance"] = _build()
    return _COMPILED["advance"]

