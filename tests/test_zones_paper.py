"""Paper mode with section III (vertex nodes, blocked leave-time windows): no route crosses a zone."""
from __future__ import annotations

import math

import pytest

from mtsp_mav.adapters.planning import solve
from mtsp_mav.adapters.stop_rules import MaxRuntime
from mtsp_mav.core.planners import SolveParams
from mtsp_mav.core.planners.exact import solve_exact
from mtsp_mav.core.planners.paper_zones import solve_paper_zones
from mtsp_mav.core.problem import problem_from_scenario
from mtsp_mav.adapters.files import load_scenario

from test_zones_exact import _check_paths, zone_scenario


@pytest.mark.parametrize("seed,n,k", [(0, 3, 1), (1, 3, 2), (3, 4, 2), (5, 2, 2), (7, 4, 1)])
def test_paper_section_iii_routes_never_cross_a_zone(seed, n, k):
    s = zone_scenario(200 + seed, n, k, "makespan" if seed % 2 else "total", avoid_targets=False)
    problem = problem_from_scenario(s)
    plan = solve_paper_zones(problem, MaxRuntime(10.0))
    assert plan.method == "paper"
    assert sorted(t for o in plan.orders.values() for t in o) == sorted(t.id for t in s.targets)
    stats = plan.extra["section_iii"]
    assert stats["vertices"] == len(problem.zones.corners_xy)
    assert "model_value" in plan.extra
    _check_paths(problem, plan, s)
    # the exact value of its routes is never better than the certified optimum
    assert plan.value >= solve_exact(problem).value * (1 - 1e-9)


def test_paper_method_via_solve_never_crosses():
    s = load_scenario("configs/obstacle_paper_triangle.yaml")
    problem = problem_from_scenario(s)
    plan = solve(problem, SolveParams(method="paper", time_limit_s=10.0))
    _check_paths(problem, plan, s)
    sec3 = solve_paper_zones(problem, MaxRuntime(10.0))
    _check_paths(problem, sec3, s)
    assert math.isfinite(sec3.extra["model_value"])
    assert sec3.extra["section_iii"]["blocked_windows"] > 0
