"""Catch-time properties against independent truth: the geometry of the meeting point."""
import math

import numpy as np
from hypothesis import given, settings, strategies as st

from mtsp_mav.core.intercept import catch_time

coord = st.floats(-1e4, 1e4, allow_nan=False)
time_ = st.floats(0, 1e3, allow_nan=False)
speed = st.floats(1.0, 50.0)
ratio = st.floats(0.0, 0.95)
angle = st.floats(0, 2 * math.pi)


@settings(max_examples=400, deadline=None)
@given(px=coord, py=coord, t=time_, qx=coord, qy=coord, s=speed, r=ratio, a=angle)
def test_vehicle_and_target_meet_at_reported_time(px, py, t, qx, qy, s, r, a):
    vx, vy = r * s * math.cos(a), r * s * math.sin(a)
    tc = float(catch_time(px, py, t, qx, qy, vx, vy, s))
    assert tc >= t
    target = (qx + vx * tc, qy + vy * tc)
    flown = s * (tc - t)
    dist = math.hypot(target[0] - px, target[1] - py)
    # the straight flight of length s * (tc - t) ends exactly at the target's position
    assert abs(dist - flown) <= 1e-9 * max(1.0, flown, abs(qx) + abs(qy) + abs(px) + abs(py))


@settings(max_examples=200, deadline=None)
@given(px=coord, py=coord, qx=coord, qy=coord, s=speed, r=ratio, a=angle,
       t0=time_, dt=st.floats(0, 100))
def test_arrival_is_non_decreasing_in_departure(px, py, qx, qy, s, r, a, t0, dt):
    """FIFO: leaving later from the same point never catches the target earlier."""
    vx, vy = r * s * math.cos(a), r * s * math.sin(a)
    early = float(catch_time(px, py, t0, qx, qy, vx, vy, s))
    late = float(catch_time(px, py, t0 + dt, qx, qy, vx, vy, s))
    assert late >= early - 1e-9 * max(1.0, early)


def test_catch_is_vectorised_and_matches_bisection():
    """Broadcasting over arrays gives what a bisection on |d + v tau| = s tau gives, point by point."""
    rng = np.random.default_rng(7)
    p = rng.uniform(-100, 100, (50, 2))
    q = rng.uniform(-100, 100, (50, 2))
    v = rng.uniform(-4, 4, (50, 2))
    t = rng.uniform(0, 10, 50)
    tc = catch_time(p[:, 0], p[:, 1], t, q[:, 0], q[:, 1], v[:, 0], v[:, 1], 10.0)
    for i in range(50):
        d = q[i] + v[i] * t[i] - p[i]
        lo, hi = 0.0, 1e4
        for _ in range(200):
            mid = (lo + hi) / 2
            if 10.0 * mid - math.hypot(*(d + v[i] * mid)) < 0:
                lo = mid
            else:
                hi = mid
        assert math.isclose(tc[i], t[i] + hi, rel_tol=1e-12, abs_tol=1e-12)


def test_catch_of_target_at_vehicle_is_immediate():
    assert float(catch_time(3.0, 4.0, 2.0, 3.0 - 2.0, 4.0 - 2.0, 1.0, 1.0, 10.0)) == 2.0
