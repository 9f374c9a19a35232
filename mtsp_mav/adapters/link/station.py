"""The ground station: links, its own heartbeat, vehicle discovery and state, target reports.

Vehicles are discovered from HEARTBEAT (any autopilot but MAV_AUTOPILOT_INVALID, so generic
autopilots such as MAVSDK's count) and told apart by the packet's source sysid, whichever
link they arrive on. Protocol clients (missions, commands) listen for one vehicle's
messages through `listen()`, which hands them an asyncio queue: no polling anywhere.
"""
from __future__ import annotations

import asyncio
import contextlib
import math
import time
from collections import deque
from dataclasses import dataclass, field
from typing import Any, Callable, Iterable, Iterator

from ...core.geodesy import Origin
from ...core.replan import link_silent
from ...core.target_report import TargetReport
from .connection import SIGNING_NOTES, Link, mavlink, opaque_id
from .signing import Signing
from .statustext import Pending, reassemble
from .vehicle_clock import VehicleClock

Clock = Callable[[], float]


TRACK_FIXES = 256   # positions kept per vehicle: a tick held up for a while still sees every fix since the last


@dataclass
class VehicleState:
    """What the ground station currently knows about one vehicle (kept current by the reader)."""

    sysid: int
    compid: int
    autopilot: int
    mav_type: int
    link: Link
    base_mode: int = 0
    custom_mode: int = 0
    system_status: int = 0
    last_heartbeat_s: float = 0.0
    lat_e7: int | None = None
    lon_e7: int | None = None
    relative_alt_m: float | None = None
    east_m: float | None = None
    north_m: float | None = None
    vel_north_mps: float = 0.0
    vel_east_mps: float = 0.0
    # (mission t_s, east_m, north_m) of its latest positions, as read: the loop sweeps every fix, not
    # only the one a tick happens to see
    track: deque = field(default_factory=lambda: deque(maxlen=TRACK_FIXES))
    position_boot_ms: int | None = None   # the vehicle's own time_boot_ms of its latest position
    mission_seq: int | None = None
    mission_total: int | None = None
    mission_state: int | None = None
    mission_id: int | None = None
    reached: list[tuple[int, float]] = field(default_factory=list)   # (seq, time) of MISSION_ITEM_REACHED
    position_heard_at: float | None = None   # time.monotonic() of the latest GLOBAL_POSITION_INT
    gps_fix_type: int | None = None          # GPS_RAW_INT fix_type (3 = 3D)
    landed_state: int | None = None          # EXTENDED_SYS_STATE landed_state (1 on ground, 2 in air)
    sensors_health: int | None = None        # SYS_STATUS onboard_control_sensors_health bits
    home_e7: tuple[int, int, float] | None = None   # HOME_POSITION lat, lon (degE7), alt AMSL (m)
    statustext: list[tuple[float, int, str]] = field(default_factory=list)   # (monotonic, severity, text), latest 50
    sources: dict[tuple[str, int], float] = field(default_factory=dict)  # (source, compid) -> monotonic of its autopilot heartbeat
    conflict: str | None = None   # two live sources claim this sysid's autopilot (heartbeats within link_timeout): no uploads

    @property
    def armed(self) -> bool:
        return bool(self.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)

    @property
    def dialect(self) -> str:
        return {mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA: "ardupilot", mavlink.MAV_AUTOPILOT_PX4: "px4"}.get(
            self.autopilot, "generic")


@dataclass
class _Listener:
    sysid: int | None
    types: frozenset[str]
    queue: asyncio.Queue


VehicleEvent = Callable[[VehicleState, str], None]
"""Called with a vehicle and one of "discovered", "reconnected" (a heartbeat after a lost link)
or "rebooted" (its boot time went backwards)."""


class GroundStation:
    """Links to vehicles and targets, with discovery, state, heartbeats and message listeners."""

    def __init__(self, urls: Iterable[str], *, sysid: int = 255, compid: int = 190, signing: Signing | None = None,
                 origin: Origin | None = None, target_sysids: dict[int, str] | None = None,
                 link_timeout_s: float = 5.0, clock: Clock = time.monotonic, heartbeat_period_s: float = 1.0,
                 real_seconds_per_clock_second: float = 1.0, vehicle_clock: VehicleClock | None = None) -> None:
        self.urls = list(urls)
        self.sysid, self.compid = sysid, compid
        self.signing = signing
        self.origin = origin
        self.target_sysids = dict(target_sysids or {})
        self.link_timeout_s = link_timeout_s
        self.vehicle_clock = vehicle_clock   # fed with every vehicle's time_boot_ms; then it is the clock
        self.clock = vehicle_clock.now if vehicle_clock is not None else clock
        self.heartbeat_period_s = heartbeat_period_s
        self.time_scale = real_seconds_per_clock_second   # timers run in real time; the clock may be faster
        self.links: list[Link] = []
        self.vehicles: dict[int, VehicleState] = {}
        self.target_reports: asyncio.Queue[TargetReport] = asyncio.Queue()
        self.last_report: dict[str, TargetReport] = {}
        self.target_fix: dict[int, int] = {}   # target sysid -> its latest GPS_RAW_INT fix_type
        self.last_heard: dict[int, float] = {}   # sysid -> time.monotonic() of its latest packet of any kind
        self._listeners: list[_Listener] = []
        self._vehicle_events: list[VehicleEvent] = []
        self._statustext_parts: dict[int, Pending] = {}   # sysid -> its unfinished long text
        self._changed = asyncio.Event()
        self._tasks: list[asyncio.Task] = []

    # -- lifecycle -------------------------------------------------------------------------------
    async def __aenter__(self) -> "GroundStation":
        await self.start()
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.close()

    async def start(self) -> None:
        """Open every link and start the heartbeat and link watchdog tasks (owned by the station)."""
        loop = asyncio.get_running_loop()
        try:
            for url in self.urls:
                link = Link(url, source_system=self.sysid, source_component=self.compid,
                            signing=self.signing, on_message=self._on_message)
                link.on_signing_note = self._notify
                self.links.append(link)
                link.start(loop)
        except Exception:
            await self.close()
            raise
        self._tasks = [asyncio.create_task(self._heartbeat(), name="gcs-heartbeat")]

    async def close(self) -> None:
        for task in self._tasks:
            task.cancel()
        for task in self._tasks:
            with contextlib.suppress(asyncio.CancelledError):
                await task
        self._tasks = []
        for link in self.links:
            link.close()
        self.links = []

    async def _heartbeat(self) -> None:
        while True:
            for link in self.links:
                link.send(link.mav.heartbeat_encode(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0,
                                                    mavlink.MAV_STATE_ACTIVE))
            self._notify()   # (a wait on a silence, such as a lost link, has no message to wake it)
            await asyncio.sleep(self.heartbeat_period_s * self.time_scale)

    def link_lost(self, v: VehicleState) -> bool:
        """No heartbeat from the vehicle for longer than `link_timeout_s` on the station's clock
        (mission time): the one lost-link rule (`replan.link_silent`) that the stream keeper and the
        loop both read. On the vehicles' own clock, which stands still while none of them is heard,
        a vehicle that sent nothing at all for `link_timeout_s` wall seconds while the clock stood
        still is lost too: else a fleet gone silent never would be."""
        if link_silent(self.clock(), v.last_heartbeat_s, self.link_timeout_s):
            return True
        if self.vehicle_clock is None or self.vehicle_clock.quiet_s() <= self.link_timeout_s:
            return False
        return time.monotonic() - self.last_heard.get(v.sysid, -math.inf) > self.link_timeout_s

    # -- sending ---------------------------------------------------------------------------------
    def send(self, sysid: int, msg: Any) -> None:
        """Send to the link the vehicle was last heard on (all links before it is known)."""
        v = self.vehicles.get(sysid)
        for link in ([v.link] if v is not None else self.links):
            link.send(msg)

    def signing_problem(self, sysid: int) -> str | None:
        """One line when `sysid` and this station disagree about signing (it sends unsigned packets
        to a signed station, signs with another key, or signs while we have none), else None."""
        for link in self.links:
            note = link.signing_notes.get(sysid)
            if note is not None:
                return f"vehicle sysid {sysid} {SIGNING_NOTES[note]}"
        return None

    def heard_since(self, sysid: int, t_monotonic: float) -> bool:
        """Whether any packet from `sysid` arrived after `t_monotonic` (a sign of life)."""
        return self.last_heard.get(sysid, -1.0) > t_monotonic

    def mav(self, sysid: int) -> Any:
        """The pymavlink encoder of the link that reaches `sysid`."""
        v = self.vehicles.get(sysid)
        return (v.link if v is not None else self.links[0]).mav

    # -- listening -------------------------------------------------------------------------------
    @contextlib.contextmanager
    def listen(self, sysid: int | None, *types: str) -> Iterator[asyncio.Queue]:
        """A queue receiving `types` messages from `sysid` (None: any) for the duration of the block."""
        listener = _Listener(sysid, frozenset(types), asyncio.Queue())
        self._listeners.append(listener)
        try:
            yield listener.queue
        finally:
            self._listeners.remove(listener)

    def on_vehicle_event(self, callback: VehicleEvent) -> None:
        """Call `callback(vehicle, event)` on discovery, reconnection and reboot of any vehicle."""
        self._vehicle_events.append(callback)

    def _event(self, v: VehicleState, event: str) -> None:
        for callback in self._vehicle_events:
            callback(v, event)

    async def wait_vehicle(self, sysid: int, timeout_s: float = 10.0) -> VehicleState:
        """Wait until a heartbeat from `sysid` has been seen."""
        async def seen() -> VehicleState:
            while sysid not in self.vehicles:
                await self._wait_change()
            return self.vehicles[sysid]
        try:
            return await asyncio.wait_for(seen(), timeout_s)
        except asyncio.TimeoutError:
            raise TimeoutError(f"vehicle sysid {sysid}: no heartbeat within {timeout_s:g} s") from None

    async def wait_for(self, predicate: Callable[[], bool], timeout_s: float) -> bool:
        """Wait until `predicate()` holds after some state change; False on timeout."""
        async def until() -> None:
            while not predicate():
                await self._wait_change()
        try:
            await asyncio.wait_for(until(), timeout_s)
            return True
        except asyncio.TimeoutError:
            return False

    async def _wait_change(self) -> None:
        self._changed.clear()
        await self._changed.wait()

    def _notify(self) -> None:
        self._changed.set()

    # -- reading ---------------------------------------------------------------------------------
    def _on_message(self, link: Link, msg: Any) -> None:
        src = msg.get_srcSystem()
        kind = msg.get_type()
        self.last_heard[src] = time.monotonic()
        if src in self.target_sysids:
            self._target_message(src, kind, msg)
        elif kind == "HEARTBEAT":
            self._heartbeat_message(link, msg)
        elif src in self.vehicles:
            self._vehicle_message(self.vehicles[src], kind, msg)
        for listener in self._listeners:
            if (listener.sysid is None or listener.sysid == src) and kind in listener.types:
                listener.queue.put_nowait(msg)

    def _heartbeat_message(self, link: Link, msg: Any) -> None:
        if msg.autopilot == mavlink.MAV_AUTOPILOT_INVALID or msg.type in NOT_AUTOPILOT_TYPES:
            return   # ground stations, companions, gimbals, cameras and other non-autopilot components
        src = msg.get_srcSystem()
        v = self.vehicles.get(src)
        event = "reconnected" if v is not None and self.link_lost(v) else None
        if v is None:
            v = self.vehicles[src] = VehicleState(src, msg.get_srcComponent(), msg.autopilot, msg.type, link)
            event = "discovered"
        v.link = link
        now = time.monotonic()
        v.sources = {k: at for k, at in v.sources.items() if now - at <= self.link_timeout_s}   # bounded
        v.sources[(link.last_source, msg.get_srcComponent())] = now
        v.conflict = sysid_conflict(src, v.sources, now, self.link_timeout_s)
        v.autopilot, v.mav_type = msg.autopilot, msg.type
        v.base_mode, v.custom_mode, v.system_status = msg.base_mode, msg.custom_mode, msg.system_status
        v.last_heartbeat_s = self.clock()
        if event is not None:
            self._event(v, event)
        self._notify()

    def _vehicle_message(self, v: VehicleState, kind: str, msg: Any) -> None:
        if kind == "GLOBAL_POSITION_INT":
            rebooted = v.position_boot_ms is not None and msg.time_boot_ms + 1000 < v.position_boot_ms
            v.position_heard_at = time.monotonic()
            if self.vehicle_clock is not None:
                self.vehicle_clock.observe(v.sysid, msg.time_boot_ms)
            if not valid_fix(msg.lat, msg.lon):
                return   # (0, 0) before a GPS fix, or out of range: streaming, but no position
            v.lat_e7, v.lon_e7 = msg.lat, msg.lon
            v.relative_alt_m = msg.relative_alt / 1000.0
            v.vel_north_mps, v.vel_east_mps = msg.vx / 100.0, msg.vy / 100.0
            v.position_boot_ms = msg.time_boot_ms
            if rebooted:
                v.track.clear()
            if self.origin is not None:
                v.east_m, v.north_m, _ = self.origin.to_local(msg.lat / 1e7, msg.lon / 1e7)
                # stamped on mission time as read: a vehicle's own clock drifts from the mission clock (which
                # follows the furthest vehicle), and a fix on it would be judged against the targets of another time
                t = self.clock()
                if not v.track or t > v.track[-1][0]:   # (a reordered or repeated packet adds nothing)
                    v.track.append((t, v.east_m, v.north_m))
            if rebooted:
                self._event(v, "rebooted")
        elif kind == "GPS_RAW_INT":
            v.gps_fix_type = msg.fix_type
        elif kind == "EXTENDED_SYS_STATE":
            v.landed_state = msg.landed_state
        elif kind == "SYS_STATUS":
            v.sensors_health = msg.onboard_control_sensors_health
        elif kind == "HOME_POSITION":
            v.home_e7 = (msg.latitude, msg.longitude, msg.altitude / 1000.0)
        elif kind == "STATUSTEXT":
            texts = self._statustext(v.sysid, msg)
            if not texts:
                return
            v.statustext = (v.statustext + [(time.monotonic(), msg.severity, t) for t in texts])[-50:]
        elif kind == "MISSION_CURRENT":
            v.mission_seq, v.mission_total = msg.seq, getattr(msg, "total", None)
            v.mission_state, v.mission_id = getattr(msg, "mission_state", None), opaque_id(msg)
        elif kind == "MISSION_ITEM_REACHED":
            v.reached.append((msg.seq, self.clock()))
        else:
            return
        self._notify()

    def _statustext(self, sysid: int, msg: Any) -> list[str]:
        """The texts a STATUSTEXT completes (long texts come in chunks: `statustext.reassemble`)."""
        pending, done = reassemble(self._statustext_parts.pop(sysid, None), getattr(msg, "id", 0),
                                   getattr(msg, "chunk_seq", 0), msg.text)
        if pending is not None:
            self._statustext_parts[sysid] = pending
        return done

    def statustext_since(self, sysid: int, t_monotonic: float) -> list[str]:
        """The vehicle's STATUSTEXT messages heard after `t_monotonic`, oldest first."""
        v = self.vehicles.get(sysid)
        return [text for at, _sev, text in (v.statustext if v else []) if at > t_monotonic]

    def _target_message(self, src: int, kind: str, msg: Any) -> None:
        if kind == "GPS_RAW_INT":
            self.target_fix[src] = msg.fix_type
            return
        report = target_report(self.target_sysids[src], src, kind, msg, self.origin, self.clock(),
                               self.target_fix.get(src))
        if report is not None:
            self.last_report[report.target] = report
            self.target_reports.put_nowait(report)
            self._notify()


NOT_AUTOPILOT_TYPES = frozenset(getattr(mavlink, f"MAV_TYPE_{n}") for n in (
    "GCS", "GIMBAL", "ADSB", "CAMERA", "ONBOARD_CONTROLLER", "ANTENNA_TRACKER", "SERVO", "ODID", "FLARM")
    if hasattr(mavlink, f"MAV_TYPE_{n}"))


def sysid_conflict(sysid: int, sources: dict[tuple[str, int], float], now: float, window_s: float) -> str | None:
    """Why `sysid` cannot be trusted as one vehicle: autopilot heartbeats within `window_s` from two
    source addresses, or from two component ids (None: one live source)."""
    live = sorted(src for src, at in sources.items() if now - at <= window_s)
    if len(live) < 2:
        return None
    where = " and ".join(f"{addr} (compid {comp})" for addr, comp in live)
    return f"sysid {sysid} is claimed by {len(live)} autopilots at once: {where}"


def valid_fix(lat_e7: int, lon_e7: int) -> bool:
    """A GLOBAL_POSITION_INT position that can be true: not the (0, 0) that autopilots send before
    a GPS fix, and within the range of latitude and longitude."""
    return not (lat_e7 == 0 and lon_e7 == 0) and abs(lat_e7) <= 900_000_000 and abs(lon_e7) <= 1_800_000_000


def target_report(target: str, sysid: int, kind: str, msg: Any, origin: Origin | None, t_s: float,
                  fix_type: int | None = None) -> TargetReport | None:
    """Turn ADSB_VEHICLE, FOLLOW_TARGET or GLOBAL_POSITION_INT into a local-frame report; None if
    unusable: no origin, a message without valid coordinates, the (0, 0) of no GPS fix, coordinates
    out of range, or a GLOBAL_POSITION_INT from a target whose latest GPS_RAW_INT `fix_type` says it
    has no 3D fix. A non-finite velocity is dropped (the position still counts)."""
    if origin is None:
        return None
    vel: tuple[float | None, float | None] = (None, None)
    if kind == "ADSB_VEHICLE":
        if not msg.flags & mavlink.ADSB_FLAGS_VALID_COORDS:
            return None
        if msg.flags & mavlink.ADSB_FLAGS_VALID_VELOCITY and msg.flags & mavlink.ADSB_FLAGS_VALID_HEADING:
            speed, hdg = msg.hor_velocity / 100.0, math.radians(msg.heading / 100.0)
            vel = (speed * math.sin(hdg), speed * math.cos(hdg))
    elif kind == "FOLLOW_TARGET":
        if not msg.est_capabilities & 1:
            return None
        if msg.est_capabilities & 2:
            vel = (float(msg.vel[1]), float(msg.vel[0]))   # vel is north, east, down
    elif kind == "GLOBAL_POSITION_INT":
        if fix_type is not None and fix_type < mavlink.GPS_FIX_TYPE_3D_FIX:
            return None
        vel = (msg.vy / 100.0, msg.vx / 100.0)
    else:
        return None
    if not valid_fix(msg.lat, msg.lon):
        return None
    if not all(v is not None and math.isfinite(v) for v in vel):
        vel = (None, None)
    east, north, _ = origin.to_local(msg.lat / 1e7, msg.lon / 1e7)
    return TargetReport(target, sysid, t_s, east, north, vel[0], vel[1], kind)
