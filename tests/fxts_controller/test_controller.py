"""The low-level controller in closed loop with the nonlinear Segway (RK4, dt = 1e-4 s, T = 0.2 s).

"Assumptions hold" on a run means, checked at every step with ``h < 0``: the QP is SOLVED
(not RELAXED) and its slack gives ``rho = delta/(2 alpha) < r``, so Definition 3 puts the state
in the whole-space domain with the settling bound ``mu pi/(alpha sqrt(1-r^2)) <= T``. The
theorem then says ``h`` reaches 0 within ``T``; this is what the closed loop must show.

With the paper's unweighted ``h`` the assumptions hold only in a thin set: ``L_g h = -(x-z).g``
and ``g`` has no ``p`` or ``theta`` component, so position and pitch errors are invisible to the
input at first order, and the demanded rate (``d||x-z||/dt <= -alpha/sqrt(2) = -25.6`` per
second for ``mu = 2``) exceeds what 25 V can do in almost every other direction. The positive
test therefore uses pitch-rate errors (the direction the input acts on most), and the broad
random sample over ``D_i`` checks the implication and documents what happens without it.
"""

from __future__ import annotations

import math
import random
from dataclasses import replace

import pytest
from segway_sim.integrator import rk4_step

from fxts_controller.controller import PLAUSIBLE_ABS, ControllerSettings, LowLevelController
from fxts_controller.errors import ConfigError
from fxts_controller.fxt_params import FxtParams
from fxts_controller.status import BAD_INPUT, FALLBACK, RELAXED, SOLVED

DT = 1e-4
N_STEPS = 2000  # T = 0.2 s
ORIGIN = (0.0, 0.0, 0.0, 0.0)
PAPER_X0 = (-1.0, 0.0, 0.1, 0.3)
# The theorem's setting: the paper's alpha rule (the pi branch bounds the settling time when
# rho < r) and an expensive slack, so that rho < r can hold. The package defaults (MATLAB alpha,
# cheap slack, weighted h; docs/reproduction.md) are tuned for the closed loop instead.
THEOREM = ControllerSettings(fxt=FxtParams(alpha_rule="paper"), w_delta=1.0, c_delta=10.0,
                             barrier_weights=(1.0, 1.0, 1.0, 1.0))


def _run(x0, z, u_m, settings):
    ctl = LowLevelController(settings)
    alpha, r = settings.fxt.alpha, settings.fxt.r
    x = tuple(x0)
    held, reached, statuses, slack_max, u_abs_max = True, False, set(), 0.0, 0.0
    for _ in range(N_STEPS):
        res = ctl.step(x, z, u_m)
        assert math.isfinite(res.u) and abs(res.u) <= settings.u_max
        statuses.add(res.status)
        slack_max = max(slack_max, res.slack)
        u_abs_max = max(u_abs_max, abs(res.u))
        # The theorem is about settling: check its assumptions until h first reaches 0.
        if not reached and (res.status != SOLVED or res.slack >= 2.0 * alpha * r):
            held = False
        reached = reached or res.h >= 0.0
        x = rk4_step(x, res.u, DT)
    ratio = math.dist(x, z) / settings.fxt.c
    return {"held": held, "reached": reached, "ratio": ratio, "statuses": statuses, "slack_max": slack_max, "x": x}


def _random_in_d(rng, radius):
    v = [rng.gauss(0.0, 1.0) for _ in range(4)]
    n = math.sqrt(sum(t * t for t in v))
    rad = radius * rng.random() ** 0.25  # uniform in the 4-ball
    return [t / n * rad for t in v]


@pytest.mark.parametrize("weights", [(1.0, 1.0, 1.0, 1.0), (10.0, 1.0, 10.0, 1.0)])
@pytest.mark.parametrize("z", [ORIGIN, PAPER_X0])
def test_reaches_c_within_t_where_assumptions_hold(z, weights) -> None:
    settings = replace(THEOREM, barrier_weights=weights)
    rng = random.Random(7)
    c = settings.fxt.c
    for _ in range(5):
        e_w = rng.choice((-1.0, 1.0)) * rng.uniform(1.05 * c, 3.0 * c)
        x0 = (z[0], z[1], z[2], z[3] + e_w)
        out = _run(x0, z, 0.0, settings)
        assert out["held"], (x0, out)
        assert out["reached"], (x0, out)


def test_held_implies_reached_on_a_sample_where_both_cases_occur() -> None:
    """Near the pitch-rate axis the assumptions hold, elsewhere in D_i they fail: held => reached.

    The theorem's settings; 10 states within 0.1 c of the pitch-rate axis at 1.05-3 c, 10 uniform
    in D_i. The sample must contain runs of both kinds, or the implication is not exercised.
    """
    rng = random.Random(11)
    c, d = THEOREM.fxt.c, THEOREM.fxt.d
    near = [(*(rng.uniform(-0.1 * c, 0.1 * c) for _ in range(3)), rng.choice((-1.0, 1.0)) * rng.uniform(1.05 * c, 3.0 * c))
            for _ in range(10)]
    far = [_random_in_d(rng, d) for _ in range(10)]
    runs = [_run(x0, ORIGIN, 0.0, THEOREM) for x0 in near + far]
    held = [out for out in runs if out["held"]]
    assert len(held) >= 5 and len(runs) - len(held) >= 5, [out["held"] for out in runs]
    for x0, out in zip(near + far, runs):
        if out["held"]:
            assert out["reached"], (x0, out)


def test_generic_states_in_d_violate_the_assumptions_and_stay_bounded() -> None:
    """20 states uniform in D_i around the origin, default settings, u_m = 0.

    Documented: from generic states in D_i the assumptions fail and the slack absorbs the demand
    (unbounded slack: never RELAXED), so h does not reach 0 within T; the input stays bounded.
    """
    settings = ControllerSettings()
    rng = random.Random(11)
    runs = [_run(_random_in_d(rng, settings.fxt.d), ORIGIN, 0.0, settings) for _ in range(20)]
    assert all(out["statuses"] == {SOLVED} for out in runs)
    assert sum(out["held"] for out in runs) == 0
    assert max(out["ratio"] for out in runs) > 10.0


def test_lgh_zero_equilibrium_stays_put_with_slack() -> None:
    """x - z along p at rest: f(x) = 0 and L_g h = 0 for all u, so only the slack can answer.

    The QP sets u_l = 0 and delta = alpha (V^(gamma1-1) + V^(gamma2-1)); the state never moves.
    """
    settings = ControllerSettings()
    p = settings.fxt
    x0 = (0.5, 0.0, 0.0, 0.0)
    ctl = LowLevelController(settings)
    res = ctl.step(x0, ORIGIN, 0.0)
    v = -res.h
    assert res.u_l == 0.0 and res.status == SOLVED
    assert res.slack == pytest.approx(p.alpha * (v ** (p.gamma1 - 1) + v ** (p.gamma2 - 1)))
    out = _run(x0, ORIGIN, 0.0, settings)
    assert out["x"] == pytest.approx(x0, abs=1e-12)
    assert not out["reached"] and not out["held"]


def test_bounded_slack_relaxes_within_bounds() -> None:
    """Assumption 3's bound delta <= 2 alpha r_bar: where the input saturates, RELAXED appears.

    With the paper's barrier (W = I), whose r_bar is the paper's.
    """
    settings = ControllerSettings(slack_bound="assumption3", barrier_weights=(1.0, 1.0, 1.0, 1.0))
    rng = random.Random(3)
    statuses, slack_max = set(), 0.0
    for _ in range(6):
        out = _run(_random_in_d(rng, settings.fxt.d), ORIGIN, 0.0, settings)
        statuses |= out["statuses"]
        slack_max = max(slack_max, out["slack_max"])
    assert slack_max <= settings.delta_max * (1 + 1e-12)
    assert statuses <= {SOLVED, RELAXED} and RELAXED in statuses


def test_h_zero_lgh_zero_is_relaxed() -> None:
    """On the edge of C_i with the error along p and a moving target: h = 0, L_g h = 0, L_f h < 0."""
    ctl = LowLevelController(THEOREM)
    z = (0.0, 0.5, 0.0, 0.0)
    res = ctl.step((0.005, 0.5, 0.0, 0.0), z, 3.0)
    assert res.status == RELAXED and res.u == 3.0 and res.slack == 0.0


@pytest.mark.parametrize(
    ("x", "z", "u_m", "u"),
    [
        ((math.nan, 0, 0, 0), ORIGIN, 3.0, 3.0),
        (ORIGIN, (0, math.inf, 0, 0), 30.0, 25.0),
        (ORIGIN, ORIGIN, math.nan, 0.0),
        (ORIGIN, ORIGIN, -math.inf, 0.0),
        ((math.inf, -math.inf, 0, 0), ORIGIN, -40.0, -25.0),
        # Finite but huge: the squared error overflows; reported as bad input, u = clip(u_m).
        ((1e308, 1e308, 0, 0), ORIGIN, 0.0, 0.0),
        ((1e300, -1e300, 1e300, 1e300), ORIGIN, 0.0, 0.0),
        ((1e300, -1e300, 1e300, 1e300), ORIGIN, 7.0, 7.0),
        # Finite, representable, but no Segway state: the plausibility bound, on state and target.
        ((0, 0, PLAUSIBLE_ABS, 0), ORIGIN, -2.0, -2.0),
        (ORIGIN, (-PLAUSIBLE_ABS, 0, 0, 0), 30.0, 25.0),
    ],
)
def test_bad_inputs(x, z, u_m, u) -> None:
    for mode in ("fxt", "exponential", "off"):
        res = LowLevelController(ControllerSettings(mode=mode)).step(x, z, u_m)
        assert res.status == BAD_INPUT and res.u == u, (mode, res)
        assert math.isnan(res.h) and res.u_l == 0.0


def test_just_below_the_plausibility_bound_is_controlled() -> None:
    """An entry just below PLAUSIBLE_ABS is still a state: the QP answers it (bounded input)."""
    below = math.nextafter(PLAUSIBLE_ABS, 0.0)
    for x in ((below, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0, -below)):
        for mode in ("fxt", "exponential"):
            res = LowLevelController(ControllerSettings(mode=mode)).step(x, ORIGIN, 0.0)
            assert res.status == SOLVED and math.isfinite(res.h) and abs(res.u) <= 25.0, (x, mode, res)


def test_mode_off_passes_the_planner_input_through_clipped() -> None:
    off = LowLevelController(ControllerSettings(mode="off")).step((0.1, 0, 0, 0), ORIGIN, 40.0)
    assert off.u == 25.0 and off.u_l == 0.0


def _h_trace(x0, settings):
    ctl = LowLevelController(settings)
    x, trace = tuple(x0), []
    for _ in range(N_STEPS):
        res = ctl.step(x, ORIGIN, 0.0)
        assert res.status == SOLVED and abs(res.u) <= settings.u_max
        trace.append((res.h, res.slack))
        x = rk4_step(x, res.u, DT)
    return trace


@pytest.mark.parametrize("x0", [(0.0, 0.0, 0.0, 0.01), (0.0, 0.0, 0.0, -0.02), (0.001, 0.002, 0.0, 0.01)])
def test_exponential_mode_decays_h_at_its_rate_and_only_fixed_time_reaches_c(x0) -> None:
    """Outside C_i the exponential condition h' >= -lambda h - delta |h| is |h|' <= -(lambda - delta)|h|.

    So along the closed loop ``log|h_k| <= log|h_0| - sum_j (lambda - delta_j) dt`` (up to the
    zero-order hold), and h < 0 throughout: it never reaches C_i. The fixed-time mode from the
    same state ends closer (the matched rate makes the two demand the same on the edge of D_i,
    the fixed-time one more inside), and with u = 0 the error grows (the pendulum falls).
    """
    s = ControllerSettings(mode="exponential")
    lam = s.exp_rate
    assert lam == pytest.approx(s.fxt.alpha * (s.v_max**0.5 + s.v_max**-0.5))  # weighted V on the edge of D_i
    trace = _h_trace(x0, s)
    log_h0, budget = math.log(-trace[0][0]), 0.0
    for k, (h, slack) in enumerate(trace):
        assert h < 0.0, k
        assert math.log(-h) <= log_h0 - budget + 1e-2, (k, h)  # 1 % for the hold
        budget += (lam - slack) * DT
    assert budget > 0.5  # the bound is not vacuous: |h| must fall by more than a third
    fxt = _h_trace(x0, ControllerSettings(mode="fxt"))
    assert fxt[-1][0] > trace[-1][0], (fxt[-1], trace[-1])
    ctl_off = LowLevelController(ControllerSettings(mode="off"))
    x = tuple(x0)
    for _ in range(N_STEPS):
        res_off = ctl_off.step(x, ORIGIN, 0.0)
        x = rk4_step(x, res_off.u, DT)
    assert res_off.h < trace[0][0]


def test_osqp_solver_matches_closed_form_in_loop() -> None:
    a = LowLevelController(ControllerSettings())
    b = LowLevelController(ControllerSettings(solver="osqp"))
    x = (0.0, 0.05, 0.02, 0.1)
    fallbacks = 0
    for _ in range(200):
        ra, rb = a.step(x, ORIGIN, 1.0), b.step(x, ORIGIN, 1.0)
        if rb.status == FALLBACK:  # OSQP short of 1e-9 in max_iter: it says so, u = clip(u_m)
            fallbacks += 1
            assert rb.u == 1.0
        else:
            assert rb.u == pytest.approx(ra.u, abs=1e-6)
        x = rk4_step(x, ra.u, DT)
    assert fallbacks <= 20


@pytest.mark.parametrize(
    ("kwargs", "needle"),
    [
        ({"mode": "cbf"}, "controller.mode"),
        ({"u_max": 0.0}, "controller.u_max"),
        ({"w_delta": 0.0}, "controller.w_delta"),
        ({"c_delta": -1.0}, "controller.c_delta"),
        ({"slack_bound": "hard"}, "controller.slack_bound"),
        ({"exp_rate_rule": -2.0}, "controller.exp_rate_rule"),
        ({"exp_rate_rule": "fast"}, "controller.exp_rate_rule"),
        ({"solver": "qpoases"}, "controller.solver"),
        ({"slack_floor": -1.0}, "controller.slack_floor"),
        ({"slack_floor": math.inf}, "controller.slack_floor"),
        ({"fxt": FxtParams(mu=0.8)}, r"fxt.mu must be > 1 \(got 0.8\)"),
    ],
)
def test_settings_validation(kwargs, needle) -> None:
    with pytest.raises(ConfigError, match=needle):
        LowLevelController(ControllerSettings(**kwargs))


def test_slack_floor_changes_the_qp_only_where_abs_h_is_below_it() -> None:
    """With slack_floor = s the QP is the paper's wherever |h| >= s c^2/2, and below it the slack's
    coefficient is s c^2/2 (checked against the closed-form QP with that coefficient)."""
    from fxts_controller.fxt_qp import solve_closed_form

    paper = LowLevelController(ControllerSettings())
    floored = LowLevelController(ControllerSettings(slack_floor=20.0))
    z = (0.0, 0.0, 0.0, 0.0)
    far = (0.02, -0.01, 0.01, 0.05)  # |h| = 2.3e-3, far above 20 c^2/2 = 2.5e-4
    assert floored.step(far, z, 1.0)[:6] == paper.step(far, z, 1.0)[:6]  # all but the solve time
    near = (0.0016, 0.0, 0.0, 0.0)  # just outside C_i: h = -5e-7
    res = floored.step(near, z, 0.0)
    assert -2.5e-4 < res.h < 0.0
    ref = paper.step(near, z, 0.0)
    assert res.h == ref.h
    # Rebuild the QP the controller solves and solve it with the floored coefficient.
    s = ControllerSettings()
    from segway_sim.model import dynamics

    f0 = dynamics(*near, 0.0)
    g1 = dynamics(*near, 1.0)
    wts = s.barrier_weights
    we = [w * (a - b) for w, a, b in zip(wts, near, z)]
    lfh = -sum(e * fi for e, fi in zip(we, f0))
    lgh = -sum(e * (gi - fi) for e, gi, fi in zip(we, g1, f0))
    p = s.fxt
    rhs = p.alpha * ((-res.h) ** p.gamma1 + (-res.h) ** p.gamma2)
    sol = solve_closed_form(lgh, 20.0 * 0.5 * p.c**2, rhs - lfh, -25.0, 25.0, math.inf, s.w_delta, s.c_delta)
    assert res.u_l == pytest.approx(sol.u, rel=1e-12, abs=1e-15)
    assert res.slack == pytest.approx(sol.s, rel=1e-12)


def test_weighted_hot_path_matches_barrier_module() -> None:
    """The unrolled Segway path computes the same weighted h, L_f h and L_g h as barrier.py."""
    import numpy as np
    from segway_sim.model import f as seg_f
    from segway_sim.model import g as seg_g

    from fxts_controller.barrier import barrier, lie_derivatives

    w = (10.0, 1.0, 10.0, 1.0)
    settings = replace(THEOREM, barrier_weights=w, c_delta=0.0)
    ctl = LowLevelController(settings)
    rng = random.Random(5)
    for _ in range(20):
        x = [rng.uniform(-0.3, 0.3) for _ in range(4)]
        z = [rng.uniform(-0.3, 0.3) for _ in range(4)]
        res = ctl.step(x, z, 0.0)
        assert res.h == pytest.approx(barrier(x, z, settings.fxt.c, w), rel=1e-12, abs=1e-15)
        lf, lg = lie_derivatives(x, z, seg_f(np.array(x)), np.asarray(seg_g(np.array(x))).reshape(-1), w)
        # The QP's constraint is lg u_l + |h| delta >= rhs - lf (u_m = 0): check it is met.
        rhs = settings.fxt.alpha * ((-res.h) ** settings.fxt.gamma1 + (-res.h) ** settings.fxt.gamma2) if res.h < 0 else 0.0
        assert lf + lg * res.u_l >= rhs - res.slack * abs(res.h) - 1e-9 * (1 + abs(rhs))


@pytest.mark.parametrize("weights", [(0.5, 1.0, 1.0, 1.0), (1.0, 1.0, math.inf, 1.0), "1111", (1.0, 1.0)])
def test_barrier_weights_validation(weights) -> None:
    with pytest.raises(ConfigError, match="barrier_weights"):
        LowLevelController(ControllerSettings(barrier_weights=weights))
