"""The exact planner against brute force, and the paper's Table 1 cases."""
import math

import numpy as np
import pytest

from mtsp_mav.core.evaluate import route_times
from mtsp_mav.core.planners.exact import solve_exact
from mtsp_mav.core.problem import problem_from_scenario
from mtsp_mav.adapters.files import load_scenario

from helpers import brute_force, brute_force_least_sum_at_makespan, random_scenario

CASES = [(seed, n, k, obj) for seed in range(50) for (n, k, obj) in
         [(1 + seed % 6, 1 + seed % 3, "makespan"), (1 + (seed + 3) % 6, 1 + (seed + 1) % 3, "total"),
          (6, 1 + seed % 3, "makespan" if seed % 2 else "total"), (2 + seed % 5, 3, "makespan")]]


@pytest.mark.parametrize("seed,n,k,objective", CASES)
def test_exact_matches_brute_force(seed, n, k, objective):
    rng = np.random.default_rng(1000 + seed)
    s = random_scenario(rng, n, k, objective=objective, mixed=seed % 4 != 0, use_all=(seed % 7 == 0 and n >= k))
    plan = solve_exact(problem_from_scenario(s))
    truth, orders = brute_force(s)
    assert plan.status == "optimal"
    assert math.isclose(plan.value, truth, rel_tol=1e-9), (plan.orders, orders)
    assert plan.lower_bound == plan.value
    # every target is visited exactly once across the routes
    assert sorted(t for o in plan.orders.values() for t in o) == sorted(t.id for t in s.targets)
    if s.planner.use_all_vehicles:
        assert all(plan.orders[v.id] for v in s.vehicles)


@pytest.mark.parametrize("seed", range(40))
def test_makespan_plan_has_the_least_sum_of_returns_among_the_optimal_ones(seed):
    """The makespan fixes only the longest route; among the splits that reach it the plan takes the
    one whose return times sum least (what the heuristic compares second), so a re-plan does not move
    targets between vehicles whose routes the makespan leaves free."""
    rng = np.random.default_rng(5000 + seed)
    n, k = 2 + seed % 5, 2 + seed % 2
    s = random_scenario(rng, n, k, objective="makespan", mixed=seed % 3 != 0, use_all=(seed % 5 == 0 and n >= k))
    plan = solve_exact(problem_from_scenario(s))
    makespan, least_sum = brute_force_least_sum_at_makespan(s)
    assert math.isclose(plan.value, makespan, rel_tol=1e-9)
    assert math.isclose(sum(r.return_time_s for r in plan.routes), least_sum, rel_tol=1e-9), plan.orders


def test_unused_vehicle_returns_at_start_time_plus_travel_home():
    rng = np.random.default_rng(3)
    s = random_scenario(rng, 1, 3, objective="makespan", mixed=True)
    plan = solve_exact(problem_from_scenario(s))
    for r, v in zip(plan.routes, s.vehicles):
        if not r.visits:
            hx, hy = v.home_point
            expect = v.start_time_s + math.hypot(hx - v.start[0], hy - v.start[1]) / v.speed_mps
            assert math.isclose(r.return_time_s, expect, rel_tol=1e-12, abs_tol=1e-12)


def test_paper_single_uav_route():
    s = load_scenario("configs/paper_single_uav.yaml")
    plan = solve_exact(problem_from_scenario(s))
    assert plan.orders == {"uav1": ["B", "C", "A"]}
    # the paper's linearised model reports 23.375; exact is within 1 % of it, and brute force agrees
    assert abs(plan.value - 23.375) / plan.value < 0.01
    assert math.isclose(plan.value, brute_force(s)[0], rel_tol=1e-12)


def test_paper_two_uav_route():
    s = load_scenario("configs/paper_two_uav.yaml")
    plan = solve_exact(problem_from_scenario(s))
    routes = sorted(tuple(o) for o in plan.orders.values())
    assert routes == [("B",), ("C", "A")]
    assert abs(plan.value - 13.527) / plan.value < 0.01
    assert math.isclose(plan.value, brute_force(s)[0], rel_tol=1e-12)


def test_plan_path_goes_through_catches_at_speed():
    """Each path leg is flown at exactly the vehicle's speed, from start to home."""
    rng = np.random.default_rng(11)
    s = random_scenario(rng, 5, 2)
    problem = problem_from_scenario(s)
    plan = solve_exact(problem)
    for r, v in zip(plan.routes, s.vehicles):
        assert r.path[0] == (v.start[0], v.start[1], v.start_time_s)
        assert r.path[-1][:2] == tuple(v.home_point)
        for a, b in zip(r.path, r.path[1:]):
            leg = math.hypot(b[0] - a[0], b[1] - a[1])
            assert math.isclose(leg, v.speed_mps * (b[2] - a[2]), rel_tol=1e-9, abs_tol=1e-9)
        for visit in r.visits:
            target = s.target(visit.target)
            assert np.allclose(target.at(visit.time_s), visit.position, rtol=0, atol=1e-9)
        times, _ = route_times(problem, s.vehicles.index(v), [problem.target_ids.index(x.target) for x in r.visits])
        assert times == [x.time_s for x in r.visits]


def test_twelve_targets_three_vehicles_runs():
    rng = np.random.default_rng(5)
    plan = solve_exact(problem_from_scenario(random_scenario(rng, 12, 3)))
    assert plan.status == "optimal"
    assert len([t for o in plan.orders.values() for t in o]) == 12
