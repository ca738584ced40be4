"""Tests of the MPC planner: constraints, optimality against an independent model, fallbacks."""

from __future__ import annotations

import dataclasses
import math

import cvxpy as cp
import numpy as np
import pytest
from fxts_planner.errors import ConfigError
from fxts_planner.mpc import MpcPlanner, MpcSettings, Plan, shifted_sequence
from fxts_planner.status import INFEASIBLE, OPTIMAL, SHIFTED
from segway_sim.model import linearization, zoh

A, B = linearization()
TOL = 1e-6  # constraint residual accepted as "solver tolerance" (Clarabel: 1e-8 relative)
PAPER1_X0 = np.array([-1.0, 0.0, 0.1, 0.3])
PAPER2_X0 = np.array([-1.0, 0.0, 0.495, 0.3])
PAPER2 = MpcSettings(period_s=0.25, d=1.0, c=0.04, x_t_bounds=(10.0, 5.0, 0.5, 10.0 * math.pi))


@pytest.fixture(scope="module", params=["clarabel", "cvxpy"])
def planner(request: pytest.FixtureRequest) -> MpcPlanner:
    return MpcPlanner(MpcSettings(backend=request.param), A, B)


@pytest.fixture(scope="module")
def planners() -> dict[str, MpcPlanner]:
    return {be: MpcPlanner(MpcSettings(backend=be), A, B) for be in ("clarabel", "cvxpy")}


def violations(s: MpcSettings, abar: np.ndarray, bbar: np.ndarray, x: np.ndarray, z: np.ndarray, v: np.ndarray) -> dict[str, float]:
    """Each constraint of docs/method.md section 2, written out again, as a residual (<= 0 is met)."""
    n_steps = len(v)
    box = np.asarray(s.x_t_bounds) - s.c
    out = {
        "dynamics": max(float(np.max(np.abs(z[k + 1] - abar @ z[k] - bbar * v[k]))) for k in range(n_steps)),
        "rate": max(float(np.linalg.norm(z[k + 1] - z[k])) - (s.d - s.c) for k in range(n_steps)),
        "box": max(float(np.max(np.abs(z[k]) - box)) for k in range(n_steps + 1)),
        "input": float(np.max(np.abs(v))) - s.um_max,
        "reset": float(np.linalg.norm(z[0] - x)) - (s.c if s.reset_radius is None else s.reset_radius),
    }
    if s.terminal == "origin":
        out["terminal"] = float(np.max(np.abs(z[n_steps])))
    return out


def assert_valid(s: MpcSettings, abar: np.ndarray, bbar: np.ndarray, x: np.ndarray, z: np.ndarray, v: np.ndarray) -> None:
    bad = {k: r for k, r in violations(s, abar, bbar, x, z, v).items() if r > TOL}
    assert not bad, f"violated: {bad}"


def reference_cost(s: MpcSettings, x: np.ndarray) -> float | None:
    """The SOCP rebuilt from scratch, one constraint at a time, no Parameters; None if infeasible."""
    abar, bbar = zoh(A, B, s.period_s)
    n_steps = s.horizon
    z = [cp.Variable(4) for _ in range(n_steps + 1)]
    v = [cp.Variable() for _ in range(n_steps)]
    q, qf = np.diag(s.q_diag), np.diag(s.qf_diag)
    box = np.asarray(s.x_t_bounds) - s.c
    cost = sum(cp.quad_form(z[k], q) + s.r * cp.square(v[k]) for k in range(n_steps)) + cp.quad_form(z[n_steps], qf)
    # The two labelled deviations (off by default), written out again: a cost on the reset's
    # distance from the state and a tighter reset cone.
    cost = cost + s.reset_weight * cp.sum_squares(z[0] - x)
    cons = [cp.norm(z[0] - x) <= (s.c if s.reset_radius is None else s.reset_radius)]
    for k in range(n_steps):
        cons += [
            z[k + 1] == abar @ z[k] + bbar * v[k],
            cp.norm(z[k + 1] - z[k]) <= s.d - s.c,
            cp.abs(v[k]) <= s.um_max,
        ]
    cons += [cp.abs(zk) <= box for zk in z]
    if s.terminal == "origin":
        cons.append(z[n_steps] == 0)
    prob = cp.Problem(cp.Minimize(cost), cons)
    prob.solve(solver=cp.CLARABEL)
    return float(prob.value) if prob.status == cp.OPTIMAL else None


def random_starts(count: int, seed: int) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    return [rng.uniform(-1, 1, 4) * np.array([3.0, 0.5, 0.15, 0.5]) for _ in range(count)]


# --- settings ---------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("period_s", 0.0),
        ("period_s", math.nan),
        ("horizon", 0),
        ("horizon", 2.5),
        ("c", 0.0),
        ("c", 0.7),
        ("d", 0.001),
        ("x_t_bounds", (10.0, 5.0, 0.004, 1.0)),
        ("x_t_bounds", (10.0, 5.0, 0.3)),
        ("um_max", 0.0),
        ("q_diag", (1.0, -1.0, 0.0, 0.0)),
        ("qf_diag", (1.0, 1.0)),
        ("r", -1e-3),
        ("terminal", "ball"),
        ("backend", "osqp"),
        ("reset_weight", -1.0),
        ("reset_weight", math.inf),
        ("reset_weight_c2", -0.5),
        ("reset_weight_c2", math.nan),
        ("reset_radius", 0.006),
        ("reset_radius", -1e-3),
        ("reset_radius", math.nan),
    ],
)
def test_settings_reject_with_parameter_name(field: str, value: object) -> None:
    with pytest.raises(ConfigError, match=field if field != "d" else "c and d"):
        MpcSettings(**{field: value})


def test_settings_accept_lists_and_freeze() -> None:
    s = MpcSettings(x_t_bounds=[10, 5, 0.3, 31], q_diag=[1, 1, 1, 1])
    assert s.x_t_bounds == (10.0, 5.0, 0.3, 31.0)
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.c = 0.1  # type: ignore[misc]


def test_planner_rejects_mismatched_model() -> None:
    with pytest.raises(ConfigError, match="a must be"):
        MpcPlanner(MpcSettings(), np.eye(3), np.ones(3))
    with pytest.raises(ConfigError, match="b must be"):
        MpcPlanner(MpcSettings(), A, np.ones((4, 2)))


# --- the optimum ------------------------------------------------------------------------------


def test_paper1_start_is_feasible_and_meets_every_constraint(planner: MpcPlanner) -> None:
    plan = planner.solve(PAPER1_X0)
    assert plan.status == OPTIMAL
    assert plan.feasible
    assert plan.z.shape == (26, 4)
    assert plan.v.shape == (25,)
    assert_valid(planner.settings, planner.abar, planner.bbar, PAPER1_X0, plan.z, plan.v)
    np.testing.assert_allclose(plan.z_target, planner.abar @ plan.z_reset + planner.bbar * plan.u_m, atol=1e-7)
    assert np.array_equal(plan.z_reset, plan.z[0])
    assert np.array_equal(plan.z_target, plan.z[1])
    assert plan.u_m == plan.v[0]
    assert not plan.z.flags.writeable


def test_optimal_cost_matches_independent_formulation(planner: MpcPlanner) -> None:
    checked = 0
    for x in random_starts(12, seed=1):
        ref = reference_cost(planner.settings, x)
        plan = planner.solve(x)
        assert (ref is not None) == (plan.status == OPTIMAL), x
        if ref is None:
            continue
        assert_valid(planner.settings, planner.abar, planner.bbar, x, plan.z, plan.v)
        assert plan.cost == pytest.approx(ref, rel=1e-5)
        checked += 1
        if checked == 5:
            break
    assert checked == 5


def test_terminal_none_matches_independent_formulation() -> None:
    s = MpcSettings(terminal="none")
    planner = MpcPlanner(s, A, B)
    for x in (PAPER1_X0, np.array([1.0, 0.2, -0.05, 0.1])):
        plan = planner.solve(x)
        assert plan.status == OPTIMAL
        assert_valid(s, planner.abar, planner.bbar, x, plan.z, plan.v)
        assert plan.cost == pytest.approx(reference_cost(s, x), rel=1e-5)


def test_backends_agree(planners: dict[str, MpcPlanner]) -> None:
    for x in [PAPER1_X0, *random_starts(10, seed=2)]:
        a, b = planners["clarabel"].solve(x), planners["cvxpy"].solve(x)
        assert a.status == b.status, x
        if a.status == OPTIMAL:
            assert a.cost == pytest.approx(b.cost, rel=1e-5)
            np.testing.assert_allclose(a.z_target, b.z_target, atol=1e-5)


@pytest.mark.parametrize("backend", ["clarabel", "cvxpy"])
def test_paper2_start_is_feasible_with_the_reset_on_the_box_edge(backend: str) -> None:
    """Scenario 2 starts at theta = 0.495; the reset must lie in X_T minus C (theta <= 0.5 - 0.04
    = 0.46) and within c = 0.04 of the state: theta has to move by at least 0.035 <= 0.04, so the
    problem is feasible, and only just. From theta = 0.505 it would have to move 0.045 > c."""
    s = dataclasses.replace(PAPER2, backend=backend)
    planner = MpcPlanner(s, A, B)
    plan = planner.solve(PAPER2_X0)
    assert plan.status == OPTIMAL and plan.feasible, plan.reason
    assert_valid(s, planner.abar, planner.bbar, PAPER2_X0, plan.z, plan.v)
    assert plan.cost == pytest.approx(reference_cost(s, PAPER2_X0), rel=1e-5)
    assert 0.495 - 0.04 - TOL <= plan.z_reset[2] <= 0.5 - 0.04 + TOL
    beyond = PAPER2_X0 + np.array([0.0, 0.0, 0.01, 0.0])
    assert planner.solve(beyond).status == INFEASIBLE
    assert reference_cost(s, beyond) is None


# --- infeasibility ----------------------------------------------------------------------------


@pytest.mark.parametrize(
    "x",
    [
        np.array([50.0, 0.0, 0.0, 0.0]),  # far outside X_T
        np.array([0.0, 0.0, 0.3 + 0.006, 0.0]),  # theta beyond the box by more than c
        np.array([0.0, 0.0, -0.31, 0.0]),
        np.array([0.0, 0.0, 0.0, 40.0]),
    ],
)
@pytest.mark.parametrize("backend", ["clarabel", "cvxpy"])
def test_infeasible_start_gives_recovery_plan(x: np.ndarray, backend: str) -> None:
    s = MpcSettings(backend=backend)
    planner = MpcPlanner(s, A, B)
    plan = planner.solve(x)
    assert plan.status == INFEASIBLE
    assert not plan.feasible
    assert "infeasible" in plan.reason.lower()
    assert np.array_equal(plan.z_reset, x)
    np.testing.assert_allclose(plan.z_target, planner.abar @ x + planner.bbar * plan.u_m, atol=1e-12)
    assert abs(plan.u_m) <= s.um_max
    assert np.all(np.isfinite(plan.z))
    assert math.isnan(plan.cost)


def test_recovery_plan_picks_the_input_closest_to_the_box() -> None:
    s = MpcSettings()
    planner = MpcPlanner(s, A, B)
    x = np.array([0.0, 0.0, 0.31, 0.0])
    plan = planner.solve(x)
    box = s.box

    def dist(u: float) -> float:
        y = planner.abar @ x + planner.bbar * u
        return float(np.linalg.norm(np.maximum(np.abs(y) - box, 0.0)))

    def rate_ok(u: float) -> bool:
        return float(np.linalg.norm(planner.abar @ x + planner.bbar * u - x)) <= s.d - s.c + 1e-9

    grid = [u for u in np.linspace(-s.um_max, s.um_max, 3001) if rate_ok(u)]
    assert grid
    assert rate_ok(plan.u_m)
    assert dist(plan.u_m) <= min(dist(u) for u in grid) + 1e-9


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_state_never_calls_the_solver(bad: float, monkeypatch: pytest.MonkeyPatch) -> None:
    planner = MpcPlanner(MpcSettings(), A, B)

    def boom(x: np.ndarray) -> None:
        raise AssertionError("solver called")

    monkeypatch.setattr(planner._backend, "solve", boom)
    plan = planner.solve(np.array([0.0, bad, 0.0, 0.0]))
    assert plan.status == INFEASIBLE
    assert plan.reason == "non-finite state"
    assert plan.u_m == 0.0
    assert np.all(plan.z == 0.0)


# --- the shifted plan (Theorem 1) -------------------------------------------------------------


def test_shifted_plan_is_feasible_by_construction(planner: MpcPlanner) -> None:
    s = planner.settings
    rng = np.random.default_rng(3)
    checked = 0
    for x in random_starts(80, seed=4):
        plan = planner.solve(x)
        if plan.status != OPTIMAL:
            continue
        zs, vs = shifted_sequence(plan.z, plan.v, planner.abar)
        direction = rng.normal(size=4)
        x_next = plan.z[1] + direction / np.linalg.norm(direction) * s.c * rng.uniform(0.0, 0.999)
        assert_valid(s, planner.abar, planner.bbar, x_next, zs, vs)
        checked += 1
    assert checked >= 30


def test_solver_failure_returns_shifted_plan_then_recovery(monkeypatch: pytest.MonkeyPatch) -> None:
    planner = MpcPlanner(MpcSettings(), A, B)
    first = planner.solve(PAPER1_X0)
    assert first.status == OPTIMAL
    monkeypatch.setattr(planner._backend, "solve", lambda x: (False, "Clarabel status NumericalError", None, None))
    x1 = first.z[1] + np.array([0.002, 0.0, 0.0, -0.002])
    second = planner.solve(x1)
    assert second.status == SHIFTED
    assert not second.feasible
    assert "shifted" in second.reason and "NumericalError" in second.reason
    assert math.isnan(second.cost)
    zs, vs = shifted_sequence(first.z, first.v, planner.abar)
    np.testing.assert_array_equal(second.z, zs)
    np.testing.assert_array_equal(second.v, vs)
    assert_valid(planner.settings, planner.abar, planner.bbar, x1, second.z, second.v)
    far = second.z[1] + np.array([0.0, 0.0, 0.05, 0.0])  # not within c of the shifted z_1
    third = planner.solve(far)
    assert third.status == INFEASIBLE
    assert "not valid" in third.reason


def test_plan_is_frozen() -> None:
    plan = MpcPlanner(MpcSettings(), A, B).solve(PAPER1_X0)
    assert isinstance(plan, Plan)
    with pytest.raises(dataclasses.FrozenInstanceError):
        plan.status = 3  # type: ignore[misc]


# --- labelled deviations: reset_weight, reset_radius (off by default) ---------------------------


def test_deviations_are_off_by_default() -> None:
    s = MpcSettings()
    assert s.reset_weight == 0.0
    assert s.reset_weight_c2 == 0.0
    assert s.total_reset_weight == 0.0
    assert s.reset_radius is None
    assert s.reset_tol == s.c


def test_reset_weight_c2_is_the_same_deviation_in_units_of_one_over_c_squared() -> None:
    """reset_weight_c2 = 0.575 is the absolute weight 0.575 / c^2 (2.3e4 for c = 0.005): the same
    plan, bit for bit, as reset_weight = 2.3e4; the two add when both are set."""
    a = MpcPlanner(MpcSettings(reset_weight_c2=0.575), A, B).solve(PAPER1_X0)
    b = MpcPlanner(MpcSettings(reset_weight=0.575 / 0.005**2), A, B).solve(PAPER1_X0)
    assert a.status == b.status == OPTIMAL
    np.testing.assert_array_equal(a.z, b.z)
    assert MpcSettings(reset_weight=100.0, reset_weight_c2=0.5, c=0.04, d=1.0).total_reset_weight == pytest.approx(412.5)


@pytest.mark.parametrize("backend", ["clarabel", "cvxpy"])
@pytest.mark.parametrize(("weight", "radius"), [(100.0, None), (3e4, None), (3e4, 0.00375), (0.0, 0.0025)])
def test_reset_deviations_match_independent_formulation(backend: str, weight: float, radius: float | None) -> None:
    """The optimum with w ||z_0 - x||^2 in the cost (and/or a tighter reset cone) equals an
    independent cvxpy model's, meets every constraint, and the reported cost includes the term."""
    s = MpcSettings(backend=backend, reset_weight=weight, reset_radius=radius)
    planner = MpcPlanner(s, A, B)
    checked = 0
    # Several states in a row on one planner: the Clarabel backend updates b and q in place.
    for x in [PAPER1_X0, *random_starts(12, seed=5)]:
        ref = reference_cost(s, x)
        plan = planner.solve(x)
        assert (ref is not None) == (plan.status == OPTIMAL), x
        if ref is None:
            continue
        assert_valid(s, planner.abar, planner.bbar, x, plan.z, plan.v)
        assert plan.cost == pytest.approx(ref, rel=1e-5)
        term = weight * float(np.sum((plan.z_reset - x) ** 2))
        assert plan.cost == pytest.approx(MpcPlanner(MpcSettings(), A, B).cost(plan.z, plan.v) + term, rel=1e-12)
        checked += 1
        if checked == 5:
            break
    assert checked == 5


def test_reset_weight_backends_agree() -> None:
    pl = {be: MpcPlanner(MpcSettings(backend=be, reset_weight=3e4), A, B) for be in ("clarabel", "cvxpy")}
    for x in [PAPER1_X0, *random_starts(8, seed=6)]:
        a, b = pl["clarabel"].solve(x), pl["cvxpy"].solve(x)
        assert a.status == b.status, x
        if a.status == OPTIMAL:
            assert a.cost == pytest.approx(b.cost, rel=1e-5)
            np.testing.assert_allclose(a.z_reset, b.z_reset, atol=1e-5)
            np.testing.assert_allclose(a.z_target, b.z_target, atol=1e-5)


def test_clarabel_q_update_equals_a_fresh_build() -> None:
    """Re-solving on one Clarabel planner (b and q rewritten in place) gives what a planner built
    for that state alone gives: the in-place q update needs no rebuild."""
    s = MpcSettings(reset_weight=3e4)
    reused = MpcPlanner(s, A, B)
    for x in [PAPER1_X0, *random_starts(4, seed=7), PAPER1_X0]:
        a = reused.solve(x)
        b = MpcPlanner(s, A, B).solve(x)
        assert a.status == b.status
        if a.status == OPTIMAL:
            np.testing.assert_allclose(a.z, b.z, atol=1e-9)
            assert a.cost == pytest.approx(b.cost, rel=1e-9)


def test_reset_weight_moves_the_reset_off_the_cone_edge() -> None:
    """The paper's problem parks the reset on the cone's edge (||z_0 - x|| = c); a large enough
    reset weight pulls it inside, towards x."""
    x = np.array([-0.5, 0.1, 0.05, 0.0])
    paper = MpcPlanner(MpcSettings(), A, B).solve(x)
    dev = MpcPlanner(MpcSettings(reset_weight=1e6), A, B).solve(x)
    assert paper.status == OPTIMAL and dev.status == OPTIMAL
    assert np.linalg.norm(paper.z_reset - x) == pytest.approx(0.005, rel=1e-4)
    assert np.linalg.norm(dev.z_reset - x) < 0.5 * 0.005


def test_cost_needs_the_state_with_a_reset_weight() -> None:
    planner = MpcPlanner(MpcSettings(reset_weight=1.0), A, B)
    plan = planner.solve(PAPER1_X0)
    with pytest.raises(ValueError, match="measured state"):
        planner.cost(plan.z, plan.v)
    assert planner.cost(plan.z, plan.v, PAPER1_X0) == pytest.approx(plan.cost, rel=1e-12)
