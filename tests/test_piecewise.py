"""Catches of targets on piecewise-linear tracks, against an independent grid-and-bisection search."""
import dataclasses
import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from mtsp_mav.core.evaluate import route_times
from mtsp_mav.core.intercept import catch_time
from mtsp_mav.core.piecewise import PiecewiseMotion, Segments, with_tracks
from mtsp_mav.core.planners.exact import solve_exact
from mtsp_mav.core.problem import problem_from_scenario

from helpers import random_scenario


# -- independent truth ------------------------------------------------------------------------------
def true_pos(track, before, t):
    """Target position by plain scalar interpolation (written apart from mtsp_mav.core.piecewise)."""
    t0, e0, n0 = track[0]
    if t <= t0:
        return e0 + before[0] * (t - t0), n0 + before[1] * (t - t0)
    for (ta, ea, na), (tb, eb, nb) in zip(track, track[1:]):
        if t <= tb:
            f = (t - ta) / (tb - ta)
            return ea + (eb - ea) * f, na + (nb - na) * f
    return track[-1][1], track[-1][2]


def true_catch(track, before, p, t, s, grid=0.05):
    """First tau >= t with |q(tau) - p| <= s (tau - t): scan a fine grid for the first sign change,
    then bisect inside that cell (no use of monotonicity beyond the cell)."""
    def g(tau):
        e, n = true_pos(track, before, tau)
        return math.hypot(e - p[0], n - p[1]) - s * (tau - t)
    if g(t) <= 0:
        return t
    lo = t
    while True:
        hi = lo + grid
        if g(hi) <= 0:
            break
        lo = hi
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if g(mid) <= 0 else (mid, hi)
    return hi


def random_track(rng, s, n_pts=None, t_first=None):
    n_pts = n_pts or int(rng.integers(1, 6))
    t = float(rng.uniform(0, 10)) if t_first is None else t_first
    e, n = (float(x) for x in rng.uniform(-100, 100, 2))
    pts = [(t, e, n)]
    for _ in range(n_pts - 1):
        dt = float(rng.uniform(0.5, 15))
        spd = 0.0 if rng.random() < 0.2 else float(rng.uniform(0, 0.9)) * s
        ang = float(rng.uniform(0, 2 * math.pi))
        t, e, n = t + dt, e + spd * dt * math.cos(ang), n + spd * dt * math.sin(ang)
        pts.append((t, e, n))
    ang = float(rng.uniform(0, 2 * math.pi))
    before = (0.5 * s * math.cos(ang), 0.5 * s * math.sin(ang)) if rng.random() < 0.5 else (0.0, 0.0)
    return pts, before


@pytest.mark.parametrize("seed", range(25))
def test_catch_matches_grid_search(seed):
    rng = np.random.default_rng(seed)
    s = float(rng.uniform(8, 15))
    track, before = random_track(rng, s)
    seg = Segments.build(track, before)
    px = rng.uniform(-150, 150, 8)
    py = rng.uniform(-150, 150, 8)
    t = rng.uniform(-5, track[-1][0] + 5, 8)
    got = seg.catch(px[:, None], py[:, None], t[None, :], s)   # (8, 8), the DP's broadcasting shape
    assert got.shape == (8, 8)
    for a in range(8):
        for b in range(8):
            want = true_catch(track, before, (px[a], py[a]), t[b], s)
            assert got[a, b] == pytest.approx(want, abs=1e-7), (a, b)
            e, n = seg.position(got[a, b])
            assert math.hypot(e - px[a], n - py[a]) == pytest.approx(s * (got[a, b] - t[b]), abs=1e-6)


def test_position_matches_scalar_interpolation():
    rng = np.random.default_rng(5)
    track, before = random_track(rng, 10.0, n_pts=5)
    before = (1.0, -2.0)
    seg = Segments.build(track, before)
    ts = np.linspace(track[0][0] - 10, track[-1][0] + 10, 301)
    e, n = seg.position(ts)
    for i, t in enumerate(ts):
        assert (e[i], n[i]) == pytest.approx(true_pos(track, before, t), abs=1e-9)


@settings(max_examples=150, deadline=None)
@given(seed=st.integers(0, 10**6), t1=st.floats(-10, 60), dt=st.floats(0, 40),
       px=st.floats(-200, 200), py=st.floats(-200, 200))
def test_fifo(seed, t1, dt, px, py):
    rng = np.random.default_rng(seed)
    s = float(rng.uniform(8, 15))
    track, before = random_track(rng, s)
    seg = Segments.build(track, before)
    c1, c2 = seg.catch(px, py, [t1, t1 + dt], s)
    assert c1 >= t1 and c2 >= t1 + dt
    assert c1 <= c2 + 1e-9


def test_one_segment_equals_closed_form():
    rng = np.random.default_rng(11)
    for _ in range(50):
        s = float(rng.uniform(8, 15))
        q0 = rng.uniform(-100, 100, 2)
        v = rng.uniform(-0.6, 0.6, 2) * s / math.sqrt(2)
        horizon = 1e5
        track = [(0.0, *q0), (horizon, *(q0 + v * horizon))]
        seg = Segments.build(track, v)   # the same line before t = 0 too
        p = rng.uniform(-100, 100, (20, 2))
        t = rng.uniform(-10, 50, 20)
        got = seg.catch(p[:, 0], p[:, 1], t, s)
        want = catch_time(p[:, 0], p[:, 1], t, q0[0], q0[1], v[0], v[1], s)
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-9)


def test_before_first_point_uses_scenario_velocity_or_holds():
    rng = np.random.default_rng(2)
    problem = problem_from_scenario(random_scenario(rng, 2, 1))
    tracks = {tid: [(20.0, 0.0, 0.0), (30.0, 10.0, 0.0)] for tid in problem.target_ids}
    p = with_tracks(problem, tracks)
    e, n = p.target_at(0, 10.0)
    assert (float(e), float(n)) == pytest.approx((-10 * problem.tvel[0, 0], -10 * problem.tvel[0, 1]))
    h = with_tracks(problem, tracks, before="hold")
    assert tuple(float(c) for c in h.target_at(1, 10.0)) == (0.0, 0.0)
    assert tuple(float(c) for c in h.target_at(1, 99.0)) == (10.0, 0.0)


def test_rejects_fast_segments_and_zones():
    rng = np.random.default_rng(3)
    problem = problem_from_scenario(random_scenario(rng, 1, 1))
    fast = [(0.0, 0.0, 0.0), (1.0, float(problem.speed[0]) + 1, 0.0)]
    with pytest.raises(ValueError, match="not slower"):
        with_tracks(problem, [fast])
    with pytest.raises(ValueError, match="increase"):
        PiecewiseMotion.from_tracks([[(1.0, 0, 0), (1.0, 1, 1)]])
    motion = PiecewiseMotion.from_tracks([[(0.0, 0.0, 0.0)]])
    with pytest.raises(ValueError, match="zones"):
        dataclasses.replace(problem, zones=object(), motion=motion)
    with pytest.raises(ValueError, match="zones"):
        with_tracks(dataclasses.replace(problem, zones=object()), [[(0.0, 0.0, 0.0)]])


# -- the exact DP on piecewise tracks -----------------------------------------------------------------
def brute_force_tracks(problem, tracks, befores):
    """Optimum over every assignment and order, timed with the independent grid-and-bisection catch."""
    n, K = problem.n, problem.k

    def route(k, order):
        x, y = problem.start[k]
        t = float(problem.start_time[k])
        for j in order:
            t = true_catch(tracks[j], befores[j], (x, y), t, float(problem.speed[k]), grid=0.5)
            x, y = true_pos(tracks[j], befores[j], t)
        return t + math.hypot(problem.home[k, 0] - x, problem.home[k, 1] - y) / problem.speed[k]

    best = math.inf
    for assign in itertools.product(range(K), repeat=n):
        per = [[j for j in range(n) if assign[j] == k] for k in range(K)]
        rets = []
        for k in range(K):
            rets.append(min(route(k, o) for o in itertools.permutations(per[k])))
        val = max(rets) if problem.objective == "makespan" else sum(rets)
        best = min(best, val)
    return best


@pytest.mark.parametrize("seed", range(6))
def test_exact_dp_with_tracks_matches_brute_force(seed):
    rng = np.random.default_rng(100 + seed)
    n, k = (4, 2) if seed % 2 else (3, 2)
    problem = problem_from_scenario(random_scenario(rng, n, k, objective="total" if seed % 3 == 2 else "makespan"))
    slowest = float(np.min(problem.speed))
    pairs = [random_track(rng, slowest, n_pts=int(rng.integers(2, 5)), t_first=float(rng.uniform(-5, 5)))
             for _ in range(n)]
    tracks = [tr for tr, _ in pairs]
    p = with_tracks(problem, dict(zip(problem.target_ids, tracks)), before="scenario")
    befores = [tuple(problem.tvel[j]) for j in range(n)]
    plan = solve_exact(p)
    assert plan.status == "optimal"
    assert plan.value == pytest.approx(brute_force_tracks(p, tracks, befores), rel=1e-7)
    # the plan's catches are on the tracks
    for r in plan.routes:
        for v in r.visits:
            j = p.target_ids.index(v.target)
            assert v.position == pytest.approx(true_pos(tracks[j], befores[j], v.time_s), abs=1e-6)


def test_constant_velocity_track_gives_the_same_plan_as_the_closed_form():
    rng = np.random.default_rng(7)
    problem = problem_from_scenario(random_scenario(rng, 5, 2))
    horizon = 1e4
    tracks = {tid: [(0.0, *problem.tpos[j]), (horizon, *(problem.tpos[j] + problem.tvel[j] * horizon))]
              for j, tid in enumerate(problem.target_ids)}
    a, b = solve_exact(problem), solve_exact(with_tracks(problem, tracks))
    assert b.value == pytest.approx(a.value, rel=1e-11)
    assert a.orders == b.orders
    times, _ = route_times(with_tracks(problem, tracks), 0, [0, 1])
    assert times == pytest.approx(route_times(problem, 0, [0, 1])[0], rel=1e-11)
