"""False certificates found by audits (issues 15 and 19), each rebuilt as an instance and checked
against the exact DP: no method may call a plan optimal that is not, nor prove a bound above
the optimum."""
import math

import numpy as np
import pytest

from mtsp_mav.adapters.stop_rules import MaxRuntime
from mtsp_mav.core.planners.exact import solve_exact
from mtsp_mav.core.planners.milp import solve_milp
from mtsp_mav.core.problem import problem_from_scenario
from mtsp_mav.core.scenario import scenario_from_dict


def _index_orders(p, names):
    return [[p.target_ids.index(t) for t in o] for o in names]


# Issue 15: two vehicles, the second starting 300 m away at t = 300 s; five near targets, one far.
ISSUE15 = {
    "name": "issue15", "objective": "total",
    "vehicles": [{"id": "a", "speed": 10, "start": [0, 0]},
                 {"id": "b", "speed": 10, "start": [300, 0], "start_time": 300}],
    "targets": [
        {"id": "N0", "position": [57.1, -50.3], "velocity": [1.44, -0.54]},
        {"id": "N1", "position": [36.2, -39.1], "velocity": [-0.88, -0.71]},
        {"id": "N2", "position": [48.3, -2.7], "velocity": [1.13, -1.18]},
        {"id": "N3", "position": [58.1, -15.6], "velocity": [-2.14, 1.0]},
        {"id": "N4", "position": [-38.7, 13.1], "velocity": [2.73, -0.54]},
        {"id": "F", "position": [225.6, -84.7], "velocity": [0, 0]},
    ],
}


@pytest.mark.parametrize("warm", [
    [["N0", "N1", "N2", "N3", "N4"], ["F"]],          # the far target to the late vehicle
    [["N0", "N1", "N2", "N3", "N4", "F"], []],        # everything to the first vehicle
])
def test_issue15_tangent_milp_with_a_late_vehicle_does_not_certify_a_worse_plan(warm):
    """The catch-time box of the total objective must allow vehicle b's catches (idle return 300 s
    above vehicle a's): with the smallest idle return for every vehicle the model excluded the
    optimum and called a 354.856 plan optimal (exact: 342.592)."""
    p = problem_from_scenario(scenario_from_dict(ISSUE15))
    truth = solve_exact(p).value
    plan = solve_milp(p, MaxRuntime(60), use_dp_bound=False, warm_start=_index_orders(p, warm))
    assert plan.lower_bound <= truth * (1 + 1e-9)
    assert plan.status == "optimal", plan.extra
    assert math.isclose(plan.value, truth, rel_tol=1e-6)


def test_issue15_optimal_catches_lie_in_every_window_of_their_vehicle():
    """The windows the model is built on contain the optimum's catch times (at upper = the optimum)."""
    from mtsp_mav.core.evaluate import route_times
    from mtsp_mav.core.planners.arcs import horizon
    p = problem_from_scenario(scenario_from_dict(ISSUE15))
    ex = solve_exact(p)
    hz = horizon(p, ex.value)
    caught = 0
    for k, order in enumerate(_index_orders(p, ex.orders.values())):
        times, ret = route_times(p, k, order)
        assert ret <= hz.cap[k]
        for j, t in zip(order, times):
            assert hz.lo[j] - 1e-9 <= hz.first[k, j] - 1e-9 <= t <= hz.cap[k] <= hz.hi[j]
            caught += 1
    assert caught == p.n and ex.orders["b"] == ["F"]   # the late vehicle does catch one


def test_a_plan_with_an_infinite_or_nan_value_is_never_optimal():
    """use_all_vehicles with a vehicle left unused: the value is infinite, whatever the bound says."""
    from mtsp_mav.core.evaluate import build_plan
    from mtsp_mav.core.plan import Plan
    d = {**ISSUE15, "planner": {"use_all_vehicles": True}}
    p = problem_from_scenario(scenario_from_dict(d))
    for lb in (0.0, 1e3, math.inf):
        plan = build_plan(p, [list(range(p.n)), []], method="test", lower_bound=lb, solve_seconds=0.0)
        assert math.isinf(plan.value) and plan.status == "feasible"
        forced = build_plan(p, [list(range(p.n)), []], method="test", lower_bound=lb, solve_seconds=0.0,
                            status="optimal")
        assert forced.status == "feasible"
    for bad in (math.inf, math.nan):
        with pytest.raises(ValueError, match="status optimal"):
            Plan("s", "total", bad, 0.0, "optimal", "test", 0.0, ())


def hzc1(seed: int) -> dict:
    """Issue 19's hzc1 kind: three vehicles at the origin, a fourth 1000 m east from t = 300 s;
    T0-T11 in a 120 m square moving at up to 3 m/s, F0-F2 static within 10 m of (1000, 0)."""
    rng = np.random.default_rng(seed)
    targets = []
    for j in range(12):
        spd, ang = float(rng.uniform(0, 3)), float(rng.uniform(0, 2 * math.pi))
        targets.append({"id": f"T{j}", "position": [float(x) for x in rng.uniform(-60, 60, 2)],
                        "velocity": [spd * math.cos(ang), spd * math.sin(ang)]})
    for j in range(3):
        r, ang = float(rng.uniform(0, 10)), float(rng.uniform(0, 2 * math.pi))
        targets.append({"id": f"F{j}", "position": [1000 + r * math.cos(ang), r * math.sin(ang)]})
    vehicles = [{"id": f"v{i}", "speed": 10.0, "start": [0, 0]} for i in range(3)]
    vehicles.append({"id": "v3", "speed": 10.0, "start": [1000, 0], "start_time": 300})
    return {"name": "hzc1", "objective": "total", "vehicles": vehicles, "targets": targets}


def test_issue19_hzc1_milp_through_solve_never_certifies_a_worse_plan():
    """Before the per-vehicle caps: milp (10 s) called 343.723 optimal here; the exact DP proves 342.434."""
    from mtsp_mav.adapters.planning import solve
    from mtsp_mav.core.planners import SolveParams
    p = problem_from_scenario(scenario_from_dict(hzc1(1)))
    truth = solve_exact(p).value
    plan = solve(p, SolveParams(method="milp", time_limit_s=10))
    assert plan.lower_bound <= truth * (1 + 1e-9)
    assert plan.value >= truth * (1 - 1e-9)
    if plan.status == "optimal":
        assert math.isclose(plan.value, truth, rel_tol=1e-6)


def paper_fleet_case(seed: int) -> dict:
    """Issue 19's kind: two vehicles at 9.11 m/s with the same home (one starting at t = 14.1 s),
    one at 12.7 m/s, three targets, two rectangular zones, every vehicle to be used."""
    rng = np.random.default_rng(seed)
    home = [float(x) for x in rng.uniform(-80, 80, 2)]
    pt = lambda: [float(x) for x in rng.uniform(-80, 80, 2)]  # noqa: E731
    vehicles = [{"id": "a", "speed": 9.11, "start": pt(), "home": home},
                {"id": "b", "speed": 9.11, "start": pt(), "home": home, "start_time": 14.1},
                {"id": "c", "speed": 12.7, "start": pt()}]
    targets = []
    for j in range(3):
        spd, ang = float(rng.uniform(0.1, 0.4)) * 9.11, float(rng.uniform(0, 2 * math.pi))
        targets.append({"id": f"t{j}", "position": [float(x) for x in rng.uniform(-100, 100, 2)],
                        "velocity": [spd * math.cos(ang), spd * math.sin(ang)]})
    obstacles = []
    for i in range(2):
        (cx, cy), (w, h) = rng.uniform(-50, 50, 2), rng.uniform(10, 40, 2) / 2
        obstacles.append({"id": f"z{i}", "polygon": [[cx - w, cy - h], [cx + w, cy - h], [cx + w, cy + h], [cx - w, cy + h]]})
    return {"name": "fleet", "objective": "makespan", "vehicles": vehicles, "targets": targets,
            "obstacles": obstacles, "planner": {"use_all_vehicles": True}}


@pytest.mark.parametrize("seed", [2, 13])
def test_issue19_paper_with_zones_uses_every_vehicle_for_a_target(seed):
    """The fleet constraint counted a start arc to a zone corner as a used vehicle: one flew
    start -> corner -> home with no target, the value was infinite, and it was called optimal."""
    from mtsp_mav.adapters.planning import solve
    from mtsp_mav.core.planners import SolveParams
    p = problem_from_scenario(scenario_from_dict(paper_fleet_case(seed)))
    plan = solve(p, SolveParams(method="paper", time_limit_s=5))
    assert all(plan.orders.values()), plan.orders
    assert math.isfinite(plan.value)
    assert plan.value >= solve_exact(p).value * (1 - 1e-9)
