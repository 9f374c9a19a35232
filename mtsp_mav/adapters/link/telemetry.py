"""Telemetry micro-service: ask each vehicle for the streams the loop needs, and keep asking.

ArduPilot sends nothing but HEARTBEAT on a link until a ground station asks (measured on
ArduCopter SITL); PX4 streams a fixed set unasked. So on discovery, after a lost link comes
back, after a reboot, and whenever a vehicle that is heard stops sending positions, the
station asks again: MAV_CMD_SET_MESSAGE_INTERVAL per message, or the older REQUEST_DATA_STREAM
groups when the vehicle does not know that command. A vehicle that still sends no position
is named in one line (`StreamKeeper.problem`), so a run that waits for it can say why.
"""
from __future__ import annotations

import asyncio
import contextlib
import time
from typing import Callable, Mapping, Sequence

from .commands import CommandError, command
from .connection import mavlink
from .station import GroundStation, VehicleState

# message id -> rate (Hz of vehicle time) the loop wants
DEFAULT_RATES_HZ: Mapping[int, float] = {
    mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 5.0,
    mavlink.MAVLINK_MSG_ID_MISSION_CURRENT: 1.0,
    mavlink.MAVLINK_MSG_ID_HOME_POSITION: 0.5,
    mavlink.MAVLINK_MSG_ID_SYS_STATUS: 1.0,
    mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 1.0,
    mavlink.MAVLINK_MSG_ID_GPS_RAW_INT: 1.0,
}

# REQUEST_DATA_STREAM groups (as ArduPilot maps them) that carry those messages
_FALLBACK_GROUPS = (mavlink.MAV_DATA_STREAM_POSITION, mavlink.MAV_DATA_STREAM_EXTENDED_STATUS,
                    mavlink.MAV_DATA_STREAM_EXTRA3)


def rates_for_step(step_s: float) -> dict[int, float]:
    """The default rates with positions once per supervisor step (the loop looks once a step)."""
    return {**DEFAULT_RATES_HZ, mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 1.0 / step_s}


async def request_streams(gs: GroundStation, sysid: int, rates_hz: Mapping[int, float], *,
                          vehicle: str | None = None, timeout_s: float = 1.0, retries: int = 2) -> str:
    """Ask for every stream in `rates_hz`; returns the method that was accepted
    ("SET_MESSAGE_INTERVAL" or "REQUEST_DATA_STREAM", which has no answer to wait for)."""
    for msg_id, hz in rates_hz.items():
        try:
            await command(gs, sysid, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, (float(msg_id), 1e6 / hz),
                          vehicle=vehicle, timeout_s=timeout_s, retries=retries)
        except CommandError as exc:
            if exc.result in (None, mavlink.MAV_RESULT_UNSUPPORTED):
                request_data_streams(gs, sysid, max(rates_hz.values()))
                return "REQUEST_DATA_STREAM"
            # one message the vehicle cannot stream is not a reason to give up the others
    return "SET_MESSAGE_INTERVAL"


def request_data_streams(gs: GroundStation, sysid: int, rate_hz: float) -> None:
    """The legacy way (MAVProxy's): whole stream groups at one rate."""
    mav = gs.mav(sysid)
    for group in _FALLBACK_GROUPS:
        gs.send(sysid, mav.request_data_stream_encode(sysid, 1, group, max(1, round(rate_hz)), 1))


class StreamKeeper:
    """Keeps every vehicle of a ground station streaming: asks on discovery, reconnection and
    reboot, and asks again (with the fallback too) while a heard vehicle sends no positions."""

    def __init__(self, gs: GroundStation, rates_hz: Mapping[int, float] = DEFAULT_RATES_HZ, *,
                 stale_s: float = 3.0, log: Callable[[str], None] | None = None) -> None:
        self.gs, self.rates_hz, self.stale_s = gs, dict(rates_hz), stale_s
        self.log = log or (lambda _msg: None)
        self.method: dict[int, str] = {}            # sysid -> how its streams were last asked for
        self.asked_at: dict[int, float] = {}        # sysid -> time.monotonic() of the last request
        self.attempts: dict[int, int] = {}
        self._requests: dict[int, asyncio.Task] = {}   # sysid -> its latest stream request
        self._watch: asyncio.Task | None = None
        gs.on_vehicle_event(self._on_event)

    async def __aenter__(self) -> "StreamKeeper":
        self._watch = asyncio.create_task(self._watchdog(), name="stream-watchdog")
        for v in list(self.gs.vehicles.values()):
            self._ask(v.sysid)
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.close()

    async def close(self) -> None:
        for task in [*self._requests.values(), *([self._watch] if self._watch else [])]:
            if task.done():
                continue
            task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await task
        self._requests.clear()
        self._watch = None

    def _on_event(self, v: VehicleState, event: str) -> None:
        if self._watch is not None:
            self.attempts[v.sysid] = 0
            self._ask(v.sysid)

    def _asking(self, sysid: int) -> bool:
        task = self._requests.get(sysid)
        return task is not None and not task.done()

    def _ask(self, sysid: int) -> None:
        if not self._asking(sysid):
            self._requests[sysid] = asyncio.create_task(self._request(sysid), name=f"streams-{sysid}")

    async def _request(self, sysid: int) -> None:
        self.asked_at[sysid] = time.monotonic()
        self.attempts[sysid] = self.attempts.get(sysid, 0) + 1
        method = await request_streams(self.gs, sysid, self.rates_hz)
        if self.attempts[sysid] > 1:   # asked before and still nothing: the other way too
            request_data_streams(self.gs, sysid, max(self.rates_hz.values()))
            method = f"{method} and REQUEST_DATA_STREAM"
        self.method[sysid] = method

    async def settled(self, sysids: Sequence[int], timeout_s: float) -> bool:
        """Wait until the stream request of every one of `sysids` is done (answered, or given up);
        False if one was never made, or they took longer than `timeout_s` of wall time."""
        tasks = [self._requests.get(s) for s in sysids]
        if any(t is None for t in tasks):
            return False
        _, pending = await asyncio.wait(tasks, timeout=timeout_s)
        return not pending

    def streaming(self, sysid: int) -> bool:
        """Positions from `sysid` arrived within the last `stale_s` seconds."""
        v = self.gs.vehicles.get(sysid)
        return v is not None and v.position_heard_at is not None and time.monotonic() - v.position_heard_at <= self.stale_s

    def problem(self, sysid: int) -> str | None:
        """Why `sysid` gives no telemetry, in one line (None while it streams or was never asked)."""
        if self.streaming(sysid) or sysid not in self.asked_at:
            return None
        v = self.gs.vehicles.get(sysid)
        if v is None:
            return f"vehicle sysid {sysid}: no heartbeat"
        asked = self.method.get(sysid, "SET_MESSAGE_INTERVAL (no answer)")
        return (f"vehicle sysid {sysid}: sends heartbeats but no GLOBAL_POSITION_INT after "
                f"{self.attempts.get(sysid, 0)} request(s) with {asked}")

    async def _watchdog(self) -> None:
        """Ask again, with growing pauses, while a vehicle is heard but its positions are stale."""
        while True:
            await asyncio.sleep(0.5)
            now = time.monotonic()
            for sysid, v in list(self.gs.vehicles.items()):
                if self.streaming(sysid):
                    self.attempts[sysid] = 0
                    continue
                if self.gs.link_lost(v) or self._asking(sysid):
                    continue
                pause = self.stale_s * min(4, 2 ** max(0, self.attempts.get(sysid, 0) - 1))
                if now - self.asked_at.get(sysid, -1e9) >= pause:
                    if self.attempts.get(sysid, 0) == 2:
                        self.log(f"vehicle sysid {sysid}: no telemetry yet; asking again with REQUEST_DATA_STREAM too")
                    self._ask(sysid)
