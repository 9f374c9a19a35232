"""Plans -> per-vehicle MAVLink missions: the translator between the local, timed plan and the autopilot.

A plan is timed points in a local east/north frame; an autopilot wants a list of
MISSION_ITEM_INT values in WGS84. This module is the pure core of that translation: no
I/O, no clocks. `build_missions(scenario, plan)` gives one validated `Mission` per vehicle,
each with a side table saying which item is which target's predicted intercept.

Layout of a mission (dialect chosen per vehicle by `vehicles[].autopilot`):

    ardupilot:  0 home  1 takeoff  2 speed  3.. waypoints (corners and intercepts)  finish
    px4:                0 takeoff  1 speed  2.. waypoints                           finish

With `airborne: true` (a re-plan mid-flight) there is no takeoff item; `Mission.first_seq`
is the first waypoint, the item the supervisor sets as current after an upload. The finish
is `rtl` (NAV_RETURN_TO_LAUNCH), `land` (a waypoint home, then NAV_LAND there) or `loiter`
(a waypoint home, then NAV_LOITER_UNLIM there).

Frames: items with a position use MAV_FRAME_GLOBAL_RELATIVE_ALT_INT (altitude above
home); items without one (DO_CHANGE_SPEED, RTL) use MAV_FRAME_MISSION, as QGroundControl
sends them (PX4 rejects non-navigation commands in a global frame); the ArduPilot home
item uses MAV_FRAME_GLOBAL_INT with the altitude above mean sea level, as ArduPilot itself
reports it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Sequence

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from .errors import InputError
from .geodesy import Origin, to_e7
from .plan import Plan, Route
from .zones import free_space_of, grow, path_violations, zone_polygon

MAV_CMD_NAV_WAYPOINT = mavlink.MAV_CMD_NAV_WAYPOINT
MAV_CMD_NAV_LOITER_UNLIM = mavlink.MAV_CMD_NAV_LOITER_UNLIM
MAV_CMD_NAV_RETURN_TO_LAUNCH = mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH
MAV_CMD_NAV_LAND = mavlink.MAV_CMD_NAV_LAND
MAV_CMD_NAV_TAKEOFF = mavlink.MAV_CMD_NAV_TAKEOFF
MAV_CMD_DO_CHANGE_SPEED = mavlink.MAV_CMD_DO_CHANGE_SPEED

FRAME_GLOBAL_INT = mavlink.MAV_FRAME_GLOBAL_INT
FRAME_RELATIVE_ALT_INT = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
FRAME_MISSION = mavlink.MAV_FRAME_MISSION
MISSION_TYPE_MISSION = mavlink.MAV_MISSION_TYPE_MISSION

AUTOPILOTS = ("ardupilot", "px4")
SPEED_TYPE_GROUND = 1          # DO_CHANGE_SPEED param1: the planner's speeds are ground speeds
_NO_THROTTLE_CHANGE = -1.0     # DO_CHANGE_SPEED param3
_POSITIONAL = frozenset({MAV_CMD_NAV_WAYPOINT, MAV_CMD_NAV_TAKEOFF, MAV_CMD_NAV_LOITER_UNLIM, MAV_CMD_NAV_LAND})
_FLYING = frozenset({MAV_CMD_NAV_WAYPOINT, MAV_CMD_NAV_TAKEOFF, MAV_CMD_NAV_LOITER_UNLIM})   # altitude must be > 0
_NAN_PARAM4_OK = _POSITIONAL   # ArduPilot accepts NaN only in param4 of these (yaw: keep the current heading mode)
_MATCH_TOL_M = 1e-6
# ArduPilot's navigation commands (AP_Mission::is_nav_cmd): ids up to MAV_CMD_NAV_LAST (95) and these
_AP_NAV_EXTRA = frozenset({mavlink.MAV_CMD_NAV_SET_YAW_SPEED, mavlink.MAV_CMD_NAV_SCRIPT_TIME,
                           mavlink.MAV_CMD_NAV_ATTITUDE_TIME})
_AP_TAKEOFFS = frozenset({MAV_CMD_NAV_TAKEOFF, mavlink.MAV_CMD_NAV_TAKEOFF_LOCAL, mavlink.MAV_CMD_NAV_VTOL_TAKEOFF})


class InvalidMissionError(InputError, ValueError):
    """A mission, made from a plan or read from a file, that is not valid or safe to fly: one line
    naming the vehicle and the item. (A transfer that fails is `link.mission_client.MissionError`.)"""


@dataclass(frozen=True)
class MissionItem:
    """One MISSION_ITEM_INT: lat/lon in degE7 integers, altitude in metres (frame-relative)."""

    seq: int
    frame: int
    command: int
    current: int
    autocontinue: int
    param1: float
    param2: float
    param3: float
    param4: float
    x_lat_e7: int
    y_lon_e7: int
    z_alt_m: float
    mission_type: int = MISSION_TYPE_MISSION

    @property
    def command_name(self) -> str:
        return command_name(self.command)

    def same_as(self, other: "MissionItem") -> bool:
        """Field-by-field equality where NaN equals NaN (dataclass == says NaN != NaN)."""
        return all(_same(getattr(self, f), getattr(other, f)) for f in _FIELDS)


_FIELDS = tuple(MissionItem.__dataclass_fields__)


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return a == b


@dataclass(frozen=True)
class ItemTarget:
    """Side-table row: mission item `seq` is the predicted intercept of `target_id`."""

    seq: int
    target_id: str
    time_s: float
    east: float
    north: float


@dataclass(frozen=True)
class Mission:
    """One vehicle's mission, ready for upload or for a file."""

    vehicle_id: str
    sysid: int | None
    autopilot: str                      # "ardupilot" | "px4"
    items: tuple[MissionItem, ...]
    targets: tuple[ItemTarget, ...]     # which item is which target (only intercept waypoints)
    first_seq: int                      # first item to fly: set as current after an upload mid-flight
    home_lat_e7: int                    # the vehicle's home (ArduPilot seq 0, QGC plannedHomePosition)
    home_lon_e7: int
    home_alt_amsl_m: float
    altitude_m: float                   # flight altitude above home
    speed_mps: float
    finish_seq: int = -1                # first item of the finish (RTL, or the way home)

    @property
    def count(self) -> int:
        return len(self.items)

    def next_seq_after(self, caught: set[str] | frozenset[str]) -> int:
        """The item to fly on with once the targets in `caught` are caught: the next intercept, or the finish."""
        return next((t.seq for t in self.targets if t.target_id not in caught), self.finish_seq)

    def target_of(self, seq: int) -> ItemTarget | None:
        """The side-table row of item `seq`, or None when that item is not an intercept."""
        return next((t for t in self.targets if t.seq == seq), None)

    def seq_of(self, target_id: str) -> int | None:
        """The item that intercepts `target_id`, or None when this vehicle does not chase it."""
        return next((t.seq for t in self.targets if t.target_id == target_id), None)


def command_name(command: int) -> str:
    """MAV_CMD number -> short name ('NAV_WAYPOINT'), from pymavlink's dialect."""
    entry = mavlink.enums["MAV_CMD"].get(command)
    return entry.name.removeprefix("MAV_CMD_") if entry is not None else f"MAV_CMD {command}"


def mavlink_fields(item: MissionItem, target_system: int, target_component: int = 1) -> dict[str, Any]:
    """Keyword arguments for pymavlink's MAVLink_mission_item_int_message (or mission_item_int_send)."""
    return {
        "target_system": target_system, "target_component": target_component,
        "seq": item.seq, "frame": item.frame, "command": item.command, "current": item.current,
        "autocontinue": item.autocontinue, "param1": item.param1, "param2": item.param2,
        "param3": item.param3, "param4": item.param4, "x": item.x_lat_e7, "y": item.y_lon_e7,
        "z": item.z_alt_m, "mission_type": item.mission_type,
    }


# ---------------------------------------------------------------------------------------------
# Building


def vehicle_altitude(scenario: Any, vehicle_id: str) -> float:
    """Flight altitude of a vehicle: its own altitude plus its index times mission.altitude_step."""
    index = next(i for i, v in enumerate(scenario.vehicles) if v.id == vehicle_id)
    return float(scenario.vehicles[index].altitude_m + index * scenario.mission.altitude_step_m)


def require_origin(scenario: Any) -> Origin:
    """The scenario's geodetic anchor, or an InvalidMissionError saying it has none."""
    anchor = scenario.anchor
    if anchor is None:
        raise InvalidMissionError(f"scenario {scenario.name}: no origin, so its local plan cannot become a mission "
                                  f"(add origin: {{lat: .., lon: .., alt: ..}})")
    return anchor


def build_missions(scenario: Any, plan: Plan) -> dict[str, Mission]:
    """One validated mission per vehicle of the plan, in scenario order.

    A vehicle on the ground with nothing to catch gets no mission (it stays where it is);
    an airborne one with nothing to catch gets a mission that takes it home.
    """
    origin = require_origin(scenario)
    if plan.scenario != scenario.name:
        raise InvalidMissionError(f"plan: made for scenario {plan.scenario!r}, not {scenario.name!r}")
    known = {v.id for v in scenario.vehicles}
    targets = {t.id for t in scenario.targets}
    routes: dict[str, Route] = {}
    for r in plan.routes:
        if r.vehicle not in known:
            raise InvalidMissionError(f"plan: route for vehicle {r.vehicle!r}, which scenario {scenario.name} "
                                      f"does not have")
        for v in r.visits:
            if v.target not in targets:
                raise InvalidMissionError(f"vehicle {r.vehicle}: plan visits target {v.target!r}, which scenario "
                                          f"{scenario.name} does not have")
        routes[r.vehicle] = r
    missions: dict[str, Mission] = {}
    for vehicle in scenario.vehicles:
        route = routes.get(vehicle.id)
        if route is None or (not route.visits and not vehicle.airborne):
            continue
        missions[vehicle.id] = build_route_mission(scenario, route, origin=origin)
    return missions


def build_route_mission(scenario: Any, route: Route, *, origin: Origin | None = None) -> Mission:
    """The validated mission for one route of a plan (see the module docstring for its layout)."""
    origin = origin if origin is not None else require_origin(scenario)
    vehicle = scenario.vehicle(route.vehicle)
    cfg = scenario.mission
    dialect = vehicle.autopilot
    if dialect not in AUTOPILOTS:
        raise InvalidMissionError(f"vehicle {vehicle.id}: unknown autopilot {dialect!r} "
                                  f"(choose from {', '.join(AUTOPILOTS)})")
    alt = vehicle_altitude(scenario, vehicle.id)
    px4 = dialect == "px4"
    yaw = math.nan if px4 else 0.0    # PX4 flies param4 as a heading; ArduPilot Copter ignores it
    home_en = (float(vehicle.home_point[0]), float(vehicle.home_point[1]))
    start_en = (float(route.path[0][0]), float(route.path[0][1])) if route.path else tuple(map(float, vehicle.start))
    if (cfg.finish == "rtl" and not vehicle.airborne
            and math.dist(home_en, tuple(map(float, vehicle.start))) > _MATCH_TOL_M):
        raise InvalidMissionError(f"vehicle {vehicle.id}: finish rtl returns to where it armed (its start), not to its "
                                  f"home {list(home_en)}; use mission.finish land or loiter")

    def latlon(what: str, seq: int, east: float, north: float) -> tuple[int, int]:
        if not (math.isfinite(east) and math.isfinite(north)):
            raise InvalidMissionError(f"vehicle {vehicle.id}, item {seq} ({what}): position ({east}, {north}) "
                                      f"is not finite")
        lat, lon, _ = origin.to_geodetic(east, north, 0.0)
        if not (math.isfinite(lat) and math.isfinite(lon)):
            raise InvalidMissionError(f"vehicle {vehicle.id}, item {seq} ({what}): position converts to non-finite "
                                      f"lat/lon ({lat}, {lon})")
        return to_e7(lat), to_e7(lon)

    items: list[MissionItem] = []

    def add(command: int, frame: int, p1: float = 0.0, p2: float = 0.0, p3: float = 0.0, p4: float = 0.0,
            en: tuple[float, float] | None = None, z: float = 0.0, what: str = "") -> int:
        seq = len(items)
        lat, lon = latlon(what or command_name(command), seq, *en) if en is not None else (0, 0)
        items.append(MissionItem(seq, frame, command, 0, 1, float(p1), float(p2), float(p3), float(p4),
                                 lat, lon, float(z)))
        return seq

    home_lat, home_lon = latlon("home", 0, *home_en)
    home_alt = float(origin.alt)
    if not px4:
        items.append(MissionItem(0, FRAME_GLOBAL_INT, MAV_CMD_NAV_WAYPOINT, 0, 1, 0.0, 0.0, 0.0, 0.0,
                                 home_lat, home_lon, home_alt))
    if not vehicle.airborne:
        add(MAV_CMD_NAV_TAKEOFF, FRAME_RELATIVE_ALT_INT, p4=yaw, en=start_en, z=alt)
    add(MAV_CMD_DO_CHANGE_SPEED, FRAME_MISSION, SPEED_TYPE_GROUND, vehicle.speed_mps, _NO_THROTTLE_CHANGE, 0.0)

    radius = cfg.acceptance_radius_m if cfg.acceptance_radius_m is not None else cfg.capture_radius_m
    side: list[ItemTarget] = []
    visits = list(route.visits)
    points = list(route.path[1:])
    # the last path point is the way home, unless the last catch is itself at home
    ends_home = bool(points) and not (visits and _is_visit(points[-1], visits[-1])) \
        and math.dist(points[-1][:2], home_en) <= _MATCH_TOL_M
    if ends_home:
        points = points[:-1]
    first_seq = len(items)
    vi = 0
    prev = start_en
    space = free_space_of(scenario) if scenario.obstacles and cfg.run_out_m > 0 else None
    for i, p in enumerate(points):
        if vi < len(visits) and _is_visit(p, visits[vi]):
            v = visits[vi]
            seq = add(MAV_CMD_NAV_WAYPOINT, FRAME_RELATIVE_ALT_INT, 0.0, radius, 0.0, yaw, (p[0], p[1]), alt,
                      what=f"intercept of {v.target}")
            side.append(ItemTarget(seq, v.target, float(v.time_s), float(v.position[0]), float(v.position[1])))
            vi += 1
            nxt = points[i + 1][:2] if i + 1 < len(points) else home_en
            out = run_out_point(prev, (p[0], p[1]), nxt, cfg.run_out_m, space)
            if out is not None:
                add(MAV_CMD_NAV_WAYPOINT, FRAME_RELATIVE_ALT_INT, 0.0, radius, 0.0, yaw, out, alt,
                    what=f"run-out after {v.target}")
        else:
            add(MAV_CMD_NAV_WAYPOINT, FRAME_RELATIVE_ALT_INT, 0.0, radius, 0.0, yaw, (p[0], p[1]), alt,
                what="corner")
        prev = (p[0], p[1])
    if vi != len(visits):
        missing = visits[vi]
        raise InvalidMissionError(f"vehicle {vehicle.id}: the route's path does not pass its catch of {missing.target} "
                                  f"at t={missing.time_s:g} s")
    finish_seq = len(items)
    if cfg.finish == "rtl":
        add(MAV_CMD_NAV_RETURN_TO_LAUNCH, FRAME_MISSION)
    else:
        add(MAV_CMD_NAV_WAYPOINT, FRAME_RELATIVE_ALT_INT, 0.0, radius, 0.0, yaw, home_en, alt, what="home")
        if cfg.finish == "land":
            add(MAV_CMD_NAV_LAND, FRAME_RELATIVE_ALT_INT, 0.0, 0.0, 0.0, yaw, home_en, 0.0, what="land")
        else:
            add(MAV_CMD_NAV_LOITER_UNLIM, FRAME_RELATIVE_ALT_INT, 0.0, 0.0, 0.0, yaw, home_en, alt, what="loiter")
    mission = Mission(vehicle.id, vehicle.sysid, dialect, tuple(items), tuple(side), first_seq,
                      home_lat, home_lon, home_alt, alt, float(vehicle.speed_mps), finish_seq)
    validate_mission(mission, cfg.max_items)
    return mission


def run_out_point(prev: Sequence[float], at: Sequence[float], nxt: Sequence[float], run_out_m: float,
                  space: Any = None) -> tuple[float, float] | None:
    """Where a vehicle should aim after an intercept so that it passes the intercept point at speed.

    A real copter brakes towards a waypoint whose next leg turns away and cuts the corner by its
    acceptance radius, so it would reach an intercept point slowly, late, or not at all; a waypoint
    `run_out_m` further along the approach makes the intercept a point it flies straight through.
    None when there is no approach direction or the run-out (or the leg after it) would enter a
    no-fly zone of `space`."""
    dx, dy = at[0] - prev[0], at[1] - prev[1]
    d = math.hypot(dx, dy)
    if run_out_m <= 0 or d < 1e-6:
        return None
    out = (at[0] + dx / d * run_out_m, at[1] + dy / d * run_out_m)
    if space is not None and path_violations(space, [tuple(at), out, tuple(nxt)]):
        return None
    return out


def _is_visit(point: Sequence[float], visit: Any) -> bool:
    return (abs(point[2] - visit.time_s) <= 1e-9 * max(1.0, abs(visit.time_s))
            and math.dist(point[:2], visit.position) <= _MATCH_TOL_M)


def fence_polygons(scenario: Any) -> tuple[tuple[tuple[float, float], ...], ...]:
    """The scenario's obstacles, each grown by `planner.obstacle_margin` as the planner grows it
    (`zones.grow`, mitred), as (lat, lon) degree polygons (open rings, counter-clockwise): the
    exclusion zones of the geofence (`geofence.py`). Only a grown zone's outer ring is kept."""
    if not scenario.obstacles:
        return ()
    origin = require_origin(scenario)
    out = []
    for i, o in enumerate(scenario.obstacles):
        ring = grow(zone_polygon(i, o), scenario.planner.obstacle_margin_m).exterior.coords[:-1]
        out.append(tuple(origin.to_geodetic(float(e), float(n), 0.0)[:2] for e, n in ring))
    return tuple(out)


# ---------------------------------------------------------------------------------------------
# Validation


_LAT_E7 = 90 * 10**7
_LON_E7 = 180 * 10**7


def _check_ardupilot_takeoff(mission: Mission, who: str) -> None:
    """A mission with a takeoff must start with it, as ArduPilot judges it when AUTO starts on the
    ground (AP_Mission::starts_with_takeoff_cmd): the first navigation command after the home item,
    DO and CONDITION commands and NAV_DELAY passed over, is the takeoff ("Auto: Missing Takeoff
    Cmd" otherwise; ArduCopter SITL flew DO_CHANGE_SPEED, then the takeoff, and refused a waypoint first)."""
    takeoff_at = [it.seq for it in mission.items[1:] if it.command in _AP_TAKEOFFS]
    if not takeoff_at:
        return
    navigation = (it for it in mission.items[1:] if it.command != mavlink.MAV_CMD_NAV_DELAY
                  and (it.command <= mavlink.MAV_CMD_NAV_LAST or it.command in _AP_NAV_EXTRA))
    first = next(navigation)
    if first.command not in _AP_TAKEOFFS:
        name = command_name(mission.items[takeoff_at[0]].command)
        raise InvalidMissionError(f"{who}, item {takeoff_at[0]} ({name}): ArduPilot starts a mission on the ground "
                                  f"only with its takeoff, and item {first.seq} ({command_name(first.command)}) "
                                  f"is flown before it")


def validate_mission(mission: Mission, max_items: int) -> None:
    """Refuse anything that must not reach a vehicle; the message names the vehicle and item."""
    who = f"vehicle {mission.vehicle_id}"
    if mission.autopilot not in AUTOPILOTS:
        raise InvalidMissionError(f"{who}: unknown autopilot {mission.autopilot!r}")
    if not mission.items:
        raise InvalidMissionError(f"{who}: mission has no items")
    if len(mission.items) > max_items:
        raise InvalidMissionError(f"{who}: mission has {len(mission.items)} items, "
                                  f"more than mission.max_items {max_items}")
    if not 0 <= mission.first_seq < len(mission.items):
        raise InvalidMissionError(f"{who}: first item {mission.first_seq} is outside the mission's "
                                  f"{len(mission.items)} items")
    if not (math.isfinite(mission.home_alt_amsl_m) and abs(mission.home_lat_e7) <= _LAT_E7
            and abs(mission.home_lon_e7) <= _LON_E7):
        raise InvalidMissionError(f"{who}: home position ({mission.home_lat_e7}, {mission.home_lon_e7}, "
                                  f"{mission.home_alt_amsl_m}) is out of range")
    for i, it in enumerate(mission.items):
        where = f"{who}, item {i} ({command_name(it.command)})"
        if it.seq != i:
            raise InvalidMissionError(f"{where}: seq {it.seq}, expected {i} (items must be numbered 0, 1, 2, ...)")
        if it.current not in (0, 1) or it.autocontinue not in (0, 1):
            raise InvalidMissionError(f"{where}: current and autocontinue must be 0 or 1")
        if it.mission_type != MISSION_TYPE_MISSION:
            raise InvalidMissionError(f"{where}: mission_type {it.mission_type}, expected {MISSION_TYPE_MISSION}")
        for name in ("param1", "param2", "param3", "param4"):
            value = getattr(it, name)
            if math.isnan(value) and name == "param4" and it.command in _NAN_PARAM4_OK:
                continue
            if not math.isfinite(value):
                raise InvalidMissionError(f"{where}: {name} is {value}")
        if not isinstance(it.x_lat_e7, int) or not isinstance(it.y_lon_e7, int):
            raise InvalidMissionError(f"{where}: latitude/longitude must be degE7 integers")
        if abs(it.x_lat_e7) > _LAT_E7:
            raise InvalidMissionError(f"{where}: latitude {it.x_lat_e7 / 1e7:.7f} out of range [-90, 90]")
        if abs(it.y_lon_e7) > _LON_E7:
            raise InvalidMissionError(f"{where}: longitude {it.y_lon_e7 / 1e7:.7f} out of range [-180, 180]")
        if not math.isfinite(it.z_alt_m):
            raise InvalidMissionError(f"{where}: altitude is {it.z_alt_m}")
        home_item = mission.autopilot == "ardupilot" and i == 0
        if home_item:
            if it.command != MAV_CMD_NAV_WAYPOINT:
                raise InvalidMissionError(f"{where}: ArduPilot missions start with the home item (NAV_WAYPOINT)")
            continue
        if it.frame == FRAME_RELATIVE_ALT_INT and it.command in _FLYING and not it.z_alt_m > 0:
            raise InvalidMissionError(f"{where}: altitude {it.z_alt_m:g} m above home must be positive")
    if mission.autopilot == "ardupilot":
        _check_ardupilot_takeoff(mission, who)
    seqs = {t.seq for t in mission.targets}
    for t in mission.targets:
        if not 0 <= t.seq < len(mission.items) or mission.items[t.seq].command != MAV_CMD_NAV_WAYPOINT:
            raise InvalidMissionError(f"{who}, item {t.seq}: side table names target {t.target_id} for an item that is "
                                      f"not a waypoint")
    if len(seqs) != len(mission.targets):
        raise InvalidMissionError(f"{who}: side table lists an item twice")

