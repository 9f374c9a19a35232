"""False certificates found by audits (issues 15 and 19), each rebuilt as an instance and checked
against the exact DP: no method may call a plan optimal that is not, nor prove a bound above
the optimum."""
import math

import pytest

from mtsp_mav.planners.exact import solve_exact
from mtsp_mav.planners.milp import solve_milp
from mtsp_mav.problem import problem_from_scenario
from mtsp_mav.scenario import scenario_from_dict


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
    plan = solve_milp(p, time_limit_s=60, use_dp_bound=False, warm_start=_index_orders(p, warm))
    assert plan.lower_bound <= truth * (1 + 1e-9)
    assert plan.status == "optimal", plan.extra
    assert math.isclose(plan.value, truth, rel_tol=1e-6)


def test_issue15_optimal_catches_lie_in_every_window_of_their_vehicle():
    """The windows the model is built on contain the optimum's catch times (at upper = the optimum)."""
    from mtsp_mav.evaluate import route_times
    from mtsp_mav.planners.arcs import horizon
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
