"""Mission files that ground stations read: QGroundControl `.plan` JSON and `QGC WPL 110` text.

Pure string <-> items functions (`plan_dumps` / `plan_loads`, `wpl_dumps` / `wpl_loads`)
plus thin atomic file writers. Both formats round-trip a Mission's items exactly at degE7.

Conventions of the files (those of QGroundControl, MAVProxy and Mission Planner):
- Files use the non-_INT frame numbers (3 relative altitude, 0 AMSL, 10 terrain); items use
  the _INT ones (6, 5, 11). The translation is done here, both ways.
- `.plan`: the home is `plannedHomePosition` [lat, lon, alt AMSL], never an item; QGC puts
  it back at seq 0 when it uploads to ArduPilot, so an ArduPilot mission's seq 0 home item
  is written there and rebuilt from there. `doJumpId` counts from 1. NaN params are null.
- WPL: row 0 is the home position for every autopilot (QGC reads row 0 of a WPL 110 file
  as the planned home). For ArduPilot that row is the mission's home item; for PX4 a home
  row is added in front and dropped again when reading with autopilot "px4".
- So both files count items with the home at 0 for every autopilot, and so do their DO_JUMP
  targets (param1; in a `.plan` the target's doJumpId): QGC subtracts 1 from a DO_JUMP's
  param1 when it sends to a vehicle without a home item and adds 1 when it reads one back
  (PlanManager), and so does `_renumbered` here.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass, replace
from typing import Any, Sequence

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from .geodesy import from_e7, to_e7
from .geofence import FencePolygon, check_polygon, polygons_from_degrees
from .mission import (FRAME_GLOBAL_INT, MAV_CMD_NAV_WAYPOINT, InvalidMissionError, Mission, MissionItem,
                      validate_mission)
from .text import InputFileError, parse_json

WPL_HEADER = "QGC WPL 110"
GROUND_STATION = "mtsp-mav"
NAME_MAX = 255     # bytes of one file name on Linux, macOS and Windows file systems
FIRMWARE_TYPE = {"ardupilot": mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, "px4": mavlink.MAV_AUTOPILOT_PX4}
AUTOPILOT_OF_FIRMWARE = {v: k for k, v in FIRMWARE_TYPE.items()}
VEHICLE_TYPE = mavlink.MAV_TYPE_QUADROTOR
_TO_FILE_FRAME = {
    mavlink.MAV_FRAME_GLOBAL_INT: mavlink.MAV_FRAME_GLOBAL,
    mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT: mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
    mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT: mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT,
}
_FROM_FILE_FRAME = {v: k for k, v in _TO_FILE_FRAME.items()}
# QGC's AltitudeMode (QGroundControlQmlGlobal::AltMode): 0 Mixed, 1 Relative, 2 Absolute,
# 3 CalcAboveTerrain (an absolute-frame item whose AMSL altitude QGC computed from terrain data), 4 TerrainFrame
_ALTITUDE_MODE = {mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT: 1, mavlink.MAV_FRAME_GLOBAL: 2,
                  mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT: 4}
_CALC_ABOVE_TERRAIN = 3
MAV_CMD_DO_JUMP = mavlink.MAV_CMD_DO_JUMP


class MissionFileError(InvalidMissionError):
    """A mission file that cannot be read: one line naming the file part and the problem."""


@dataclass(frozen=True)
class MissionFile:
    """What a mission file holds: the dialect, the home (degE7, AMSL metres) and the items."""

    autopilot: str
    home_lat_e7: int
    home_lon_e7: int
    home_alt_amsl_m: float
    items: tuple[MissionItem, ...]
    cruise_speed_mps: float | None = None


def file_frame(frame: int) -> int:
    """Item frame -> the number written in files (GLOBAL_RELATIVE_ALT_INT 6 -> 3, ...)."""
    return _TO_FILE_FRAME.get(frame, frame)


def item_frame(frame: int) -> int:
    """File frame -> the MISSION_ITEM_INT frame (3 -> 6, 0 -> 5, 10 -> 11)."""
    return _FROM_FILE_FRAME.get(frame, frame)


def _renumbered(items: Sequence[MissionItem], by: int) -> tuple[MissionItem, ...]:
    """`items` with their seq and every DO_JUMP's target seq (param1) moved by `by`: between a list
    with the home at seq 0 (ArduPilot's, and the files' numbering) and one without (PX4's)."""
    return tuple(replace(it, seq=it.seq + by,
                         param1=it.param1 + by if it.command == MAV_CMD_DO_JUMP else it.param1) for it in items)


def home_item(home_lat_e7: int, home_lon_e7: int, home_alt: float) -> MissionItem:
    """The home row ArduPilot keeps at seq 0 (and WPL files carry first): a waypoint at the home position."""
    return MissionItem(0, FRAME_GLOBAL_INT, MAV_CMD_NAV_WAYPOINT, 0, 1, 0.0, 0.0, 0.0, 0.0,
                       home_lat_e7, home_lon_e7, float(home_alt))


def _json_num(x: float) -> float | int | None:
    """NaN/inf -> null (JSON has no NaN); whole numbers stay numbers."""
    return None if not math.isfinite(x) else x


def _num_from_json(x: Any, where: str) -> float:
    if x is None:
        return math.nan
    if isinstance(x, bool) or not isinstance(x, (int, float)):
        raise MissionFileError(f"{where}: expected a number or null, got {x!r}")
    return float(x)


# ---------------------------------------------------------------------------------------------
# QGroundControl .plan


def plan_dict(mission: Mission, fence: Sequence[Sequence[tuple[float, float]]] = ()) -> dict[str, Any]:
    """The QGC `.plan` document of a mission; `fence` polygons (lat, lon) become exclusion zones."""
    items = mission.items[1:] if mission.autopilot == "ardupilot" else _renumbered(mission.items, 1)
    if mission.autopilot == "ardupilot" and not (mission.items and mission.items[0].same_as(
            home_item(mission.home_lat_e7, mission.home_lon_e7, mission.home_alt_amsl_m))):
        raise MissionFileError(f"vehicle {mission.vehicle_id}, item 0: not the home item of the mission's home "
                               f"position, which a .plan file could not carry")
    out_items = []
    for n, it in enumerate(items, start=1):
        frame = file_frame(it.frame)
        entry: dict[str, Any] = {
            "type": "SimpleItem", "command": it.command, "frame": frame,
            "params": [_json_num(it.param1), _json_num(it.param2), _json_num(it.param3), _json_num(it.param4),
                       from_e7(it.x_lat_e7), from_e7(it.y_lon_e7), _json_num(it.z_alt_m)],
            "autoContinue": bool(it.autocontinue), "doJumpId": n,
        }
        if frame in _ALTITUDE_MODE:
            entry.update({"AMSLAltAboveTerrain": None, "Altitude": _json_num(it.z_alt_m),
                          "AltitudeMode": _ALTITUDE_MODE[frame]})
        out_items.append(entry)
    return {
        "fileType": "Plan", "version": 1, "groundStation": GROUND_STATION,
        "mission": {
            "version": 2, "firmwareType": FIRMWARE_TYPE[mission.autopilot], "vehicleType": VEHICLE_TYPE,
            "cruiseSpeed": mission.speed_mps, "hoverSpeed": mission.speed_mps, "globalPlanAltitudeMode": 1,
            "plannedHomePosition": [from_e7(mission.home_lat_e7), from_e7(mission.home_lon_e7),
                                    mission.home_alt_amsl_m],
            "items": out_items,
        },
        "geoFence": {"version": 2, "circles": [], "polygons": [
            {"version": 1, "inclusion": False, "polygon": [[float(lat), float(lon)] for lat, lon in poly]}
            for poly in fence]},
        "rallyPoints": {"version": 2, "points": []},
    }


def plan_dumps(mission: Mission, fence: Sequence[Sequence[tuple[float, float]]] = ()) -> str:
    """The `.plan` text (valid JSON: NaN written as null)."""
    return json.dumps(plan_dict(mission, fence), indent=4, allow_nan=False) + "\n"


def plan_loads(text: str, source: str = "plan") -> MissionFile:
    """Read a `.plan` document back into items (an ArduPilot home item is rebuilt at seq 0)."""
    try:
        doc = parse_json(text, source)
    except InputFileError as exc:
        raise MissionFileError(str(exc)) from None
    if not isinstance(doc, dict) or doc.get("fileType") != "Plan":
        raise MissionFileError(f"{source}: not a QGroundControl plan (fileType must be \"Plan\")")
    m = doc.get("mission")
    if not isinstance(m, dict) or m.get("version") != 2:
        raise MissionFileError(f"{source}: mission: expected an object with version 2")
    firmware = m.get("firmwareType")
    if firmware not in AUTOPILOT_OF_FIRMWARE:
        raise MissionFileError(f"{source}: mission.firmwareType: {firmware!r} is neither ArduPilot (3) nor PX4 (12)")
    autopilot = AUTOPILOT_OF_FIRMWARE[firmware]
    home = m.get("plannedHomePosition")
    if not isinstance(home, list) or len(home) != 3:
        raise MissionFileError(f"{source}: mission.plannedHomePosition: expected [lat, lon, alt]")
    h = [_num_from_json(x, f"{source}: mission.plannedHomePosition") for x in home]
    if not all(math.isfinite(x) for x in h):
        raise MissionFileError(f"{source}: mission.plannedHomePosition: lat, lon and alt must be numbers")
    home_lat, home_lon = to_e7(h[0]), to_e7(h[1])
    raw = m.get("items")
    if not isinstance(raw, list):
        raise MissionFileError(f"{source}: mission.items: expected a list")
    items: list[MissionItem] = [home_item(home_lat, home_lon, h[2])]   # QGC numbers the items from 1, home at 0
    for i, entry in enumerate(raw):
        where = f"{source}: mission.items[{i}]"
        if not isinstance(entry, dict) or entry.get("type") != "SimpleItem":
            raise MissionFileError(f"{where}: only SimpleItem entries are supported")
        params = entry.get("params")
        if not isinstance(params, list) or len(params) != 7:
            raise MissionFileError(f"{where}.params: expected 7 values")
        p = [_num_from_json(x, f"{where}.params") for x in params]
        for key in ("command", "frame"):
            if isinstance(entry.get(key), bool) or not isinstance(entry.get(key), int):
                raise MissionFileError(f"{where}.{key}: expected an integer")
        if not isinstance(entry.get("autoContinue"), bool):
            raise MissionFileError(f"{where}.autoContinue: expected true or false")
        if not (math.isfinite(p[4]) and math.isfinite(p[5])):
            raise MissionFileError(f"{where}.params: latitude and longitude must be numbers")
        _check_altitude_mode(entry, where)
        items.append(MissionItem(len(items), item_frame(entry["frame"]), entry["command"], 0,
                                 int(entry["autoContinue"]), p[0], p[1], p[2], p[3], to_e7(p[4]), to_e7(p[5]), p[6]))
    speed = m.get("cruiseSpeed")
    return MissionFile(autopilot, home_lat, home_lon, h[2],
                       tuple(items) if autopilot == "ardupilot" else _renumbered(items[1:], -1),
                       float(speed) if isinstance(speed, (int, float)) and not isinstance(speed, bool) else None)


def _check_altitude_mode(entry: dict[str, Any], where: str) -> None:
    """An item's `AltitudeMode`, when present, must say what its frame says (as QGC reads it):
    1 relative (frame 3), 2 absolute (0), 4 terrain frame (10), 3 calculated above terrain (an
    absolute frame 0 item whose params[6] is the AMSL altitude)."""
    if "AltitudeMode" not in entry:
        return
    mode, frame = entry["AltitudeMode"], entry["frame"]
    want = _ALTITUDE_MODE.get(frame)
    ok = (mode == want or (mode == _CALC_ABOVE_TERRAIN and frame == mavlink.MAV_FRAME_GLOBAL)) \
        and isinstance(mode, int) and not isinstance(mode, bool)
    if not ok:
        raise MissionFileError(f"{where}.AltitudeMode: {mode!r} does not match frame {frame} "
                               f"(QGC: 1 relative = frame 3, 2 absolute = 0, 3 above terrain = 0, 4 terrain = 10)")


def plan_fence(text: str, source: str = "plan") -> tuple[FencePolygon, ...]:
    """The polygons of a `.plan` document's geoFence (exclusion and inclusion), checked: each a list of
    3 to 255 [lat, lon] pairs in range; circles are refused (mtsp-mav does not upload them), so a
    fence is never uploaded in part. No geoFence, or no polygons: ()."""
    try:
        doc = parse_json(text, source)
    except InputFileError as exc:
        raise MissionFileError(str(exc)) from None
    fence = doc.get("geoFence", {}) if isinstance(doc, dict) else {}
    if not isinstance(fence, dict):
        raise MissionFileError(f"{source}: geoFence: expected an object")
    if fence.get("circles"):
        raise MissionFileError(f"{source}: geoFence.circles: circular fences are not supported (polygons only)")
    polygons = fence.get("polygons", [])
    if not isinstance(polygons, list):
        raise MissionFileError(f"{source}: geoFence.polygons: expected a list")
    return tuple(_fence_polygon(p, f"{source}: geoFence.polygons[{i}]") for i, p in enumerate(polygons))


def check_no_rally_points(text: str, source: str = "plan") -> None:
    """Refuse a `.plan` document whose rallyPoints section has points: mtsp-mav uploads the mission
    and the geoFence polygons only, and a plan must not go up with part of it left out unsaid."""
    try:
        doc = parse_json(text, source)
    except InputFileError as exc:
        raise MissionFileError(str(exc)) from None
    rally = doc.get("rallyPoints", {}) if isinstance(doc, dict) else {}
    if not isinstance(rally, dict) or rally.get("points"):
        raise MissionFileError(f"{source}: rallyPoints: rally points are not supported (only the mission and "
                               f"geoFence polygons are uploaded); remove them, or upload the plan with QGC")


def _fence_polygon(entry: Any, where: str) -> FencePolygon:
    if not isinstance(entry, dict) or not isinstance(entry.get("polygon"), list):
        raise MissionFileError(f"{where}: expected an object with a polygon list")
    inclusion = entry.get("inclusion", True)          # QGC's default for a polygon is an inclusion fence
    if not isinstance(inclusion, bool):
        raise MissionFileError(f"{where}.inclusion: expected true or false")
    vertices = []
    for j, pt in enumerate(entry["polygon"]):
        ok = (isinstance(pt, list) and len(pt) == 2
              and all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in pt))
        if not ok or not (abs(pt[0]) <= 90 and abs(pt[1]) <= 180):
            raise MissionFileError(f"{where}.polygon[{j}]: expected [lat, lon] within +-90, +-180, got {pt!r}")
        vertices.append((float(pt[0]), float(pt[1])))
    (poly,) = polygons_from_degrees([vertices], inclusion)
    try:
        check_polygon(poly, f"{where}.polygon")
    except ValueError as exc:
        raise MissionFileError(str(exc)) from None
    return poly


# ---------------------------------------------------------------------------------------------
# QGC WPL 110


def _deg_e7_text(value_e7: int) -> str:
    """degE7 integer -> decimal degrees with 8 decimals, exactly (no float rounding involved)."""
    sign = "-" if value_e7 < 0 else ""
    whole, frac = divmod(abs(int(value_e7)), 10**7)
    return f"{sign}{whole}.{frac:07d}0"


def _float_text(x: float) -> str:
    """Shortest text that reads back as the same float ('nan' for NaN)."""
    return "nan" if math.isnan(x) else repr(float(x))


def _wpl_row(it: MissionItem, index: int) -> str:
    return "\t".join((str(index), str(it.current), str(file_frame(it.frame)), str(it.command),
                      _float_text(it.param1), _float_text(it.param2), _float_text(it.param3), _float_text(it.param4),
                      _deg_e7_text(it.x_lat_e7), _deg_e7_text(it.y_lon_e7), _float_text(it.z_alt_m),
                      str(it.autocontinue)))


def wpl_dumps(mission: Mission) -> str:
    """`QGC WPL 110` text: header, then one tab-separated row of 12 fields per item; row 0 is home."""
    rows = [WPL_HEADER]
    items = list(mission.items)
    if mission.autopilot == "px4":
        items = [home_item(mission.home_lat_e7, mission.home_lon_e7, mission.home_alt_amsl_m),
                 *_renumbered(items, 1)]
    rows.extend(_wpl_row(it, i) for i, it in enumerate(items))
    return "\n".join(rows) + "\n"


def wpl_loads(text: str, autopilot: str = "ardupilot", source: str = "waypoints") -> MissionFile:
    """Read `QGC WPL 110` text; with autopilot "px4" row 0 (home) is not a mission item."""
    if autopilot not in FIRMWARE_TYPE:
        raise MissionFileError(f"{source}: unknown autopilot {autopilot!r}")
    lines = text.splitlines()
    if not lines or lines[0].strip() != WPL_HEADER:
        raise MissionFileError(f"{source}: line 1: expected {WPL_HEADER!r}")
    rows: list[MissionItem] = []
    for n, line in enumerate(lines[1:], start=2):
        if not line.strip() or line.startswith("#"):
            continue
        f = line.rstrip("\r\n").split("\t")
        if len(f) != 12:
            f = line.split()
        if len(f) != 12:
            raise MissionFileError(f"{source}: line {n}: {len(f)} fields, expected 12")
        try:
            index, current, frame, command, autocontinue = (int(f[i]) for i in (0, 1, 2, 3, 11))
            p1, p2, p3, p4, lat, lon, alt = (float(f[i]) for i in range(4, 11))
        except ValueError:
            raise MissionFileError(f"{source}: line {n}: not a row of numbers") from None
        if index != len(rows):
            raise MissionFileError(f"{source}: line {n}: index {index}, expected {len(rows)}")
        if not (math.isfinite(lat) and math.isfinite(lon)):
            raise MissionFileError(f"{source}: line {n}: latitude and longitude must be numbers")
        rows.append(MissionItem(index, item_frame(frame), command, current, autocontinue, p1, p2, p3, p4,
                                to_e7(lat), to_e7(lon), alt))
    if not rows:
        raise MissionFileError(f"{source}: no items (row 0 must be the home position)")
    home = rows[0]
    items = rows if autopilot == "ardupilot" else _renumbered(rows[1:], -1)
    return MissionFile(autopilot, home.x_lat_e7, home.y_lon_e7, home.z_alt_m, tuple(items))


def for_vehicle(mf: MissionFile, dialect: str) -> tuple[MissionItem, ...]:
    """The items a vehicle of `dialect` gets from a file. ArduPilot keeps the file's home item at
    seq 0; PX4 and generic vehicles (MAVSDK, any other autopilot) get the mission protocol's plain
    list, seq 0 being the first mission item: a `.plan` written for ArduPilot loses its home item,
    as a `.waypoints` file's home row does, so both files of one mission put the same items up."""
    if dialect == "ardupilot" or mf.autopilot != "ardupilot":
        return mf.items
    return _renumbered(mf.items[1:], -1)


# ---------------------------------------------------------------------------------------------
# What can be sent

FLOAT32_MAX = 3.4028234663852886e38
MAX_MISSION_ITEMS = 65535          # MISSION_COUNT.count is a uint16
_WIRE_INTS = (("command", 65535, "uint16"), ("frame", 255, "uint8"))


def check_sendable(mf: MissionFile, source: str) -> MissionFile:
    """`mf` itself when every item fits MAVLink's fields (uint16 command, uint8 frame, float32
    params, int32 degE7, at most 65535 items) and is one a vehicle may fly (validate_mission:
    latitudes within +-90, current and autocontinue 0 or 1, finite altitudes, positive heights
    above home); else MissionFileError naming the file and item. Checked before connecting. No items
    at all (PX4's convention: no home item) is the empty mission a download of a cleared vehicle writes."""
    if len(mf.items) > MAX_MISSION_ITEMS:
        raise MissionFileError(f"{source}: {len(mf.items)} items, more than the {MAX_MISSION_ITEMS} MAVLink can count")
    for i, it in enumerate(mf.items):
        for name, top, kind in _WIRE_INTS:
            if not 0 <= getattr(it, name) <= top:
                raise MissionFileError(f"{source}: item {i}: {name} {getattr(it, name)} does not fit MAVLink's {kind}")
        for name in ("param1", "param2", "param3", "param4", "z_alt_m"):
            value = getattr(it, name)
            if math.isfinite(value) and abs(value) > FLOAT32_MAX:
                raise MissionFileError(f"{source}: item {i}: {name} {value:g} does not fit MAVLink's float32")
    if not mf.items:
        return mf      # a PX4 file with nothing in it: MISSION_COUNT 0, the protocol's clear, as QGC sends an empty plan
    tag = "\0file\0"
    mission = Mission(tag, None, mf.autopilot, mf.items, (), 0, mf.home_lat_e7, mf.home_lon_e7,
                      mf.home_alt_amsl_m, 0.0, mf.cruise_speed_mps or 0.0)
    try:
        validate_mission(mission, MAX_MISSION_ITEMS)
    except InvalidMissionError as exc:
        raise MissionFileError(str(exc).replace(f"vehicle {tag}", source, 1)) from None
    return mf


# ---------------------------------------------------------------------------------------------
# Files


def file_stem(scenario_name: str, vehicle_id: str) -> str:
    """`<scenario>-<vehicle id>`, refused when it could escape the output directory."""
    stem = f"{scenario_name}-{vehicle_id}"
    if any(c in stem for c in "/\\\0") or stem.startswith(".") or not stem.isprintable():
        raise InvalidMissionError(f"vehicle {vehicle_id!r}: file name {stem!r} is not a plain file name")
    if len(stem.encode()) + len(".waypoints") > NAME_MAX:
        raise InvalidMissionError(f"vehicle {vehicle_id[:20]!r}...: file name of {len(stem.encode())} bytes plus the "
                                  f"suffix is longer than the {NAME_MAX} a file system takes")
    return stem


def render_files(scenario_name: str, missions: dict[str, Mission], formats: Sequence[str],
                 fence: Sequence[Sequence[tuple[float, float]]] = ()) -> dict[str, str]:
    """File name -> text for every mission and format ('plan', 'wpl'); pure, nothing written."""
    out: dict[str, str] = {}
    for vid, mission in missions.items():
        stem = file_stem(scenario_name, vid)
        if "plan" in formats:
            out[f"{stem}.plan"] = plan_dumps(mission, fence)
        if "wpl" in formats:
            out[f"{stem}.waypoints"] = wpl_dumps(mission)
    return out
