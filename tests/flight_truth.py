"""The closed-loop SITL tests' truth: every position fix each vehicle sent (the firmware's own
telemetry, at the vehicle's own time), the targets' true motion as the emitters run it, and how
close a vehicle really came to a target around the time the loop claimed a catch. Independent of
the product's catch test (its sweep, allowances and estimates)."""
from __future__ import annotations

import math
from typing import Callable

Fix = tuple[float, float, float]   # (mission t_s, east, north)


def min_distance(a0, a1, b0, b1, steps: int = 200) -> float:
    """Least distance between two points moving linearly from a0 to a1 and b0 to b1 (sampled finely)."""
    return min(math.dist((a0[0] + (a1[0] - a0[0]) * s, a0[1] + (a1[1] - a0[1]) * s),
                         (b0[0] + (b1[0] - b0[0]) * s, b0[1] + (b1[1] - b0[1]) * s))
               for s in (i / steps for i in range(steps + 1)))


class FlightTruth:
    """Collects, at every tick (`record` as the run's on_tick), the fixes each vehicle sent since
    the last; `target_at(target, t_s)` is the target's true position at mission time t_s (the
    emitters' clock is stepped onto mission time)."""

    def __init__(self, target_at: Callable[[str, float], tuple[float, float]]) -> None:
        self.target_at = target_at
        self.fixes: dict[str, list[Fix]] = {}

    def record(self, sup) -> None:
        for f in sup.fly.values():
            v = sup.gs.vehicles.get(f.sysid)
            seen = self.fixes.setdefault(f.id, [])
            if v is not None:
                seen += [fx for fx in v.track if not seen or fx[0] > seen[-1][0]]

    def approach(self, vehicle: str, target: str, t_s: float, window_s: float = 1.0, max_gap_s: float = 1.0) -> float:
        """How close the vehicle came to the target over its fixes within `window_s` of t_s, each
        pair no more than `max_gap_s` apart swept linearly; inf when no fix of that window exists."""
        rows = [fx for fx in self.fixes.get(vehicle, []) if abs(fx[0] - t_s) <= window_s]
        best = min((math.dist(fx[1:], self.target_at(target, fx[0])) for fx in rows), default=math.inf)
        for (t0, e0, n0), (t1, e1, n1) in zip(rows, rows[1:]):
            if t1 - t0 <= max_gap_s:
                best = min(best, min_distance((e0, n0), (e1, n1), self.target_at(target, t0), self.target_at(target, t1)))
        return best
