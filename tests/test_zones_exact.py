"""The exact planner with no-fly zones against brute force, and every planned segment checked by shapely."""
from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from shapely.geometry import LineString, Polygon
from shapely.ops import unary_union

from mtsp_mav.core.evaluate import combine
from mtsp_mav.core.planners.exact import solve_exact
from mtsp_mav.core.problem import problem_from_scenario
from mtsp_mav.core.scenario import scenario_from_dict
from mtsp_mav.core.zones import path_violations

from test_zones import star_polygon


def zone_scenario(seed: int, n: int, k: int, objective: str, *, avoid_targets: bool = True, margin: float = 0.0):
    """Random instance with 1-2 zones in the middle of the area; optionally no target ever enters one."""
    rng = np.random.default_rng(seed)
    for _ in range(1000):
        nz = 1 + seed % 2
        zones = [star_polygon(rng, rng.uniform(-40, 40, 2), 8, 30) for _ in range(nz)]
        U = unary_union([Polygon(z).buffer(margin, join_style="mitre", mitre_limit=2.0) for z in zones])
        vehicles = []
        for i in range(k):
            st = [float(x) for x in rng.uniform(-80, 80, 2)]
            v = {"id": f"v{i}", "speed": float(rng.uniform(8, 12)), "start": st,
                 "start_time": float(rng.uniform(0, 3))}
            if rng.random() < 0.5:
                v["home"] = [float(x) for x in rng.uniform(-80, 80, 2)]
            vehicles.append(v)
        if any(U.buffer(0.5).contains(_pt(v["start"])) or U.buffer(0.5).contains(_pt(v.get("home", v["start"])))
               for v in vehicles):
            continue
        slow = min(v["speed"] for v in vehicles)
        targets = []
        for j in range(n):
            spd, ang = float(rng.uniform(0.1, 0.5)) * slow, float(rng.uniform(0, 2 * math.pi))
            targets.append({"id": f"t{j}", "position": [float(x) for x in rng.uniform(-100, 100, 2)],
                            "velocity": [spd * math.cos(ang), spd * math.sin(ang)]})
        if avoid_targets and any(_track(t, 200.0).intersects(U.buffer(0.5)) for t in targets):
            continue
        doc = {"name": "z", "objective": objective, "vehicles": vehicles, "targets": targets,
               "planner": {"obstacle_margin": margin}}
        # only instances where the zones matter: the zone-free optimum flies through one
        free_plan = solve_exact(problem_from_scenario(scenario_from_dict(doc)))
        core = U.buffer(-1e-3)
        if not any(LineString([a[:2], b[:2]]).intersects(core)
                   for r in free_plan.routes for a, b in zip(r.path, r.path[1:]) if a[:2] != b[:2]):
            continue
        doc["obstacles"] = [{"id": f"z{i}", "polygon": z} for i, z in enumerate(zones)]
        return scenario_from_dict(doc)
    raise RuntimeError("no instance")


def _pt(p):
    from shapely.geometry import Point
    return Point(p)


def _track(t, horizon):
    (x, y), (vx, vy) = t["position"], t["velocity"]
    return LineString([(x, y), (x + vx * horizon, y + vy * horizon)])


def brute_force_orders(problem) -> float:
    """Optimum over every assignment and every order, each route timed by chaining Problem.catch.

    Per vehicle, every ordered prefix is extended once (a permutation tree), so n = 6 stays cheap.
    """
    n, K = problem.n, problem.k
    best_for = []
    for k in range(K):
        best = {0: float(problem.go_home(k, *problem.start[k], problem.start_time[k]))}
        stack = [(0, float(problem.start[k, 0]), float(problem.start[k, 1]), float(problem.start_time[k]))]
        while stack:
            mask, x, y, t = stack.pop()
            for j in range(n):
                if mask >> j & 1:
                    continue
                tc = float(problem.catch(k, j, x, y, t))
                if not math.isfinite(tc):
                    continue
                qx, qy = (float(c) for c in problem.target_at(j, tc))
                m2 = mask | 1 << j
                home = float(problem.go_home(k, qx, qy, tc))
                best[m2] = min(best.get(m2, math.inf), home)
                stack.append((m2, qx, qy, tc))
        best_for.append(best)
    full = (1 << n) - 1
    value = math.inf
    for assign in itertools.product(range(K), repeat=n):
        masks = [sum(1 << j for j in range(n) if assign[j] == k) for k in range(K)]
        value = min(value, combine(problem.objective, [best_for[k].get(m, math.inf) for k, m in enumerate(masks)]))
    assert full >= 0
    return value


CASES = [(seed, 2 + seed % 5, 1 + seed % 2, "makespan" if seed % 3 else "total") for seed in range(14)]


@pytest.mark.parametrize("seed,n,k,objective", CASES)
def test_exact_with_zones_matches_brute_force(seed, n, k, objective):
    s = zone_scenario(seed, n, k, objective)
    problem = problem_from_scenario(s)
    plan = solve_exact(problem)
    truth = brute_force_orders(problem)
    assert plan.status == "optimal"
    assert math.isclose(plan.value, truth, rel_tol=1e-9)
    _check_paths(problem, plan, s)


@pytest.mark.parametrize("seed", range(6))
def test_no_planned_segment_enters_a_zone(seed):
    """Targets may cross the zones here (and start inside them); the vehicles' paths never do."""
    s = zone_scenario(100 + seed, 5, 2, "makespan", avoid_targets=False, margin=1.5 * (seed % 2))
    problem = problem_from_scenario(s)
    plan = solve_exact(problem)
    assert math.isfinite(plan.value)
    _check_paths(problem, plan, s)


def _check_paths(problem, plan, s):
    margin = s.planner.obstacle_margin_m
    merged = unary_union([Polygon(o.polygon) for o in s.obstacles])
    for r in plan.routes:
        v = s.vehicle(r.vehicle)
        pts = [p[:2] for p in r.path]
        assert pts[0] == tuple(v.start) and pts[-1] == tuple(v.home_point)
        for a, b in zip(pts, pts[1:]):
            if a == b:
                continue
            seg = LineString([a, b])
            # exact shapely check against the merged zones, with a 1e-6 m tolerance for touching
            assert not seg.intersects(merged.buffer(-1e-6)), (a, b)
            if margin:
                assert seg.distance(merged) >= margin - 1e-6, (a, b)
        for a, b in zip(r.path, r.path[1:]):      # flown at no more than the vehicle's speed
            assert math.hypot(b[0] - a[0], b[1] - a[1]) <= v.speed_mps * (b[2] - a[2]) + 1e-6
        assert path_violations(problem.zones, r.path, speed=v.speed_mps) == []
