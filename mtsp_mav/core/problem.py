"""The numeric form of a scenario that every planner works on, with its exact timing model.

A Problem is arrays (targets' positions and velocities, vehicles' speeds, starts, start
times and homes) plus its timing model (`timing`, see `mtsp_mav.core.timing`), which every
planner and the evaluator share, so that no two parts of the program can disagree about a
time: the constant-velocity closed form, or the no-fly zones (paths around them), or a
target motion when `motion` is set (e.g. a `piecewise.PiecewiseMotion`; motion and zones
are not combined).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .scenario import Scenario
from .timing import CLOSED_FORM, Timing

Array = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class Problem:
    """Targets 0..n-1 and vehicles 0..K-1 as arrays; times are absolute seconds."""

    name: str
    objective: str
    target_ids: tuple[str, ...]
    tpos: Array          # (n, 2) target position at t = 0, metres east/north
    tvel: Array          # (n, 2) target velocity, m/s
    vehicle_ids: tuple[str, ...]
    speed: Array         # (K,) m/s
    start: Array         # (K, 2)
    start_time: Array    # (K,) s
    home: Array          # (K, 2)
    use_all_vehicles: bool = False
    zones: Any = None    # a zones.FreeSpace when the scenario has no-fly zones
    motion: Any = None   # target motion other than constant velocity (piecewise.PiecewiseMotion)

    def __post_init__(self) -> None:
        if self.motion is not None and self.zones is not None:
            raise ValueError("problem: a target motion cannot be combined with no-fly zones")

    @property
    def n(self) -> int:
        return len(self.target_ids)

    @property
    def k(self) -> int:
        return len(self.vehicle_ids)

    @property
    def timing(self) -> Timing:
        """The timing model: the target motion if set, else the zones if any, else the closed form."""
        if self.motion is not None:
            return self.motion
        if self.zones is not None:
            return self.zones
        return CLOSED_FORM

    def target_at(self, j: int, t: ArrayLike) -> tuple[Array, Array]:
        """Target j's position at absolute time t."""
        return self.timing.target_at(self, j, t)

    def catch(self, k: int, j: int, px: ArrayLike, py: ArrayLike, t: ArrayLike) -> Array:
        """Earliest time vehicle k, at (px, py) at time t, can catch target j (vectorised)."""
        return self.timing.catch(self, k, j, px, py, t)

    def go_home(self, k: int, px: ArrayLike, py: ArrayLike, t: ArrayLike) -> Array:
        """Time vehicle k, at (px, py) at time t, reaches its home (vectorised)."""
        return self.timing.go_home(self, k, px, py, t)

    def corners(self, k: int, p: Sequence[float], t0: float, q: Sequence[float], t1: float) -> list[tuple[float, float, float]]:
        """Zone corners (east, north, time) that vehicle k turns at between p at t0 and q at t1."""
        if self.zones is None:
            return []
        return self.zones.corners(self, k, p, t0, q, t1)

    def same_vehicle(self, a: int, b: int) -> bool:
        """Whether vehicles a and b are interchangeable (same speed, start, start time, home)."""
        return bool(self.speed[a] == self.speed[b] and self.start_time[a] == self.start_time[b]
                    and np.array_equal(self.start[a], self.start[b]) and np.array_equal(self.home[a], self.home[b]))


def problem_from_scenario(s: Scenario) -> Problem:
    """Build the numeric problem of a validated scenario (zones included when present)."""
    p = Problem(
        name=s.name,
        objective=s.objective,
        target_ids=tuple(t.id for t in s.targets),
        tpos=np.array([t.position for t in s.targets], dtype=np.float64).reshape(-1, 2),
        tvel=np.array([t.velocity for t in s.targets], dtype=np.float64).reshape(-1, 2),
        vehicle_ids=tuple(v.id for v in s.vehicles),
        speed=np.array([v.speed_mps for v in s.vehicles], dtype=np.float64),
        start=np.array([v.start for v in s.vehicles], dtype=np.float64).reshape(-1, 2),
        start_time=np.array([v.start_time_s for v in s.vehicles], dtype=np.float64),
        home=np.array([v.home_point for v in s.vehicles], dtype=np.float64).reshape(-1, 2),
        use_all_vehicles=s.planner.use_all_vehicles,
    )
    if s.obstacles:
        from .zones import attach_zones  # no-fly geometry only when the scenario has zones
        p = attach_zones(p, s)
    return p
