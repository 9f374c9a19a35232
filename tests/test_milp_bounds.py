"""DP-based makespan bounds (planners/bounds.py) against the exact DP: never above the optimum, tight."""
import math

import numpy as np
import pytest

from mtsp_mav.adapters.planning import solve
from mtsp_mav.adapters.stop_rules import MaxRuntime, StepClock
from mtsp_mav.core.evaluate import orders_value
from mtsp_mav.core.planners import SolveParams
from mtsp_mav.core.planners.bounds import dp_makespan_bound, makespan_cover_bound, pruned_table
from mtsp_mav.core.planners.exact import solve_exact, vehicle_table
from mtsp_mav.core.planners.milp import solve_milp
from mtsp_mav.core.problem import problem_from_scenario

from helpers import random_scenario

# (seed, n, K, mixed, use_all, slack on the incumbent)
CASES = [(s, 1 + s % 9, 1 + s % 3, s % 2 == 0, s % 5 == 0 and 1 + s % 9 >= 1 + s % 3, 0.3 * (s % 4))
         for s in range(36)]


def _problem(seed, n, k, objective="makespan", mixed=True, use_all=False, ratio=(0.2, 0.6)):
    rng = np.random.default_rng(seed)
    return problem_from_scenario(random_scenario(rng, n, k, objective=objective, mixed=mixed,
                                                 speed_ratio=ratio, use_all=use_all))


@pytest.mark.parametrize("seed,n,k,mixed,use_all,slack", CASES)
def test_dp_makespan_bound_is_valid_tight_and_its_plan_reaches_it(seed, n, k, mixed, use_all, slack):
    p = _problem(seed, n, k, mixed=mixed, use_all=use_all)
    truth = solve_exact(p).value
    bound, orders = dp_makespan_bound(p, truth * (1 + slack))
    assert bound <= truth * (1 + 1e-12)
    assert bound >= truth * (1 - 1e-8)
    if orders is not None:
        assert math.isclose(orders_value(p, orders), truth, rel_tol=1e-9)
    else:
        assert use_all   # recovery may only fail when every vehicle must fly


@pytest.mark.parametrize("seed", range(6))
def test_pruned_table_is_exact_up_to_the_incumbent_and_never_below_the_truth_beyond(seed):
    p = _problem(400 + seed, 8, 2, mixed=True)
    full = vehicle_table(p, seed % 2).best_return
    upper = float(np.quantile(full, 0.4))
    pr = pruned_table(p, seed % 2, upper).best_return
    inside = full <= upper
    assert np.allclose(pr[inside], full[inside], rtol=1e-12)
    assert np.all(pr[~inside] >= full[~inside] * (1 - 1e-12))


@pytest.mark.parametrize("seed", range(4))
def test_cover_bound_with_unpruned_tables_is_the_exact_makespan(seed):
    p = _problem(500 + seed, 7, 3, mixed=seed % 2 == 0)
    truth = solve_exact(p).value
    tables = [vehicle_table(p, k) for k in range(p.k)]
    bound, orders = makespan_cover_bound(p, tables, np.inf)
    assert truth * (1 - 1e-8) <= bound <= truth
    assert math.isclose(orders_value(p, orders), truth, rel_tol=1e-9)


def test_dp_bound_is_for_makespan_only_and_respects_the_deadline():
    assert dp_makespan_bound(_problem(1, 5, 2, objective="total"), 1e9) is None
    from mtsp_mav.core.planners.bounds import dp_bound
    assert dp_bound(_problem(3, 5, 2, objective="total"), 1e9, stop=MaxRuntime(0.0, StepClock())) is None
    assert dp_makespan_bound(_problem(2, 9, 2), 1e9, stop=MaxRuntime(0.0, StepClock())) is None


@pytest.mark.parametrize("seed", range(4))
def test_milp_with_the_dp_bound_is_optimal_for_both_objectives(seed):
    for objective in ("makespan", "total"):
        p = _problem(600 + seed, 5 + seed, 1 + seed % 3, objective=objective, mixed=seed % 2 == 1)
        truth = solve_exact(p).value
        plan = solve_milp(p, MaxRuntime(30))
        assert plan.status == "optimal" and math.isclose(plan.value, truth, rel_tol=1e-6)
        assert plan.lower_bound <= truth * (1 + 1e-9)
        if objective == "makespan":
            assert plan.extra["rounds"] == 0 or "dp_bound" not in plan.extra


def test_milp_at_16_targets_is_proven_optimal_by_the_dp_bound():
    p = _problem(700, 16, 3, mixed=False, ratio=(0.2, 0.4))
    plan = solve(p, SolveParams(method="milp", time_limit_s=30))
    assert plan.method == "milp" and plan.status == "optimal"
    assert plan.lower_bound <= plan.value


def test_with_no_fly_zones_the_dp_bound_stays_valid():
    from helpers import random_scenario_dict
    from mtsp_mav.core.scenario import scenario_from_dict
    d = random_scenario_dict(np.random.default_rng(3), 6, 2, mixed=False, speed_ratio=(0.1, 0.3))
    d["obstacles"] = [{"id": "z1", "polygon": [[20, 20], [80, 20], [80, 80], [20, 80]]},
                      {"id": "z2", "polygon": [[-90, -60], [-30, -60], [-30, -10], [-90, -10]]}]
    p = problem_from_scenario(scenario_from_dict(d))
    truth = solve_exact(p).value
    bound, orders = dp_makespan_bound(p, truth * 1.2)
    assert truth * (1 - 1e-8) <= bound <= truth * (1 + 1e-12)
    assert math.isclose(orders_value(p, orders), truth, rel_tol=1e-9)


@pytest.mark.parametrize("seed", range(0, 30, 2))
def test_dp_total_bound_is_valid_and_tight_and_the_lagrangian_never_exceeds_the_optimum(seed):
    from mtsp_mav.core.planners.bounds import dp_bound, lagrangian_total_bound
    n, k = 1 + seed % 9, 1 + seed % 3
    p = _problem(800 + seed, n, k, objective="total", mixed=seed % 4 == 0, use_all=seed % 5 == 0 and n >= k)
    truth = solve_exact(p).value
    bound, orders = dp_bound(p, truth * (1 + 0.3 * (seed % 3)))
    assert truth * (1 - 1e-8) <= bound <= truth * (1 + 1e-12)
    if orders is not None:
        assert math.isclose(orders_value(p, orders), truth, rel_tol=1e-9)
    lag = lagrangian_total_bound(p, [vehicle_table(p, v) for v in range(k)], truth * 1.1)
    assert lag <= truth * (1 + 1e-12)
