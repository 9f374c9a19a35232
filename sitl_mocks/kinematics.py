"""Point-mass flight in local metres: move toward a goal at bounded speeds, in fixed steps.

The model is deliberately simple and exact, so tests can predict it: horizontal
speed is the commanded cruise speed, vertical speed the climb or descent rate, both
applied at once with no acceleration; a step that would overshoot lands exactly on
the goal. Time to cover a straight leg of length d is therefore d / speed (to within
one step).
"""
from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass
class PointMass:
    """True state: east, north, up (above home) in metres; velocity in m/s (east, north, up)."""

    e: float = 0.0
    n: float = 0.0
    u: float = 0.0
    ve: float = 0.0
    vn: float = 0.0
    vu: float = 0.0
    heading_deg: float = 0.0

    def step_toward(self, goal: tuple[float, float, float], speed: float, climb: float, descent: float,
                    dt: float) -> bool:
        """Advance dt seconds toward goal (e, n, u); True once exactly on the goal."""
        ge, gn, gu = goal
        de, dn, du = ge - self.e, gn - self.n, gu - self.u
        dist_h = math.hypot(de, dn)
        max_h = max(speed, 0.0) * dt
        if dist_h <= max_h:
            new_e, new_n = ge, gn
        else:
            new_e, new_n = self.e + de / dist_h * max_h, self.n + dn / dist_h * max_h
        max_v = (climb if du > 0 else descent) * dt
        new_u = gu if abs(du) <= max_v else self.u + math.copysign(max_v, du)
        self.ve, self.vn, self.vu = (new_e - self.e) / dt, (new_n - self.n) / dt, (new_u - self.u) / dt
        if dist_h > 1e-9:
            self.heading_deg = math.degrees(math.atan2(de, dn)) % 360.0
        self.e, self.n, self.u = new_e, new_n, new_u
        return new_e == ge and new_n == gn and new_u == gu

    def hold(self) -> None:
        self.ve = self.vn = self.vu = 0.0

    def distance_to(self, goal: tuple[float, float, float]) -> float:
        return math.dist((self.e, self.n, self.u), goal)

    def horizontal_distance_to(self, goal: tuple[float, float]) -> float:
        return math.hypot(goal[0] - self.e, goal[1] - self.n)
