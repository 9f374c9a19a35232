"""Pure decisions of the closed loop: the problem as it stands now, drift, catches, what changed.

The supervisor (the imperative shell) gathers telemetry and estimates; these functions turn
them into a scenario "from the present" (vehicles where they are, targets where they are
estimated to be), decide whether a new plan is worth flying, and which missions changed.
No sockets, no clocks: every time is an argument.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping, Sequence

from .plan import Plan, Route
from .scenario import Scenario, Target, Vehicle

SPEED_MARGIN = 0.98   # an estimated target speed is kept below this fraction of the slowest vehicle's
GROUND_SAME_PLACE_M = 2.0   # a vehicle on the ground this close to its start is at its start


@dataclass(frozen=True)
class VehicleNow:
    """Where a vehicle is now, as the supervisor believes."""

    id: str
    east_m: float
    north_m: float
    airborne: bool          # at mission altitude: its missions skip takeoff
    climb_s: float = 0.0    # not yet airborne: seconds until it is up (on the pad or climbing)


@dataclass(frozen=True)
class TargetNow:
    """A target's estimated state at time t_s (position and velocity in the local frame)."""

    id: str
    t_s: float
    east_m: float
    north_m: float
    vel_east_mps: float
    vel_north_mps: float

    def at(self, t_s: float) -> tuple[float, float]:
        dt = t_s - self.t_s
        return self.east_m + self.vel_east_mps * dt, self.north_m + self.vel_north_mps * dt


def present_scenario(scenario: Scenario, now_s: float, vehicles: Sequence[VehicleNow],
                     targets: Sequence[TargetNow]) -> Scenario:
    """The scenario as it stands at `now_s`: the given vehicles from where they are, the given targets.

    Vehicles not yet at altitude start after their `climb_s` (their missions keep the takeoff). Target
    velocities are clamped below the slowest vehicle's speed (a noisy estimate must not make a
    target uncatchable), and positions are projected back to t = 0 as the scenario format wants.
    """
    by_id = {v.id: v for v in scenario.vehicles}
    new_vehicles: list[Vehicle] = []
    for v in vehicles:
        base = by_id[v.id]
        here = (v.east_m, v.north_m)
        if not v.airborne and math.dist(here, base.start) <= GROUND_SAME_PLACE_M:
            here = base.start   # still on its pad: position fixes jitter by centimetres
        new_vehicles.append(base.model_copy(update={
            "start": here, "home": base.home_point,
            "start_time_s": now_s + (0.0 if v.airborne else v.climb_s), "airborne": v.airborne}))
    slowest = min((by_id[v.id].speed_mps for v in vehicles), default=math.inf)
    known = {t.id: t for t in scenario.targets}
    new_targets: list[Target] = []
    for t in targets:
        ve, vn = clamp_speed(t.vel_east_mps, t.vel_north_mps, SPEED_MARGIN * slowest)
        e0, n0 = t.east_m - ve * t.t_s, t.north_m - vn * t.t_s
        base = known.get(t.id)
        fields = {"position": (e0, n0), "velocity": (ve, vn)}
        new_targets.append(base.model_copy(update=fields) if base is not None
                           else Target(id=t.id, position=(e0, n0), velocity=(ve, vn)))
    return scenario.model_copy(update={"vehicles": new_vehicles, "targets": new_targets})


def clamp_speed(ve: float, vn: float, max_speed: float) -> tuple[float, float]:
    """Scale (ve, vn) down to at most max_speed."""
    s = math.hypot(ve, vn)
    if s <= max_speed or s == 0.0:
        return ve, vn
    k = max_speed / s
    return ve * k, vn * k


def drifted(plan: Plan, targets: Mapping[str, TargetNow], threshold_m: float, after_s: float) -> list[tuple[str, float]]:
    """Planned intercepts (still ahead of `after_s`) whose target is now predicted elsewhere."""
    out = []
    for r in plan.routes:
        for v in r.visits:
            est = targets.get(v.target)
            if est is None or v.time_s < after_s:
                continue
            e, n = est.at(v.time_s)
            d = math.hypot(e - v.position[0], n - v.position[1])
            if d > threshold_m:
                out.append((v.target, d))
    return out


def closest_approach(p0: Sequence[float], p1: Sequence[float], q0: Sequence[float], q1: Sequence[float]) -> float:
    """Least distance between two points moving linearly over the same interval (p0->p1, q0->q1)."""
    rx, ry = q0[0] - p0[0], q0[1] - p0[1]
    dx, dy = (q1[0] - q0[0]) - (p1[0] - p0[0]), (q1[1] - q0[1]) - (p1[1] - p0[1])
    dd = dx * dx + dy * dy
    s = 0.0 if dd == 0 else max(0.0, min(1.0, -(rx * dx + ry * dy) / dd))
    return math.hypot(rx + s * dx, ry + s * dy)


def route_changed(flying: Sequence[tuple[str, float, float]] | None, new: Route, tol_m: float) -> bool:
    """Whether a vehicle's new route differs from the intercepts it flies, (target, east, north) as
    uploaded and still to catch: other targets, or an intercept moved more than `tol_m`."""
    if flying is None:
        return True
    if [t for t, _, _ in flying] != [v.target for v in new.visits]:
        return True
    return any(math.dist((e, n), v.position) > tol_m for (_, e, n), v in zip(flying, new.visits))


def remaining_orders(plan: Plan, vehicles: Sequence[str], targets: Sequence[str]) -> dict[str, list[str]]:
    """The current plan's visiting orders restricted to vehicles still flying and targets still to catch."""
    keep_t, keep_v = set(targets), set(vehicles)
    orders = {v: [t for t in order if t in keep_t] for v, order in plan.orders.items() if v in keep_v}
    return {v: orders.get(v, []) for v in vehicles}
