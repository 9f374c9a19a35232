"""Earliest catch of a constant-velocity target by a constant-speed vehicle, in closed form.

A vehicle at point p at time t, flying at speed s, meets a target that is at q at time t
and moves with velocity v after tau seconds, where |d + v tau| = s tau and d = q - p.
Squaring gives a tau^2 - 2 b tau - |d|^2 = 0 with a = s^2 - |v|^2 > 0 and b = d.v, whose
only non-negative root is written in the form that avoids cancellation for either sign
of b. Everything is vectorised over numpy broadcasting.
"""
from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.float64]


def catch_delay(dx: ArrayLike, dy: ArrayLike, vx: ArrayLike, vy: ArrayLike, speed: ArrayLike) -> Array:
    """Seconds until the catch, for relative offset d = target - vehicle and target velocity v.

    Requires |v| < speed (validated at scenario load); returns 0 where d = 0.
    """
    dx, dy, vx, vy, s = (np.asarray(x, dtype=np.float64) for x in (dx, dy, vx, vy, speed))
    return delay_of(dx, dy, vx, vy, s * s - (vx * vx + vy * vy))


def delay_of(dx: Array, dy: Array, vx: Array, vy: Array, a: Array) -> Array:
    """catch_delay on float arrays with a = speed^2 - |v|^2 given (the planners' fast path keeps a per target)."""
    b = dx * vx + dy * vy
    dd = dx * dx + dy * dy
    root = np.sqrt(b * b + a * dd)
    with np.errstate(divide="ignore", invalid="ignore"):
        big = root + np.abs(b)
        # b >= 0: tau = (b + root) / a ; b < 0: tau = dd / (root - b) (same root, no cancellation)
        tau = np.where(b >= 0, big / a, dd / big)
    return np.where(dd > 0, tau, 0.0)


def catch_time(
    px: ArrayLike, py: ArrayLike, t: ArrayLike,
    qx0: ArrayLike, qy0: ArrayLike, vx: ArrayLike, vy: ArrayLike, speed: ArrayLike,
) -> Array:
    """Absolute time of the earliest catch from (px, py) at time t of a target at (qx0, qy0) at t = 0."""
    t = np.asarray(t, dtype=np.float64)
    vx = np.asarray(vx, dtype=np.float64)
    vy = np.asarray(vy, dtype=np.float64)
    dx = np.asarray(qx0) + vx * t - np.asarray(px)
    dy = np.asarray(qy0) + vy * t - np.asarray(py)
    return t + catch_delay(dx, dy, vx, vy, speed)


def travel_time(px: ArrayLike, py: ArrayLike, qx: ArrayLike, qy: ArrayLike, speed: ArrayLike) -> Array:
    """Seconds to fly straight from p to a fixed point q."""
    return np.hypot(np.asarray(qx) - np.asarray(px), np.asarray(qy) - np.asarray(py)) / np.asarray(speed)
