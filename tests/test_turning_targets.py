"""Every method times turning targets (piecewise tracks, Problem.motion) as the exact DP does
(issues 19 and 14: one timing model, `mtsp_mav.core.timing`): each plan's value is its routes re-timed independently along the tracks
(grid search and bisection, test_piecewise.true_catch), no bound exceeds the DP's optimum (the DP
with tracks is checked against brute force in test_piecewise), and `optimal` only at it."""
import math

import numpy as np
import pytest

from mtsp_mav.adapters.planning import solve
from mtsp_mav.adapters.stop_rules import MaxRuntime
from mtsp_mav.core.piecewise import with_tracks
from mtsp_mav.core.planners import SolveParams
from mtsp_mav.core.planners.arcs import horizon, simple_lower_bound, tau
from mtsp_mav.core.planners.exact import solve_exact
from mtsp_mav.core.planners.milp import solve_milp
from mtsp_mav.core.problem import problem_from_scenario

from helpers import random_scenario
from test_piecewise import brute_force_tracks, true_catch, true_pos


def turning_problem(seed: int, objective: str, n: int = 6, k: int | None = None):
    """Targets that keep their scenario velocity until a turn at 2-8 s, then double back
    (turned by 120-240 degrees), and stop at t = 300 s; the constant-velocity prior is wrong."""
    rng = np.random.default_rng(500 + seed)
    k = 1 + seed % 3 if k is None else k
    base = problem_from_scenario(random_scenario(rng, n, k, objective=objective, speed_ratio=(0.3, 0.6)))
    tracks = []
    for j in range(base.n):
        t1 = float(rng.uniform(2, 8))
        p1 = base.tpos[j] + base.tvel[j] * t1
        a = float(rng.uniform(2 * math.pi / 3, 4 * math.pi / 3))
        rot = np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])
        p2 = p1 + rot @ base.tvel[j] * (300.0 - t1)
        tracks.append([(0.0, *base.tpos[j]), (t1, *p1), (300.0, *p2)])
    return with_tracks(base, tracks), tracks


def retime(p, tracks, k: int, names) -> float:
    """Return time of vehicle k flying `names` in order, timed independently along the tracks."""
    x, y, t = float(p.start[k, 0]), float(p.start[k, 1]), float(p.start_time[k])
    s = float(p.speed[k])
    for name in names:
        j = p.target_ids.index(name)
        before = tuple(p.tvel[j])
        t = true_catch(tracks[j], before, (x, y), t, s, grid=0.02)
        x, y = true_pos(tracks[j], before, t)
    return t + math.hypot(p.home[k, 0] - x, p.home[k, 1] - y) / s


def methods(p):
    yield "exact", solve(p, SolveParams(method="exact"))
    yield "auto", solve(p, SolveParams(method="auto", time_limit_s=5))
    yield "heuristic", solve(p, SolveParams(method="heuristic", time_limit_s=0.5))
    yield "milp", solve(p, SolveParams(method="milp", time_limit_s=5))
    yield "milp without the DP bound", solve_milp(p, MaxRuntime(5), use_dp_bound=False)
    yield "paper", solve(p, SolveParams(method="paper", time_limit_s=5))
    yield "bnp", solve(p, SolveParams(method="bnp", time_limit_s=5))


@pytest.mark.parametrize("seed,objective", [(0, "makespan"), (1, "total"), (2, "makespan"), (3, "total")])
def test_every_method_times_turning_targets_as_the_dp(seed, objective):
    p, tracks = turning_problem(seed, objective)
    truth = solve_exact(p).value
    tol = 1e-9 * truth
    for what, plan in methods(p):
        returns = [retime(p, tracks, p.vehicle_ids.index(v), names) for v, names in plan.orders.items()]
        independent = max(returns) if objective == "makespan" else sum(returns)
        assert plan.value == pytest.approx(independent, rel=1e-7), what
        for r, ret in zip(plan.routes, returns):
            assert r.return_time_s == pytest.approx(ret, rel=1e-7), what
        assert plan.lower_bound <= truth + tol, f"{what}: bound {plan.lower_bound} above the optimum {truth}"
        assert plan.value >= truth - tol, what
        if plan.status == "optimal":
            assert plan.value == pytest.approx(truth, rel=1e-6), what
    assert simple_lower_bound(p) <= truth + tol


@pytest.mark.parametrize("seed,objective", [(4, "makespan"), (5, "total")])
def test_every_method_meets_brute_force_on_turning_targets(seed, objective):
    """Four turning targets, two vehicles: the optimum over every assignment and order, timed by
    grid search and bisection along the tracks, is what every certified method returns, and no
    method's bound is above it."""
    p, tracks = turning_problem(seed, objective, n=4, k=2)
    truth = brute_force_tracks(p, tracks, [tuple(p.tvel[j]) for j in range(p.n)])
    tol = 1e-7 * truth
    for what, plan in methods(p):
        assert plan.value >= truth - tol, what
        assert plan.lower_bound <= truth + tol, f"{what}: bound {plan.lower_bound} above the optimum {truth}"
        if plan.status == "optimal":
            assert plan.value == pytest.approx(truth, rel=1e-7), what


@pytest.mark.parametrize("seed", range(3))
def test_arc_durations_and_windows_follow_the_tracks(seed):
    """tau_ij(t) is the catch along the tracks from target i's tracked position; the optimum's
    catches lie in the horizon's windows."""
    p, tracks = turning_problem(seed, "makespan")
    s = float(p.speed[0])
    for i, j, t in [(0, 1, 1.0), (1, 2, 6.0), (2, 0, 20.0), (3, 4, 40.0)]:
        xi, yi = true_pos(tracks[i], tuple(p.tvel[i]), t)
        want = true_catch(tracks[j], tuple(p.tvel[j]), (xi, yi), t, s, grid=0.02) - t
        assert float(tau(p, 0, i, j, t)) == pytest.approx(want, rel=1e-7, abs=1e-7)
    ex = solve_exact(p)
    hz = horizon(p, ex.value)
    for r in ex.routes:
        for v in r.visits:
            j = p.target_ids.index(v.target)
            assert hz.lo[j] - 1e-9 <= v.time_s <= hz.hi[j] + 1e-9
