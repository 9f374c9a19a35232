"""The heuristic: within 3% of the DP optimum on small cases, deterministic, fast on big ones."""
import math
import time

import numpy as np
import pytest

from mtsp_mav.adapters.planning import solve
from mtsp_mav.adapters.stop_rules import MaxRuntime
from mtsp_mav.core.evaluate import orders_value
from mtsp_mav.core.planners import SolveParams
from mtsp_mav.core.planners.exact import solve_exact
from mtsp_mav.core.planners.heuristic import Evaluator, solve_heuristic
from mtsp_mav.core.problem import problem_from_scenario
from mtsp_mav.core.evaluate import route_times

from helpers import random_scenario


def _p(seed, n, k, objective="makespan", mixed=True, **kw):
    return problem_from_scenario(random_scenario(np.random.default_rng(seed), n, k, objective=objective,
                                                 mixed=mixed, speed_ratio=(0.2, 0.4), **kw))


@pytest.mark.parametrize("seed", range(24))
def test_heuristic_is_within_3_percent_of_optimal(seed):
    n, k = 2 + seed % 7, 1 + seed % 3
    p = _p(seed, n, k, "makespan" if seed % 2 else "total", mixed=seed % 3 != 0, use_all=(seed % 5 == 0 and n >= k))
    truth = solve_exact(p).value
    plan = solve_heuristic(p, MaxRuntime(10), max_iterations=60)
    assert plan.value >= truth * (1 - 1e-9)
    assert plan.value <= truth * 1.03
    assert plan.lower_bound <= truth * (1 + 1e-9)
    if p.use_all_vehicles:
        assert all(plan.orders.values())


def test_batched_evaluation_matches_the_evaluator():
    p = _p(3, 9, 2)
    ev = Evaluator(p)
    rng = np.random.default_rng(0)
    route = [int(j) for j in rng.permutation(9)[:6]]
    cands = np.array([j for j in range(9) if j not in route])
    ins = ev.insert_returns(1, route, cands)
    for a, c in enumerate(cands):
        for q in range(len(route) + 1):
            assert math.isclose(ins[a, q], route_times(p, 1, route[:q] + [int(c)] + route[q:])[1], rel_tol=1e-12)
    rem = ev.remove_returns(1, route)
    for q in range(len(route)):
        assert math.isclose(rem[q], route_times(p, 1, route[:q] + route[q + 1:])[1], rel_tol=1e-12)
    batch = np.array([route, route[::-1]])
    assert np.allclose(ev.batch(1, batch), [route_times(p, 1, route)[1], route_times(p, 1, route[::-1])[1]])


def test_deterministic_for_a_seed():
    p = _p(5, 30, 4)
    a = solve_heuristic(p, MaxRuntime(60), seed=3, max_iterations=15)
    b = solve_heuristic(p, MaxRuntime(60), seed=3, max_iterations=15)
    assert a.orders == b.orders and a.value == b.value
    assert a.extra["iterations"] == 15


def test_large_fleet_gives_a_valid_plan_within_the_time_limit():
    p = _p(6, 120, 6, mixed=False)
    t0 = time.perf_counter()
    plan = solve(p, SolveParams(method="heuristic", time_limit_s=3))
    assert time.perf_counter() - t0 < 6
    assert sorted(t for o in plan.orders.values() for t in o) == sorted(p.target_ids)
    assert math.isclose(plan.value, orders_value(p, [[p.target_ids.index(t) for t in o]
                                                     for o in plan.orders.values()]))
    assert plan.status == "feasible" and plan.lower_bound <= plan.value


def test_progress_reports_improvements():
    seen = []
    p = _p(8, 20, 3)
    solve(p, SolveParams(method="heuristic", time_limit_s=1, progress=lambda *a: seen.append(a)))
    assert seen and all(s == "heuristic" for s, _, _ in seen)
    vals = [v for _, v, _ in seen]
    assert vals == sorted(vals, reverse=True)
