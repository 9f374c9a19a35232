"""Helpers for link-layer tests: free UDP ports and hand-made mission items."""
from __future__ import annotations

import math
import socket

from mtsp_mav.adapters.link.connection import mavlink
from mtsp_mav.core.scenario import Scenario, scenario_from_dict


def ardupilot_and_px4(name: str) -> Scenario:
    """Two mock vehicles, one of each dialect (sysids 1 and 2), and one target (sysid 50)."""
    return scenario_from_dict({
        "name": name,
        "origin": {"lat": 47.397742, "lon": 8.545594, "alt": 488.0},
        "vehicles": [{"id": "ap", "sysid": 1, "speed": 10.0, "autopilot": "ardupilot"},
                     {"id": "px", "sysid": 2, "speed": 10.0, "start": [10.0, 0.0], "autopilot": "px4"}],
        "targets": [{"id": "T", "position": [100.0, 0.0], "velocity": [0.0, 1.0], "sysid": 50}],
    })


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def sample_items(n: int, lat0_e7: int = 473977420, lon0_e7: int = 85455940) -> list[dict]:
    """An ArduPilot-style mission: home, takeoff, speed, then n-3 waypoints on a spiral, as MISSION_ITEM_INT fields."""
    items = [dict(command=mavlink.MAV_CMD_NAV_WAYPOINT, param1=0.0, param2=0.0, param3=0.0, param4=0.0,
                  x=lat0_e7, y=lon0_e7, z=0.0),
             dict(command=mavlink.MAV_CMD_NAV_TAKEOFF, param1=0.0, param2=0.0, param3=0.0, param4=0.0,
                  x=0, y=0, z=30.0),
             dict(command=mavlink.MAV_CMD_DO_CHANGE_SPEED, param1=1.0, param2=10.0, param3=-1.0, param4=0.0,
                  x=0, y=0, z=0.0)]
    for i in range(max(0, n - 3)):
        r = 200 + 3 * i
        items.append(dict(command=mavlink.MAV_CMD_NAV_WAYPOINT, param1=0.0, param2=2.0, param3=0.0, param4=0.0,
                          x=lat0_e7 + int(r * math.cos(i)), y=lon0_e7 + int(r * math.sin(i)), z=30.0 + i % 7))
    out = []
    for seq, it in enumerate(items[:n]):
        out.append(dict(seq=seq, frame=mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, current=0, autocontinue=1,
                        mission_type=0, **it))
    return out
