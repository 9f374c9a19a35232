"""Issue 17: `--time-limit` is honoured by every phase of the heuristic, construction included.

The stop rule runs on a clock that moves one second at every read (`StepClock`), so the tests are
exact and do not depend on the machine: no search step may start once a read has shown the limit
passed, and a problem whose first plan cannot be built in time is an error that says so.
"""
from __future__ import annotations

import numpy as np
import pytest

from mtsp_mav.adapters.stop_rules import MaxRuntime, StepClock
from mtsp_mav.core.evaluate import orders_value
from mtsp_mav.core.planners import PlannerError, SolveParams, solve
from mtsp_mav.core.planners.heuristic import ConstructionTimeout, Heuristic
from mtsp_mav.core.problem import problem_from_scenario
from mtsp_mav.core.stop import NO_LIMIT

from helpers import random_scenario

SEARCH_STEPS = ("batch", "batch_from", "insert_returns", "remove_returns")


def _watched(problem, clock: StepClock, deadline: float) -> tuple[Heuristic, list[float]]:
    """A heuristic whose search steps record the clock's last reading when they start."""
    h = Heuristic(problem, seed=3)
    late: list[float] = []
    for name in SEARCH_STEPS:
        step = getattr(h.ev, name)

        def watched(*a, _step=step, **kw):
            if clock.now_s > deadline:
                late.append(clock.now_s)
            return _step(*a, **kw)
        setattr(h.ev, name, watched)
    return h, late


@pytest.mark.parametrize("limit", [40.0, 80.0, 200.0, 1000.0])
def test_no_search_step_starts_after_the_time_limit(limit):
    """Each limit stops a different phase: construction done, then local search or LNS cut short."""
    problem = problem_from_scenario(random_scenario(np.random.default_rng(5), 30, 3))
    clock = StepClock()
    h, late = _watched(problem, clock, 1.0 + limit)    # the rule reads 1.0 when it is made
    orders, stats = h.run(MaxRuntime(limit, clock))
    assert late == []
    assert sorted(j for r in orders for j in r) == list(range(problem.n))
    assert orders_value(problem, orders) <= stats["construction_value"] + 1e-9


def test_a_plan_too_large_to_construct_in_time_is_an_error():
    problem = problem_from_scenario(random_scenario(np.random.default_rng(6), 1000, 2))
    clock = StepClock()
    h, late = _watched(problem, clock, 1.0 + 10.0)
    with pytest.raises(ConstructionTimeout, match=r"1000 targets are too many to construct a first plan within the "
                                                  r"time limit of 10 s \(\d+ placed by twice the limit\)"):
        h.run(MaxRuntime(10.0, clock))
    assert late == []
    assert clock.now_s <= 1.0 + 2 * 10.0 + 1.0        # gave up at the first read past twice the limit


def test_regret_insertion_cut_short_is_completed_by_appending():
    """Out of time mid-construction but within twice the limit: a complete plan, not an error."""
    problem = problem_from_scenario(random_scenario(np.random.default_rng(6), 12, 2))
    clock = StepClock()
    h, late = _watched(problem, clock, 1.0 + 8.0)
    orders, _ = h.run(MaxRuntime(8.0, clock))
    assert late == []
    assert sorted(j for r in orders for j in r) == list(range(problem.n))


def test_construction_timeout_reaches_the_cli_as_a_planner_error():
    problem = problem_from_scenario(random_scenario(np.random.default_rng(7), 1000, 2))
    with pytest.raises(PlannerError, match="too many to construct"):
        solve(problem, SolveParams(method="heuristic", stop=MaxRuntime(3.0, StepClock())))


def test_a_small_plan_is_completed_however_late_the_clock_reads():
    """Appending asks the rule once per APPEND_CHUNK targets: below that, a slow machine (here a
    clock that jumps an hour per read) still gets its plan, never a spurious timeout."""
    from mtsp_mav.core.planners.heuristic import APPEND_CHUNK
    problem = problem_from_scenario(random_scenario(np.random.default_rng(6), APPEND_CHUNK, 3))
    orders, _ = Heuristic(problem, seed=3).run(MaxRuntime(0.05, StepClock(3600.0)))
    assert sorted(j for r in orders for j in r) == list(range(problem.n))


def test_warm_starts_for_other_methods_always_complete_construction():
    """heuristic_orders (the MILP's and paper mode's warm start) is not strict: those callers bound
    their own time, and a missing warm start would fail them."""
    problem = problem_from_scenario(random_scenario(np.random.default_rng(6), 40, 2))
    orders, _ = Heuristic(problem, seed=3).run(MaxRuntime(10.0, StepClock()), strict=False)
    assert sorted(j for r in orders for j in r) == list(range(problem.n))


def test_appending_times_routes_as_the_evaluator_does():
    """The O(1) append keeps the same states a full re-timing of the route gives."""
    from mtsp_mav.core.planners.heuristic import _State
    problem = problem_from_scenario(random_scenario(np.random.default_rng(8), 9, 3))
    h = Heuristic(problem)
    S = _State(h.ev, [[0], [], [1]])
    assert h.append_rest(S, NO_LIMIT)
    assert sorted(j for r in S.routes for j in r) == list(range(problem.n))
    for k, route in enumerate(S.routes):
        again = h.ev.states(k, route)
        assert all(np.allclose(a, b, rtol=1e-12, atol=1e-9) for a, b in zip(S.st[k], again))
        assert S.ret[k] == pytest.approx(float(h.ev.home(k, *(a[-1] for a in again))), rel=1e-12)
