"""The exact (lazy-tangent) MILP against the exact DP: optimum reached, bound never above it."""
import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from mtsp_mav.adapters.planning import solve
from mtsp_mav.adapters.stop_rules import MaxRuntime
from mtsp_mav.core.evaluate import orders_value
from mtsp_mav.core.planners import PlannerError, SolveParams
from mtsp_mav.core.planners.arcs import home_tangent, horizon, simple_lower_bound, tau, tau_tangent
from mtsp_mav.core.planners.exact import solve_exact
from mtsp_mav.core.planners.milp import build_tangent_model, solve_milp
from mtsp_mav.core.problem import problem_from_scenario

from helpers import random_scenario

# (seed, n, K, objective, mixed vehicles)
CASES = [(s, 2 + s % 7, 1 + s % 3, "makespan" if s % 2 else "total", s % 3 == 0) for s in range(12)]
CASES += [(100, 8, 3, "makespan", False), (101, 6, 2, "total", False), (102, 7, 2, "makespan", True)]


def _problem(seed, n, k, objective, mixed, **kw):
    rng = np.random.default_rng(seed)
    return problem_from_scenario(random_scenario(rng, n, k, objective=objective, mixed=mixed,
                                                 speed_ratio=(0.2, 0.4), **kw))


@pytest.mark.parametrize("seed,n,k,objective,mixed", CASES)
def test_milp_reaches_the_exact_optimum_with_a_valid_bound(seed, n, k, objective, mixed):
    p = _problem(seed, n, k, objective, mixed)
    truth = solve_exact(p).value
    # the tangent MILP alone; seed 6 needs ~30 s of CPU, which a loaded 2-core machine stretched past
    # 200 s of wall: the limit is there only to end a hang, never to decide the outcome
    plan = solve_milp(p, MaxRuntime(3600), use_dp_bound=False)
    assert plan.status == "optimal", plan.extra
    assert math.isclose(plan.value, truth, rel_tol=1e-6)
    assert plan.lower_bound <= truth * (1 + 1e-9)
    assert math.isclose(plan.value, orders_value(p, [[p.target_ids.index(t) for t in o]
                                                     for o in plan.orders.values()]), rel_tol=1e-12)


@pytest.mark.parametrize("seed", range(4))
def test_auto_reaches_the_optimum(seed):
    p = _problem(200 + seed, 3 + seed, 2, "makespan", seed % 2 == 0)
    plan = solve(p, SolveParams(method="auto", time_limit_s=30))
    assert plan.status == "optimal" and plan.extra["auto"] == "exact"
    assert math.isclose(plan.value, solve_exact(p).value, rel_tol=1e-6)


def test_auto_picks_exact_then_branch_and_price_then_heuristic_by_size():
    from mtsp_mav.core.planners import AUTO_BNP_MAX, choose_method
    assert choose_method(_problem(1, 8, 2, "makespan", False)) == "exact"
    assert choose_method(_problem(1, 13, 2, "makespan", False)) == "milp"      # its DP cover bound proves
    assert choose_method(_problem(1, 40, 3, "makespan", False)) == "bnp"
    assert choose_method(_problem(1, AUTO_BNP_MAX + 1, 3, "makespan", False)) == "heuristic"


def test_auto_takes_the_dp_for_the_total_up_to_its_limit_and_no_heuristic_before_the_dp_bound():
    from mtsp_mav.core.planners import auto_warm_share, choose_method
    from mtsp_mav.core.planners.bounds import DP_MAX_TARGETS
    from mtsp_mav.core.planners.exact import MAX_TARGETS
    assert choose_method(_problem(1, MAX_TARGETS, 2, "total", False)) == "exact"
    assert choose_method(_problem(1, MAX_TARGETS + 1, 2, "total", False)) == "bnp"
    assert auto_warm_share(_problem(1, DP_MAX_TARGETS, 2, "makespan", False)) == 0.0
    assert auto_warm_share(_problem(1, DP_MAX_TARGETS + 1, 2, "makespan", False)) > 0.0
    p = _problem(2, 13, 2, "total", False)
    plan = solve(p, SolveParams(method="auto", time_limit_s=60))
    assert plan.extra["auto"] == "exact" and plan.status == "optimal"


def test_cbc_gives_the_same_optimum():
    p = _problem(7, 6, 2, "makespan", False)
    plan = solve_milp(p, MaxRuntime(60), solver="cbc")
    assert plan.status == "optimal"
    assert math.isclose(plan.value, solve_exact(p).value, rel_tol=1e-6)


def test_time_limit_returns_a_feasible_plan_and_a_valid_bound():
    p = _problem(11, 12, 3, "makespan", True)
    truth = solve_exact(p).value
    plan = solve_milp(p, MaxRuntime(0.5), use_dp_bound=False)
    assert plan.status in ("feasible", "optimal")
    assert sorted(t for o in plan.orders.values() for t in o) == sorted(p.target_ids)
    assert plan.value >= truth * (1 - 1e-9)
    assert plan.lower_bound <= truth * (1 + 1e-9)


def test_warm_start_from_the_optimum_proves_it():
    p = _problem(12, 7, 2, "total", False)
    ex = solve_exact(p)
    plan = solve(p, SolveParams(method="milp", warm_start=ex, time_limit_s=30))
    assert plan.status == "optimal" and math.isclose(plan.value, ex.value, rel_tol=1e-6)


def test_use_all_vehicles_is_respected_and_bad_inputs_are_one_line_errors():
    p = _problem(13, 5, 3, "makespan", False, use_all=True)
    plan = solve_milp(p, MaxRuntime(30))
    assert all(plan.orders.values())
    assert math.isclose(plan.value, solve_exact(p).value, rel_tol=1e-6)
    small = _problem(14, 2, 3, "makespan", False, use_all=True)
    for m in ("milp", "paper", "heuristic", "auto"):
        with pytest.raises(PlannerError) as e:
            solve(small, SolveParams(method=m))
        assert "\n" not in str(e.value)
    with pytest.raises(PlannerError):
        solve(p, SolveParams(method="milp", solver="gurobi"))


def test_initial_model_with_no_cuts_beyond_tangents_is_a_relaxation():
    """The tangent model's optimum (one solve, no loop) is below the exact optimum."""
    p = _problem(15, 6, 2, "makespan", False)
    ex = solve_exact(p)
    model = build_tangent_model(p, ex.value)
    res = model.solve("highs", 30)
    assert res.bound <= ex.value * (1 + 1e-9)
    assert simple_lower_bound(p) <= ex.value * (1 + 1e-12)


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 10_000), a=st.floats(-50, 200), b=st.floats(-50, 200), lam=st.floats(0, 1))
def test_catch_duration_is_convex_and_tangents_underestimate(seed, a, b, lam):
    p = _problem(seed, 3, 1, "makespan", True)
    f = lambda t: float(tau(p, 0, 0, 1, t))   # noqa: E731
    m = lam * a + (1 - lam) * b
    assert f(m) <= lam * f(a) + (1 - lam) * f(b) + 1e-7 * (1 + abs(f(a)) + abs(f(b)))
    v, g = tau_tangent(p, 0, 0, 1, a)
    assert float(v + g * (b - a)) <= f(b) + 1e-7 * (1 + abs(f(b)))
    # the slope is the derivative
    h = 1e-4
    assert abs(float(g) - (f(a + h) - f(a - h)) / (2 * h)) < 1e-4 * (1 + abs(float(g)))
    hv, hg = home_tangent(p, 0, 0, a)
    from mtsp_mav.core.planners.arcs import home_time
    assert float(hv + hg * (b - a)) <= float(home_time(p, 0, 0, b)) + 1e-7 * (1 + float(hv))


def test_horizon_contains_the_optimal_catch_times():
    from mtsp_mav.core.evaluate import route_times
    for seed in range(5):
        p = _problem(300 + seed, 6, 2, "total" if seed % 2 else "makespan", True)
        ex = solve_exact(p)
        hz = horizon(p, ex.value * 1.01)
        for k, r in enumerate(ex.routes):
            order = [p.target_ids.index(v.target) for v in r.visits]
            for j, t in zip(order, route_times(p, k, order)[0]):
                assert hz.lo[j] - 1e-9 <= t <= hz.hi[j] + 1e-9


def test_with_no_fly_zones_the_bound_stays_valid_and_auto_uses_the_dp():
    from helpers import random_scenario_dict
    from mtsp_mav.core.scenario import scenario_from_dict
    d = random_scenario_dict(np.random.default_rng(3), 6, 2, mixed=False, speed_ratio=(0.1, 0.3))
    d["obstacles"] = [{"id": "z1", "polygon": [[20, 20], [80, 20], [80, 80], [20, 80]]},
                      {"id": "z2", "polygon": [[-90, -60], [-30, -60], [-30, -10], [-90, -10]]}]
    p = problem_from_scenario(scenario_from_dict(d))
    assert p.zones is not None
    truth = solve_exact(p).value
    plan = solve(p, SolveParams(method="milp", time_limit_s=2))
    assert plan.status in ("optimal", "feasible")
    assert plan.lower_bound <= truth * (1 + 1e-9) <= plan.value * (1 + 2e-9)
    auto = solve(p, SolveParams(method="auto", time_limit_s=5))
    assert auto.extra["auto"] == "exact" and auto.status == "optimal"


def test_a_cbc_process_that_dies_leaves_the_incumbent_not_a_traceback(monkeypatch):
    """CBC 2.10 (PuLP's binary) was seen to die of SIGSEGV given a MIP start and a short -sec in the
    second round; PuLP raises PulpSolverError, which is no RuntimeError, and `plan --solver cbc` ended
    in a traceback. Now the method stops there with its best plan and only what it proved."""
    import pulp
    from mtsp_mav.core.planners.paper import solve_paper
    real = pulp.PULP_CBC_CMD.actualSolve
    calls = []

    def dies_from_the_second_round(self, lp, **kw):
        calls.append(1)
        if len(calls) == 1:
            return real(self, lp, **kw)
        raise pulp.PulpSolverError("Pulp: Error while trying to execute, use msg=True for more details" + self.path)
    monkeypatch.setattr(pulp.PULP_CBC_CMD, "actualSolve", dies_from_the_second_round)
    p = _problem(10, 5, 2, "total", False)      # two rounds with a solver that lives
    truth = solve_exact(p).value
    plan = solve_milp(p, MaxRuntime(60), solver="cbc", use_dp_bound=False)
    assert len(calls) == 2 and plan.extra["stopped"] == "cbc failed" and plan.extra["rounds"] == 2
    assert plan.value >= truth * (1 - 1e-9) and plan.lower_bound <= truth * (1 + 1e-9)
    assert math.isclose(plan.value, orders_value(p, [[p.target_ids.index(t) for t in o]
                                                     for o in plan.orders.values()]), rel_tol=1e-12)
    calls.append(1)     # from now on every call dies
    paper = solve_paper(p, MaxRuntime(60), solver="cbc")
    assert "fallback" in paper.extra and paper.value >= truth * (1 - 1e-9) and paper.lower_bound <= truth * (1 + 1e-9)
    # and through the dispatcher the CLI uses: a plan, not an exception
    got = solve(p, SolveParams(method="milp", solver="cbc", time_limit_s=60))
    assert got.value >= truth * (1 - 1e-9) and got.lower_bound <= truth * (1 + 1e-9)
