"""Stop rules (core/stop.py, adapters/stop_rules.py): what they count, and planners stopped by a rule
on a clock that steps at every read, so where they stop is the same on any machine. The truths
are the rules' arithmetic and the exact DP's optimum."""
from __future__ import annotations

import math

import numpy as np
import pytest

from helpers import random_scenario
from mtsp_mav.adapters.planning import solve
from mtsp_mav.adapters.stop_rules import MaxRuntime, StepClock
from mtsp_mav.core import planners
from mtsp_mav.core.evaluate import orders_value
from mtsp_mav.core.planners import SolveParams
from mtsp_mav.core.planners.branch_price import solve_branch_price
from mtsp_mav.core.planners.exact import solve_exact
from mtsp_mav.core.planners.heuristic import solve_heuristic
from mtsp_mav.core.problem import problem_from_scenario
from mtsp_mav.core.stop import NO_LIMIT


def test_max_runtime_counts_from_when_it_is_made_on_its_clock():
    rule = MaxRuntime(2.0, StepClock(0.5))   # reads 0.5: its limit ends at 2.5
    assert (rule.limit_s, rule.remaining_s(), rule.elapsed_s()) == (2.0, 1.5, 1.0)   # reads 1.0, then 1.5
    part = rule.sub(1.0)                     # reads 2.0: ends at 3.0, not bounded by the rule's 2.5
    assert part.limit_s == 1.0 and part.remaining_s() == 0.5                        # reads 2.5
    assert rule.remaining_s() == -0.5 and part.remaining_s() == -0.5                # reads 3.0, then 3.5


def test_a_rule_of_n_steps_lets_n_reads_pass():
    rule = MaxRuntime(3, StepClock())
    assert [rule.remaining_s() >= 0 for _ in range(5)] == [True, True, True, False, False]


def test_max_runtime_without_a_limit_still_measures():
    clock = StepClock()
    rule = MaxRuntime(math.inf, clock)
    assert rule.remaining_s() == math.inf and rule.elapsed_s() == 2.0


def test_no_limit_never_stops_and_cannot_time_a_part():
    assert NO_LIMIT.remaining_s() == math.inf and NO_LIMIT.elapsed_s() == 0.0
    assert NO_LIMIT.sub(math.inf) is NO_LIMIT
    with pytest.raises(ValueError, match="needs a clock"):
        NO_LIMIT.sub(2.0)


def _small(objective: str):
    return problem_from_scenario(random_scenario(np.random.default_rng(3), 9, 3, objective=objective))


def _orders(problem, plan) -> list[list[int]]:
    return [[problem.target_ids.index(t) for t in plan.orders.get(v, [])] for v in problem.vehicle_ids]


def _check_valid(problem, plan, optimum: float) -> None:
    """Every target caught once, the value the evaluator's, the bound below the optimum below the value."""
    orders = _orders(problem, plan)
    assert sorted(j for o in orders for j in o) == list(range(problem.n))
    assert math.isclose(plan.value, orders_value(problem, orders), rel_tol=1e-12)
    assert plan.lower_bound <= optimum * (1 + 1e-9) <= plan.value * (1 + 2e-9)


@pytest.mark.parametrize("objective", ["makespan", "total"])
@pytest.mark.parametrize("steps", [5, 40, 160])
def test_bnp_stopped_by_steps_returns_a_feasible_plan_and_a_valid_bound(objective, steps):
    """Stopped in the warm start, in the root's column generation or in the tree (makespan): always
    a complete plan and a bound that holds, and the same ones on a second run."""
    problem = _small(objective)
    optimum = solve_exact(problem).value
    plan = solve_branch_price(problem, MaxRuntime(steps, StepClock()))
    assert plan.extra["stopped"] == "time limit" and plan.status == "feasible"
    _check_valid(problem, plan, optimum)
    again = solve_branch_price(problem, MaxRuntime(steps, StepClock()))
    assert (again.orders, again.lower_bound, again.extra) == (plan.orders, plan.lower_bound, plan.extra)


@pytest.mark.parametrize("objective", ["makespan", "total"])
def test_bnp_given_enough_steps_proves_the_optimum(objective):
    problem = _small(objective)
    plan = solve_branch_price(problem, MaxRuntime(10_000, StepClock()))
    assert plan.status == "optimal" and "stopped" not in plan.extra
    assert math.isclose(plan.value, solve_exact(problem).value, rel_tol=1e-6)


@pytest.mark.parametrize("steps", [3, 30, 300])
def test_the_heuristic_stopped_by_steps_is_feasible_and_repeatable(steps):
    problem = _small("makespan")
    optimum = solve_exact(problem).value
    plan = solve_heuristic(problem, MaxRuntime(steps, StepClock()), seed=1)
    _check_valid(problem, plan, optimum)
    again = solve_heuristic(problem, MaxRuntime(steps, StepClock()), seed=1)
    assert (again.orders, again.extra) == (plan.orders, plan.extra)


def test_solve_plans_under_the_given_rule():
    """The shell's solve keeps a rule it is given: solve_seconds is that rule's count of steps."""
    clock = StepClock()
    plan = solve(_small("total"), SolveParams(method="heuristic", time_limit_s=1e-9, stop=MaxRuntime(50, clock)))
    assert plan.solve_seconds == clock.now_s - 1.0     # its last read, counted from its first


def test_the_core_solve_needs_a_rule():
    with pytest.raises(TypeError, match="reads no clock"):
        planners.solve(_small("total"), SolveParams(method="exact"))
