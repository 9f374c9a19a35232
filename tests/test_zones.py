"""No-fly zones: obstacle-aware catch times against independent truths, edge rules, bad input."""
from __future__ import annotations

import heapq
import json
import math

import numpy as np
import pytest
import yaml
from shapely.geometry import LineString, Point, Polygon
from shapely.ops import unary_union

from mtsp_mav.app.cli import main
from mtsp_mav.core.planners.exact import solve_exact
from mtsp_mav.core.problem import problem_from_scenario
from mtsp_mav.core.scenario import ScenarioError, scenario_from_dict
from mtsp_mav.adapters.files import load_scenario
from mtsp_mav.core.zones import FreeSpace, UnreachableError, grow, path_violations


# ------------------------------------------------------------------------------------------
# shared helpers (also used by test_zones_exact.py)


def star_polygon(rng: np.random.Generator, centre, r_lo=5.0, r_hi=20.0) -> list[list[float]]:
    """A random star-shaped (often non-convex) simple polygon."""
    m = int(rng.integers(3, 8))
    ang = np.sort(rng.uniform(0, 2 * math.pi, m))
    ang = ang + np.arange(m) * 1e-3      # distinct angles
    rad = rng.uniform(r_lo, r_hi, m)
    pts = [[float(centre[0] + r * math.cos(a)), float(centre[1] + r * math.sin(a))] for a, r in zip(ang, rad)]
    if not Polygon(pts).is_valid or Polygon(pts).area < 1.0:
        return [[centre[0] - 5, centre[1] - 5], [centre[0] + 5, centre[1] - 5], [centre[0], centre[1] + 6]]
    return pts


def independent_distance(union, p, x) -> float:
    """Shortest free path length p -> x: Dijkstra over ALL vertices of the zones, visibility by shapely.

    Written without mtsp_mav.core.zones: a segment is blocked iff its interior meets the zones' interior
    (shapely relate, DE-9IM 'T********'); x inside a zone is unreachable.
    """
    if union.contains(Point(x)):
        return math.inf
    verts = []
    polys = [union] if union.geom_type == "Polygon" else list(union.geoms)
    for poly in polys:
        for ring in (poly.exterior, *poly.interiors):
            verts.extend(tuple(c) for c in ring.coords[:-1])
    nodes = [tuple(p), *verts, tuple(x)]

    def free(a, b):
        if a == b:
            return True
        return not LineString([a, b]).relate_pattern(union, "T********")

    dist = {0: 0.0}
    heap = [(0.0, 0)]
    done = set()
    while heap:
        d, i = heapq.heappop(heap)
        if i in done:
            continue
        done.add(i)
        if i == len(nodes) - 1:
            return d
        for j in range(len(nodes)):
            if j in done:
                continue
            nd = d + math.dist(nodes[i], nodes[j])
            if nd < dist.get(j, math.inf) and free(nodes[i], nodes[j]):
                dist[j] = nd
                heapq.heappush(heap, (nd, j))
    return math.inf


def grid_catch(union, p, t, q0, v, s, t_max, coarse=0.05, fine=200) -> float:
    """First time on a fine grid at which the target is within s * elapsed of p along free paths."""
    def ok(tt):
        x = (q0[0] + v[0] * tt, q0[1] + v[1] * tt)
        return independent_distance(union, p, x) <= s * (tt - t) + 1e-9

    g = t
    while g <= t_max:
        if ok(g):
            break
        g += coarse
    else:
        return math.inf
    if g == t:
        return t
    for tt in np.linspace(g - coarse, g, fine + 1):
        if ok(tt):
            return float(tt)
    return g


def scenario(doc_extra=None, **kw):
    d = {"vehicles": [{"id": "u", "speed": 10.0}], "targets": [{"id": "T", "position": [20.0, 0.0]}]}
    d.update(doc_extra or {})
    d.update(kw)
    return scenario_from_dict(d)


WALL = [[10, -5], [11, -5], [11, 20], [10, 20]]


# ------------------------------------------------------------------------------------------
# catch times against the independent grid truth


def _random_catch_case(seed):
    rng = np.random.default_rng(seed)
    nz = 1 + seed % 3
    polys = [star_polygon(rng, rng.uniform(-30, 30, 2)) for _ in range(nz)]
    union = unary_union([Polygon(p) for p in polys])
    while True:
        p = tuple(float(c) for c in rng.uniform(-60, 60, 2))
        if not union.intersects(Point(p).buffer(0.5)):
            break
    s = float(rng.uniform(8, 12))
    spd = float(rng.uniform(0.1, 0.6)) * s
    ang = float(rng.uniform(0, 2 * math.pi))
    v = (spd * math.cos(ang), spd * math.sin(ang))
    if seed % 4 == 0:      # target starts inside a zone and has to come out
        c = union.representative_point()
        q0 = (c.x - v[0] * 0.5, c.y - v[1] * 0.5)
    else:
        q0 = tuple(float(c) for c in rng.uniform(-50, 50, 2))
    t = float(rng.uniform(0, 3))
    return polys, union, p, t, q0, v, s


@pytest.mark.parametrize("seed", range(24))
def test_catch_matches_fine_grid_truth(seed):
    polys, union, p, t, q0, v, s = _random_catch_case(seed)
    space = FreeSpace([Polygon(x) for x in polys], [f"z{i}" for i in range(len(polys))])

    class P:   # the Problem fields FreeSpace.catch reads
        speed = np.array([s])
        tpos = np.array([q0])
        tvel = np.array([v])

    T = float(space.catch(P, 0, 0, p[0], p[1], t))
    truth = grid_catch(union, p, t, q0, v, s, t_max=t + 60)
    assert math.isfinite(T) and math.isfinite(truth)
    assert T <= truth + 1e-7                       # T* is the infimum: every reachable grid point is later
    assert truth - T <= 0.05 / 200 + 1e-7          # and the first one is within one fine grid step
    # at T* the target is outside the zones and reachable along the free path
    q = (q0[0] + v[0] * T, q0[1] + v[1] * T)
    assert not union.buffer(-1e-6).contains(Point(q))
    assert independent_distance(union.buffer(-1e-6), p, q) <= s * (T - t) + 1e-6


def test_catch_vectorised_shapes_match_scalar_calls():
    rng = np.random.default_rng(5)
    polys = [star_polygon(rng, (0, 0)), star_polygon(rng, (25, 10))]
    space = FreeSpace([Polygon(x) for x in polys], ["a", "b"])

    class P:
        speed = np.array([10.0])
        tpos = np.array([[40.0, -20.0]])
        tvel = np.array([[-3.0, 2.0]])

    px = rng.uniform(-60, 60, (7, 5))
    py = rng.uniform(-60, 60, (7, 5))
    keep = ~np.array([[union_contains(space, x, y) for x, y in zip(rx, ry)] for rx, ry in zip(px, py)])
    px, py = np.where(keep, px, -80.0), np.where(keep, py, -80.0)
    t = rng.uniform(0, 4, (1, 5))
    T = space.catch(P, 0, 0, px, py, t)
    assert T.shape == (7, 5) and T.dtype == np.float64
    for i in range(7):
        for j in range(5):
            assert T[i, j] == pytest.approx(float(space.catch(P, 0, 0, px[i, j], py[i, j], t[0, j])), abs=1e-12)
    H = space.go_home(type("Q", (), {"home": np.array([[-50.0, 50.0]]), "speed": np.array([10.0])}), 0, px, py, t)
    assert H.shape == (7, 5)


def union_contains(space, x, y):
    return space.union.contains(Point(x, y))


# ------------------------------------------------------------------------------------------
# hand-made cases


def test_wall_forces_detour_through_end_corners():
    """Vehicle at the origin, target behind a wall x in [10, 11], y in [-5, 20], moving north at 1 m/s.

    The free path turns at the wall's lower corners (10, -5) and (11, -5); with L0 = sqrt(125) + 1
    the catch tau solves sqrt(81 + (tau + 5)^2) = 10 tau - L0, i.e.
    99 tau^2 - (20 L0 + 10) tau + (L0^2 - 106) = 0.
    """
    s = scenario(targets=[{"id": "T", "position": [20.0, 0.0], "velocity": [0.0, 1.0]}],
                 obstacles=[{"id": "wall", "polygon": WALL}])
    problem = problem_from_scenario(s)
    L0 = math.sqrt(125) + 1
    a, b, c = 99.0, -(20 * L0 + 10), L0 ** 2 - 106
    tau = (-b + math.sqrt(b * b - 4 * a * c)) / (2 * a)
    assert float(problem.catch(0, 0, 0.0, 0.0, 0.0)) == pytest.approx(tau, rel=1e-12)
    assert tau == pytest.approx(2.382056, abs=1e-6)
    # straight-line catch would have been 2.04 s: the wall costs the detour
    assert float(problem.catch(0, 0, 0.0, 0.0, 0.0)) > 2.0
    plan = solve_exact(problem)
    path = plan.routes[0].path
    assert [tuple(round(c, 9) for c in pt[:2]) for pt in path] == [
        (0, 0), (10, -5), (11, -5), (20, round(tau, 9)), (11, -5), (10, -5), (0, 0)]
    assert path[1][2] == pytest.approx(math.sqrt(125) / 10, rel=1e-12)
    assert path[2][2] == pytest.approx(L0 / 10, rel=1e-12)
    home = math.sqrt(81 + (tau + 5) ** 2) + L0
    assert plan.value == pytest.approx(tau + home / 10, rel=1e-12)
    assert path_violations(problem.zones, path, speed=10.0) == []


def test_wall_detour_in_the_plan_json(tmp_path, capsys):
    f = tmp_path / "wall.yaml"
    f.write_text(yaml.safe_dump({"vehicles": [{"id": "u", "speed": 10.0}],
                                 "targets": [{"id": "T", "position": [20.0, 0.0]}],
                                 "obstacles": [{"id": "wall", "polygon": WALL}]}))
    assert main(["plan", str(f), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    path = doc["routes"][0]["path"]
    d1, d2 = math.sqrt(125), math.sqrt(106)
    assert [p[:2] for p in path[:4]] == [[0, 0], [10, -5], [11, -5], [20, 0]]
    assert [p[2] for p in path[:4]] == pytest.approx([0, d1 / 10, (d1 + 1) / 10, (d1 + 1 + d2) / 10], rel=1e-12)
    assert doc["routes"][0]["visits"][0]["time"] == pytest.approx((d1 + 1 + d2) / 10, rel=1e-12)


def test_target_inside_zone_is_caught_when_it_comes_out():
    """Square zone x, y in [10, 20] x [-5, 5]; the target crosses it eastwards at 1 m/s from (15, 0).

    The straight catch (~1.66 s) is inside the zone; the target leaves at x = 20 at t = 5, when the
    vehicle (26.2 m of free path away, 2.6 s) is already waiting: the catch is at exactly t = 5.
    """
    s = scenario(targets=[{"id": "T", "position": [15.0, 0.0], "velocity": [1.0, 0.0]}],
                 obstacles=[{"id": "box", "polygon": [[10, -5], [20, -5], [20, 5], [10, 5]]}])
    problem = problem_from_scenario(s)
    assert float(problem.catch(0, 0, 0.0, 0.0, 0.0)) == pytest.approx(5.0, abs=1e-6)
    plan = solve_exact(problem)
    assert plan.routes[0].visits[0].time_s == pytest.approx(5.0, abs=1e-6)
    assert path_violations(problem.zones, plan.routes[0].path, speed=10.0) == []


def test_target_hidden_then_emerging_from_zone_far_side():
    """The target is inside a zone and comes out late: the first catch is at its exit, not before."""
    s = scenario(targets=[{"id": "T", "position": [0.0, 30.0], "velocity": [0.0, -2.0]}],
                 obstacles=[{"id": "box", "polygon": [[-10, -10], [10, -10], [10, 10], [-10, 10]]}],
                 vehicles=[{"id": "u", "speed": 10.0, "start": [0.0, 40.0]}])
    problem = problem_from_scenario(s)
    # direct chase catches it at y = 30 - 2*t before it enters: 10 t = 10 + 2 t -> t = 1.25
    assert float(problem.catch(0, 0, 0.0, 40.0, 0.0)) == pytest.approx(1.25, rel=1e-12)
    # starting at t = 20 (the target is inside for 10 < t < 20 and leaves at (0, -10) at t = 20) the vehicle
    # goes round the east side: (0, 40) -> (10, 10) -> (10, -10), leaving that corner at time a, then
    # sqrt(100 + (40 - 2u)^2) = 10 (u - a): 96 u^2 + (160 - 200 a) u + (100 a^2 - 1700) = 0
    a = 20 + (math.sqrt(1000) + 20) / 10
    B, C = 160 - 200 * a, 100 * a * a - 1700
    u = (-B + math.sqrt(B * B - 4 * 96 * C)) / (2 * 96)
    assert float(problem.catch(0, 0, 0.0, 40.0, 20.0)) == pytest.approx(u, rel=1e-12)
    assert problem.corners(0, (0.0, 40.0), 20.0, (0.0, 30 - 2 * u), u) in (
        [(10.0, 10.0, pytest.approx(20 + math.sqrt(1000) / 10)), (10.0, -10.0, pytest.approx(a))],
        [(-10.0, 10.0, pytest.approx(20 + math.sqrt(1000) / 10)), (-10.0, -10.0, pytest.approx(a))])


def test_target_that_never_comes_out_is_unreachable(tmp_path, capsys):
    s = {"vehicles": [{"id": "u", "speed": 10.0}], "targets": [{"id": "hidden", "position": [15.0, 0.0]}],
         "obstacles": [{"id": "box", "polygon": [[10, -5], [20, -5], [20, 5], [10, 5]]}]}
    with pytest.raises(UnreachableError, match="hidden"):
        problem_from_scenario(scenario_from_dict(s))
    f = tmp_path / "s.yaml"
    f.write_text(yaml.safe_dump(s))
    assert main(["plan", str(f)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "hidden" in err[0] and "horizon" in err[0]


def test_horizon_cuts_a_late_exit():
    base = {"vehicles": [{"id": "u", "speed": 10.0}],
            "targets": [{"id": "slow", "position": [15.0, 0.0], "velocity": [0.1, 0.0]}],
            "obstacles": [{"id": "box", "polygon": [[10, -5], [20, -5], [20, 5], [10, 5]]}]}
    p = problem_from_scenario(scenario_from_dict(base))          # default horizon: leaves at t = 50
    assert float(p.catch(0, 0, 0.0, 0.0, 0.0)) == pytest.approx(50.0, abs=1e-5)
    with pytest.raises(UnreachableError, match="slow"):
        problem_from_scenario(scenario_from_dict({**base, "planner": {"horizon": 40.0}}))


def test_unreachable_target_is_avoided_when_another_vehicle_can_catch_it():
    """One vehicle's start is walled in (a hole in a ring of zones): the other vehicle takes the target."""
    ring_out = [[-20, -20], [20, -20], [20, 20], [-20, 20]]
    s = scenario_from_dict({
        "vehicles": [{"id": "caged", "speed": 10.0, "start": [0.0, 0.0]},
                     {"id": "free", "speed": 10.0, "start": [40.0, 0.0]}],
        "targets": [{"id": "T", "position": [40.0, 30.0]}],
        "obstacles": [{"id": "n", "polygon": [[-20, 10], [20, 10], [20, 20], [-20, 20]]},
                      {"id": "s", "polygon": [[-20, -20], [20, -20], [20, -10], [-20, -10]]},
                      {"id": "w", "polygon": [[-20, -20], [-10, -20], [-10, 20], [-20, 20]]},
                      {"id": "e", "polygon": [[10, -20], [20, -20], [20, 20], [10, 20]]}]})
    problem = problem_from_scenario(s)
    assert not np.isfinite(problem.catch(0, 0, 0.0, 0.0, 0.0))
    plan = solve_exact(problem)
    assert plan.orders == {"caged": [], "free": ["T"]}
    assert ring_out   # the four zones merge into one ring with a hole


# ------------------------------------------------------------------------------------------
# margin


def test_margin_buffer_is_polygonal_and_keeps_the_margin():
    tri = Polygon([[10, 5], [30, 5], [20, 25]])
    g = grow(tri, 2.0)
    assert len(g.exterior.coords) - 1 <= 6                       # few corners (mitred/bevelled)
    assert g.contains(tri.buffer(2.0 - 1e-9, quad_segs=64))       # contains the true (round) buffer
    assert all(Point(c).distance(tri) >= 2.0 - 1e-9 for c in g.exterior.coords)


def test_margin_paths_keep_distance():
    rng = np.random.default_rng(7)
    obstacles = [{"id": f"z{i}", "polygon": star_polygon(rng, c)} for i, c in enumerate([(0, 0), (40, 10)])]
    s = scenario_from_dict({
        "vehicles": [{"id": "u", "speed": 10.0, "start": [-50.0, -40.0]}],
        "targets": [{"id": "a", "position": [60.0, 20.0], "velocity": [-1.0, 0.5]},
                    {"id": "b", "position": [20.0, 40.0], "velocity": [0.5, -0.5]},
                    {"id": "c", "position": [-40.0, 40.0]}],
        "obstacles": obstacles, "planner": {"obstacle_margin": 3.0}})
    problem = problem_from_scenario(s)
    plan = solve_exact(problem)
    for r in plan.routes:
        pts = [p[:2] for p in r.path]
        for a, b in zip(pts, pts[1:]):
            if a != b:
                for o in obstacles:
                    assert LineString([a, b]).distance(Polygon(o["polygon"])) >= 3.0 - 1e-6
        assert path_violations(problem.zones, r.path, speed=10.0) == []


# ------------------------------------------------------------------------------------------
# validation (via the CLI: exit 2 and one line naming the obstacle)


def _plan_file(tmp_path, doc):
    f = tmp_path / "s.yaml"
    f.write_text(yaml.safe_dump(doc))
    return str(f)


BAD = [
    ("bowtie", {"obstacles": [{"id": "bow", "polygon": [[0, 10], [10, 20], [10, 10], [0, 20]]}]},
     ["obstacles[0].polygon", "bow", "simple"]),
    ("two corners", {"obstacles": [{"id": "stick", "polygon": [[0, 10], [10, 20]]}]},
     ["obstacles[0].polygon", "stick", "3"]),
    ("repeated corner", {"obstacles": [{"id": "rep", "polygon": [[0, 10], [10, 20], [0, 10]]}]},
     ["obstacles[0].polygon", "rep", "3"]),
    ("start inside", {"obstacles": [{"id": "ok", "polygon": [[50, 50], [60, 50], [60, 60]]},
                                    {"id": "radar1", "polygon": [[-5, -5], [5, -5], [0, 5]]}]},
     ["obstacles[1].polygon", "radar1", "u", "start"]),
    ("home inside", {"vehicles": [{"id": "u", "speed": 10.0, "home": [20.0, 10.0]}],
                     "obstacles": [{"id": "radar1", "polygon": [[10, 5], [30, 5], [20, 25]]}]},
     ["obstacles[0].polygon", "radar1", "u", "home"]),
    ("start in margin", {"obstacles": [{"id": "near", "polygon": [[1, -5], [10, -5], [10, 5], [1, 5]]}],
                         "planner": {"obstacle_margin": 2.0}},
     ["obstacles[0].polygon", "near", "u", "margin"]),
    ("start inside merged zones", {"obstacles": [{"id": "left", "polygon": [[-5, -5], [0, -5], [0, 5], [-5, 5]]},
                                                 {"id": "right", "polygon": [[0, -5], [5, -5], [5, 5], [0, 5]]}],
                                   "vehicles": [{"id": "u", "speed": 10.0, "start": [0.0, 1.0]}]},
     ["obstacles[0].polygon", "left", "u", "start"]),
]


@pytest.mark.parametrize("label,extra,needles", BAD, ids=[b[0] for b in BAD])
def test_bad_zones_one_line_exit_2(tmp_path, capsys, label, extra, needles):
    doc = {"vehicles": [{"id": "u", "speed": 10.0}], "targets": [{"id": "T", "position": [40.0, 0.0]}]}
    doc.update(extra)
    assert main(["plan", _plan_file(tmp_path, doc)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    for needle in needles:
        assert needle in err[0], (needle, err[0])


def test_start_on_zone_boundary_is_allowed_and_overlaps_merge(tmp_path, capsys):
    doc = {"vehicles": [{"id": "u", "speed": 10.0, "start": [0.0, 0.0]}],
           "targets": [{"id": "T", "position": [30.0, 0.0]}],
           "obstacles": [{"id": "a", "polygon": [[0, -5], [10, -5], [10, 5], [0, 5]]},
                         {"id": "b", "polygon": [[8, -8], [20, -8], [20, 2], [8, 2]]},      # overlaps a
                         {"id": "c", "polygon": [[20, -8], [22, -8], [22, 0], [20, 0]]}]}   # touches b
    s = scenario_from_dict(doc)
    problem = problem_from_scenario(s)
    assert problem.zones.union.geom_type == "Polygon"             # merged into one zone
    assert main(["plan", _plan_file(tmp_path, doc), "--json"]) == 0
    path = json.loads(capsys.readouterr().out)["routes"][0]["path"]
    assert [tuple(p[:2]) for p in path[:3]] == [(0, 0), (0, 5), (10, 5)]
    assert path_violations(problem.zones, path, speed=10.0) == []


def test_scenario_error_is_a_value_error_line():
    with pytest.raises(ScenarioError, match=r"obstacles\[0\]\.polygon: obstacle bow is not a simple polygon"):
        scenario(obstacles=[{"id": "bow", "polygon": [[0, 10], [10, 20], [10, 10], [0, 20]]}])


def test_obstacle_configs_load_and_plan():
    for name in ("obstacle_wall", "obstacle_paper_triangle", "obstacle_three", "obstacle_eight"):
        s = load_scenario(f"configs/{name}.yaml")
        problem = problem_from_scenario(s)
        if problem.n <= 8:
            plan = solve_exact(problem)
            for r in plan.routes:
                assert path_violations(problem.zones, r.path, speed=problem.speed[problem.vehicle_ids.index(r.vehicle)]) == []


def test_catch_from_the_point_where_a_target_leaves_a_zone():
    """A target caught as it comes out of a wall is on the wall's edge line, rounded either way;
    from there the leg to a target behind the wall runs along the edge and round both corners
    (hand geometry: wall x in [-1, 1], y in [-40, 40]; the target leaves at x = 1)."""
    doc = {"name": "exit", "vehicles": [{"id": "u", "speed": 10.0, "start": [-20.0, 0.0]}],
           "targets": [{"id": "X", "position": [-7.263, -6.74], "velocity": [0.684, 0.0]},
                       {"id": "P", "position": [-35.694, -39.018]}],
           "obstacles": [{"id": "wall", "polygon": [[-1, -40], [1, -40], [1, 40], [-1, 40]]}]}
    p = problem_from_scenario(scenario_from_dict(doc))
    t_exit = (1 + 7.263) / 0.684
    ex, ey = (float(c) for c in p.target_at(0, t_exit))
    hand = (40 - 6.74 + 2 + math.dist((-1, -40), (-35.694, -39.018))) / 10
    for x in (ex, 1.0, float(np.nextafter(1.0, 0.0)), float(np.nextafter(1.0, 2.0))):
        assert float(p.catch(0, 1, x, ey, t_exit)) == pytest.approx(t_exit + hand, abs=1e-6)


RING = [{"id": "n", "polygon": [[-20, 10], [20, 10], [20, 20], [-20, 20]]},
        {"id": "s", "polygon": [[-20, -20], [20, -20], [20, -10], [-20, -10]]},
        {"id": "w", "polygon": [[-20, -20], [-10, -20], [-10, 20], [-20, 20]]},
        {"id": "e", "polygon": [[10, -20], [20, -20], [20, 20], [10, 20]]}]


@pytest.mark.parametrize("vehicle, target", [((0.0, 0.0), (50.0, 0.0)), ((50.0, 0.0), (0.0, 0.0))],
                         ids=["vehicle walled in", "target walled in"])
def test_a_walled_off_target_is_not_said_to_be_inside_a_zone(tmp_path, capsys, vehicle, target):
    """The target stands in the open (shapely: in no zone); only the ring of zones parts it from the
    vehicle. The line said "(it stays inside a no-fly zone)", which sent the operator to the wrong place."""
    from shapely.geometry import Point, Polygon
    assert not any(Polygon(z["polygon"]).intersects(Point(target)) for z in RING)
    f = tmp_path / "s.yaml"
    f.write_text(yaml.safe_dump({"vehicles": [{"id": "u", "speed": 10.0, "start": list(vehicle)}],
                                 "targets": [{"id": "T", "position": list(target)}], "obstacles": RING}))
    assert main(["plan", str(f)]) == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert "targets[0]: target T cannot be caught" in line and "wall it off from every vehicle" in line, line
