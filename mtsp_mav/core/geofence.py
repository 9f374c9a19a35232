"""Geofence: no-fly zones as a MAVLink fence (mission protocol, mission_type FENCE), pure.

The scenario's zones, each grown by `planner.obstacle_margin` exactly as the planner grows them
(`zones.grow`: mitred buffer), become exclusion polygons: one MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION
(5002) item per vertex, param1 = the polygon's vertex count, vertices in order, lat/lon in degE7
(`mission.fence_polygons` gives the polygons, so the `.plan` file's geoFence and the uploaded
fence are the same). A `.plan` may also carry inclusion polygons (5001); they go up as such.

What the firmware stores and gives back on download (read in its source, checked on SITL):

* ArduPilot (`MissionItemProtocol_Fence::get_item_as_mission_item`, `AC_PolyFence_loader`): the
  vertex's degE7 lat/lon (int32, exact) and its polygon's vertex count (a uint8, so at most 255
  vertices) in param1; everything else zero: frame 0, z 0, params 2-4 0, autocontinue 0.
  It accepts frames 0/3/5/6/10/11 and refuses a non-finite or out-of-range param1.
* PX4 (`MavlinkMissionManager`, dataman `mission_fence_point_s`): lat/lon as doubles (degE7 back
  exactly), altitude, vertex count; downloaded with MISSION_REQUEST_INT in frame 5
  (MAV_FRAME_GLOBAL_INT), param1 the vertex count, params 2-4 0, autocontinue 0, z as sent.
* A generic vehicle: compared on what a vertex means (command, param1, lat, lon).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from .geodesy import to_e7

FENCE = mavlink.MAV_MISSION_TYPE_FENCE                     # 1
EXCLUSION = mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION   # 5002
INCLUSION = mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION   # 5001
POLYGON_COMMANDS = (INCLUSION, EXCLUSION)
MAX_VERTICES = 255                                        # ArduPilot keeps the count in a uint8
SENT_FRAME = mavlink.MAV_FRAME_GLOBAL_INT                 # what we send (both firmwares accept it)


@dataclass(frozen=True)
class FencePolygon:
    """One fence polygon: its vertices (lat, lon degE7, an open ring) and whether it is an inclusion zone."""

    vertices: tuple[tuple[int, int], ...]
    inclusion: bool = False

    @property
    def command(self) -> int:
        return INCLUSION if self.inclusion else EXCLUSION


def polygons_from_degrees(rings: Sequence[Sequence[tuple[float, float]]], inclusion: bool = False
                          ) -> tuple[FencePolygon, ...]:
    """(lat, lon) degree rings -> FencePolygons in degE7 (a closing vertex equal to the first is dropped)."""
    out = []
    for ring in rings:
        pts = [(to_e7(lat), to_e7(lon)) for lat, lon in ring]
        if len(pts) > 1 and pts[0] == pts[-1]:
            pts = pts[:-1]
        out.append(FencePolygon(tuple(pts), inclusion))
    return tuple(out)


def check_polygon(poly: FencePolygon, where: str) -> None:
    """ValueError naming `where` for a polygon no autopilot takes (fewer than 3 or more than 255 vertices)."""
    n = len(poly.vertices)
    if n < 3:
        raise ValueError(f"{where}: {n} vertices, a fence polygon needs at least 3")
    if n > MAX_VERTICES:
        raise ValueError(f"{where}: {n} vertices, more than the {MAX_VERTICES} ArduPilot can store per polygon")


def fence_items(polygons: Sequence[FencePolygon]) -> list[dict[str, Any]]:
    """MISSION_ITEM_INT fields (seq from 0, mission_type FENCE) of every polygon's vertices, in order."""
    items: list[dict[str, Any]] = []
    for i, poly in enumerate(polygons):
        check_polygon(poly, f"fence polygon {i}")
        for lat, lon in poly.vertices:
            items.append(dict(seq=len(items), frame=SENT_FRAME, command=poly.command, current=0, autocontinue=0,
                              param1=float(len(poly.vertices)), param2=0.0, param3=0.0, param4=0.0,
                              x=int(lat), y=int(lon), z=0.0, mission_type=FENCE))
    return items


def polygons_of_items(items: Sequence[Mapping[str, Any]]) -> tuple[FencePolygon, ...]:
    """The polygons a downloaded fence holds (vertex runs of one command and count); ValueError when
    the items do not form whole polygons (a vertex count that does not match its run)."""
    out: list[FencePolygon] = []
    i = 0
    while i < len(items):
        cmd, count = int(items[i]["command"]), items[i]["param1"]
        if cmd not in POLYGON_COMMANDS or not (math.isfinite(count) and count >= 3 and count == int(count)):
            raise ValueError(f"fence item {i}: command {cmd}, vertex count {count!r} is not a polygon vertex")
        n = int(count)
        run = items[i:i + n]
        if len(run) < n or any(int(it["command"]) != cmd or it["param1"] != count for it in run):
            raise ValueError(f"fence item {i}: a polygon of {n} vertices is cut short")
        out.append(FencePolygon(tuple((int(it["x"]), int(it["y"])) for it in run), cmd == INCLUSION))
        i += n
    return tuple(out)


def stored_fence_item(item: Mapping[str, Any], dialect: str) -> dict[str, Any]:
    """A fence vertex as the firmware of `dialect` gives it back on download (module docstring)."""
    base = {"seq": int(item["seq"]), "command": int(item["command"]), "x": int(item["x"]), "y": int(item["y"]),
            "param1": float(item["param1"]), "param2": 0.0, "param3": 0.0, "param4": 0.0}
    if dialect == "ardupilot":
        return {**base, "frame": mavlink.MAV_FRAME_GLOBAL, "autocontinue": 0, "z": 0.0}
    if dialect == "px4":
        return {**base, "frame": mavlink.MAV_FRAME_GLOBAL_INT, "autocontinue": 0, "z": float(item["z"])}
    return base
