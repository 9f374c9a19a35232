"""A mission item as the autopilot stores it, so that verify-by-download compares like with like.

Pure. ArduPilot keeps a compact `Mission_Command` per item and rebuilds MISSION_ITEM_INT from it
on download (`AP_Mission::mavlink_int_to_mission_cmd` / `mission_cmd_to_mavlink_int`, checked on
ArduCopter SITL): seq 0 is its own home; `current` comes back 0 and `autocontinue` 1; only the
params a command keeps survive (NAV_WAYPOINT: its hold time in whole seconds; the acceptance
radius is the WPNAV_RADIUS parameter); items with a location come back in frame 3 (relative) or 0
(absolute) with the altitude in whole centimetres; items without one come back in frame 0 with
x = y = z = 0. Commands not listed here are compared as sent, so a rewrite we do not know about
shows up as a difference rather than being waved through.

PX4 (measured on PX4 SITL, main 2026-03) keeps its own `mission_item_s` and drops the params
it has no field for: NAV_WAYPOINT loses param3 (pass radius), NAV_TAKEOFF params 1-3, NAV_LAND
params 1 and 3, NAV_LOITER_UNLIM params 1-2; NAV_LOITER_TIME param2 (heading required) becomes
0/1; yaw goes through radians (float32 noise); float frames come back as their INT twins; items
without a location (RTL, DO_CHANGE_SPEED, DO_JUMP, CONDITION_DELAY in MAV_FRAME_MISSION) come
back exactly as sent. RTL in a global frame is refused ("Invalid item"). Generic vehicles are
compared as sent, with INT and float frames taken as the same. Fence items (mission_type FENCE)
are compared in the fence's stored form (`geofence.stored_fence_item`).
"""
from __future__ import annotations

import math
from typing import Any, Callable, Mapping

from ...core.geofence import FENCE, stored_fence_item

# ArduPilot: commands stored with a location (AP_Mission::stored_in_location)
_AP_LOCATION = frozenset({16, 17, 18, 19, 21, 22, 30, 31, 82, 83, 84, 85, 94, 179, 189, 195, 201})
_AP_RELATIVE = {3: 3, 6: 3, 0: 0, 5: 0, 10: 10, 11: 10}   # sent frame -> stored frame

_FLOAT_TWIN = {6: 3, 5: 0, 11: 10}                         # INT frames -> float frames


def _whole(x: float, lo: float = 0.0, hi: float = 65535.0) -> float:
    """A float stored in an integer field: truncated toward zero, clamped to the field's range."""
    if math.isnan(x):
        return 0.0
    return float(int(max(lo, min(hi, x))))


def _signed_radius(p3: float) -> float:
    return math.copysign(_whole(abs(p3)), p3) if not math.isnan(p3) else 0.0


# command -> (p1, p2, p3, p4 as sent) -> (p1, p2, p3, p4 as stored), for ArduCopter
_AP_PARAMS: dict[int, Callable[[list[float]], list[float]]] = {
    16: lambda p: [_whole(p[0]), 0.0, 0.0, 0.0],                             # NAV_WAYPOINT: hold s
    17: lambda p: [0.0, 0.0, _signed_radius(p[2]), 0.0],                     # NAV_LOITER_UNLIM: radius
    19: lambda p: [_whole(p[0]), 0.0, -1.0 if p[2] < 0 else 1.0, 1.0 if p[3] > 0 else 0.0],   # NAV_LOITER_TIME
    20: lambda p: [0.0, 0.0, 0.0, 0.0],                                      # NAV_RETURN_TO_LAUNCH
    21: lambda p: [_whole(p[0]), 0.0, 0.0, -1.0 if p[3] < 0 else 1.0],       # NAV_LAND: abort alt, yaw dir
    22: lambda p: [_whole(p[0]), 0.0, 0.0, 0.0],                             # NAV_TAKEOFF: pitch
    93: lambda p: list(p),                                                   # NAV_DELAY
    112: lambda p: [p[0], 0.0, 0.0, 0.0],                                    # CONDITION_DELAY
    177: lambda p: [_whole(p[0]), _whole(p[1], -32768, 32767), 0.0, 0.0],    # DO_JUMP
    178: lambda p: [_whole(p[0], 0, 255), p[1], p[2], 0.0],                 # DO_CHANGE_SPEED
}


# command -> stored params, for PX4
_PX4_PARAMS: dict[int, Callable[[list[float]], list[float]]] = {
    16: lambda p: [p[0], p[1], 0.0, p[3]],                                   # NAV_WAYPOINT
    17: lambda p: [0.0, 0.0, p[2], p[3]],                                    # NAV_LOITER_UNLIM
    19: lambda p: [p[0], 1.0 if p[1] > 0 else 0.0, p[2], p[3]],              # NAV_LOITER_TIME
    21: lambda p: [0.0, p[1], 0.0, p[3]],                                    # NAV_LAND
    22: lambda p: [0.0, 0.0, 0.0, p[3]],                                     # NAV_TAKEOFF
}


def stored_form(item: Mapping[str, Any], dialect: str) -> dict[str, Any] | None:
    """`item` (MISSION_ITEM_INT fields) as the vehicle will return it; None where the vehicle
    puts its own value (ArduPilot's home at seq 0)."""
    out = {k: item[k] for k in ("seq", "frame", "command", "current", "autocontinue", "x", "y", "z")}
    params = [float(item[f"param{i}"]) for i in range(1, 5)]
    cmd, frame = int(item["command"]), int(item["frame"])
    if dialect != "ardupilot":
        out["frame"] = _FLOAT_TWIN.get(frame, frame)
        if dialect == "px4" and cmd in _PX4_PARAMS:
            params = _PX4_PARAMS[cmd](params)
        return {**out, **{f"param{i + 1}": p for i, p in enumerate(params)}}
    if int(item["seq"]) == 0:
        return None
    out["current"], out["autocontinue"] = 0, 1
    if cmd in _AP_LOCATION:
        out["frame"] = _AP_RELATIVE.get(frame, frame)
        out["z"] = math.trunc(round(float(item["z"]) * 100.0, 3)) / 100.0   # centimetres
    else:
        out["frame"], out["x"], out["y"], out["z"] = 0, 0, 0, 0.0
    if cmd in _AP_PARAMS:
        params = _AP_PARAMS[cmd](params)
    return {**out, **{f"param{i + 1}": p for i, p in enumerate(params)}}


def same_stored(sent: Mapping[str, Any], got: Mapping[str, Any], dialect: str) -> bool:
    """Whether a downloaded item is what the vehicle stores for the sent one: integers exact, params
    at float32 precision, altitude to the centimetre."""
    if int(sent.get("mission_type", 0)) == FENCE:
        return _same_fence_item(sent, got, dialect)
    a, b = stored_form(sent, dialect), stored_form(got, dialect)
    if a is None or b is None:
        return True
    for key in ("seq", "frame", "command", "autocontinue", "x", "y"):   # (`current` is a transfer flag)
        if int(a[key]) != int(b[key]):
            return False
    if not math.isclose(float(a["z"]), float(b["z"]), abs_tol=0.0101 if dialect == "ardupilot" else 1e-4):
        return False
    for i in range(1, 5):
        x, y = float(a[f"param{i}"]), float(b[f"param{i}"])
        if not ((math.isnan(x) and math.isnan(y)) or math.isclose(x, y, rel_tol=1e-6, abs_tol=1e-6)):
            return False
    return True


def _same_fence_item(sent: Mapping[str, Any], got: Mapping[str, Any], dialect: str) -> bool:
    """A downloaded fence vertex against the one sent: exact in every field the firmware keeps."""
    want = stored_fence_item(sent, dialect)
    return int(got.get("mission_type", 0)) == FENCE and all(
        math.isclose(float(got[k]), float(v), rel_tol=1e-6, abs_tol=1e-6) if isinstance(v, float) else int(got[k]) == v
        for k, v in want.items())
