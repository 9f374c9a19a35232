"""Pure decisions of the closed loop: the problem as it stands now, drift, catches, what changed.

The supervisor (the imperative shell) gathers telemetry and estimates; these functions turn
them into a scenario "from the present" (vehicles where they are, targets where they are
estimated to be), decide whether a new plan is worth flying, and which missions changed.
No sockets, no clocks: every time is an argument.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Container, Mapping, Sequence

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
    home: tuple[float, float] | None = None   # where its RTL really returns, when not the scenario's home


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
            "start": here, "home": v.home if v.home is not None else base.home_point,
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


def drifted(plan: Plan, targets: Mapping[str, TargetNow], threshold_m: float, after_s: float,
            aimed: Mapping[str, tuple[float, float]] | None = None) -> list[tuple[str, float]]:
    """Planned intercepts (still ahead of `after_s`) whose target is now predicted elsewhere than
    the point the vehicle really flies at: `aimed` (target -> intercept as uploaded and confirmed)
    where given, else the plan's. (A plan kept without upload moves its points by less than the
    upload tolerance each time; measured against them, the flown point drifted unseen.)"""
    out = []
    aimed = aimed or {}
    for r in plan.routes:
        for v in r.visits:
            est = targets.get(v.target)
            if est is None or v.time_s < after_s:
                continue
            e, n = est.at(v.time_s)
            pe, pn = aimed.get(v.target, v.position)
            d = math.hypot(e - pe, n - pn)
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


def keeps_pursuit(pursuing: str | None, new: Route, caught: Container[str]) -> bool:
    """Whether a vehicle in close-in pursuit goes on pursuing after its new mission is uploaded: it
    does while the mission's next target is still the one it pursues. Pointing it at the mission
    instead switches it to AUTO and, a tick later, back to GUIDED, at every re-plan of the pursuit
    (mocks: re-plans each second through a 4 s pursuit); its mission takes over when the pursuit
    ends, at the item after the catch."""
    nxt = next((x.target for x in new.visits if x.target not in caught), None)
    return pursuing is not None and nxt == pursuing


def needs_upload(flying: Sequence[tuple[str, float, float]] | None, new: Route, tol_m: float, *,
                 failed: bool = False, missed: bool = False) -> bool:
    """Whether a vehicle gets its new route uploaded: it changed by more than `tol_m`, or the last
    upload failed, or the vehicle just missed a target (issue 13: a re-plan after a miss must send
    it back at the target even when the intercept barely moved, since it has flown past that item)."""
    return failed or missed or route_changed(flying, new, tol_m)


@dataclass(frozen=True)
class Phase:
    """How the present scenario treats a vehicle: from the air (missions skip takeoff) or from
    the ground/its takeoff climb (missions keep the takeoff, which ends `climb_s` from now)."""

    airborne: bool
    climb_s: float


def flight_phase(started: bool, armed: bool, rel_alt_m: float, mission_alt_m: float, was_up: bool,
                 climb_rate_mps: float) -> Phase:
    """A vehicle that has been up and is still armed in the air (in RTL, descending, or slowed by a
    re-plan) is airborne from where it is, whatever its height: planned as a ground vehicle its
    mission would take off again and be refused (issue 13). One still in its first climb keeps its
    takeoff; one on the ground (never started, landed, disarmed) climbs from where it is."""
    if started and armed and was_up and rel_alt_m > ON_GROUND_M:
        return Phase(True, 0.0)
    climbing = started and armed
    return Phase(False, max(0.0, mission_alt_m - (max(0.0, rel_alt_m) if climbing else 0.0)) / climb_rate_mps)


ON_GROUND_M = 0.5   # below this relative altitude a vehicle is on the ground
AIRBORNE_FRACTION = 0.9   # this close to its mission altitude a vehicle has climbed (missions skip takeoff)


def at_mission_altitude(rel_alt_m: float | None, mission_alt_m: float) -> bool:
    """Climbed to within AIRBORNE_FRACTION of its mission altitude, so its horizontal flight has
    begun: the one test for having been up, for pursuit and for running late."""
    return (rel_alt_m or 0.0) >= AIRBORNE_FRACTION * mission_alt_m


def link_silent(t_s: float, last_heartbeat_s: float, timeout_s: float) -> bool:
    """No heartbeat for longer than the link timeout, in mission time: the link is lost (and,
    once a heartbeat is within it again, back)."""
    return t_s - last_heartbeat_s > timeout_s


def needs_start(*, has_mission: bool, usable: bool, started: bool, armed: bool, on_ground: bool,
                has_work: bool) -> bool:
    """Which vehicles the loop (re)starts: every usable one with a mission that is not flying
    it: never started, or started and since landed or disarmed while targets remain on its
    route (issue 13: a landed copter was never started again)."""
    if not has_mission or not usable:
        return False
    if not started:
        return True
    return has_work and (not armed or on_ground)


def landed_with_work(started: bool, armed: bool, rel_alt_m: float, was_up: bool, has_work: bool) -> bool:
    """A started vehicle with targets still on its route that is disarmed, or back on the ground
    after having been up (before its climb it is on the ground by design)."""
    return started and has_work and (not armed or (was_up and rel_alt_m <= ON_GROUND_M))


def adoption_margin_s(flying_s: float, sigma_m: float, slowest_vehicle_mps: float,
                      fastest_target_mps: float, *, floor_s: float, fraction: float, sigmas: float) -> float:
    """How much better a new plan must be before it replaces the flying one: real vehicles lose
    time on every change (`floor_s`, `fraction` of the plan), and a target known to `sigma_m`
    per axis may be up to `sigmas` x sqrt(2) x sigma_m from its estimate, which moves a catch by
    that distance over the closing speed: a gain smaller than that is noise, and chasing it
    makes vehicles swap routes back and forth (issue 13)."""
    closing = max(1e-6, slowest_vehicle_mps - fastest_target_mps)
    noise_s = sigmas * math.sqrt(2.0) * sigma_m / closing
    return max(floor_s, fraction * flying_s, noise_s)


def choose_plan(current_s: float | None, candidate_s: float | None, margin_s: float) -> str | None:
    """'current' (keep the flying plan, re-timed), 'candidate' (adopt the new one) or None (neither
    exists). The flying plan is kept whenever it still covers every target (current_s given) and
    the candidate does not beat it by the margin: whatever triggered the re-plan, a new plan
    no better than the old is only a change of course."""
    if candidate_s is None:
        return None if current_s is None else "current"
    if current_s is None:
        return "candidate"
    return "candidate" if candidate_s < current_s - margin_s else "current"
