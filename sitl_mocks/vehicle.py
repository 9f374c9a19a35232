"""Mock autopilot logic: modes, arming, commands, mission execution and telemetry.

``VehicleSim`` is pure: ``handle(msg, now, wall)`` answers a decoded message with the
messages to send, ``step(dt, now)`` integrates the point mass one fixed step and
returns the events it produced (MISSION_ITEM_REACHED), and ``heartbeat()``,
``global_position_int()``, ``mission_current()`` build telemetry. The endpoint
(``endpoint.py``) connects it to the clock and a UDP socket.

Dialects (ArduPilot Copter vs PX4) differ where the real ones do: custom modes and
MAV_AUTOPILOT, the home item at seq 0, refusals (ArduPilot: FAILED, e.g. AUTO with no
mission or "Missing Takeoff Cmd", arming in AUTO; PX4: DENIED), and what a mission
uploaded in flight does: ArduPilot keeps flying the command it was executing until
the current item is set again (or AUTO is re-entered); PX4 keeps its index (0 if the new
mission is shorter) and flies on to the new item there at once (measured on PX4 SITL,
tests/test_sitl_px4.py).

ArduPilot, as measured on ArduCopter SITL (tests/test_conformance_ardupilot.py): telemetry
only when asked (``streams.py``), the parameter protocol with WPNAV_RADIUS as the waypoint
acceptance radius (``params.py``), refusals with the firmware's STATUSTEXT ("Arm: ...",
"Auto: Missing Takeoff Cmd"), DENIED for an out-of-range current item, not armable (and no
home) for ``armable_after`` s, disarmed after ``disarm_delay`` s armed on the ground,
MISSION_CURRENT seq 0 until a mission runs, SYS_STATUS / EXTENDED_SYS_STATE / GPS_RAW_INT.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, Literal

from mtsp_mav.core.geodesy import Origin

from .kinematics import PointMass
from .mission_server import Item, MissionServer
from .params import ParamTable
from .streams import (EXTENDED_SYS_STATE, GLOBAL_POSITION_INT, GPS_RAW_INT, HOME_POSITION, MISSION_CURRENT,
                      SYS_STATUS, Streams, px4_defaults)
from .wire import mavlink, mission_current

M = mavlink
Dialect = Literal["ardupilot", "px4"]


def ardupilot_defaults(telemetry_hz: float) -> dict[int, float]:
    """What the ArduPilot mock streams unasked: nothing (ArduCopter sends only HEARTBEAT)."""
    return {}

# name -> (ArduPilot Copter custom_mode, PX4 (main, sub))
MODES: dict[str, tuple[int | None, tuple[int, int] | None]] = {
    "MANUAL": (0, (1, 0)),  # ArduPilot STABILIZE, PX4 MANUAL
    "GUIDED": (4, (4, 3)),  # PX4 AUTO.LOITER (hold) plays GUIDED
    "AUTO": (3, (4, 4)),  # PX4 AUTO.MISSION
    "RTL": (6, (4, 5)),
    "LAND": (9, (4, 6)),
    "LOITER": (5, None),
    "POSCTL": (None, (3, 0)),
    "TAKEOFF": (None, (4, 2)),
}
HOLD_MODES = {"MANUAL", "GUIDED", "LOITER", "POSCTL"}
NAV_COMMANDS = {16, 17, 19, 20, 21, 22, 93}
FORCE_DISARM = 21196


PX4_ARM_DENIED = "Arming denied: Resolve system health failures first"   # 51 bytes: two chunks
PX4_MISSION_REJECTED = "Switching to Mission is currently not available"   # PX4 Commander::printRejectMode


def px4_custom_mode(main: int, sub: int) -> int:
    return (main << 16) | (sub << 24)


@dataclass(frozen=True)
class VehicleParams:
    """Tunables of a mock vehicle (all from the sim: section, with these defaults)."""

    max_speed: float = 20.0
    climb_rate: float = 3.0
    descent_rate: float = 1.5
    acceptance_radius: float = 2.0
    rtl_altitude: float = 15.0
    takeoff_altitude: float = 10.0
    max_items: int = 500
    telemetry_hz: float = 5.0
    rerequest_s: float = 0.25
    upload_timeout_s: float = 8.0
    boot_s: float = 0.0  # ArduPilot: sim s of MAV_STATE_BOOT after start, uploads get NO_SPACE
    armable_after: float = 0.0  # sim s after start before arming is accepted (ArduPilot FAILED, PX4 TEMPORARILY_REJECTED)
    not_armable_text: str = "Arm: Need Position Estimate"
    px4_not_armable_text: str = "Preflight Fail: heading estimate not stable"
    disarm_delay: float = 10.0  # ArduCopter DISARM_DELAY: armed on the ground without climbing; 0 = never
    start_rejections: int = 0  # PX4: the first N MISSION_START answered TEMPORARILY_REJECTED (as PX4 SITL under load)


@dataclass(frozen=True)
class VehicleSnapshot:
    """Read-only snapshot of a mock vehicle's true state (for tests and the supervisor)."""

    id: str
    sysid: int
    t: float
    position: tuple[float, float, float]
    velocity: tuple[float, float, float]
    armed: bool
    mode: str
    current_seq: int
    mission_state: int
    items: tuple[Item, ...]  # as stored (ArduPilot: home at 0); () if nothing uploaded
    opaque_id: int
    speed: float
    reached: tuple[tuple[int, float], ...]
    home: tuple[float, float]
    landed: bool


@dataclass
class _Active:
    """The command being executed (a copy: ArduPilot keeps flying it after a re-upload)."""

    seq: int
    item: Item
    arrived: bool = False
    hold_until: float | None = None
    phase: int = 0


@dataclass
class VehicleSim:
    """One mock autopilot's state and protocol logic (no I/O)."""

    id: str
    sysid: int
    dialect: Dialect
    origin: Origin
    home_en: tuple[float, float]
    start_en: tuple[float, float]
    cruise_speed: float
    altitude: float = 30.0
    airborne: bool = False
    params: VehicleParams = field(default_factory=VehicleParams)
    compid: int = 1

    def __post_init__(self) -> None:
        self.body = PointMass(self.start_en[0], self.start_en[1], self.altitude if self.airborne else 0.0)
        self.armed = self.airborne
        self.mode = "GUIDED" if self.airborne else "MANUAL"
        self.speed = min(self.cruise_speed, self.params.max_speed)
        self.current_seq = 0
        self.active: _Active | None = None
        self.complete = False
        self.started = False
        self.resume_set = False   # PX4: an item was set current after the mission completed
        self.reached: list[tuple[int, float]] = []
        self.hold_point = (self.body.e, self.body.n, self.body.u)
        self.rtl_phase = 0
        self.now = 0.0
        self.idle_armed_s = 0.0
        self.start_rejections_left = self.params.start_rejections
        self.outbox: list[M.MAVLink_message] = []
        self.streams = Streams(defaults=px4_defaults(self.params.telemetry_hz) if self.dialect == "px4"
                               else ardupilot_defaults(self.params.telemetry_hz))
        self.param_table = ParamTable({
            "WPNAV_RADIUS": self.params.acceptance_radius * 100, "WPNAV_SPEED": self.speed * 100,
            "WPNAV_SPEED_UP": self.params.climb_rate * 100, "WPNAV_SPEED_DN": self.params.descent_rate * 100,
            "RTL_ALT": self.params.rtl_altitude * 100, "DISARM_DELAY": self.params.disarm_delay})
        self.mission = MissionServer(
            self.sysid, self.compid, self.dialect, max_items=self.params.max_items,
            home_item=self.home_item, can_clear=self._can_clear, on_replaced=self._on_replaced,
            storage_ready=lambda: not self.booting,
            rerequest_s=self.params.rerequest_s, upload_timeout_s=self.params.upload_timeout_s)

    # -- geometry --------------------------------------------------------------------
    @property
    def home_amsl(self) -> float:
        return self.origin.alt

    @property
    def home_set(self) -> bool:
        """ArduCopter sets its home with its first position estimate (here: once armable)."""
        return self.armable

    @property
    def booting(self) -> bool:
        """ArduCopter's first second or two: heartbeat says BOOT, mission storage answers NO_SPACE."""
        return self.dialect == "ardupilot" and self.now < self.params.boot_s

    @property
    def armable(self) -> bool:
        return self.now >= self.params.armable_after

    def home_item(self) -> Item:
        """Seq 0 of an ArduPilot download: the vehicle's own home, AMSL, frame 0 (0,0,0 until set)."""
        if not self.home_set:
            return Item(0, 0, M.MAV_CMD_NAV_WAYPOINT, 0, 1, 0.0, 0.0, 0.0, 0.0, 0, 0, 0.0)
        lat, lon, _ = self.origin.to_geodetic(self.home_en[0], self.home_en[1], 0.0)
        return Item(0, 0, M.MAV_CMD_NAV_WAYPOINT, 0, 1, 0.0, 0.0, 0.0, 0.0, round(lat * 1e7), round(lon * 1e7),
                    self.home_amsl)

    def acceptance_radius(self, item: Item) -> float:
        """ArduCopter ignores NAV_WAYPOINT param2 and uses WPNAV_RADIUS (cm); PX4 takes param2 if set."""
        if self.dialect == "ardupilot":
            return self.param_table.get("WPNAV_RADIUS") / 100.0
        return item.param2 if (item.command == M.MAV_CMD_NAV_WAYPOINT and item.param2 > 0) else self.params.acceptance_radius

    def _goal_of(self, item: Item) -> tuple[float, float, float]:
        """Local (e, n, up above home) of a global item; lat = lon = 0 means here."""
        if item.x == 0 and item.y == 0:
            e, n = self.body.e, self.body.n
        else:
            e, n, _ = self.origin.to_local(item.x / 1e7, item.y / 1e7)
        up = item.z - self.home_amsl if item.frame in (0, 5) else item.z
        return e, n, up

    @property
    def landed(self) -> bool:
        return self.body.u <= 0.01

    def _can_clear(self, mission_type: int) -> bool:
        return not (self.dialect == "ardupilot" and mission_type == 0 and self.mode == "AUTO" and self.armed
                    and not self.landed)

    # -- mission bookkeeping ------------------------------------------------------------
    @property
    def items(self) -> tuple[Item, ...]:
        return self.mission.items(0)

    @property
    def first_seq(self) -> int:
        return 1 if self.dialect == "ardupilot" else 0

    @property
    def real_count(self) -> int:
        return max(0, len(self.items) - self.first_seq)

    def mission_state(self) -> int:
        if self.real_count == 0:
            return M.MISSION_STATE_NO_MISSION
        if self.complete:
            return M.MISSION_STATE_COMPLETE
        if self.dialect == "px4" and self.mode == "AUTO":
            return M.MISSION_STATE_ACTIVE   # PX4 SITL: ACTIVE in mission mode, even disarmed on the ground
        if not self.started:
            return M.MISSION_STATE_NOT_STARTED
        return M.MISSION_STATE_ACTIVE if self.mode == "AUTO" else M.MISSION_STATE_PAUSED

    def _on_replaced(self, mission_type: int, items: tuple[Item, ...]) -> None:
        if mission_type != 0:
            return
        if self.dialect == "ardupilot":
            # Keeps flying the active command copy; the index (and a COMPLETE state) stays until set again.
            return
        # PX4 SITL (main 2026-03) keeps its index across an upload when the new mission has that
        # item, and flies on to the new item there at once; otherwise it starts over at 0.
        self.current_seq = self.current_seq if self.current_seq < len(items) else 0
        self.complete = False
        if self.mode == "AUTO" and self.armed:
            self._start_item(self.current_seq)
        else:
            self.active = None

    def _start_item(self, seq: int) -> None:
        """Make items[seq] the active command; run DO commands at once until a NAV command."""
        items = self.items
        for _ in range(len(items) + 1):
            if seq >= len(items):
                self.active = None
                self.complete = True
                self.current_seq = max(self.first_seq, len(items) - 1)
                self.hold_point = (self.body.e, self.body.n, self.body.u)
                return
            item = items[seq]
            self.current_seq = seq
            self.started = True
            if item.command == M.MAV_CMD_NAV_RETURN_TO_LAUNCH and self.dialect == "px4":
                self._px4_mission_rtl(seq)
                return
            if item.command in NAV_COMMANDS:
                self.active = _Active(seq, item)
                return
            self._do_command(item)
            self._item_reached(seq)
            seq += 1

    def _px4_mission_rtl(self, seq: int) -> None:
        """PX4 SITL: a mission's RTL item switches the vehicle to RTL mode (AUTO.RTL) at once; MISSION_CURRENT
        shows the next item, or, RTL being the last, the RTL item with the mission COMPLETE."""
        self._item_reached(seq)
        self.active = None
        self.complete = seq + 1 >= len(self.items)
        self.current_seq = seq if self.complete else seq + 1
        self.mode, self.rtl_phase = "RTL", 0
        self.hold_point = (self.body.e, self.body.n, self.body.u)
        self.resume_set = False

    def _do_command(self, item: Item) -> None:
        if item.command == M.MAV_CMD_DO_CHANGE_SPEED and item.param2 > 0:
            self.speed = min(item.param2, self.params.max_speed)

    def _item_reached(self, seq: int) -> None:
        self.reached.append((seq, self.now))
        self.outbox.append(M.MAVLink_mission_item_reached_message(seq))

    # -- physics ---------------------------------------------------------------------------
    def step(self, dt: float, now: float) -> list[M.MAVLink_message]:
        """Integrate one fixed step ending at sim time ``now``; returns events to send."""
        self.now = now
        p = self.params
        self._auto_disarm(dt)
        if not self.armed:
            self.body.hold()
        elif self.mode == "AUTO":
            self._step_auto(dt)
        elif self.mode == "RTL":
            if self._step_rtl(dt):
                self._landed_disarm()
        elif self.mode == "LAND":
            if self.body.step_toward((self.body.e, self.body.n, 0.0), self.speed, p.climb_rate, p.descent_rate, dt):
                self._landed_disarm()
        elif self.mode == "TAKEOFF":
            goal = (self.hold_point[0], self.hold_point[1], self.hold_point[2])
            if self.body.step_toward(goal, self.speed, p.climb_rate, p.descent_rate, dt):
                self.mode = "GUIDED"
        else:  # hold modes (and GUIDED takeoff)
            if self.landed and self.hold_point[2] <= 0.01:
                self.body.hold()
            else:
                self.body.step_toward(self.hold_point, self.speed, p.climb_rate, p.descent_rate, dt)
        out, self.outbox = self.outbox, []
        return out

    def _wants_up(self) -> bool:
        """Commanded to leave the ground: a takeoff item or a hold point above it."""
        act = self.active
        taking_off = self.mode == "AUTO" and act is not None and act.item.command == M.MAV_CMD_NAV_TAKEOFF
        return taking_off or self.hold_point[2] > 0.01 or self.mode == "TAKEOFF"

    def _auto_disarm(self, dt: float) -> None:
        """ArduCopter disarms itself after DISARM_DELAY s armed on the ground without taking off."""
        delay = self.param_table.get("DISARM_DELAY") if self.dialect == "ardupilot" else 0.0
        if not (self.armed and self.landed and delay > 0 and not self._wants_up()):
            self.idle_armed_s = 0.0
            return
        self.idle_armed_s += dt
        if self.idle_armed_s >= delay - 1e-9:
            self._landed_disarm()
            self._text(M.MAV_SEVERITY_INFO, "Disarming motors")

    def _text(self, severity: int, text: str) -> None:
        """A STATUSTEXT; longer than 50 bytes, in chunks with one id (MAVLink 2, as both firmwares)."""
        data = text.encode()
        self.text_id = (getattr(self, "text_id", -1) + 1) % 65536
        for seq, at in enumerate(range(0, max(1, len(data)), 50)):
            self.outbox.append(M.MAVLink_statustext_message(severity, data[at:at + 50], self.text_id, seq))

    def _landed_disarm(self) -> None:
        self.armed = False
        self.body.hold()
        self.hold_point = (self.body.e, self.body.n, 0.0)

    def _step_rtl(self, dt: float) -> bool:
        """Climb to RTL altitude, fly home, descend; True once landed."""
        p, b = self.params, self.body
        alt = max(self.hold_point[2], p.rtl_altitude)
        if self.rtl_phase == 0:
            if b.step_toward((b.e, b.n, max(b.u, alt)), self.speed, p.climb_rate, p.descent_rate, dt):
                self.rtl_phase = 1
            return False
        if self.rtl_phase == 1:
            if b.step_toward((self.home_en[0], self.home_en[1], b.u), self.speed, p.climb_rate, p.descent_rate, dt):
                self.rtl_phase = 2
            return False
        return b.step_toward((self.home_en[0], self.home_en[1], 0.0), self.speed, p.climb_rate, p.descent_rate, dt)

    def _step_auto(self, dt: float) -> None:
        p, b = self.params, self.body
        act = self.active
        if act is None:
            if not self.complete and self.real_count:
                self._start_item(max(self.current_seq, self.first_seq))
                act = self.active
            if act is None:
                b.step_toward(self.hold_point, self.speed, p.climb_rate, p.descent_rate, dt)
                return
        item = act.item
        cmd = item.command
        done = False
        if cmd == M.MAV_CMD_NAV_TAKEOFF:
            target = item.z if item.z > 0 else p.takeoff_altitude
            done = b.u >= target - 1e-6 or b.step_toward((b.e, b.n, target), self.speed, p.climb_rate,
                                                         p.descent_rate, dt)
        elif cmd in (M.MAV_CMD_NAV_WAYPOINT, M.MAV_CMD_NAV_LOITER_UNLIM, M.MAV_CMD_NAV_LOITER_TIME):
            goal = self._goal_of(item)
            b.step_toward(goal, self.speed, p.climb_rate, p.descent_rate, dt)
            radius = self.acceptance_radius(item)
            if not act.arrived and b.distance_to(goal) <= radius:
                act.arrived = True
                hold = 0.0 if cmd == 17 else max(item.param1, 0.0) if not math.isnan(item.param1) else 0.0
                act.hold_until = self.now + hold
                if cmd == 16:
                    self._item_reached(act.seq)
            if act.arrived and cmd != 17 and act.hold_until is not None and self.now >= act.hold_until - 1e-9:
                if cmd == 19:
                    self._item_reached(act.seq)
                self._advance(act.seq, reached_sent=True)
                return
            return
        elif cmd == M.MAV_CMD_NAV_DELAY:
            b.hold()
            if act.hold_until is None:
                act.hold_until = self.now + max(item.param1, 0.0)
            done = self.now >= act.hold_until - 1e-9
        elif cmd == M.MAV_CMD_NAV_LAND:
            goal = self._goal_of(item)
            if act.phase == 0:
                if b.step_toward((goal[0], goal[1], b.u), self.speed, p.climb_rate, p.descent_rate, dt):
                    act.phase = 1
            else:
                done = b.step_toward((goal[0], goal[1], 0.0), self.speed, p.climb_rate, p.descent_rate, dt)
            if done:
                self._item_reached(act.seq)
                self._landed_disarm()
                self.active, self.complete = None, True
                return
        elif cmd == M.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            self.hold_point = (b.e, b.n, b.u) if act.phase == 0 else self.hold_point
            act.phase = 1
            if self._step_rtl(dt):
                self._item_reached(act.seq)
                self._landed_disarm()
                self.active, self.complete = None, True
            return
        if done:
            self._advance(act.seq)

    def _advance(self, seq: int, reached_sent: bool = False) -> None:
        if not reached_sent:
            self._item_reached(seq)
        self._start_item(seq + 1)

    # -- commands ----------------------------------------------------------------------------
    def _starts_with_takeoff(self) -> bool:
        """ArduPilot's AP_Mission::starts_with_takeoff_cmd: the first navigation command after the home
        (ids up to MAV_CMD_NAV_LAST, 95; DO and CONDITION commands run first), NAV_DELAYs passed over, is
        a takeoff. SITL starts DO_CHANGE_SPEED, NAV_TAKEOFF on the ground and refuses NAV_WAYPOINT first."""
        for item in self.items[1:]:
            if item.command > M.MAV_CMD_NAV_LAST or item.command == M.MAV_CMD_NAV_DELAY:
                continue
            return item.command in (M.MAV_CMD_NAV_TAKEOFF, M.MAV_CMD_NAV_TAKEOFF_LOCAL)
        return False

    def _refuse(self) -> int:
        return M.MAV_RESULT_FAILED if self.dialect == "ardupilot" else M.MAV_RESULT_DENIED

    def set_mode(self, name: str) -> int:
        """Enter a mode by name; returns a MAV_RESULT."""
        if name not in MODES or MODES[name][0 if self.dialect == "ardupilot" else 1] is None:
            return M.MAV_RESULT_FAILED if self.dialect == "ardupilot" else M.MAV_RESULT_UNSUPPORTED
        if name == "AUTO":
            if self.dialect == "ardupilot" and self.armed and self.landed and not self._starts_with_takeoff():
                self._text(M.MAV_SEVERITY_CRITICAL, "Auto: Missing Takeoff Cmd")
                self._text(M.MAV_SEVERITY_WARNING, "Mode change to AUTO failed: init failed")
                return M.MAV_RESULT_FAILED
            if self.real_count == 0:
                if not self.armed:  # SITL (both): accepted disarmed; ArduPilot's empty mission "completes"
                    self.mode, self.complete, self.active = "AUTO", True, None
                    return M.MAV_RESULT_ACCEPTED
                return self._refuse()
            if self.mode != "AUTO" or self.active is None:
                if self.complete and self.dialect == "px4" and not self.resume_set:
                    self.mode = "GUIDED"   # PX4 SITL: mission mode on a finished mission holds (AUTO.LOITER)
                    self.hold_point = (self.body.e, self.body.n, self.body.u)
                    return M.MAV_RESULT_ACCEPTED
                if self.complete:
                    self.complete = False
                    self.current_seq = self.first_seq if self.dialect == "ardupilot" else self.current_seq
                self.mode = "AUTO"
                if self.armed:
                    self._start_item(max(self.current_seq, self.first_seq))
            return M.MAV_RESULT_ACCEPTED
        self.mode = name
        self.hold_point = (self.body.e, self.body.n, self.body.u)
        self.rtl_phase = 0
        if name == "TAKEOFF":
            self.hold_point = (self.body.e, self.body.n, max(self.body.u, self.params.takeoff_altitude))
        return M.MAV_RESULT_ACCEPTED

    def mode_from_custom(self, custom_mode: int, main: int | None = None, sub: int | None = None) -> str | None:
        for name, (ardu, px4) in MODES.items():
            if self.dialect == "ardupilot" and ardu == custom_mode:
                return name
            if self.dialect == "px4" and px4 is not None:
                if main is not None and (main, sub or 0) == px4:
                    return name
                if main is None and px4_custom_mode(*px4) == custom_mode:
                    return name
        return None

    def custom_mode(self) -> int:
        ardu, px4 = MODES[self.mode]
        return (ardu or 0) if self.dialect == "ardupilot" else px4_custom_mode(*(px4 or (0, 0)))

    def _arm(self) -> int:
        """Arm, or refuse as ArduCopter does (FAILED with an "Arm: ..." STATUSTEXT)."""
        if self.armed:
            return M.MAV_RESULT_ACCEPTED
        if self.dialect == "ardupilot":
            if self.mode == "AUTO":  # arming in AUTO needs an option bit
                self._text(M.MAV_SEVERITY_CRITICAL, "Arm: AUTO mode not armable")
                return M.MAV_RESULT_FAILED
            if not self.armable:
                self._text(M.MAV_SEVERITY_CRITICAL, self.params.not_armable_text)
                return M.MAV_RESULT_FAILED
            self._text(M.MAV_SEVERITY_INFO, "Arming motors")
        elif not self.armable:   # as PX4 SITL while its heading estimate settles
            self._text(M.MAV_SEVERITY_CRITICAL, PX4_ARM_DENIED)
            self._text(M.MAV_SEVERITY_CRITICAL, self.params.px4_not_armable_text)
            return M.MAV_RESULT_TEMPORARILY_REJECTED
        self.armed = True
        self.idle_armed_s = 0.0
        self.hold_point = (self.body.e, self.body.n, self.body.u)
        return M.MAV_RESULT_ACCEPTED

    def set_current(self, seq: int) -> bool:
        """MAV_CMD_DO_SET_MISSION_CURRENT: never changes the mode."""
        if self.dialect == "ardupilot" and seq == 0:
            seq = 1
        if not 0 <= seq < len(self.items) or self.real_count == 0:
            return False
        self.current_seq = seq
        if self.dialect == "px4" and self.mode != "AUTO" and self.complete:
            self.resume_set = True   # PX4 SITL: still COMPLETE until mission mode resumes at this item
            return True
        self.complete = False
        if self.mode == "AUTO" and self.armed:
            self._start_item(seq)
        else:
            self.active = None
        return True

    def command(self, cmd: int, p: list[float], frame: int | None = None) -> int:
        """Execute a COMMAND_LONG / COMMAND_INT; returns the MAV_RESULT for its ACK."""
        if cmd == M.MAV_CMD_DO_REPOSITION and self.dialect == "px4":
            return self.reposition(p, frame)
        if cmd == M.MAV_CMD_COMPONENT_ARM_DISARM:
            if p[0] >= 0.5:
                return self._arm()
            if not self.landed and int(p[1]) != FORCE_DISARM:
                return M.MAV_RESULT_FAILED
            if self.armed and self.dialect == "ardupilot":
                self._text(M.MAV_SEVERITY_INFO, "Disarming motors")
            self._landed_disarm() if self.landed else setattr(self, "armed", False)
            return M.MAV_RESULT_ACCEPTED
        if cmd == M.MAV_CMD_DO_SET_MODE:
            if not int(p[0]) & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
                return M.MAV_RESULT_UNSUPPORTED
            if self.dialect == "px4" and p[1] < 256:
                name = self.mode_from_custom(0, int(p[1]), int(p[2]))
            else:
                name = self.mode_from_custom(int(p[1]))
            if name is None:   # PX4 SITL accepts an unknown main mode and stays in its mode
                return M.MAV_RESULT_FAILED if self.dialect == "ardupilot" else M.MAV_RESULT_ACCEPTED
            return self.set_mode(name)
        if cmd == M.MAV_CMD_MISSION_START:
            if self.real_count == 0 and self.dialect == "px4":
                return self._refuse()
            if self.dialect == "px4":
                if not self.armed:
                    return M.MAV_RESULT_DENIED
                if self.start_rejections_left > 0:
                    self.start_rejections_left -= 1
                    self._text(M.MAV_SEVERITY_CRITICAL, PX4_MISSION_REJECTED)
                    return M.MAV_RESULT_TEMPORARILY_REJECTED
                if p[0] >= 0 and int(p[0]) < len(self.items):
                    self.current_seq = int(p[0])
                    self.complete = False
                    self.active = None
            result = self.set_mode("AUTO")
            if result == M.MAV_RESULT_ACCEPTED and self.armed and self.active is None and not self.complete:
                self._start_item(max(self.current_seq, self.first_seq))
            return result
        if cmd == M.MAV_CMD_NAV_TAKEOFF:
            if not self.armed:
                return self._refuse()
            alt = p[6] if p[6] > 0 else self.params.takeoff_altitude
            if self.dialect == "ardupilot":
                if self.mode != "GUIDED" or not self.landed:
                    return M.MAV_RESULT_FAILED
                self.hold_point = (self.body.e, self.body.n, alt)
                return M.MAV_RESULT_ACCEPTED
            self.mode = "TAKEOFF"
            self.hold_point = (self.body.e, self.body.n, max(alt, self.body.u))
            return M.MAV_RESULT_ACCEPTED
        if cmd == M.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            return self.set_mode("RTL")
        if cmd == M.MAV_CMD_NAV_LAND:
            return self.set_mode("LAND")
        if cmd == M.MAV_CMD_DO_CHANGE_SPEED:
            if p[1] > 0:
                self.speed = min(p[1], self.params.max_speed)
            return M.MAV_RESULT_ACCEPTED
        if cmd == M.MAV_CMD_DO_SET_MISSION_CURRENT:
            if self.dialect == "px4":   # PX4 SITL (main 2026-03): only the MISSION_SET_CURRENT message
                return M.MAV_RESULT_UNSUPPORTED
            if self.set_current(int(p[0])):
                return M.MAV_RESULT_ACCEPTED
            return M.MAV_RESULT_DENIED if self.dialect == "ardupilot" else M.MAV_RESULT_FAILED
        return M.MAV_RESULT_UNSUPPORTED

    # -- messages ------------------------------------------------------------------------------
    def handle(self, msg: M.MAVLink_message, now: float, wall: float) -> list[M.MAVLink_message]:
        """Answer one decoded message addressed to this vehicle (or broadcast)."""
        self.now = now
        kind = msg.get_type()
        ts = getattr(msg, "target_system", None)
        if ts is not None and ts not in (0, self.sysid):
            return []
        tc = getattr(msg, "target_component", None)
        if tc is not None and tc not in (0, self.compid):
            return []
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        if kind.startswith("MISSION_") and kind not in ("MISSION_SET_CURRENT",):
            out = self.mission.handle(msg, wall)
            if self.dialect == "ardupilot" and any(
                    o.get_type() == "MISSION_ACK" and o.type == 0 and kind.startswith("MISSION_ITEM") for o in out):
                out.append(M.MAVLink_statustext_message(M.MAV_SEVERITY_INFO, b"Flight plan received"))
            return out + self._drain()
        if kind == "MISSION_SET_CURRENT":
            self.set_current(msg.seq)
            return [self.mission_current()] + self._drain()
        if kind in ("COMMAND_LONG", "COMMAND_INT"):
            if kind == "COMMAND_LONG":
                params = [msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6, msg.param7]
            else:
                params = [msg.param1, msg.param2, msg.param3, msg.param4, msg.x / 1e7, msg.y / 1e7, msg.z]
            params = [0.0 if (isinstance(v, float) and math.isnan(v)) else v for v in params]
            extra, result = self._special_command(msg.command, params)
            if result is None:
                result = self.command(msg.command, params, getattr(msg, "frame", None) if kind == "COMMAND_INT" else None)
            ack = M.MAVLink_command_ack_message(msg.command, result, 0, 0, src[0], src[1])
            return [ack] + extra + self._drain()
        if kind == "SET_POSITION_TARGET_GLOBAL_INT":
            self.position_target(msg)
            return self._drain()
        if kind.startswith("PARAM_") and self.dialect == "ardupilot":
            out = self.param_table.handle(msg)
            if kind == "PARAM_SET" and out:
                self._param_changed(out[0].param_id)
            return out
        if kind == "REQUEST_DATA_STREAM" and self.dialect == "ardupilot":
            self.streams.request_stream(msg.req_stream_id, msg.req_message_rate, msg.start_stop)
            return []
        if kind == "SET_MODE":
            if msg.target_system != self.sysid:
                return []
            name = self.mode_from_custom(msg.custom_mode)
            if name is not None:
                self.set_mode(name)
            return self._drain()
        return []

    def position_target(self, msg: M.MAVLink_message) -> None:
        """A guided setpoint: ArduCopter follows it only in GUIDED, armed and in the air; the mock flies
        to the point at the setpoint's horizontal speed (within its own limit)."""
        if self.dialect != "ardupilot" or self.mode != "GUIDED" or not self.armed or self.landed:
            return
        e, n, _ = self.origin.to_local(msg.lat_int / 1e7, msg.lon_int / 1e7)
        self.hold_point = (e, n, float(msg.alt))
        speed = math.hypot(msg.vx, msg.vy)
        if speed > 0:
            self.speed = min(speed, self.params.max_speed)

    def reposition(self, p: list[float], frame: int | None) -> int:
        """PX4's DO_REPOSITION as PX4 SITL takes it: COMMAND_INT in MAV_FRAME_GLOBAL_INT only (lat, lon
        degrees at 5, 6; altitude AMSL at 7); armed and in the air, hold (GUIDED) at the point,
        flown to at p1 m/s if given."""
        if frame != M.MAV_FRAME_GLOBAL_INT:
            return 9   # MAV_RESULT_COMMAND_UNSUPPORTED_MAV_FRAME (newer than this pymavlink's enum)
        if not self.armed or self.landed:
            return M.MAV_RESULT_DENIED
        self.mode = "GUIDED"
        e, n, u = self.origin.to_local(p[4], p[5], p[6])
        self.hold_point = (e, n, u)   # (the mock's home is at the origin's altitude)
        if p[0] > 0:
            self.speed = min(p[0], self.params.max_speed)
        return M.MAV_RESULT_ACCEPTED

    def _param_changed(self, name: str) -> None:
        if name == "WPNAV_SPEED":
            self.speed = min(max(self.param_table.get(name) / 100.0, 0.1), self.params.max_speed)

    def _drain(self) -> list[M.MAVLink_message]:
        out, self.outbox = self.outbox, []
        return out

    def _special_command(self, cmd: int, p: list[float]) -> tuple[list[M.MAVLink_message], int | None]:
        """Message requests and rates; (messages to send, result) or ([], None) if not one of them."""
        if cmd == M.MAV_CMD_GET_HOME_POSITION:
            return [self.home_position()], M.MAV_RESULT_ACCEPTED
        if cmd == M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            return [self.autopilot_version()], M.MAV_RESULT_ACCEPTED
        if cmd == M.MAV_CMD_REQUEST_MESSAGE:
            build = self.builders().get(int(p[0]))
            return ([build()], M.MAV_RESULT_ACCEPTED) if build else ([], M.MAV_RESULT_UNSUPPORTED)
        if cmd == M.MAV_CMD_SET_MESSAGE_INTERVAL:
            self.streams.set_interval(int(p[0]), p[1])
            return [], M.MAV_RESULT_ACCEPTED
        if cmd == M.MAV_CMD_GET_MESSAGE_INTERVAL:
            interval = self.streams.interval(int(p[0]))
            us = -1 if interval is None else round(interval * 1e6)
            return [M.MAVLink_message_interval_message(int(p[0]), us)], M.MAV_RESULT_ACCEPTED
        return [], None

    def builders(self) -> dict[int, Callable[[], M.MAVLink_message]]:
        """Message id -> builder, for streams and MAV_CMD_REQUEST_MESSAGE."""
        return {HOME_POSITION: self.home_position, M.MAVLINK_MSG_ID_AUTOPILOT_VERSION: self.autopilot_version,
                GLOBAL_POSITION_INT: self.global_position_int, MISSION_CURRENT: self.mission_current,
                M.MAVLINK_MSG_ID_HEARTBEAT: self.heartbeat, SYS_STATUS: self.sys_status,
                EXTENDED_SYS_STATE: self.extended_sys_state, GPS_RAW_INT: self.gps_raw_int}

    def heartbeat(self) -> M.MAVLink_message:
        base = M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (M.MAV_MODE_FLAG_SAFETY_ARMED if self.armed else 0)
        autopilot = M.MAV_AUTOPILOT_ARDUPILOTMEGA if self.dialect == "ardupilot" else M.MAV_AUTOPILOT_PX4
        flying = not self.landed if self.dialect == "ardupilot" else self.armed
        status = M.MAV_STATE_BOOT if self.booting else M.MAV_STATE_ACTIVE if flying else M.MAV_STATE_STANDBY
        return M.MAVLink_heartbeat_message(M.MAV_TYPE_QUADROTOR, autopilot, base, self.custom_mode(), status, 3)

    def global_position_int(self) -> M.MAVLink_message:
        b = self.body
        lat, lon, alt = self.origin.to_geodetic(b.e, b.n, b.u)
        hdg = int(round(b.heading_deg * 100)) % 36000
        return M.MAVLink_global_position_int_message(
            int(self.now * 1000) & 0xFFFFFFFF, round(lat * 1e7), round(lon * 1e7), round(alt * 1000),
            round(b.u * 1000), round(b.vn * 100), round(b.ve * 100), round(-b.vu * 100), hdg)

    def landed_state(self) -> int:
        """MAV_LANDED_STATE as ArduCopter reports it: on ground, taking off, landing, in air."""
        act = self.active
        cmd = act.item.command if (self.mode == "AUTO" and act is not None) else None
        if self.landed and not (self.armed and self._wants_up()):
            return M.MAV_LANDED_STATE_ON_GROUND
        if cmd == M.MAV_CMD_NAV_TAKEOFF or self.mode == "TAKEOFF":
            return M.MAV_LANDED_STATE_TAKEOFF
        descending = (self.mode == "LAND" or (self.mode == "RTL" and self.rtl_phase == 2)
                      or (cmd == M.MAV_CMD_NAV_LAND and act is not None and act.phase == 1))
        return M.MAV_LANDED_STATE_LANDING if descending else M.MAV_LANDED_STATE_IN_AIR

    def extended_sys_state(self) -> M.MAVLink_message:
        return M.MAVLink_extended_sys_state_message(M.MAV_VTOL_STATE_MC, self.landed_state())

    def sys_status(self) -> M.MAVLink_message:
        """SYS_STATUS with the pre-arm-check bit healthy once armable; a full 3S battery."""
        sensors = 0x0020FC2F | M.MAV_SYS_STATUS_PREARM_CHECK  # gyro, accel, mag, baro, GPS, controls, AHRS
        health = sensors if self.armable else sensors & ~M.MAV_SYS_STATUS_PREARM_CHECK
        return M.MAVLink_sys_status_message(sensors, sensors, health, 0, 12600, 0, 100, 0, 0, 0, 0, 0, 0)

    def gps_raw_int(self) -> M.MAVLink_message:
        """GPS_RAW_INT: fix type 6 (SITL's simulated receiver) once armable, 1 (no fix) before."""
        b = self.body
        lat, lon, alt = self.origin.to_geodetic(b.e, b.n, b.u)
        fix, sats = (6, 10) if self.armable else (1, 0)
        vel = round(math.hypot(b.ve, b.vn) * 100)
        cog = round(math.degrees(math.atan2(b.ve, b.vn)) % 360 * 100) if vel else 0
        return M.MAVLink_gps_raw_int_message(int(self.now * 1e6), fix, round(lat * 1e7), round(lon * 1e7),
                                             round(alt * 1000), 121, 200, vel, cog, sats)

    def mission_current(self) -> M.MAVLink_message:
        total = self.real_count if self.real_count or self.dialect == "ardupilot" else 65535   # PX4: none
        return mission_current(self.current_seq, total, self.mission_state(), int(self.mode == "AUTO"),
                               self.mission.opaque_id(0), self.mission.opaque_id(1), self.mission.opaque_id(2))

    def home_position(self) -> M.MAVLink_message:
        lat, lon, alt = self.origin.to_geodetic(self.home_en[0], self.home_en[1], 0.0)
        return M.MAVLink_home_position_message(round(lat * 1e7), round(lon * 1e7), round(alt * 1000),
                                               self.home_en[1], self.home_en[0], 0.0, [1.0, 0.0, 0.0, 0.0],
                                               0.0, 0.0, 0.0, int(self.now * 1e6))

    def autopilot_version(self) -> M.MAVLink_message:
        caps = (M.MAV_PROTOCOL_CAPABILITY_MISSION_INT | M.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
                | M.MAV_PROTOCOL_CAPABILITY_MAVLINK2 | M.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE
                | M.MAV_PROTOCOL_CAPABILITY_MISSION_RALLY | M.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT)
        return M.MAVLink_autopilot_version_message(caps, 0, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, self.sysid,
                                                   [0] * 18)

    def snapshot(self) -> VehicleSnapshot:
        b = self.body
        return VehicleSnapshot(self.id, self.sysid, self.now, (b.e, b.n, b.u), (b.ve, b.vn, b.vu), self.armed, self.mode,
                            self.current_seq, self.mission_state(), self.mission.stored(0), self.mission.opaque_id(0), self.speed,
                            tuple(self.reached), self.home_en, self.landed)
