"""Exact catch times of targets on piecewise-linear tracks (pure; no I/O).

A target follows timed points (t, east, north), linear in between. After its last point it
holds still there; before its first point it moves at a constant velocity that ends at the
first point (by default the problem's own velocity, `Problem.tvel`, so a track that starts
later than the mission continues the scenario's constant-velocity prior; pass
`before="hold"` to hold at the first point instead).

Timing. A vehicle at p at time t, flying at speed s, catches a target with position q(.) at
the first tau >= t with f(tau) = |q(tau) - p| - s (tau - t) <= 0. With every segment slower
than the vehicle, f strictly decreases, so the catch is unique and FIFO holds (leaving later
never catches earlier), and the exact solver's "earliest is best" argument carries over.
Segment by segment: on segment i, q agrees with a line moving at that segment's constant
velocity; the closed-form catch of that line from (p, t) (`intercept.catch_delay`) is the true
catch exactly when it falls inside the segment, and the true catch lies in the first segment
(in time, ending after t) whose line catch falls before its end. Everything is vectorised
over numpy broadcasting, in the shape the subset DP passes.

Plug in with `with_tracks(problem, tracks)` (it sets `Problem.motion`, a `timing.Timing`);
every planner and the evaluator then time everything along the tracks. Catch durations along a track are not convex,
so the tangent MILP is not built for such problems (`milp` gives the DP's bound and plan, or the
heuristic's); zones cannot be combined with a motion.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .intercept import catch_delay
from .timing import CLOSED_FORM

Array = NDArray[np.float64]
Point = tuple[float, float, float]


@dataclass(frozen=True, eq=False)
class Segments:
    """One target's motion as consecutive constant-velocity segments covering all time.

    Segment i runs from start[i] to end[i] (the first starts at -inf, the last ends at +inf);
    its line is q(tau) = ref_pos[i] + vel[i] (tau - ref_t[i]) for all tau.
    """

    times: Array      # (m,) the track's point times, increasing
    points: Array     # (m, 2)
    before_vel: Array  # (2,) velocity before the first point
    start: Array      # (m + 1,)
    end: Array        # (m + 1,)
    ref_t: Array      # (m + 1,)
    ref_pos: Array    # (m + 1, 2)
    vel: Array        # (m + 1, 2)

    @property
    def max_speed(self) -> float:
        return float(np.max(np.hypot(self.vel[:, 0], self.vel[:, 1])))

    @staticmethod
    def build(track: Sequence[Point], before_vel: Sequence[float] = (0.0, 0.0)) -> "Segments":
        pts = np.asarray(track, dtype=np.float64).reshape(-1, 3)
        if len(pts) == 0:
            raise ValueError("piecewise: a track needs at least one point")
        if not np.all(np.isfinite(pts)):
            raise ValueError("piecewise: track values must be finite")
        if np.any(np.diff(pts[:, 0]) <= 0):
            raise ValueError("piecewise: track times must increase strictly")
        times, xy = pts[:, 0].copy(), pts[:, 1:].copy()
        bv = np.asarray(before_vel, dtype=np.float64).reshape(2)
        dt = np.diff(times)
        inner_vel = np.diff(xy, axis=0) / dt[:, None] if len(times) > 1 else np.zeros((0, 2))
        start = np.concatenate([[-math.inf], times])
        end = np.concatenate([times, [math.inf]])
        ref_t = np.concatenate([[times[0]], times])          # every line is anchored at a track point
        ref_pos = np.vstack([xy[:1], xy])
        vel = np.vstack([bv[None, :], inner_vel, np.zeros((1, 2))])
        return Segments(times, xy, bv, start, end, ref_t, ref_pos, vel)

    def position(self, t: ArrayLike) -> tuple[Array, Array]:
        t = np.asarray(t, dtype=np.float64)
        x = np.interp(t, self.times, self.points[:, 0])
        y = np.interp(t, self.times, self.points[:, 1])
        early = np.minimum(t - self.times[0], 0.0)
        return x + self.before_vel[0] * early, y + self.before_vel[1] * early

    def catch(self, px: ArrayLike, py: ArrayLike, t: ArrayLike, speed: float) -> Array:
        """Earliest catch time from (px, py) at time t (broadcast) at the given speed."""
        px, py, t = np.broadcast_arrays(*(np.asarray(a, dtype=np.float64) for a in (px, py, t)))
        out = np.full(t.shape, np.nan)
        todo = np.ones(t.shape, dtype=bool)
        t_min = float(np.min(t)) if t.size else 0.0
        for i in range(len(self.start)):
            if self.end[i] <= t_min and i + 1 < len(self.start):
                continue   # ends before every departure: it cannot hold the catch
            vx, vy = self.vel[i]
            # the segment's line, evaluated at the departure time
            qx = self.ref_pos[i, 0] + vx * (t - self.ref_t[i])
            qy = self.ref_pos[i, 1] + vy * (t - self.ref_t[i])
            tc = t + catch_delay(qx - px, qy - py, vx, vy, speed)
            hit = todo & (tc <= self.end[i]) & (self.end[i] > t)
            out = np.where(hit, tc, out)
            todo &= ~hit
            if not todo.any():
                break
        return out


@dataclass(frozen=True, eq=False)
class PiecewiseMotion:
    """Piecewise-linear tracks for every target of a Problem, as its `motion` (indexed like its targets)."""

    tracks: tuple[Segments, ...]

    @staticmethod
    def from_tracks(tracks: Sequence[Sequence[Point]], before: Sequence[Sequence[float]] | None = None) -> "PiecewiseMotion":
        """One track per target; `before[j]` is target j's velocity before its first point (default: hold)."""
        if before is not None and len(before) != len(tracks):
            raise ValueError("piecewise: one `before` velocity per track")
        return PiecewiseMotion(tuple(Segments.build(tr, (0.0, 0.0) if before is None else before[j])
                                     for j, tr in enumerate(tracks)))

    def check(self, problem: Any) -> None:
        """Every segment must be slower than the slowest vehicle (else catches are not FIFO)."""
        if len(self.tracks) != problem.n:
            raise ValueError(f"piecewise: {len(self.tracks)} tracks for {problem.n} targets")
        slowest = float(np.min(problem.speed)) if problem.k else math.inf
        for j, seg in enumerate(self.tracks):
            if seg.max_speed >= slowest:
                raise ValueError(f"piecewise: target {problem.target_ids[j]} moves at {seg.max_speed:.3f} m/s on "
                                 f"some segment, not slower than the slowest vehicle ({slowest:.3f} m/s)")

    def target_at(self, problem: Any, j: int, t: ArrayLike) -> tuple[Array, Array]:
        return self.tracks[j].position(t)

    def catch(self, problem: Any, k: int, j: int, px: ArrayLike, py: ArrayLike, t: ArrayLike) -> Array:
        return self.tracks[j].catch(px, py, t, float(problem.speed[k]))

    def go_home(self, problem: Any, k: int, px: ArrayLike, py: ArrayLike, t: ArrayLike) -> Array:
        return CLOSED_FORM.go_home(problem, k, px, py, t)   # straight home: the tracks change only the targets


def with_tracks(problem: Any, tracks: Mapping[str, Sequence[Point]] | Sequence[Sequence[Point]], *,
                before: str = "scenario") -> Any:
    """The problem with its targets on the given tracks (by target id, or in target order).

    before="scenario": before its first point a target moves at the problem's velocity `tvel`;
    before="hold": it waits at its first point.
    """
    if problem.zones is not None:
        raise ValueError("piecewise: tracks cannot be combined with no-fly zones")
    if isinstance(tracks, Mapping):
        missing = [t for t in problem.target_ids if t not in tracks]
        if missing:
            raise ValueError(f"piecewise: no track for {', '.join(missing)}")
        ordered = [tracks[t] for t in problem.target_ids]
    else:
        ordered = list(tracks)
    if before not in ("scenario", "hold"):
        raise ValueError("piecewise: before must be 'scenario' or 'hold'")
    vel = [tuple(problem.tvel[j]) for j in range(problem.n)] if before == "scenario" else None
    motion = PiecewiseMotion.from_tracks(ordered, vel)
    motion.check(problem)
    return dataclasses.replace(problem, motion=motion)
