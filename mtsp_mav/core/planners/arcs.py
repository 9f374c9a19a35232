"""Arc timing for the MILP planners: convex catch durations, their tangents, and horizons.

A vehicle of speed s leaving target i at time t (where i is at p_i(t) = p_i0 + v_i t)
catches target j after tau_ij(t) seconds, the smallest tau >= 0 with
|d0 + w t + v_j tau| <= s tau (d0 = p_j0 - p_i0, w = v_j - v_i). That set is a
second-order cone in (t, tau), so tau_ij is convex in t on the whole real line and every
tangent line is a global under-estimator. Flying home from i, h_i(t) = |home - p_i(t)| / s,
is a norm of an affine map, so it is convex too. Tangents of the zone-free functions stay
under-estimators when no-fly zones lengthen the real paths.

Vehicles are grouped into classes of interchangeable ones (same speed, start, start time
and home), so a model never carries identical copies of a vehicle.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..intercept import travel_time
from ..problem import Problem
from ..timing import catch_many, positions, zone_free

Array = NDArray[np.float64]

# Tangent lines are lowered by this relative amount, so that rounding can never push one above tau.
TANGENT_SLACK = 1e-9


def vehicle_classes(problem: Problem) -> list[list[int]]:
    """Vehicles grouped into classes of interchangeable ones, in first-appearance order."""
    classes: list[list[int]] = []
    for k in range(problem.k):
        for c in classes:
            if problem.same_vehicle(c[0], k):
                c.append(k)
                break
        else:
            classes.append([k])
    return classes


def tau(problem: Problem, k: int, i, j, t) -> Array:
    """Zone-free catch duration tau_ij(t) for vehicle k (vectorised over i, j, t), along the
    problem's target motion (constant velocity, or Problem.motion)."""
    free = zone_free(problem)
    t = np.asarray(t, dtype=np.float64)
    px, py = positions(problem, i, t, free)
    return catch_many(problem, k, j, px, py, t, free) - t


def require_tangents(problem: Problem) -> None:
    """Tangents under-estimate only convex durations: constant-velocity targets (zones allowed)."""
    if problem.motion is not None:
        raise ValueError("tangents: catch durations along piecewise target tracks are not convex")


def tau_tangent(problem: Problem, k: int, i, j, a) -> tuple[Array, Array]:
    """(value, slope) of tau_ij at a; slope 0 where tau = 0 (a valid subgradient at the minimum)."""
    require_tangents(problem)
    i = np.asarray(i, dtype=np.int64)
    j = np.asarray(j, dtype=np.int64)
    a = np.asarray(a, dtype=np.float64)
    val = tau(problem, k, i, j, a)
    tp, tv = problem.tpos, problem.tvel
    s = float(problem.speed[k])
    vj = tv[j]
    w = tv[j] - tv[i]
    d = (tp[j] - tp[i]) + w * a[..., None] + vj * val[..., None]
    num = np.sum(d * w, axis=-1)
    den = np.sum(d * vj, axis=-1) - s * s * val     # < 0 whenever tau > 0
    with np.errstate(divide="ignore", invalid="ignore"):
        slope = np.where(val > 1e-12, -num / den, 0.0)
    return val, slope


def home_time(problem: Problem, k: int, i, t) -> Array:
    """Zone-free time to fly home from target i's position at time t."""
    px, py = positions(problem, i, t, zone_free(problem))
    return travel_time(px, py, problem.home[k, 0], problem.home[k, 1], problem.speed[k])


def home_tangent(problem: Problem, k: int, i, a) -> tuple[Array, Array]:
    """(value, slope) of the home-flight duration from target i at time a."""
    require_tangents(problem)
    i = np.asarray(i, dtype=np.int64)
    a = np.asarray(a, dtype=np.float64)
    e = problem.home[k] - (problem.tpos[i] + problem.tvel[i] * a[..., None])
    dist = np.hypot(e[..., 0], e[..., 1])
    s = float(problem.speed[k])
    with np.errstate(divide="ignore", invalid="ignore"):
        slope = np.where(dist > 1e-12, -np.sum(e * problem.tvel[i], axis=-1) / (dist * s), 0.0)
    return dist / s, slope


def argmin_convex(f, lo: Array, hi: Array, iters: int = 60) -> Array:
    """Golden-section minimiser of a vectorised convex function f on [lo, hi] (elementwise)."""
    g = (np.sqrt(5.0) - 1) / 2
    a, b = lo.astype(np.float64).copy(), hi.astype(np.float64).copy()
    c = b - g * (b - a)
    d = a + g * (b - a)
    fc, fd = f(c), f(d)
    for _ in range(iters):
        left = fc < fd
        b = np.where(left, d, b)
        a = np.where(left, a, c)
        c_new = b - g * (b - a)
        d_new = a + g * (b - a)
        c, d = c_new, d_new
        fc, fd = f(c), f(d)
    return (a + b) / 2


@dataclass(frozen=True)
class Horizon:
    """Bounds on every target's catch time in any plan no worse than `upper` (the incumbent)."""

    upper: float
    lo: Array          # (n,) earliest possible catch of each target (by any vehicle)
    hi: Array          # (n,) latest useful catch time
    idle: Array        # (K,) return time of each vehicle if unused
    first: Array       # (K, n) catch time of j straight from vehicle k's start (exact, zone-aware)
    cap: Array         # (K,) latest return of each vehicle (so latest catch by it) in such plans


def idle_returns(problem: Problem) -> Array:
    """(K,) return time of each vehicle flying straight home unused: no route of it returns earlier."""
    return np.array([float(problem.go_home(k, problem.start[k, 0], problem.start[k, 1], problem.start_time[k]))
                     for k in range(problem.k)])


def return_caps(problem: Problem, upper: float, idle: Array) -> Array:
    """(K,) latest return of each vehicle in any plan of value <= upper.

    Makespan: upper. Total: upper minus the other vehicles' idle returns (every vehicle returns
    no earlier than its idle return), so each vehicle has its own cap; a vehicle whose idle
    return is late (a late start, a far home) may return later than the others."""
    if problem.objective == "makespan":
        return np.full(problem.k, upper)
    return upper - (idle.sum() - idle)


def horizon(problem: Problem, upper: float, slack: float = 1e-6) -> Horizon:
    """Time window of each target for plans with value <= upper (makespan or total).

    A target is caught no later than its vehicle returns, and the window must hold for
    whichever vehicle catches it, so its end is the largest of the vehicles' return caps."""
    n, K = problem.n, problem.k
    first = np.empty((K, n))
    for k in range(K):
        first[k] = catch_many(problem, k, np.arange(n), problem.start[k, 0], problem.start[k, 1],
                              problem.start_time[k])
    idle = idle_returns(problem)
    lo = first.min(axis=0) if K else np.zeros(n)
    up = upper * (1 + slack) + slack
    cap = return_caps(problem, up, idle)
    hi = np.full(n, float(cap.max()) if K else up)
    hi = np.maximum(hi, lo)
    return Horizon(up, lo, hi, idle, first, cap)


def simple_lower_bound(problem: Problem) -> float:
    """A cheap proven bound: each target's direct catch then straight home, and idle returns."""
    hz = horizon(problem, np.inf)
    if problem.n == 0:
        return float(hz.idle.max() if problem.objective == "makespan" else hz.idle.sum()) if problem.k else 0.0
    ret = np.empty((problem.k, problem.n))
    for k in range(problem.k):
        ret[k] = hz.first[k] + home_time(problem, k, np.arange(problem.n), hz.first[k])
    if problem.objective == "makespan":
        return float(max(ret.min(axis=0).max(), hz.idle.max()))
    return float(hz.idle.sum() + (ret - hz.idle[:, None]).min(axis=0).max())
