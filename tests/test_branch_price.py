"""Branch-and-price against independent truths: the exact subset DP (values, bounds, status) and
brute-force enumeration of routes (the labelling's least reduced cost)."""
from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from helpers import random_scenario
from mtsp_mav.adapters.planning import solve
from mtsp_mav.adapters.stop_rules import MaxRuntime
from mtsp_mav.core.evaluate import orders_value, route_times
from mtsp_mav.core.planners import SolveParams
from mtsp_mav.core.planners.branch_price import solve_branch_price
from mtsp_mav.core.planners.exact import solve_exact
from mtsp_mav.core.planners.pricing import PricingSpec, price
from mtsp_mav.core.problem import problem_from_scenario

LIMIT = 600.0   # generous: these instances take well under a second; the limit is never what a test checks


def _instances(seed: int, count: int, n_max: int = 10):
    rng = np.random.default_rng(seed)
    for i in range(count):
        n = int(rng.integers(1, n_max + 1))
        k = int(rng.integers(1, 4))
        objective = ("makespan", "total")[i % 2]
        use_all = bool(rng.random() < 0.2) and n >= k
        s = random_scenario(rng, n, k, objective=objective, mixed=bool(rng.random() < 0.6), use_all=use_all)
        yield problem_from_scenario(s)


def _check_against_dp(problem, plan):
    opt = solve_exact(problem).value
    assert plan.lower_bound <= opt * (1 + 1e-9)
    assert plan.status == "optimal"
    assert math.isclose(plan.value, opt, rel_tol=1e-6)
    assert math.isclose(plan.value, orders_value(problem, [list(map(problem.target_ids.index, o))
                                                          for o in plan.orders.values()]), rel_tol=1e-12)


@pytest.mark.parametrize("seed", range(4))
def test_optimal_value_matches_dp_with_heuristic_start(seed):
    for problem in _instances(seed, 12):
        _check_against_dp(problem, solve_branch_price(problem, MaxRuntime(LIMIT)))


def _poor_start(problem):
    """Every target on the last vehicle in index order: the tree, not the start, must find the optimum."""
    return [[] for _ in range(problem.k - 1)] + [list(range(problem.n))]


@pytest.mark.parametrize("seed", range(4))
def test_optimal_value_matches_dp_from_a_poor_start(seed):
    for problem in _instances(100 + seed, 10, n_max=9):
        if problem.use_all_vehicles:
            continue
        plan = solve_branch_price(problem, MaxRuntime(LIMIT), warm_start=_poor_start(problem), heuristic=False)
        _check_against_dp(problem, plan)


def test_bound_stays_below_the_optimum_when_stopped_early():
    for problem in _instances(7, 8):
        plan = solve_branch_price(problem, MaxRuntime(0.0))
        assert plan.lower_bound <= solve_exact(problem).value * (1 + 1e-9)
        assert plan.status in ("optimal", "feasible")


def _brute_min_rc(problem, spec, pi, mu):
    best = math.inf
    for L in range(1, problem.n + 1):
        for perm in itertools.permutations(range(problem.n), L):
            ret = route_times(problem, spec.k, perm)[1]
            if ret <= spec.cap:
                best = min(best, spec.weight * (ret - spec.idle) - sum(pi[j] for j in perm) - mu)
    return best


@pytest.mark.parametrize("weight", [0.0, 1.0])
def test_exact_pricing_finds_the_least_reduced_cost(weight):
    rng = np.random.default_rng(11)
    for _ in range(6):
        n = int(rng.integers(1, 6))
        problem = problem_from_scenario(random_scenario(rng, n, 1))
        k = 0
        idle = route_times(problem, k, [])[1]
        full = route_times(problem, k, list(range(n)))[1]
        cap = float(rng.uniform(idle, full + 20))
        elementary = np.full(n, (1 << n) - 1, dtype=np.int64)   # ng = everything: elementary routes only
        spec = PricingSpec(k, idle, weight, cap, ~np.eye(n + 1, dtype=bool), elementary)
        pi = rng.uniform(-5, 60, n)
        mu = float(rng.uniform(-30, 0))
        cols, least = price(problem, spec, pi, mu)
        truth = _brute_min_rc(problem, spec, pi, mu)
        assert math.isclose(least, truth, rel_tol=1e-9, abs_tol=1e-9)
        for c in cols:
            ret = route_times(problem, k, c.order)[1]
            assert math.isclose(c.ret, ret, rel_tol=1e-12)
            assert math.isclose(c.rc, weight * (ret - idle) - pi[list(c.order)].sum() - mu, rel_tol=1e-9, abs_tol=1e-9)


def test_use_all_vehicles_with_too_few_targets_is_refused():
    rng = np.random.default_rng(3)
    problem = problem_from_scenario(random_scenario(rng, 2, 3, use_all=True))
    with pytest.raises(ValueError, match="use_all_vehicles"):
        solve_branch_price(problem, MaxRuntime(1.0))


def test_bnp_is_a_method_and_auto_names_it():
    rng = np.random.default_rng(5)
    problem = problem_from_scenario(random_scenario(rng, 6, 2, objective="total"))
    plan = solve(problem, SolveParams(method="bnp", time_limit_s=LIMIT))
    assert plan.method == "bnp"
    assert math.isclose(plan.value, solve_exact(problem).value, rel_tol=1e-6)


@pytest.mark.parametrize("objective", ["makespan", "total"])
def test_with_no_fly_zones_optimal_only_where_fifo_holds(objective):
    """With zones, bnp certifies only where FIFO is shown (zones_fifo), and then at the DP's optimum
    (the DP's own certificate with zones is checked against brute force in test_fuzz_certificates)."""
    from test_zones_exact import zone_scenario
    from mtsp_mav.core.planners.branch_price import zones_fifo
    for seed in range(2):
        problem = problem_from_scenario(zone_scenario(seed, 5, 2, objective))
        plan = solve_branch_price(problem, MaxRuntime(LIMIT))
        dp = solve_exact(problem)
        truth = dp.value
        assert plan.lower_bound <= truth * (1 + 1e-9)
        assert plan.value >= truth * (1 - 1e-9)
        if zones_fifo(problem, plan.value):
            assert dp.status == "optimal"
            assert plan.status == "optimal" and math.isclose(plan.value, truth, rel_tol=1e-6)
        else:
            assert plan.status == "feasible"
        orders = [list(map(problem.target_ids.index, plan.orders[v])) for v in problem.vehicle_ids]
        assert math.isclose(plan.value, orders_value(problem, orders), rel_tol=1e-12)


def test_ng_growth_forbids_the_cycle_and_keeps_elementary_routes():
    from mtsp_mav.core.planners.pricing import augment_ng, ng_feasible
    n = 6
    ng = np.array([1 << j for j in range(n)], dtype=np.int64)   # remember only the target itself
    cycle = (0, 1, 2, 0, 3)
    assert ng_feasible(cycle, ng)
    assert augment_ng(ng, cycle, limit=n)
    assert not ng_feasible(cycle, ng)
    assert all(ng_feasible(perm, ng) for perm in itertools.permutations(range(n), 4))
    assert not augment_ng(ng, cycle, limit=n)   # nothing left to add
