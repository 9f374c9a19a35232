"""Command micro-service: COMMAND_LONG / COMMAND_INT answered by COMMAND_ACK, and the usual commands.

Commands that carry a position (DO_REPOSITION) go as COMMAND_INT, so lat/lon stay exact degE7
integers instead of float32 degrees. A command without an ACK is resent (COMMAND_LONG with
`confirmation` incremented); IN_PROGRESS means
the vehicle is working on it, so the ground station waits longer instead of resending.
Flight modes are encoded per dialect: ArduPilot Copter custom modes, PX4 main/sub modes.
"""
from __future__ import annotations

import asyncio
from typing import Any, Callable, Sequence

from ...core.errors import OperationError
from .connection import mavlink
from .station import GroundStation, VehicleState
from .waiting import within

COPTER_MODES = {"STABILIZE": 0, "GUIDED": 4, "AUTO": 3, "LOITER": 5, "RTL": 6, "LAND": 9, "BRAKE": 17}
PX4_MAIN = {"MANUAL": 1, "ALTCTL": 2, "POSCTL": 3, "AUTO": 4, "ACRO": 5, "OFFBOARD": 6, "STABILIZED": 7}
PX4_AUTO_SUB = {"READY": 1, "TAKEOFF": 2, "LOITER": 3, "MISSION": 4, "RTL": 5, "LAND": 6}
# Generic mode names -> PX4 (main, sub)
PX4_MODES = {"AUTO": (4, 4), "MISSION": (4, 4), "GUIDED": (4, 3), "LOITER": (4, 3), "HOLD": (4, 3),
             "RTL": (4, 5), "LAND": (4, 6), "TAKEOFF": (4, 2), "POSCTL": (3, 0), "OFFBOARD": (6, 0)}

_PX4_NAMES = {(4, 4): "AUTO", (4, 3): "LOITER", (4, 5): "RTL", (4, 6): "LAND", (4, 2): "TAKEOFF", (4, 1): "READY",
              (1, 0): "MANUAL", (2, 0): "ALTCTL", (3, 0): "POSCTL", (5, 0): "ACRO", (6, 0): "OFFBOARD",
              (7, 0): "STABILIZED"}


def result_name(code: int | None) -> str:
    if code is None:
        return "no COMMAND_ACK"
    entry = mavlink.enums["MAV_RESULT"].get(code)
    return entry.name if entry is not None else f"MAV_RESULT_{code}"


def _full_name(cmd: int) -> str:
    """MAV_CMD number -> its full enum name (MAV_CMD_NAV_WAYPOINT), for refusals."""
    entry = mavlink.enums["MAV_CMD"].get(cmd)
    return entry.name if entry is not None else f"MAV_CMD_{cmd}"


class CommandError(OperationError, RuntimeError):
    """A command the vehicle refused (`result` set) or never acknowledged (`result` None)."""

    def __init__(self, vehicle: str, cmd: int, result: int | None) -> None:
        self.reason = f"{_full_name(cmd)} {'refused: ' if result is not None else ''}{result_name(result)}"
        super().__init__(f"vehicle {vehicle}: {self.reason}")
        self.vehicle, self.command, self.result = vehicle, cmd, result


async def command(gs: GroundStation, sysid: int, cmd: int, params: Sequence[float] = (0, 0, 0, 0, 0, 0, 0), *,
                  vehicle: str | None = None, compid: int = 1, timeout_s: float = 1.5, retries: int = 5,
                  in_progress_timeout_s: float = 30.0) -> int:
    """Send COMMAND_LONG and return MAV_RESULT_ACCEPTED; raise CommandError otherwise."""
    p = [float(x) for x in params] + [0.0] * (7 - len(params))
    mav = gs.mav(sysid)
    return await _send_until_ack(gs, sysid, cmd, lambda confirmation: mav.command_long_encode(
        sysid, compid, cmd, confirmation, *p), vehicle, timeout_s, retries, in_progress_timeout_s)


async def command_int(gs: GroundStation, sysid: int, cmd: int, params: Sequence[float] = (0, 0, 0, 0), *,
                      lat_e7: int = 0, lon_e7: int = 0, alt_m: float = 0.0,
                      frame: int = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, vehicle: str | None = None,
                      compid: int = 1, timeout_s: float = 1.5, retries: int = 5,
                      in_progress_timeout_s: float = 30.0) -> int:
    """Send COMMAND_INT (params 1-4, a position as degE7 integers and an altitude in `frame`) and
    return MAV_RESULT_ACCEPTED; raise CommandError otherwise. Same ACK and retry rules as `command`
    (COMMAND_INT has no confirmation field, so a resend is the same message)."""
    p = [float(x) for x in params] + [0.0] * (4 - len(params))
    mav = gs.mav(sysid)
    return await _send_until_ack(gs, sysid, cmd, lambda _confirmation: mav.command_int_encode(
        sysid, compid, frame, cmd, 0, 0, *p, int(lat_e7), int(lon_e7), float(alt_m)),
        vehicle, timeout_s, retries, in_progress_timeout_s)


async def _send_until_ack(gs: GroundStation, sysid: int, cmd: int, encode: Callable[[int], Any],
                          vehicle: str | None, timeout_s: float, retries: int, in_progress_timeout_s: float) -> int:
    """Send `encode(confirmation)` until a COMMAND_ACK for `cmd` settles it (IN_PROGRESS: wait longer)."""
    name = vehicle or f"sysid {sysid}"
    with gs.listen(sysid, "COMMAND_ACK") as q:
        for confirmation in range(retries + 1):
            gs.send(sysid, encode(min(confirmation, 255)))
            wait = timeout_s
            while True:
                try:
                    ack = await within(q.get(), wait)
                except asyncio.TimeoutError:
                    break
                if ack.command != cmd:
                    continue
                if ack.result == mavlink.MAV_RESULT_IN_PROGRESS:
                    wait = in_progress_timeout_s
                    continue
                if ack.result == mavlink.MAV_RESULT_ACCEPTED:
                    return ack.result
                raise CommandError(name, cmd, ack.result)
    raise CommandError(name, cmd, None)


def mode_params(v: VehicleState, mode: str) -> tuple[float, float, float]:
    """DO_SET_MODE params 1-3 for a generic mode name in the vehicle's dialect."""
    mode = mode.upper()
    flag = float(mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED)
    if v.autopilot == mavlink.MAV_AUTOPILOT_PX4:
        if mode not in PX4_MODES:
            raise ValueError(f"mode {mode!r} unknown for PX4 (known: {', '.join(PX4_MODES)})")
        main, sub = PX4_MODES[mode]
        return flag, float(main), float(sub)
    if mode not in COPTER_MODES:
        raise ValueError(f"mode {mode!r} unknown for ArduPilot Copter (known: {', '.join(COPTER_MODES)})")
    return flag, float(COPTER_MODES[mode]), 0.0


def mode_name(v: VehicleState) -> str:
    """The vehicle's current mode as a name, decoded from its heartbeat's custom_mode."""
    if v.autopilot == mavlink.MAV_AUTOPILOT_PX4:
        main, sub = (v.custom_mode >> 16) & 0xFF, (v.custom_mode >> 24) & 0xFF
        name = _PX4_NAMES.get((main, sub if main == 4 else 0))
        return name if name is not None else f"PX4({main},{sub})"
    for name, value in COPTER_MODES.items():
        if value == v.custom_mode:
            return name
    return f"MODE({v.custom_mode})"


async def set_mode(gs: GroundStation, sysid: int, mode: str, **kw) -> int:
    v = gs.vehicles[sysid]
    return await command(gs, sysid, mavlink.MAV_CMD_DO_SET_MODE, mode_params(v, mode), **kw)


async def arm(gs: GroundStation, sysid: int, armed: bool = True, **kw) -> int:
    return await command(gs, sysid, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, (1.0 if armed else 0.0,), **kw)


async def mission_start(gs: GroundStation, sysid: int, first: int = 0, last: int = 0, **kw) -> int:
    return await command(gs, sysid, mavlink.MAV_CMD_MISSION_START, (float(first), float(last)), **kw)


async def takeoff(gs: GroundStation, sysid: int, altitude_m: float, **kw) -> int:
    return await command(gs, sysid, mavlink.MAV_CMD_NAV_TAKEOFF, (0, 0, 0, float("nan"), 0, 0, altitude_m), **kw)


async def return_to_launch(gs: GroundStation, sysid: int, **kw) -> int:
    return await command(gs, sysid, mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH, (), **kw)


async def land(gs: GroundStation, sysid: int, **kw) -> int:
    return await command(gs, sysid, mavlink.MAV_CMD_NAV_LAND, (0, 0, 0, float("nan"), 0, 0, 0), **kw)


async def reposition(gs: GroundStation, sysid: int, lat_e7: int, lon_e7: int, alt_m: float, *,
                     speed_mps: float = -1.0, **kw) -> int:
    """Fly to a point now (MAV_CMD_DO_REPOSITION as COMMAND_INT, switching to a guided mode;
    speed -1 = the vehicle's default; yaw left to the vehicle)."""
    return await command_int(gs, sysid, mavlink.MAV_CMD_DO_REPOSITION,
                             (speed_mps, float(mavlink.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE), 0.0, float("nan")),
                             lat_e7=lat_e7, lon_e7=lon_e7, alt_m=alt_m, **kw)
