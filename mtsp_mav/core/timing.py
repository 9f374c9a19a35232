"""One timing model for every planner and the evaluator: where a target is, when a vehicle
catches it, when the vehicle is home (pure; no I/O).

`Timing` is the protocol. Three models implement it: the constant-velocity closed form
(`ClosedForm`, `intercept.catch_time`), piecewise target tracks (`piecewise.PiecewiseMotion`)
and no-fly zones (`zones.FreeSpace`, targets at constant velocity, paths around the zones).
`Problem.timing` is the problem's model; `Problem.catch`, `go_home` and `target_at` call it.

Planners time many candidates at once, so the batched forms `catch_many` and `positions`
take arrays of target indices: a model that has them vectorised (the closed form: one numpy
expression, the planners' fast path) is called directly, any other target by target.
`catch_and_place` is the step every planner chains: the catch time and where it happens.
"""
from __future__ import annotations

import weakref
from dataclasses import dataclass
from typing import Any, Callable, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .intercept import delay_of, travel_time

Array = NDArray[np.float64]


class Timing(Protocol):
    """A timing model; `problem` supplies the vehicles (speed, home) and the targets' prior."""

    def target_at(self, problem: Any, j: int, t: ArrayLike) -> tuple[Array, Array]:
        """Target j's position at absolute times t."""
        ...

    def catch(self, problem: Any, k: int, j: int, px: ArrayLike, py: ArrayLike, t: ArrayLike) -> Array:
        """Earliest time vehicle k, at (px, py) at time t, catches target j (broadcast)."""
        ...

    def go_home(self, problem: Any, k: int, px: ArrayLike, py: ArrayLike, t: ArrayLike) -> Array:
        """Time vehicle k, at (px, py) at time t, is home (broadcast)."""
        ...


class ClosedForm:
    """Targets at constant velocity (tpos, tvel), straight flights: every time in closed form,
    vectorised over target indices too."""

    def target_at(self, problem: Any, j: int, t: ArrayLike) -> tuple[Array, Array]:
        return self.positions(problem, j, t)

    def catch(self, problem: Any, k: int, j: int, px: ArrayLike, py: ArrayLike, t: ArrayLike) -> Array:
        return self.catch_many(problem, k, j, px, py, t)

    def go_home(self, problem: Any, k: int, px: ArrayLike, py: ArrayLike, t: ArrayLike) -> Array:
        return np.asarray(t, dtype=np.float64) + travel_time(px, py, problem.home[k, 0], problem.home[k, 1],
                                                             problem.speed[k])

    @staticmethod
    def positions(problem: Any, j: ArrayLike, t: ArrayLike) -> tuple[Array, Array]:
        c = _columns(problem)
        t = np.asarray(t, dtype=np.float64)
        with np.errstate(invalid="ignore"):   # t = inf (never caught) with a zero velocity component: nan, not a warning
            return c.qx[j] + c.vx[j] * t, c.qy[j] + c.vy[j] * t

    @staticmethod
    def catch_many(problem: Any, k: int, j: ArrayLike, px: ArrayLike, py: ArrayLike, t: ArrayLike) -> Array:
        c = _columns(problem)
        t = np.asarray(t, dtype=np.float64)
        vx, vy = c.vx[j], c.vy[j]
        return t + delay_of(c.qx[j] + vx * t - px, c.qy[j] + vy * t - py, vx, vy, c.a[k][j])

    @staticmethod
    def catch_and_place(problem: Any, k: int, j: NDArray[np.int64], px: ArrayLike, py: ArrayLike,
                        t: ArrayLike) -> tuple[Array, Array, Array]:
        """catch_many and positions fused: the heuristic's inner step (catch times are finite here)."""
        c = _columns(problem)
        qx, qy, vx, vy = c.qx[j], c.qy[j], c.vx[j], c.vy[j]
        tc = t + delay_of(qx + vx * t - px, qy + vy * t - py, vx, vy, c.a[k][j])
        return tc, qx + vx * tc, qy + vy * tc


@dataclass(frozen=True, eq=False)
class _Columns:
    """A problem's targets as contiguous columns, and speed^2 - |v|^2 per vehicle and target."""

    qx: Array
    qy: Array
    vx: Array
    vy: Array
    a: Array   # (K, n)


_COLUMNS: "weakref.WeakKeyDictionary[Any, _Columns]" = weakref.WeakKeyDictionary()


def _columns(problem: Any) -> _Columns:
    """The closed form's per-problem constants, computed once (a Problem is frozen)."""
    c = _COLUMNS.get(problem)
    if c is None:
        vx, vy = problem.tvel[:, 0].copy(), problem.tvel[:, 1].copy()
        a = np.asarray(problem.speed, dtype=np.float64)[:, None] ** 2 - (vx * vx + vy * vy)[None, :]
        c = _COLUMNS[problem] = _Columns(problem.tpos[:, 0].copy(), problem.tpos[:, 1].copy(), vx, vy, a)
    return c


CLOSED_FORM = ClosedForm()


def zone_free(problem: Any) -> Timing:
    """The problem's target motion with straight flights (zones ignored): what the tangent
    MILP's convex durations and the zone-free bounds are built on."""
    return problem.motion if problem.motion is not None else CLOSED_FORM


def catch_many(problem: Any, k: int, j: ArrayLike, px: ArrayLike, py: ArrayLike, t: ArrayLike,
               timing: Timing | None = None) -> Array:
    """Catch times of targets j (an index array, broadcast with px, py, t) by vehicle k under
    `timing` (default: the problem's)."""
    tm = problem.timing if timing is None else timing
    j = np.asarray(j, dtype=np.int64)
    many = getattr(tm, "catch_many", None)
    if many is not None:
        return many(problem, k, j, px, py, t)
    return _per_target(lambda u, x, y, tu: tm.catch(problem, k, u, x, y, tu), j, px, py, t)


def positions(problem: Any, j: ArrayLike, t: ArrayLike, timing: Timing | None = None) -> tuple[Array, Array]:
    """Positions of targets j (an index array, broadcast with t) at times t."""
    tm = problem.timing if timing is None else timing
    j = np.asarray(j, dtype=np.int64)
    many = getattr(tm, "positions", None)
    if many is not None:
        return many(problem, j, t)
    x = _per_target(lambda u, tu: tm.target_at(problem, u, tu)[0], j, t)
    y = _per_target(lambda u, tu: tm.target_at(problem, u, tu)[1], j, t)
    return x, y


def catch_and_place(problem: Any, k: int, j: ArrayLike, px: ArrayLike, py: ArrayLike,
                    t: ArrayLike) -> tuple[Array, Array, Array]:
    """(time, east, north) of vehicle k's catches of targets j from states (px, py, t)."""
    fused = getattr(problem.timing, "catch_and_place", None)
    if fused is not None:
        return fused(problem, k, np.asarray(j, dtype=np.int64), px, py, t)
    tc = catch_many(problem, k, j, px, py, t)
    x, y = positions(problem, j, tc)
    return tc, x, y


def _per_target(f: Callable[..., Array], j: NDArray[np.int64], *args: ArrayLike) -> Array:
    """f(u, *args restricted to j == u) for every distinct target u, scattered back into the broadcast shape."""
    shape = np.broadcast_shapes(j.shape, *(np.shape(a) for a in args))
    jb = np.broadcast_to(j, shape)
    ab = [np.broadcast_to(np.asarray(a, dtype=np.float64), shape) for a in args]
    out = np.empty(shape)
    for u in np.unique(jb):
        m = jb == u
        out[m] = f(int(u), *(a[m] for a in ab))
    return out
