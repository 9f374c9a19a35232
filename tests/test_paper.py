"""The paper-faithful mode: routes exact-timed, never better than the optimum, hookable."""
import math

import numpy as np
import pytest

from mtsp_mav.adapters.planning import solve
from mtsp_mav.adapters.stop_rules import MaxRuntime
from mtsp_mav.core.planners import SolveParams
from mtsp_mav.core.planners.exact import solve_exact
from mtsp_mav.core.planners.paper import breakpoints_for, build_paper_model, solve_paper
from mtsp_mav.core.problem import problem_from_scenario
from mtsp_mav.adapters.files import load_scenario

from helpers import random_scenario


@pytest.mark.parametrize("seed,n,k,objective", [(s, 2 + s % 7, 1 + s % 3, "makespan" if s % 2 else "total")
                                                for s in range(8)])
def test_paper_routes_are_feasible_and_never_below_the_optimum(seed, n, k, objective):
    p = problem_from_scenario(random_scenario(np.random.default_rng(seed), n, k, objective=objective,
                                              mixed=seed % 3 == 0, speed_ratio=(0.2, 0.4)))
    truth = solve_exact(p).value
    plan = solve(p, SolveParams(method="paper", time_limit_s=30))
    assert plan.method == "paper"
    assert sorted(t for o in plan.orders.values() for t in o) == sorted(p.target_ids)
    assert plan.value >= truth * (1 - 1e-9)
    assert plan.lower_bound <= truth * (1 + 1e-9)
    assert "model_value" in plan.extra


def test_paper_two_uav_case_matches_the_paper_routes():
    s = load_scenario("configs/paper_two_uav.yaml")
    plan = solve(problem_from_scenario(s), SolveParams(method="paper"))
    assert sorted(plan.orders.values()) == sorted([["C", "A"], ["B"]])
    assert abs(plan.extra["model_value"] - 13.527) < 0.5   # the paper's linearised optimum


def test_breakpoints_are_non_uniform_and_dense_in_the_valley():
    f = lambda t: np.sqrt(1 + (t - 3.0) ** 2)   # noqa: E731  (valley at 3)
    pts = breakpoints_for(f, 0.0, 20.0, 6)
    assert len(pts) == 6 and pts[0] == 0.0 and pts[-1] == 20.0
    gaps = np.diff(pts)
    assert gaps.min() < 0.5 * gaps.max()
    assert np.argmin(np.abs(pts - 3.0)) in (1, 2)


def test_hook_can_add_constraints_before_the_solve():
    import pulp
    p = problem_from_scenario(load_scenario("configs/paper_two_uav.yaml"))
    a = p.target_ids.index("A")
    c = p.target_ids.index("C")

    def forbid_c_then_a(model):
        assert isinstance(model.prob, pulp.LpProblem) and "x" in model.variables
        for (cl, i, j), var in model.x.items():
            if (i, j) == (c, a):
                model.prob += var == 0

    plan = solve_paper(p, MaxRuntime(30.0), hook=forbid_c_then_a)
    assert ["C", "A"] not in list(plan.orders.values())


def test_more_breakpoints_build_more_cuts():
    p = problem_from_scenario(load_scenario("configs/paper_two_uav.yaml"))
    assert build_paper_model(p, 10).n_cuts > build_paper_model(p, 3).n_cuts
