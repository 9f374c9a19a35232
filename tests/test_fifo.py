"""Issue 18: with zones the catch can be non-FIFO; nothing may be certified that assumes FIFO.

Truth here is brute force over every visiting order (and every split between vehicles),
timed with chained earliest catches: for the issue's instance with an independent
geometric catch written below (shapely visibility, Dijkstra, bisection), for the seeded
wall instances with the project's single-leg catch (checked against the independent one
on the optimal routes).
"""
from __future__ import annotations

import heapq
import itertools
import math

import numpy as np
import pytest
from shapely.geometry import LineString, Point, Polygon
from shapely.ops import unary_union

from mtsp_mav.adapters.planning import solve
from mtsp_mav.adapters.stop_rules import MaxRuntime
from mtsp_mav.core import fifo
from mtsp_mav.core.evaluate import route_times
from mtsp_mav.core.planners import SolveParams
from mtsp_mav.core.planners import exact as exact_mod
from mtsp_mav.core.planners.exact import solve_exact, vehicle_table
from mtsp_mav.core.problem import problem_from_scenario
from mtsp_mav.core.scenario import scenario_from_dict

from fifo_cases import ZF2776, ZF2776_BEST, brute_optimum, brute_tables, wall_scenario

class Geo:
    """Earliest catch with polygonal zones, from first principles (no project code).

    A free path turns only at zone vertices; a segment is free if it does not meet any
    zone's interior (DE-9IM). The target is catchable at t' iff it is outside the zones and
    its free distance is at most s (t' - t); within one free stretch of its track that
    distance changes slower than s, so the feasible times form an interval found by bisection.
    """

    def __init__(self, polygons):
        self.U = unary_union([Polygon(p) for p in polygons])
        self.V = [c for g in getattr(self.U, "geoms", [self.U]) for c in list(g.exterior.coords)[:-1]]
        self.vis = {(a, b): self.free(a, b) for a in self.V for b in self.V if a != b}

    def free(self, a, b) -> bool:
        if a == b:
            return not self.U.contains(Point(a))
        return LineString([a, b]).relate(self.U)[0] == "F"

    def dist(self, p, x) -> float:
        if self.free(p, x):
            return math.dist(p, x)
        fp = {v: math.dist(p, v) for v in self.V if self.free(p, v)}
        fx = {v: math.dist(v, x) for v in self.V if self.free(v, x)}
        best, heap, done = math.inf, [(d, v) for v, d in fp.items()], set()
        heapq.heapify(heap)
        while heap:
            d, v = heapq.heappop(heap)
            if v in done or d >= best:
                continue
            done.add(v)
            best = min(best, d + fx.get(v, math.inf))
            for w in self.V:
                if w not in done and w != v and self.vis[(v, w)]:
                    heapq.heappush(heap, (d + math.dist(v, w), w))
        return best

    def stretches(self, q0, v, t0, t1):
        """Closed time intervals in [t0, t1] in which the target is outside the zones."""
        if v == (0.0, 0.0):
            return [(t0, t1)]
        track = LineString([(q0[0] + v[0] * t0, q0[1] + v[1] * t0), (q0[0] + v[0] * t1, q0[1] + v[1] * t1)])
        inside = track.intersection(self.U)
        pieces = [g for g in getattr(inside, "geoms", [inside]) if g.length > 0]
        sp = math.hypot(*v)
        cut = sorted((t0 + track.project(Point(g.coords[0])) / sp, t0 + track.project(Point(g.coords[-1])) / sp)
                     for g in pieces)
        cut = [tuple(sorted(c)) for c in cut]
        out, start = [], t0
        for a, b in cut:
            if a > start:
                out.append((start, a))
            start = max(start, b)
        if start < t1:
            out.append((start, t1))
        return out

    def catch(self, p, t, q0, v, s, horizon=1e4) -> float:
        def g(tt):
            return self.dist(p, (q0[0] + v[0] * tt, q0[1] + v[1] * tt)) - s * (tt - t)
        for a, b in self.stretches(q0, v, t, t + horizon):
            a, b = a + 1e-10 * (a > t), b - 1e-10   # crossing instants lie on the boundary: stay just outside
            if g(a) <= 0:
                return a
            if g(b) > 0:
                continue
            lo, hi = a, b
            for _ in range(80):
                mid = 0.5 * (lo + hi)
                lo, hi = (lo, mid) if g(mid) <= 0 else (mid, hi)
            return hi
        return math.inf


def geo_route(geo: Geo, doc: dict, k: int, order) -> float:
    """Return time of vehicle k flying `order` with chained earliest catches (independent timing)."""
    v = doc["vehicles"][k]
    s, p, t = v["speed"], tuple(v["start"]), v.get("start_time", 0.0)
    for j in order:
        tg = doc["targets"][j]
        q0, vel = tuple(tg["position"]), tuple(tg.get("velocity", (0.0, 0.0)))
        t = geo.catch(p, t, q0, vel, s)
        p = (q0[0] + vel[0] * t, q0[1] + vel[1] * t)
    return t + geo.dist(p, tuple(v.get("home", v["start"]))) / s


def test_zf2776_brute_force_independent_of_the_project():
    geo = Geo([o["polygon"] for o in ZF2776["obstacles"]])
    vals = {order: geo_route(geo, ZF2776, 0, order) for order in itertools.permutations(range(4))}
    best_order = min(vals, key=vals.get)
    assert vals[best_order] < ZF2776_BEST
    assert [ZF2776["targets"][j]["id"] for j in best_order] == ["Q", "P", "X", "A"]
    p = problem_from_scenario(scenario_from_dict(ZF2776))
    for order, val in vals.items():   # the project's timing agrees order by order
        assert route_times(p, 0, list(order))[1] == pytest.approx(val, abs=1e-6)


@pytest.mark.parametrize("method", ["exact", "milp", "paper", "heuristic", "auto"])
def test_zf2776_no_method_certifies_above_the_optimum(method):
    p = problem_from_scenario(scenario_from_dict(ZF2776))
    plan = solve(p, SolveParams(method=method, time_limit_s=2.0))
    assert plan.lower_bound <= ZF2776_BEST
    assert not (plan.status == "optimal" and plan.value > ZF2776_BEST)
    if method in ("exact", "auto"):
        assert plan.status == "optimal" and plan.value < ZF2776_BEST


def test_zf2776_crossing_target_is_found_and_hand_timed():
    p = problem_from_scenario(scenario_from_dict(ZF2776))
    ins = fifo.inside_intervals(p, 0)   # X enters the wall at x = -1, leaves at x = 1
    assert ins.shape == (1, 2)
    assert list(ins[0]) == pytest.approx([(-1 + 7.263) / 0.684, (1 + 7.263) / 0.684], abs=1e-9)
    assert fifo.threshold(ins, 0.0, 30.0) == pytest.approx((-1 + 7.263) / 0.684, abs=1e-9)
    assert fifo.threshold(ins, 12.1, 30.0) == -math.inf     # after it has crossed: FIFO
    assert fifo.threshold(ins, 0.0, 9.0) == -math.inf       # before it reaches the wall: FIFO
    assert all(fifo.threshold(fifo.inside_intervals(p, j), 0.0, 1e6) == -math.inf for j in (1, 2, 3))
    assert fifo.sojourn_class(ins, [5.0, 12.5, (1 + 7.263) / 0.684]).tolist() == [0, 1, -1]
    assert not fifo.is_fifo(p, 0.0, 30.0) and fifo.is_fifo(p, 12.1, 30.0)


def test_zf2776_labels_beyond_capacity_give_feasible_and_a_valid_bound(monkeypatch):
    monkeypatch.setattr(exact_mod, "LABEL_BUDGET", 1)      # one label per state: not enough here
    p = problem_from_scenario(scenario_from_dict(ZF2776))
    plan = solve_exact(p)
    assert plan.status == "feasible"
    assert plan.lower_bound <= ZF2776_BEST and plan.value >= ZF2776_BEST - 1e-5


# ---------------------------------------------------------------------------------------------
# seeded instances built to break FIFO: targets walking across thin walls


SEEDS = [*range(12), 28, 29]   # 28 and 29: the one-label DP misses the optimum itself


@pytest.fixture(scope="module")
def wall_cases():
    cases = {}
    for seed in SEEDS:
        doc = wall_scenario(seed)
        p = problem_from_scenario(scenario_from_dict(doc))
        tabs = brute_tables(p)
        cases[seed] = (doc, p, tabs, brute_optimum(p, tabs))
    return cases


def test_wall_instances_do_break_fifo(wall_cases):
    """The set is meaningful: the one-label DP misses the best return of some target set on several
    instances, and the optimum itself on two; whenever it misses, it knows it is not exact."""
    missed = 0
    for doc, p, tabs, _ in wall_cases.values():
        for k in range(p.k):
            one = vehicle_table(p, k, labels=1)
            wrong = np.isfinite(tabs[k]) & (one.best_return > tabs[k] + 1e-7)
            missed += int(wrong.any())
            assert not (one.exact and wrong.any()), doc["name"]     # the FIFO test is sound
    assert missed >= 4
    ones = {seed: [vehicle_table(p, k, labels=1).best_return for k in range(p.k)]
            for seed, (_, p, _, _) in wall_cases.items()}
    worse = [seed for seed, (_, p, _, truth) in wall_cases.items() if brute_optimum(p, ones[seed]) > truth + 1e-7]
    assert worse == [28, 29]


@pytest.mark.parametrize("seed", SEEDS)
def test_dp_tables_with_labels_match_brute_force(wall_cases, seed):
    doc, p, tabs, _ = wall_cases[seed]
    for k in range(p.k):
        tb = vehicle_table(p, k)
        assert tb.exact, doc["name"]
        fin = np.isfinite(tabs[k])
        assert np.array_equal(np.isfinite(tb.best_return), fin)
        assert np.allclose(tb.best_return[fin], tabs[k][fin], rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("method", ["exact", "milp", "heuristic"])
def test_wall_methods_against_brute_force(wall_cases, seed, method):
    doc, p, _, truth = wall_cases[seed]
    # (exact gets all the time it needs: it must prove, however busy the machine is)
    plan = solve(p, SolveParams(method=method, time_limit_s={"milp": 10.0, "exact": 300.0}.get(method, 1.0)))
    assert plan.lower_bound <= truth * (1 + 1e-8) + 1e-8
    assert plan.value >= truth * (1 - 1e-9) - 1e-9
    if plan.status == "optimal":
        assert plan.value == pytest.approx(truth, rel=1e-8, abs=1e-8)
    if method == "exact":
        assert plan.status == "optimal"


@pytest.mark.parametrize("seed", [s for s in SEEDS if 5 + s % 3 <= 5])
def test_wall_paper_mode_bound_is_valid(wall_cases, seed):
    doc, p, _, truth = wall_cases[seed]
    plan = solve(p, SolveParams(method="paper", time_limit_s=2.0))
    assert plan.lower_bound <= truth * (1 + 1e-8) + 1e-8 and plan.value >= truth * (1 - 1e-9) - 1e-9
    assert plan.status != "optimal" or plan.value == pytest.approx(truth, rel=1e-8, abs=1e-8)


@pytest.mark.parametrize("seed", [0, 3, 28, 29])
def test_project_catch_agrees_with_independent_geometry(wall_cases, seed):
    """The brute force's single-leg catch against first principles, on the exact plan's routes."""
    doc, p, _, _ = wall_cases[seed]
    geo = Geo([o["polygon"] for o in doc["obstacles"]])
    plan = solve_exact(p)
    index = {t["id"]: j for j, t in enumerate(doc["targets"])}
    for k, r in enumerate(plan.routes):
        order = [index[v.target] for v in r.visits]
        assert geo_route(geo, doc, k, order) == pytest.approx(r.return_time_s, abs=1e-6)



@pytest.mark.parametrize("objective", ["makespan", "total"])
def test_dp_bound_gives_no_bound_from_tables_whose_labels_overflowed(monkeypatch, objective):
    from mtsp_mav.core.planners.bounds import dp_bound
    monkeypatch.setattr(exact_mod, "LABEL_BUDGET", 1)
    p = problem_from_scenario(scenario_from_dict({**ZF2776, "objective": objective}))
    got = dp_bound(p, 30.0)
    assert got is None or got[0] == -math.inf
    plan = solve(p, SolveParams(method="milp", time_limit_s=2.0))
    assert plan.lower_bound <= ZF2776_BEST and not (plan.status == "optimal" and plan.value > ZF2776_BEST)


def test_zf2776_time_limit_before_the_labelled_run_gives_feasible_and_a_valid_bound():
    p = problem_from_scenario(scenario_from_dict(ZF2776))
    plan = solve_exact(p, MaxRuntime(0.0))      # the one-label run always completes; the second cannot
    assert plan.status == "feasible" and plan.extra["stopped"] == "time limit"
    assert plan.lower_bound <= ZF2776_BEST <= plan.value + 1e-5


@pytest.mark.parametrize("seed", [28, 29])
def test_tangent_milp_alone_is_a_relaxation_without_fifo(wall_cases, seed):
    """Zone-free tangents under-estimate every leg and the catch times are only bounded below, so the
    MILP's bound holds whatever FIFO does; checked where the one-label DP misses the optimum."""
    from mtsp_mav.core.planners.milp import solve_milp
    doc, p, _, truth = wall_cases[seed]
    plan = solve_milp(p, MaxRuntime(3.0), use_dp_bound=False)
    assert plan.lower_bound <= truth * (1 + 1e-8) + 1e-8 <= plan.value * (1 + 1e-8) + 2e-8
    assert plan.status != "optimal" or plan.value == pytest.approx(truth, rel=1e-8, abs=1e-8)
