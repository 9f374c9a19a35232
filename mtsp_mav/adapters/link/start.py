"""Starting a vehicle on its uploaded mission: wait until it can arm, then the sequence the
firmware accepts, with the vehicle's own words when it refuses.

Measured on ArduCopter SITL: arming is refused ("Arm: Need Position Estimate") for a while even
after SYS_STATUS reports the pre-arm checks passed, so readiness is a hint and the arm command
itself is retried while the vehicle refuses, until a deadline; AUTO on the ground needs
NAV_TAKEOFF at item 1; GUIDED, arm, MAV_CMD_MISSION_START flies the mission with no RC input;
a copter armed on the ground and not taking off disarms itself after about 10 s, so the start
command follows the arming at once. Every refusal ends in a `StartError` naming the vehicle,
the step and the reason the vehicle gave (its latest STATUSTEXT).

Measured on PX4 SITL: the same sequence works (GUIDED is PX4's AUTO.LOITER, a mission that
starts with NAV_TAKEOFF takes off on MISSION_START); arming is refused for the first ~4.5 s
with two texts about 1 s after the COMMAND_ACK ("Arming denied: Resolve system health failures
first", then the failing check, e.g. "Preflight Fail: heading estimate not stable"), reported
together in one line.
"""
from __future__ import annotations

import asyncio
import time
from typing import Awaitable, Callable

from ...core.errors import OperationError
from . import commands
from .commands import CommandError
from .connection import mavlink
from .params import ParamError, set_param
from .station import GroundStation, VehicleState

RETRY_S = 1.0   # wall seconds between arming attempts while the vehicle refuses
EXPLAIN_S = 3.0   # how long a refusal's STATUSTEXT may trail its COMMAND_ACK (PX4 SITL: about 1 s idle, over 1.5 s loaded)
# words that mark a text as a reason not to arm (ArduPilot "PreArm: ...", "Arm: ..."; PX4
# "Arming denied: ...", "Preflight Fail: ...")
ARM_WORDS = ("arm", "preflight")
GENERIC_REFUSAL = "resolve system health failures first"   # PX4's refusal that the failing check's text follows


class StartError(OperationError, RuntimeError):
    """A vehicle that could not be started: one line with the step and the vehicle's reason."""


def ready(v: VehicleState) -> bool:
    """What telemetry says about armability: a 3D GPS fix and passing pre-arm checks, where the
    vehicle reports them (a vehicle that reports neither is assumed ready and simply tried)."""
    if v.gps_fix_type is not None and v.gps_fix_type < 3:
        return False
    if v.sensors_health is not None and not v.sensors_health & mavlink.MAV_SYS_STATUS_PREARM_CHECK:
        return False
    return True


def arm_texts(gs: GroundStation, sysid: int, since: float) -> list[str]:
    """The vehicle's texts since `since` that say why it will not arm, each once at its latest place,
    oldest first (a text trailing an earlier refusal must not reorder the latest one's pair)."""
    texts = [t for t in gs.statustext_since(sysid, since) if any(w in t.lower() for w in ARM_WORDS)
             and "armed by" not in t.lower()]
    return list(reversed(dict.fromkeys(reversed(texts))))


def blocker(gs: GroundStation, v: VehicleState, since: float) -> str:
    """Why the vehicle is not armable, in one line in its own words where it said any (PX4 says
    "Arming denied: Resolve system health failures first" and then the failing check: both)."""
    texts = arm_texts(gs, v.sysid, since)
    if texts:
        return "; ".join(texts[-2:])
    if v.gps_fix_type is not None and v.gps_fix_type < 3:
        return f"no 3D GPS fix (fix type {v.gps_fix_type})"
    if v.sensors_health is not None and not v.sensors_health & mavlink.MAV_SYS_STATUS_PREARM_CHECK:
        return "pre-arm checks failing"
    return "no reason given"


async def wait_ready(gs: GroundStation, sysid: int, timeout_s: float) -> bool:
    """Wait until telemetry says the vehicle can arm; False on timeout."""
    return await gs.wait_for(lambda: sysid in gs.vehicles and ready(gs.vehicles[sysid]), timeout_s)


async def arm_when_able(gs: GroundStation, sysid: int, *, vehicle: str, timeout_s: float) -> None:
    """Arm, retrying while the vehicle refuses, until `timeout_s`; StartError with its reason."""
    began = time.monotonic()
    deadline = began + timeout_s
    while True:
        attempt = time.monotonic()
        try:
            await commands.arm(gs, sysid, vehicle=vehicle, retries=2)
            return
        except CommandError as exc:
            # the STATUSTEXT that explains a refusal follows its COMMAND_ACK
            if await gs.wait_for(lambda: bool(arm_texts(gs, sysid, attempt)), EXPLAIN_S):
                # PX4's "Arming denied: Resolve system health failures first" names no check: the line
                # naming it follows (later under load), so it is waited for as long as the first one
                generic = all(GENERIC_REFUSAL in t.lower() for t in arm_texts(gs, sysid, attempt))
                await gs.wait_for(lambda: len(arm_texts(gs, sysid, attempt)) > 1, EXPLAIN_S if generic else 0.3)
            if time.monotonic() + RETRY_S > deadline:
                why = blocker(gs, gs.vehicles[sysid], began) if exc.result is not None else exc.reason
                raise StartError(f"vehicle {vehicle}: not armable after {timeout_s:g} s: {why}") from None
            await asyncio.sleep(max(0.0, RETRY_S - (time.monotonic() - attempt)))


async def configure_waypoints(gs: GroundStation, sysid: int, *, radius_m: float, speed_mps: float,
                              vehicle: str) -> None:
    """Make the vehicle accept waypoints at `radius_m` and cruise at the planned `speed_mps`.
    ArduCopter ignores NAV_WAYPOINT param2 (it uses WPNAV_RADIUS, cm) and cruises at WPNAV_SPEED
    (cm/s) from the start of every leg until a DO_CHANGE_SPEED runs, so a plan faster than its
    WPNAV_SPEED would be flown late all the way; PX4 and others honour the mission items."""
    if gs.vehicles[sysid].dialect != "ardupilot":
        return
    try:
        await set_param(gs, sysid, "WPNAV_RADIUS", round(radius_m * 100.0))
        await set_param(gs, sysid, "WPNAV_SPEED", round(speed_mps * 100.0))
    except ParamError as exc:
        raise StartError(f"vehicle {vehicle}: cannot set its waypoint radius and speed: {exc}") from None


async def start_mission(gs: GroundStation, sysid: int, *, vehicle: str, ready_timeout_s: float = 120.0) -> None:
    """GUIDED, arm (waiting until the vehicle is armable), MISSION_START; StartError on refusal.
    A step answered TEMPORARILY_REJECTED ("retrying later should work", MAVLink; PX4 SITL under load
    refuses the switch to mission mode so) is tried again every RETRY_S until `ready_timeout_s`,
    arming again first if the vehicle disarmed meanwhile."""
    deadline = time.monotonic() + ready_timeout_s
    while True:
        if not gs.vehicles[sysid].armed:
            await wait_ready(gs, sysid, max(0.0, deadline - time.monotonic()))
            await _step(vehicle, "mode GUIDED", lambda: commands.set_mode(gs, sysid, "GUIDED", vehicle=vehicle),
                        gs, sysid, deadline)
            await arm_when_able(gs, sysid, vehicle=vehicle, timeout_s=max(0.0, deadline - time.monotonic()))
        if await _step(vehicle, "mission start", lambda: commands.mission_start(gs, sysid, vehicle=vehicle),
                       gs, sysid, deadline, holds=lambda: gs.vehicles[sysid].armed):
            return


async def _step(vehicle: str, what: str, send: Callable[[], Awaitable[object]], gs: GroundStation, sysid: int,
                deadline: float, holds: Callable[[], bool] = lambda: True) -> bool:
    """One command of the start, tried again while TEMPORARILY_REJECTED and time is left (True once
    accepted; False if `holds` stopped holding meanwhile, e.g. the vehicle disarmed); StartError with
    the vehicle's latest text otherwise."""
    while True:
        since = time.monotonic()
        try:
            await send()
            return True
        except CommandError as exc:
            await asyncio.sleep(0.2)
            said = gs.statustext_since(sysid, since)
            why = said[-1] if said else exc.reason
            if exc.result != mavlink.MAV_RESULT_TEMPORARILY_REJECTED or time.monotonic() + RETRY_S > deadline:
                raise StartError(f"vehicle {vehicle}: {what} refused: {why}") from None
        await asyncio.sleep(max(0.0, RETRY_S - (time.monotonic() - since)))
        if not holds():
            return False
