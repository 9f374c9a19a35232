"""Vehicle side of the fence (mission_type FENCE): what the firmware accepts and how it stores it.

Written from the firmware sources, independently of the ground station's code:

* ArduPilot (`MissionItemProtocol_Fence`, `AC_PolyFence_loader`): each item is checked as it
  arrives (frame global 0/3/5/6/10/11, else UNSUPPORTED_FRAME; param1 finite and, for polygon
  vertices, 0-255, else INVALID_PARAM1; fence commands 5000-5004 only, else UNSUPPORTED); the
  whole fence is validated when the last item arrives (`validate_fence`: polygons of at least 3
  vertices, every vertex of a run with its polygon's command and count, no run cut short, at
  most one return point), else MISSION_ACK ERROR and the old fence stays. Stored per vertex:
  lat/lon degE7 and the vertex count; downloaded with everything else zero (frame 0, z 0,
  params 2-4 0, autocontinue 0, current 0).
* PX4 (`MavlinkMissionManager`, dataman `mission_fence_point_s`): stores command, frame,
  lat/lon, altitude and vertex count (circles: radius); downloaded in frame 5 (GLOBAL_INT),
  param1 the count (radius), params 2-4 0, autocontinue 0, z as sent.
"""
from __future__ import annotations

import math
from dataclasses import replace
from typing import Sequence

from .wire import mavlink

M = mavlink
RETURN_POINT, POLY_INCLUSION, POLY_EXCLUSION, CIRCLE_INCLUSION, CIRCLE_EXCLUSION = 5000, 5001, 5002, 5003, 5004
FENCE_COMMANDS = {RETURN_POINT, POLY_INCLUSION, POLY_EXCLUSION, CIRCLE_INCLUSION, CIRCLE_EXCLUSION}
POLYGON = {POLY_INCLUSION, POLY_EXCLUSION}
ARDUPILOT_FRAMES = {0, 3, 5, 6, 10, 11}
PX4_FRAMES = {0, 3, 5, 6}


def check_item(item, dialect: str) -> int | None:
    """The MAV_MISSION_RESULT refusing one arriving fence item, or None to take it."""
    frames = ARDUPILOT_FRAMES if dialect == "ardupilot" else PX4_FRAMES
    if item.frame not in frames:
        return M.MAV_MISSION_UNSUPPORTED_FRAME
    if item.command not in FENCE_COMMANDS:
        return M.MAV_MISSION_UNSUPPORTED
    if dialect == "ardupilot":
        if not math.isfinite(item.param1):
            return M.MAV_MISSION_INVALID_PARAM1
        if item.command in POLYGON and not 0 <= item.param1 <= 255:
            return M.MAV_MISSION_INVALID_PARAM1
    return None


def valid_fence(items: Sequence) -> bool:
    """ArduPilot's `validate_fence`: whole polygons of >= 3 vertices, one command and count per run."""
    left, command, count, return_points = 0, None, 0, 0
    for it in items:
        if it.command in POLYGON:
            n = int(it.param1)
            if n < 3:
                return False
            if left == 0:
                left, command, count = n, it.command, n
            elif it.command != command or n != count:
                return False
            left -= 1
        elif left:
            return False
        elif it.command == RETURN_POINT:
            return_points += 1
        elif not (it.command in (CIRCLE_INCLUSION, CIRCLE_EXCLUSION) and it.param1 > 0):
            return False
    return left == 0 and return_points <= 1


def stored(item, dialect: str):
    """A fence item as a download gives it back."""
    if item.command in POLYGON:   # ArduPilot: static_cast<uint8_t>(param1); PX4: (uint16_t)(param1 + 0.5f)
        count = float(int(item.param1) if dialect == "ardupilot" else int(item.param1 + 0.5))
    else:
        count = item.param1
    if item.command == RETURN_POINT:
        count = 0.0
    common = dict(current=0, autocontinue=0, param1=count, param2=0.0, param3=0.0, param4=0.0)
    if dialect == "ardupilot":
        return replace(item, frame=0, z=0.0, **common)
    return replace(item, frame=5, **common)
