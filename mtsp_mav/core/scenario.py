"""Scenario files (YAML or JSON) loaded and validated into frozen models.

The scenario is the operator's whole statement of the problem: vehicles, targets and
their motion, no-fly zones, and settings for the planner, the mission translator and
the supervisor. Validation is strict (unknown keys, wrong types, NaN, impossible
targets are all refused) and every refusal is one line naming the field.
"""
from __future__ import annotations

import math
from typing import Annotated, Any, Literal

from pydantic import AfterValidator, BaseModel, ConfigDict, Field, Strict, ValidationError, model_validator

from .errors import ScenarioError
from .geodesy import Origin

# What a UAV scenario can mean: every physical quantity is bounded, so that no product of them
# overflows (a position of 1e300 or a speed of 1e-300 made the exact DP's value inf) and a value
# MAVLink cannot carry (ADS-B speed is uint16 cm/s, 655 m/s) never gets in.
MAX_DISTANCE_M = 1e6          # east/north of the origin, lengths and margins: 1,000 km
MIN_SPEED_MPS = 0.1           # a vehicle slower than this flies nowhere
MAX_SPEED_MPS = 300.0         # vehicles, target velocity components and climb rates
MAX_TIME_S = 1e6              # start times, limits, horizons, timeouts: 11.6 days
MAX_ALTITUDE_M = 1e4          # above home, and the origin's altitude above mean sea level


def _bounded(lo: float, hi: float, *, open_lo: bool = False) -> Any:
    return Annotated[float, Strict(), Field(allow_inf_nan=False, le=hi, **({"gt": lo} if open_lo else {"ge": lo}))]


Distance = _bounded(-MAX_DISTANCE_M, MAX_DISTANCE_M)
Length = _bounded(0.0, MAX_DISTANCE_M)
PositiveLength = _bounded(0.0, MAX_DISTANCE_M, open_lo=True)
Speed = _bounded(MIN_SPEED_MPS, MAX_SPEED_MPS)
VelocityComponent = _bounded(-MAX_SPEED_MPS, MAX_SPEED_MPS)
Duration = _bounded(0.0, MAX_TIME_S, open_lo=True)
Time = _bounded(0.0, MAX_TIME_S)
Altitude = _bounded(0.0, MAX_ALTITUDE_M, open_lo=True)
AltitudeStep = _bounded(0.0, MAX_ALTITUDE_M)
Point = tuple[Distance, Distance]
MAX_IDENT = 64               # characters of an id or a name: it goes into file names and one-line messages


def _printable(text: str) -> str:
    """Ids and names go into one-line messages and file names: no control characters."""
    bad = next((c for c in text if ord(c) < 32 or 127 <= ord(c) < 160), None)
    if bad is not None:
        raise ValueError(f"contains the control character {bad!r}; ids and names are one line of text")
    return text


def _plain_name(text: str) -> str:
    """A scenario name names the journal and picture (`runs/<name>.jsonl`): a name, not a path."""
    if any(c in text for c in "/\\") or text.startswith(".") or text.strip() != text:
        raise ValueError(f"{text!r} is not a plain name (no '/', '\\', leading '.' or surrounding spaces; "
                         f"it becomes a file name)")
    return text


Ident = Annotated[str, Strict(), Field(min_length=1, max_length=MAX_IDENT), AfterValidator(_printable)]
Name = Annotated[Ident, AfterValidator(_plain_name)]
SysId = Annotated[int, Strict(), Field(ge=1, le=254)]


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, populate_by_name=True)


class OriginModel(_Model):
    """Geodetic anchor of the local frame."""

    lat: Annotated[float, Strict(), Field(allow_inf_nan=False, ge=-90, le=90)]
    lon: Annotated[float, Strict(), Field(allow_inf_nan=False, ge=-180, le=180)]
    alt: _bounded(-MAX_ALTITUDE_M, MAX_ALTITUDE_M) = 0.0   # type: ignore[valid-type]

    def anchor(self) -> Origin:
        return Origin(self.lat, self.lon, self.alt)


class Vehicle(_Model):
    """A UAV: constant cruise speed, where and when it starts, where it returns."""

    id: Ident
    sysid: SysId | None = None
    speed_mps: Speed = Field(alias="speed")
    start: Point = (0.0, 0.0)
    home: Point | None = None
    start_time_s: Time = Field(0.0, alias="start_time")
    altitude_m: Altitude = Field(30.0, alias="altitude")
    autopilot: Literal["ardupilot", "px4"] = "ardupilot"
    airborne: bool = False
    connect: Annotated[str, Strict()] | None = None

    @property
    def home_point(self) -> Point:
        return self.home if self.home is not None else self.start


class Target(_Model):
    """A target moving at constant velocity; `position` is where it is at t = 0."""

    id: Ident
    position: Point
    velocity: tuple[VelocityComponent, VelocityComponent] = (0.0, 0.0)
    sysid: SysId | None = None

    @property
    def speed_mps(self) -> float:
        return math.hypot(*self.velocity)

    def at(self, t_s: float) -> tuple[float, float]:
        """Predicted position at time t_s."""
        return (self.position[0] + self.velocity[0] * t_s, self.position[1] + self.velocity[1] * t_s)


class Obstacle(_Model):
    """A polygonal no-fly zone in local metres (vehicles may not enter, targets may)."""

    id: Ident
    polygon: list[Point]


class PlannerConfig(_Model):
    """How to plan: method, solver and its limits (kept apart from the model, as in OR-Tools)."""

    method: Literal["auto", "exact", "milp", "paper", "heuristic", "bnp"] = "auto"
    time_limit_s: Duration = Field(30.0, alias="time_limit")
    solver: Literal["highs", "cbc"] = "highs"
    breakpoints: Annotated[int, Strict(), Field(ge=2, le=64)] = 6
    use_all_vehicles: bool = False
    seed: Annotated[int, Strict(), Field(ge=0)] = 0     # numpy's generators take no negative seed
    gap: Annotated[float, Strict(), Field(allow_inf_nan=False, ge=0, lt=1)] = 1e-6
    obstacle_margin_m: Length = Field(0.0, alias="obstacle_margin")
    horizon_s: Duration | None = Field(None, alias="horizon")


class MissionConfig(_Model):
    """How plans become MAVLink missions."""

    capture_radius_m: PositiveLength = Field(2.0, alias="capture_radius")
    # a pass is a catch when it came within capture_radius with at least this probability (catch.CatchRule);
    # below 0.5 a pass more likely outside than in would count, and at 1 only exact evidence could
    confirm_probability: Annotated[float, Strict(), Field(allow_inf_nan=False, ge=0.5, lt=1.0)] = 0.8
    acceptance_radius_m: PositiveLength | None = Field(None, alias="acceptance_radius")   # waypoint radius; default capture_radius
    finish: Literal["rtl", "land", "loiter"] = "rtl"
    altitude_step_m: AltitudeStep = Field(0.0, alias="altitude_step")
    run_out_m: Length = Field(6.0, alias="run_out")    # waypoint this far past each intercept (fly through it)
    max_items: Annotated[int, Strict(), Field(ge=3, le=65535)] = 500


class SupervisorConfig(_Model):
    """When and how the closed loop re-plans."""

    replan_budget_s: Duration = Field(1.0, alias="replan_budget")
    drift_threshold_m: PositiveLength = Field(5.0, alias="drift_threshold")
    target_timeout_s: Duration = Field(10.0, alias="target_timeout")
    on_target_timeout: Literal["drop", "flag"] = "drop"
    link_timeout_s: Duration = Field(5.0, alias="link_timeout")
    climb_rate_mps: Speed = Field(2.5, alias="climb_rate")          # to estimate when a vehicle on the ground is up
    min_replan_interval_s: Time = Field(1.0, alias="min_replan_interval")
    step_s: Duration = Field(0.2, alias="step")                         # how often the loop looks (mission seconds)
    max_duration_s: Duration | None = Field(None, alias="max_duration")  # give up after this long (default: from the plan)
    ready_timeout_s: Duration = Field(120.0, alias="ready_timeout")    # wall seconds a vehicle may take to become armable
    pursuit_range_m: Length = Field(40.0, alias="pursuit_range")  # closer than this, fly at the target (0: never)


class Scenario(_Model):
    """The whole problem statement."""

    name: Name = "scenario"
    objective: Literal["makespan", "total"] = "makespan"
    origin: OriginModel | None = None
    vehicles: list[Vehicle]
    targets: list[Target]
    obstacles: list[Obstacle] = []
    planner: PlannerConfig = PlannerConfig()
    mission: MissionConfig = MissionConfig()
    supervisor: SupervisorConfig = SupervisorConfig()
    sim: dict[str, Any] | None = None

    @model_validator(mode="after")
    def _check(self) -> "Scenario":
        if not self.vehicles:
            raise ValueError("vehicles: at least one vehicle is needed")
        if not self.targets:
            raise ValueError("targets: at least one target is needed")
        _unique("vehicles", [v.id for v in self.vehicles])
        _unique("targets", [t.id for t in self.targets])
        _unique("obstacles", [o.id for o in self.obstacles])
        _check_sysids(self)
        for j, t in enumerate(self.targets):
            for v in self.vehicles:
                if t.speed_mps >= v.speed_mps:
                    raise ValueError(
                        f"targets[{j}].velocity: target {t.id} moves at {t.speed_mps:g} m/s, not below "
                        f"vehicle {v.id}'s {v.speed_mps:g} m/s, so {v.id} can never catch it"
                    )
        for j, o in enumerate(self.obstacles):
            if len(o.polygon) < 3:
                raise ValueError(f"obstacles[{j}].polygon: obstacle {o.id} has {len(o.polygon)} corners, needs at least 3")
        if self.obstacles:
            from .zones import validate_obstacles  # shapely only when there are zones
            validate_obstacles(self.obstacles, self.vehicles, self.planner.obstacle_margin_m)
        return self

    @property
    def anchor(self) -> Origin | None:
        return self.origin.anchor() if self.origin is not None else None

    def vehicle(self, vehicle_id: str) -> Vehicle:
        return next(v for v in self.vehicles if v.id == vehicle_id)

    def target(self, target_id: str) -> Target:
        return next(t for t in self.targets if t.id == target_id)


def _unique(field: str, ids: list[str]) -> None:
    seen: set[str] = set()
    for i, ident in enumerate(ids):
        if ident in seen:
            raise ValueError(f"{field}[{i}].id: duplicate id {ident!r}")
        seen.add(ident)


def _check_sysids(s: Scenario) -> None:
    seen: dict[int, str] = {}
    for field, items in (("vehicles", s.vehicles), ("targets", s.targets)):
        for i, item in enumerate(items):
            if item.sysid is None:
                continue
            if item.sysid in seen:
                raise ValueError(f"{field}[{i}].sysid: sysid {item.sysid} already used by {seen[item.sysid]}")
            seen[item.sysid] = item.id
    free = 254 - len(seen)      # vehicles without a sysid get the free ones (_with_default_sysids)
    unset = [i for i, v in enumerate(s.vehicles) if v.sysid is None]
    if len(unset) > free:
        i = unset[free]
        raise ValueError(f"vehicles[{i}].sysid: no sysid left for vehicle {s.vehicles[i].id}: MAVLink has 254 "
                         f"(1-254), all taken by the other vehicles and the targets with a sysid")


def _with_default_sysids(s: Scenario) -> Scenario:
    """Give vehicles without a sysid the lowest free ones (vehicles count up from 1)."""
    used = {x.sysid for x in (*s.vehicles, *s.targets) if x.sysid is not None}
    free = (n for n in range(1, 255) if n not in used)
    vehicles = [v if v.sysid is not None else v.model_copy(update={"sysid": next(free)}) for v in s.vehicles]
    return s.model_copy(update={"vehicles": vehicles})


_UNION_BRANCHES = ("int", "str", "float", "bool", "none")


def _loc(loc: tuple[Any, ...], prefix: str = "") -> str:
    """pydantic's error location as a field path (`vehicles[0].speed`), union branch tags left out."""
    out = prefix
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        elif part in _UNION_BRANCHES or str(part).startswith(("function-", "tagged-union", "literal[")):
            continue
        else:
            out += ("." if out else "") + str(part)
    return out


def describe_error(err: dict[str, Any], prefix: str = "") -> str:
    """One line naming the field and the problem, from one pydantic error (`prefix` roots the path)."""
    kind, loc, msg = err["type"], _loc(err["loc"], prefix), err["msg"]
    if kind == "extra_forbidden":
        return f"{loc}: unknown key"
    if kind == "missing":
        return f"{loc}: missing required field"
    if kind in ("too_long", "too_short") and isinstance(err.get("input"), (list, tuple)) and \
            any(str(part) in _POINT_FIELDS for part in err["loc"]):
        return f"{loc}: expected two numbers [east, north], got {len(err['input'])}"
    if kind == "value_error":
        text = msg.removeprefix("Value error, ")
        return f"{loc}: {text}" if loc else text
    got = err.get("input")
    shown = repr(got) if not isinstance(got, (dict, list)) else type(got).__name__
    shown = shown if len(shown) <= 40 else shown[:37] + "..."   # a 300-character id stays a short line
    hint = ""
    if kind == "string_type" and isinstance(got, bool):   # YAML 1.1: an id `no`, `on` or `yes` is a boolean
        hint = "; YAML reads an unquoted yes/no/on/off/true/false as a boolean, so quote it"
    return f"{loc}: {msg[0].lower() + msg[1:]} (got {shown}){hint}"


_POINT_FIELDS = ("position", "velocity", "start", "home", "polygon")


def scenario_from_dict(data: Any, source: str = "scenario") -> Scenario:
    """Validate a parsed document; raise ScenarioError with one line on the first problem."""
    if not isinstance(data, dict):
        raise ScenarioError(f"{source}: the document must be a mapping of keys, got {type(data).__name__}")
    try:
        return _with_default_sysids(Scenario.model_validate(data))
    except ValidationError as exc:
        raise ScenarioError(f"{source}: {describe_error(exc.errors()[0])}") from None
