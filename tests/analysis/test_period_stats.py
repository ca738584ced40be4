"""The per-period accumulator and the guarantee class: constructed periods of each class, the
premise that failed first and its step, the bulk path against the calls, and the settling-time
bound against the comparison system it comes from."""

from __future__ import annotations

import json
import math
import random
from dataclasses import replace

import numpy as np
import pytest
from scipy.integrate import quad, solve_ivp

from fxts_analysis.guarantee import PREMISES, Premises, settling_integral, settling_time_bound
from fxts_analysis.period_stats import PeriodAccumulator
from fxts_analysis.scenarios import Numbers

# T = 0.01 s of 10 steps of 1 ms; c = 0.1, d = 1.
NUM = Numbers(name="constructed", controller_mode="fxt", period_s=0.01, dt_s=0.001, c=0.1, d=1.0,
              x_t_bounds=(1.0, 1.0, 0.5, 1.0), u_max=25.0, um_max=15.0, duration_s=0.02)
PREM = Premises(mode="fxt", alpha=10.0, mu=2.0, k=0.33, r=0.5, r_bar=2.0, slack_floor=0.0, u_max=25.0,
                period_s=0.01)
N = 10
MS = 1_000_000
Z = (0.2, 0.0, 0.1, 0.0)


def _period(acc: PeriodAccumulator, *, end=(0.25, 0.0, 0.1, 0.0), h0: float = -1e-6, slack=None, u=None,
            qp=None, skip=(), feasible: bool = True, states=None):
    """Feed one period (steps 0..9 and the boundary state 10) and return its record."""
    acc.on_reference(0, 0, (0.0,) * 4, Z, 1.0, feasible, 0)
    for k in range(N):
        x = states[k] if states is not None else (0.2 + 0.005 * k, 0.0, 0.1, 0.0)
        acc.on_state(k, k * MS, *x)
        if k in skip:
            continue
        h = h0 * (1.0 - k / 7.0)  # rising to 0 at step 7 and past it
        acc.on_status(k, k * MS, h, (slack or {}).get(k, 0.0), 0.0, 1.0, (u or {}).get(k, 1.0), (qp or {}).get(k, 0),
                      mode=0, solve_time_s=4e-6)
    return acc.on_state(N, N * MS, *end)


def test_a_period_that_meets_every_premise_and_ends_within_c_is_guaranteed() -> None:
    rec = _period(PeriodAccumulator(NUM, PREM))
    assert rec is not None and rec.i == 1 and rec.boundary_step == N
    assert rec.dist_to_target == pytest.approx(0.05) and rec.within_c
    assert rec.guarantee == "guaranteed" and rec.failed_premise is None and rec.failed_premises == {}
    # V_0 = 1e-6: the comparison system reaches 0 in (mu/alpha) atan(1e-3) = 0.2 ms <= T.
    assert rec.settling_bound_s == pytest.approx(0.2 * math.atan(1e-3))
    assert rec.statuses == N and rec.states == N and rec.rho_max == 0.0


def test_a_period_that_ends_within_c_although_the_qp_relaxed_is_observed_with_the_step() -> None:
    rec = _period(PeriodAccumulator(NUM, PREM), qp={4: 1, 7: 1})
    assert rec.within_c and rec.guarantee == "observed"
    assert (rec.failed_premise, rec.failed_step) == ("qp_solved", 4)
    assert rec.qp_not_solved_steps == 2


def test_a_period_that_ends_outside_c_is_violated_with_the_premise_that_failed_first() -> None:
    # rho = 40/(2 alpha) = 2 is within r_bar at step 3; 60/(2 alpha) = 3 is not, at step 6.
    rec = _period(PeriodAccumulator(NUM, PREM), end=(0.35, 0.0, 0.1, 0.0), slack={3: 40.0, 6: 60.0}, u={8: 25.0})
    assert not rec.within_c and rec.guarantee == "violated"
    assert (rec.failed_premise, rec.failed_step) == ("assumption3", 6)
    assert rec.failed_premises == {"assumption3": 6, "unsaturated": 8}
    assert rec.rho_max == pytest.approx(3.0) and rec.saturated_steps == 1 and rec.slack_active_steps == 2


def test_every_premise_held_yet_the_period_ended_outside_c_is_the_gap_between_samples() -> None:
    rec = _period(PeriodAccumulator(NUM, PREM), end=(0.35, 0.0, 0.1, 0.0))
    assert rec.guarantee == "violated" and rec.failed_premises == {}
    assert (rec.failed_premise, rec.failed_step) == ("sampled_data", N)


@pytest.mark.parametrize(("kw", "premises", "expected"), [
    ({"h0": -0.5}, PREM, ("settling_time", 0)),  # V_0 = 0.5: 0.2 atan(0.707) = 0.12 s > T
    ({"feasible": False}, PREM, ("plan_feasible", 0)),
    ({"skip": (5,)}, PREM, ("status_recorded", 5)),
    ({}, replace(PREM, mode="exponential"), ("fxt_mode", 0)),
    # A floor of 1e-3: the slack at step 2 relaxes by delta eps where |h| < eps, not the paper's delta |h|.
    ({"slack": {2: 1.0}}, replace(PREM, slack_floor=1e-3), ("paper_relaxation", 2)),
    ({"u": {9: -25.0}}, PREM, ("unsaturated", 9)),
])
def test_each_premise_is_named_with_its_step(kw, premises, expected) -> None:
    rec = _period(PeriodAccumulator(NUM, premises), **kw)
    assert (rec.failed_premise, rec.failed_step) == expected
    assert rec.guarantee == "observed"  # each ended within c


def test_premises_failing_at_the_same_step_are_reported_in_the_documented_order() -> None:
    rec = _period(PeriodAccumulator(NUM, PREM), qp={3: 1}, u={3: 25.0}, slack={3: 100.0})
    assert rec.failed_premises == {"qp_solved": 3, "assumption3": 3, "unsaturated": 3}
    assert rec.failed_premise == "qp_solved"
    assert PREMISES.index("qp_solved") < PREMISES.index("assumption3") < PREMISES.index("unsaturated")


def test_a_period_without_a_plan_or_boundary_state_is_violated_and_says_why() -> None:
    acc = PeriodAccumulator(NUM, PREM)
    for k in range(N):
        acc.on_state(k, k * MS, 0.0, 0.0, 0.0, 0.0)
        acc.on_status(k, k * MS, -1e-6, 0.0, 0.0, 0.0, 0.0, 0)
    acc.on_state(N + 1, (N + 1) * MS, 0.0, 0.0, 0.0, 0.0)  # the boundary state is missing
    (rec,) = acc.finish().records
    assert rec.x_end is None and rec.dist_to_target is None and rec.guarantee == "violated"
    assert rec.failed_premise == "plan_feasible"  # no plan for period 1 either


def test_totals_and_periods_of_a_run_outside_the_box() -> None:
    acc = PeriodAccumulator(NUM, PREM)
    states = [(0.2, 0.0, 0.1 if k < 4 else 0.6, 0.0) for k in range(N)]  # theta 0.6 > 0.5 from step 4: out of X_T
    states[6] = (0.2, 0.0, 1.7, 0.0)  # 1.2 from the box > d = 1: out of X
    rec = _period(acc, states=states, end=(0.25, 0.0, 0.1, 0.0))
    acc.on_state(N + 1, (N + 1) * MS, 2.5, 0.0, 0.0, 0.0)  # the next period, unfinished, leaves X_T too
    stats = acc.finish()
    assert rec.time_outside_XT_s == pytest.approx(6e-3) and rec.time_outside_X_s == pytest.approx(1e-3)
    assert rec.max_dist_outside_XT == pytest.approx(1.2) and rec.in_X is False
    assert stats.outside_XT_steps == 7 and stats.outside_X_steps == 2 and stats.left_XT_periods == (1, 2)
    assert stats.last_step == N + 1 and stats.final_state == (2.5, 0.0, 0.0, 0.0)
    json.dumps(stats.to_json(), allow_nan=False)


def test_rejected_states_repeated_plans_and_late_statuses_are_counted() -> None:
    acc = PeriodAccumulator(NUM, PREM)
    acc.on_reference(0, 0, (0.0,) * 4, Z, 1.0, True, 0)
    acc.on_reference(0, 0, (9.0,) * 4, (9.0,) * 4, 1.0, False, 2)  # a second plan for period 0
    for k in range(N + 1):
        acc.on_state(k, k * MS, 0.2, 0.0, 0.1, 0.0)
        if k < N - 1:
            acc.on_status(k, k * MS, 1e-4, 0.0, 0.0, 1.0, 1.0, 0)
    acc.on_state(3, 3 * MS, 0.0, 0.0, 0.0, 0.0)  # an old step
    acc.on_state(N + 1, (N + 1) * MS, math.nan, 0.0, 0.0, 0.0)  # not finite
    acc.on_status(N - 1, (N - 1) * MS, 1e-4, 0.0, 0.0, 1.0, 7.0, 0)  # after its period closed: late
    stats = acc.finish()
    assert stats.rejected_states == 2 and stats.rejected_references == 1 and stats.late_statuses == 1
    (rec,) = stats.records
    assert rec.z_target == Z and rec.statuses == N - 1 and rec.failed_premises == {"status_recorded": N - 1}
    assert stats.statuses == N and stats.max_abs_u == 7.0  # the late one counts in the run's totals


def _random_run(seed: int) -> list[tuple[str, tuple]]:
    """A run of 7.5 periods with plans, states and statuses, some states repeated or not finite,
    and the order disturbed: neighbours swapped, so that statuses come after their period's end."""
    rng = random.Random(seed)
    msgs: list[tuple[str, tuple]] = []
    delayed: list[tuple[str, tuple]] = []
    for k in range(75):
        if k % N == 0:
            z = (rng.uniform(-0.2, 0.2), 0.0, rng.uniform(-0.5, 0.5), 0.0)
            msgs.append(("ref", (k // N, k * MS, (0.0,) * 4, z, 1.0, rng.random() > 0.2, rng.choice((0, 0, 1)))))
        x = [rng.uniform(-1.3, 1.3), rng.uniform(-1, 1), rng.uniform(-0.6, 0.6), rng.uniform(-1, 1)]
        if rng.random() < 0.05:
            x[1] = math.nan
        step = k if rng.random() > 0.05 else max(k - 2, 0)
        if not (k % N == 0 and rng.random() < 0.3):  # now and then a boundary state is missing
            msgs.append(("state", (step, step * MS, *x)))
        msgs += delayed  # a period's last status recorded after the state that ends the period
        delayed = []
        if rng.random() > 0.05:
            status = ("status", (k, k * MS, rng.uniform(-0.01, 0.002), rng.choice((0.0, rng.uniform(0, 60))), 0.0,
                                 1.0, rng.choice((1.0, 25.0, -3.0, 12.0)), rng.choice((0, 0, 0, 1, 5)),
                                 rng.choice((0, 1)), rng.uniform(1e-6, 1e-4)))
            (delayed if k % N == N - 1 and rng.random() < 0.5 else msgs).append(status)
        if rng.random() < 0.1:
            msgs.append(("ref", (k // N, k * MS, (1.0,) * 4, (1.0,) * 4, 0.0, True, 0)))  # a repeat
    for j in range(len(msgs) - 1):
        if rng.random() < 0.25:
            msgs[j], msgs[j + 1] = msgs[j + 1], msgs[j]
    return msgs


def _calls(msgs) -> PeriodAccumulator:
    acc = PeriodAccumulator(NUM, PREM)
    for kind, m in msgs:
        if kind == "ref":
            acc.on_reference(*m)
        elif kind == "state":
            acc.on_state(*m)
        else:
            acc.on_status(*m[:8], mode=m[8], solve_time_s=m[9])
    return acc


def _bulk(msgs, cuts) -> PeriodAccumulator:
    acc = PeriodAccumulator(NUM, PREM)
    for lo, hi in zip((0, *cuts), (*cuts, len(msgs))):
        part = list(enumerate(msgs))[lo:hi]
        s = [(i, m) for i, (k, m) in part if k == "state"]
        t = [(i, m) for i, (k, m) in part if k == "status"]
        r = [(i, m) for i, (k, m) in part if k == "ref"]
        states = tuple(np.array([m[j] for _i, m in s]) for j in range(6)) if s else None
        statuses = tuple(np.array([m[j] for _i, m in t]) for j in (0, 1, 2, 3, 6, 7, 8, 9)) if t else None
        refs = [dict(zip(("period", "t_ns", "z_reset", "z_target", "u_m", "feasible", "status"), m)) for _i, m in r]
        acc.feed_arrays(states=states, statuses=statuses, references=refs,
                        state_order=np.array([i for i, _m in s]) if s else None,
                        status_order=np.array([i for i, _m in t]) if t else None,
                        reference_order=[i for i, _m in r])
    return acc


@pytest.mark.parametrize("seed", range(6))
def test_the_bulk_path_gives_the_calls_records_bit_for_bit(seed: int) -> None:
    msgs = _random_run(seed)
    calls = _calls(msgs).finish()
    assert calls.late_statuses > 0 and calls.rejected_states > 0 and calls.rejected_references > 0
    rng = random.Random(100 + seed)
    for cuts in ((), (len(msgs) // 2,), tuple(sorted(rng.sample(range(1, len(msgs)), 5)))):
        bulk = _bulk(msgs, cuts).finish()
        assert json.dumps(bulk.to_json()) == json.dumps(calls.to_json()), cuts


def test_on_state_returns_each_record_once_and_the_callback_sees_them_all() -> None:
    seen = []
    acc = PeriodAccumulator(NUM, PREM, on_record=seen.append)
    returned = [acc.on_state(k, k * MS, 0.0, 0.0, 0.0, 0.0) for k in range(3 * N + 1)]
    got = [r for r in returned if r is not None]
    assert [r.i for r in got] == [1, 2, 3] == [r.i for r in seen]
    assert [k for k, r in enumerate(returned) if r is not None] == [N, 2 * N, 3 * N]


@pytest.mark.parametrize("rho", [0.0, 0.3, 0.5, 0.9, 0.999999, 1.0, 1.2, 3.0])
@pytest.mark.parametrize("y0", [0.05, 0.3, 0.9, 1.34])
def test_the_settling_integral_is_the_integral(rho: float, y0: float) -> None:
    got = settling_integral(y0, rho)
    small_root = rho - math.sqrt(rho * rho - 1.0) if rho >= 1.0 else math.inf
    if y0 >= small_root:
        assert got == math.inf
        return
    want, _err = quad(lambda y: 1.0 / (y * y - 2.0 * rho * y + 1.0), 0.0, y0, limit=200)
    assert got == pytest.approx(want, rel=1e-6)


def test_the_settling_bound_is_where_the_comparison_system_reaches_zero() -> None:
    alpha, mu, rho, v0 = 4.93, 2.0, 0.7, 0.2
    bound = settling_time_bound(v0, rho, alpha, mu)

    def vdot(_t, v):  # V' = 2 alpha rho V - alpha V^(1+1/mu) - alpha V^(1-1/mu), while V > 0
        w = max(v[0], 0.0)
        return [2 * alpha * rho * w - alpha * w ** (1 + 1 / mu) - alpha * w ** (1 - 1 / mu)]

    hit = lambda _t, v: v[0] - 1e-12  # noqa: E731
    hit.terminal = True
    sol = solve_ivp(vdot, (0, 10), [v0], events=hit, rtol=1e-10, atol=1e-14, max_step=1e-3)
    assert sol.t_events[0][0] == pytest.approx(bound, rel=1e-3)


def test_definition_3s_branches_bound_it_where_they_apply_and_the_k_branch_is_not_global() -> None:
    mu, k, r, alpha = 2.0, 0.33, 0.5, 4.93
    pi_branch = mu * math.pi / (alpha * math.sqrt(1 - r * r))
    k_branch = mu * k / (alpha * (1 - k))
    for rho in (0.0, 0.2, 0.49):
        for y0 in (0.1, 1.0, 10.0, 1e3):
            assert settling_time_bound(y0**mu, rho, alpha, mu) <= pi_branch
    for rho in (0.5, 0.9, 1.0):
        assert settling_time_bound(k**mu, rho, alpha, mu) <= k_branch * (1 + 1e-12)
    # Definition 3 as stated gives the k branch on the whole space for r <= rho < 1: not so.
    wide = settling_time_bound(1.34**mu, 0.9, alpha, mu)
    assert wide == pytest.approx(1.78, abs=0.01) and wide > 8 * k_branch  # 1.78 s, not 0.2 s
