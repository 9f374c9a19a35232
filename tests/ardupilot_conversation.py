"""One scripted MAVLink conversation with an ArduCopter or a PX4 copter, written with raw pymavlink.

It is the conformance test's independent peer: no code from ``mtsp_mav.adapters.link`` or
``sitl_mocks``. ``converse(peer, dialect)`` talks to one vehicle (real SITL or the mock) and
returns a transcript: a flat dict of the answers that matter to this project (ACK
results, which telemetry arrives, stored items, MISSION_CURRENT fields, parameter
replies, refusal texts). Every wait is on an event (a message, or a number of the
vehicle's own 1 Hz HEARTBEATs, i.e. vehicle time) with a generous wall deadline,
never a sleep, so the transcript does not depend on machine load or --speedup.

The PX4 script (``dialect="px4"``) shares the peer, the mission transfers and the helpers, and asks
what differs: PX4's main/sub custom modes, arming refusals, its stored form (compared between the
two vehicles rather than against rules written here), MISSION_CURRENT with opaque ids, and what
an upload in flight does to the current index and mode.

Run by hand against a running vehicle: ``python tests/ardupilot_conversation.py udpin:127.0.0.1:15020 [px4]``.
"""
from __future__ import annotations

import json
import math
import os
import struct
import sys
import time
from dataclasses import dataclass, field
from typing import Callable, Iterable

os.environ["MAVLINK20"] = "1"

import numpy as np  # noqa: E402
from pymavlink import mavutil  # noqa: E402

M = mavutil.mavlink
HOME = (-35.363261, 149.165230, 584.0)  # the SITL launcher's default home (lat, lon, alt AMSL)
# HOME_POSITION is left out: ArduPilot sends it once, unasked, when its home is set.
TELEMETRY = ("GLOBAL_POSITION_INT", "SYS_STATUS", "EXTENDED_SYS_STATE", "GPS_RAW_INT", "MISSION_CURRENT",
             "ATTITUDE", "VFR_HUD")
TEXT_PREFIXES = ("Arm: ", "PreArm: ", "Auto: ", "Mode change")  # refusals, not "Arming motors" etc.
PX4_TEXT_PREFIXES = ("Arming denied", "Preflight Fail")  # (a text over 50 bytes comes in chunks: prefixes only)
BARRIER = "WPNAV_SPEED"  # a parameter every ArduCopter has, read to know a request was answered
PREARM_BIT = 0x10000000  # MAV_SYS_STATUS_PREARM_CHECK
SETTLE = 2  # heartbeats to let a request take effect (the mock's clock may slip 2 s of sim time at 8x)
WALL = 60.0  # wall-clock deadline of any single wait (the vehicle's own clock paces the rest)


def _offset(north: float, east: float) -> tuple[int, int]:
    """degE7 of a point north/east metres from HOME (flat earth; only needs to be near home)."""
    lat = HOME[0] + north / 111_320.0
    lon = HOME[1] + east / (111_320.0 * math.cos(math.radians(HOME[0])))
    return round(lat * 1e7), round(lon * 1e7)


@dataclass(frozen=True)
class Row:
    """One mission item as sent (MISSION_ITEM_INT fields)."""

    seq: int
    frame: int
    command: int
    p: tuple[float, float, float, float]
    x: int
    y: int
    z: float


def _mission(rows: list[tuple[int, int, tuple, tuple[int, int], float]]) -> list[Row]:
    return [Row(i, f, c, tuple(float(v) for v in p), xy[0], xy[1], float(z)) for i, (f, c, p, xy, z) in enumerate(rows)]


NO_TAKEOFF = _mission([
    (0, 16, (0, 0, 0, 0), _offset(500, 500), 600.0),  # "home": the vehicle replaces it
    (6, 16, (0, 0, 0, 0), _offset(20, 0), 10.0),
    (2, 20, (0, 0, 0, 0), (0, 0), 0.0),
])
FULL = _mission([
    (0, 16, (0, 0, 0, 0), _offset(500, 500), 600.0),
    (6, 22, (3.5, 1, 2, 5), (0, 0), 15.0),  # NAV_TAKEOFF, odd params
    (2, 178, (1, 7.5, -1, 0.5), (0, 0), 0.0),  # DO_CHANGE_SPEED
    (6, 16, (2.7, 2.0, 1.5, 45), _offset(25, 10), 12.34),  # NAV_WAYPOINT, hold 2.7 s, radius 2
    (5, 16, (300, 3, 0, 0), _offset(30, -10), 601.237),  # absolute altitude, hold 300 s
    (3, 16, (0, 5, 0, 0), _offset(10, 20), 15.0),  # non-_INT relative frame
    (6, 17, (1, 2, 12, 4), _offset(-20, 0), 11.0),  # NAV_LOITER_UNLIM radius 12
    (2, 93, (4, 5, 6, 7), (0, 0), 0.0),  # NAV_DELAY
    (6, 21, (2.5, 3, 4, -1), _offset(0, 0), 0.0),  # NAV_LAND, ccw
    (2, 20, (1, 2, 3, 4), (0, 0), 0.0),  # RTL; the rest is never flown, only stored
    (6, 19, (5.5, 2, -3, 0.5), _offset(5, 5), 12.0),  # NAV_LOITER_TIME, ccw
    (2, 112, (2.5, 1, 2, 3), (0, 0), 0.0),  # CONDITION_DELAY
    (2, 177, (3.7, -2.2, 1, 1), (0, 0), 0.0),  # DO_JUMP
    (2, 178, (1.6, 5.25, -1.7, 3), (0, 0), 0.0),  # DO_CHANGE_SPEED, fractional type and throttle
    (6, 17, (0, 0, -12.7, 0), _offset(-5, 5), 13.0),  # NAV_LOITER_UNLIM, ccw fractional radius
])


REPLAN = _mission([
    (0, 16, (0, 0, 0, 0), (0, 0), 0.0),
    (6, 22, (0, 0, 0, 0), (0, 0), 15.0),
    (6, 16, (0, 0, 0, 0), _offset(-60, 60), 15.0),   # far enough that seq 2 lasts seconds
    (6, 16, (0, 0, 0, 0), _offset(-70, 50), 15.0),
    (2, 20, (0, 0, 0, 0), (0, 0), 0.0),
])


def _whole(x: float) -> int:
    return int(x)  # toward zero, as the firmware's integer fields keep it


def stored_form(row: Row) -> dict:
    """What AP_Mission::mission_cmd_to_mavlink_int gives back for an uploaded row (seq >= 1),
    as read off SITL downloads of the rows above."""
    p1, p2, p3, p4 = row.p
    sign = lambda v: -1 if v < 0 else 1  # noqa: E731
    keep = {16: (_whole(p1), 0, 0, 0), 22: (_whole(p1), 0, 0, 0), 178: (_whole(p1), p2, p3, 0),
            21: (_whole(p1), 0, 0, sign(p4)), 17: (0, 0, _whole(p3), 0), 20: (0, 0, 0, 0), 93: (p1, p2, p3, p4),
            19: (_whole(p1), 0, sign(p3), 1 if p4 > 0 else 0), 112: (p1, 0, 0, 0),
            177: (_whole(p1), _whole(p2), 0, 0)}.get(row.command, (p1, p2, p3, p4))
    positional = row.command in (16, 22, 17, 21, 19)
    frame = {0: 0, 3: 3, 5: 0, 6: 3}[row.frame] if positional else 0
    return {"seq": row.seq, "frame": frame, "command": row.command, "current": 0, "autocontinue": 1,
            "params": [round(float(np.float32(v)), 5) for v in keep], "x": row.x if positional else 0,
            "y": row.y if positional else 0, "z": _cm(row.z) if positional else 0.0}


def _cm(z: float) -> float:
    """The firmware keeps altitudes as int32 cm of float32 metres (truncated), sends float32 metres."""
    cm = int(np.float32(z) * np.float32(100.0))
    return round(float(np.float32(cm) / np.float32(100.0)), 4)


def _num(v: float) -> float | None:
    """A param as compared: 5 decimals; NaN as None (NaN never equals itself)."""
    return None if math.isnan(v) else round(float(v), 5)


def ext_u32(msg, offset: int) -> int:
    """A uint32 extension field (opaque_id / mission_id) read from the raw payload, 0 if absent."""
    buf = bytes(msg.get_msgbuf())
    payload = buf[10:10 + buf[1]] if buf[0] == 0xFD else buf[6:6 + buf[1]]
    return struct.unpack("<I", (payload + bytes(offset + 4))[offset:offset + 4])[0]


@dataclass
class Peer:
    """A raw pymavlink ground station talking to one vehicle."""

    conn: object
    ts: int = 0
    texts: list[str] = field(default_factory=list)
    last_hb: object = None
    last_gcs_hb: float = 0.0
    request_types: set = field(default_factory=set)
    prefixes: tuple[str, ...] = TEXT_PREFIXES

    @classmethod
    def open(cls, url: str, dialect: str = "ardupilot") -> "Peer":
        conn = mavutil.mavlink_connection(url, source_system=255, source_component=190, dialect="ardupilotmega")
        return cls(conn, prefixes=PX4_TEXT_PREFIXES if dialect == "px4" else TEXT_PREFIXES)

    def close(self) -> None:
        self.conn.close()

    def _gcs_heartbeat(self) -> None:
        if time.monotonic() - self.last_gcs_hb >= 0.5:
            self.last_gcs_hb = time.monotonic()
            self.conn.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0)

    def next(self, deadline: float):
        """The next message from the vehicle (None past the wall deadline)."""
        while time.monotonic() < deadline:
            self._gcs_heartbeat()
            msg = self.conn.recv_match(blocking=True, timeout=0.1)
            if msg is None or msg.get_type() == "BAD_DATA":
                continue
            if self.ts and msg.get_srcSystem() != self.ts:
                continue
            if msg.get_type() == "HEARTBEAT":
                if msg.autopilot == M.MAV_AUTOPILOT_INVALID:
                    continue
                self.last_hb = msg
            if msg.get_type() == "STATUSTEXT":
                self.texts.append(msg.text)
            return msg
        return None

    def wait(self, pred: Callable, what: str, timeout: float = WALL):
        deadline = time.monotonic() + timeout
        while (msg := self.next(deadline)) is not None:
            if pred(msg):
                return msg
        raise TimeoutError(f"no {what} within {timeout:g} s")

    def first_heartbeat(self, timeout: float = WALL):
        msg = self.wait(lambda m: m.get_type() == "HEARTBEAT", "HEARTBEAT", timeout)
        self.ts = msg.get_srcSystem()
        return msg

    def collect(self, heartbeats: int) -> list:
        """Everything the vehicle sends during the next ``heartbeats`` of its HEARTBEATs (vehicle time)."""
        out, seen = [], 0
        deadline = time.monotonic() + WALL
        while seen < heartbeats:
            msg = self.next(deadline)
            if msg is None:
                raise TimeoutError(f"vehicle quiet: {seen} of {heartbeats} heartbeats")
            out.append(msg)
            seen += msg.get_type() == "HEARTBEAT"
        return out

    def command(self, command: int, *params: float) -> tuple[int, list[str]]:
        """COMMAND_LONG and its ACK result, with the refusal/acceptance texts sent up to the next heartbeat."""
        p = list(params) + [0.0] * (7 - len(params))
        self.texts = []
        self.conn.mav.command_long_send(self.ts, 1, command, 0, *p)
        ack = self.wait(lambda m: m.get_type() == "COMMAND_ACK" and m.command == command and m.get_srcComponent() == 1,
                        f"COMMAND_ACK {command}")   # (from the autopilot it was sent to, not another component)
        self.collect(1)
        return [ack.result, [t for t in self.texts if t.startswith(self.prefixes)]]

    def current(self, pred: Callable = lambda m: True, what: str = "MISSION_CURRENT"):
        return self.wait(lambda m: m.get_type() == "MISSION_CURRENT" and pred(m), what)

    # -- missions --------------------------------------------------------------------------
    def upload(self, rows: list[Row]) -> list[int]:
        """Upload; answers MISSION_REQUEST and MISSION_REQUEST_INT alike. (ACK result, opaque id).

        ArduPilot's storage is not ready for the first second or two after boot (NO_SPACE):
        retried once per heartbeat, as a ground station would."""
        for _ in range(10):
            answer = self._upload_once(rows)
            if answer[0] != M.MAV_MISSION_NO_SPACE:
                return answer
            self.collect(1)
        return answer

    def _upload_once(self, rows: list[Row]) -> list[int]:
        self.conn.mav.mission_count_send(self.ts, 1, len(rows), 0)
        while True:
            msg = self.wait(lambda m: m.get_type() in ("MISSION_REQUEST", "MISSION_REQUEST_INT", "MISSION_ACK"),
                            "mission request")
            if msg.get_type() == "MISSION_ACK":
                return [msg.type, ext_u32(msg, 4)]
            self.request_types.add(msg.get_type())
            r = rows[msg.seq]
            self.conn.mav.mission_item_int_send(self.ts, 1, r.seq, r.frame, r.command, 0, 1, *r.p, r.x, r.y, r.z, 0)

    def download(self) -> tuple[list[dict], int]:
        """Download with MISSION_REQUEST_INT; (items as dicts, opaque id from MISSION_COUNT)."""
        self.conn.mav.mission_request_list_send(self.ts, 1, 0)
        count = self.wait(lambda m: m.get_type() == "MISSION_COUNT", "MISSION_COUNT")
        items = []
        for seq in range(count.count):
            self.conn.mav.mission_request_int_send(self.ts, 1, seq, 0)
            msg = self.wait(lambda m: m.get_type() == "MISSION_ITEM_INT" and m.seq == seq, f"item {seq}")
            items.append({"seq": msg.seq, "frame": msg.frame, "command": msg.command, "current": msg.current,
                          "autocontinue": msg.autocontinue,
                          "params": [_num(v) for v in (msg.param1, msg.param2, msg.param3, msg.param4)],
                          "x": msg.x, "y": msg.y, "z": round(float(msg.z), 4)})
        self.conn.mav.mission_ack_send(self.ts, 1, 0, 0)
        return items, ext_u32(count, 5)

    # -- parameters ----------------------------------------------------------------------------
    def param(self, send: Callable[[], None], name: str | None):
        """Send a parameter request; the PARAM_VALUE answering it (for ``name``, or by index if None), or None.

        A read of BARRIER is sent behind it: the vehicle answers parameter requests in order,
        so once the barrier's answer is in, any answer to the request has come too."""
        send()
        self.conn.mav.param_request_read_send(self.ts, 1, BARRIER.encode(), -1)
        found = None
        while True:
            msg = self.wait(lambda m: m.get_type() == "PARAM_VALUE", "PARAM_VALUE")
            answers = msg.param_id == name if name is not None else msg.param_index != 65535
            if answers and found is None:
                found = msg
                continue  # the barrier's own answer is still to come, even when name is BARRIER
            if msg.param_id == BARRIER and msg.param_index == 65535:
                return found

    def read(self, name: str):
        return self.param(lambda: self.conn.mav.param_request_read_send(self.ts, 1, name.encode(), -1), name)

    def read_index(self, index: int):
        return self.param(lambda: self.conn.mav.param_request_read_send(self.ts, 1, b"", index), None)

    def set(self, name: str, value: float):
        return self.param(lambda: self.conn.mav.param_set_send(self.ts, 1, name.encode(), value, 9), name)


def _types(msgs: Iterable, kinds: Iterable[str] = TELEMETRY) -> list[str]:
    return sorted({m.get_type() for m in msgs} & set(kinds))


def _param(msg) -> list | None:
    return None if msg is None else [msg.param_id, round(msg.param_value, 4), msg.param_type]


def _mode(peer: Peer, heartbeats: int = 2) -> list:
    peer.collect(heartbeats)
    hb = peer.last_hb
    return [hb.custom_mode, bool(hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED)]


def _wait_armable(peer: Peer, t: dict) -> None:
    """Arm once per heartbeat until accepted (bounded); record the refusal texts seen on the way."""
    refusals: set = set()
    for _ in range(200):
        result, texts = peer.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        if result == M.MAV_RESULT_ACCEPTED:
            t["armable_refusals"] = sorted(refusals)
            return
        refusals.add((result, bool(texts) and all(x.startswith("Arm: ") for x in texts)))
    raise TimeoutError("never armable")


def converse(peer: Peer, t: dict | None = None, dialect: str = "ardupilot") -> dict:
    """The whole conversation; returns the transcript (filled into ``t`` as it goes, for diagnosis)."""
    t = {} if t is None else t
    if dialect == "px4":
        return converse_px4(peer, t)
    hb = peer.first_heartbeat()
    t["heartbeat"] = [hb.type, hb.autopilot, hb.custom_mode]
    t["unasked"] = _types(peer.collect(3))

    # Before the vehicle has a position estimate.
    # SITL's reason changes as it boots ("System not initialised", "Accels inconsistent", ...).
    result, texts = peer.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    t["arm_early"] = [result, bool(texts) and all(x.startswith("Arm: ") for x in texts)]
    t["takeoff_disarmed"] = peer.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 10)
    t["mode_bad"] = peer.command(M.MAV_CMD_DO_SET_MODE, 1, 99)[0]
    t["auto_no_mission"] = peer.command(M.MAV_CMD_DO_SET_MODE, 1, 3)
    t["rtl_disarmed"] = peer.command(M.MAV_CMD_DO_SET_MODE, 1, 6)
    t["land_disarmed"] = peer.command(M.MAV_CMD_DO_SET_MODE, 1, 9)
    t["start_no_mission"] = peer.command(M.MAV_CMD_MISSION_START, 0, 0)
    t["unknown_command"] = peer.command(31999)[0]
    t["back_to_stabilize"] = peer.command(M.MAV_CMD_DO_SET_MODE, 1, 0)
    t["mode_after"] = _mode(peer)

    # REQUEST_DATA_STREAM groups, then everything off again.
    peer.conn.mav.request_data_stream_send(peer.ts, 1, M.MAV_DATA_STREAM_EXTENDED_STATUS, 4, 1)
    peer.collect(SETTLE)
    t["stream_extended_status"] = _types(peer.collect(3))
    peer.conn.mav.request_data_stream_send(peer.ts, 1, M.MAV_DATA_STREAM_POSITION, 4, 1)
    peer.collect(SETTLE)
    t["stream_plus_position"] = _types(peer.collect(3))
    peer.conn.mav.request_data_stream_send(peer.ts, 1, M.MAV_DATA_STREAM_ALL, 0, 0)
    peer.collect(SETTLE)
    t["stream_all_stopped"] = _types(peer.collect(3))

    # SET_MESSAGE_INTERVAL per message.
    asked = {33: 200_000, 1: 500_000, 245: 500_000, 24: 500_000, 42: 500_000}
    t["interval_acks"] = [peer.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, mid, us)[0] for mid, us in asked.items()]
    msgs = peer.collect(4)
    t["interval_types"] = _types(msgs)
    boot = [m.time_boot_ms for m in msgs if m.get_type() == "GLOBAL_POSITION_INT"]
    gaps = sorted(b - a for a, b in zip(boot, boot[1:]))
    t["gpi_period_ok"] = bool(gaps) and abs(gaps[len(gaps) // 2] - 200) <= 40
    t["landed_state"] = next(m.landed_state for m in msgs if m.get_type() == "EXTENDED_SYS_STATE")
    sys_status = next(m for m in msgs if m.get_type() == "SYS_STATUS")
    t["sys_status_prearm_present"] = bool(sys_status.onboard_control_sensors_present & PREARM_BIT)
    cur = next(m for m in msgs if m.get_type() == "MISSION_CURRENT")
    t["current_empty"] = [cur.seq, cur.total, cur.mission_state, cur.mission_mode, ext_u32(cur, 6)]
    t["interval_stop_ack"] = peer.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, 24, -1)[0]
    peer.collect(SETTLE)
    t["after_stop"] = _types(peer.collect(3))
    t["interval_default_ack"] = peer.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, 33, 0)[0]
    peer.collect(SETTLE)
    t["after_default"] = _types(peer.collect(3))  # default = the stream's rate, stopped above
    peer.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, 33, 200_000)

    # Parameters.
    t["param_radius"] = _param(peer.read("WPNAV_RADIUS"))
    t["param_radius_index"] = peer.read("WPNAV_RADIUS").param_index
    t["param_speed"] = _param(peer.read("WPNAV_SPEED"))
    t["param_unknown"] = _param(peer.read("MTSP_NOPE"))
    t["param_new_name"] = _param(peer.read("WP_RADIUS_M"))
    reply = peer.set("WPNAV_RADIUS", 150.0)
    t["param_set"] = _param(reply)
    t["param_set_index"] = None if reply is None else reply.param_index
    t["param_after_set"] = _param(peer.read("WPNAV_RADIUS"))
    t["param_set_unknown"] = _param(peer.set("MTSP_NOPE", 1.0))
    first = peer.read_index(0)
    t["param_index0_consistent"] = first is not None and _param(peer.read(first.param_id)) == _param(first)
    t["param_index0_index"] = None if first is None else first.param_index

    # Missions: one without takeoff, set current on the ground.
    t["upload_no_takeoff"] = peer.upload(NO_TAKEOFF)
    cur = peer.current()
    t["current_no_takeoff"] = [cur.seq, cur.total, cur.mission_state, cur.mission_mode, ext_u32(cur, 6)]
    t["auto_disarmed"] = peer.command(M.MAV_CMD_DO_SET_MODE, 1, 3)
    t["arm_in_auto"] = peer.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    t["guided"] = peer.command(M.MAV_CMD_DO_SET_MODE, 1, 4)

    _wait_armable(peer, t)
    peer.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, 24, 500_000)
    t["gps_fix_3d_when_armable"] = peer.wait(lambda m: m.get_type() == "GPS_RAW_INT", "GPS_RAW_INT").fix_type >= 3
    t["auto_missing_takeoff"] = peer.command(M.MAV_CMD_DO_SET_MODE, 1, 3)
    t["start_missing_takeoff"] = peer.command(M.MAV_CMD_MISSION_START, 0, 0)
    t["disarm"] = peer.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 0)

    # The full mission, downloaded back, and set-current on the ground.
    peer.conn.mav.command_long_send(peer.ts, 1, M.MAV_CMD_REQUEST_MESSAGE, 0, 242, 0, 0, 0, 0, 0, 0)
    home = peer.wait(lambda m: m.get_type() == "HOME_POSITION", "HOME_POSITION")
    t["upload_full"] = peer.upload(FULL)
    t["upload_request_types"] = sorted(peer.request_types)
    items, opaque = peer.download()
    t["download_count"] = [len(items), opaque]
    t["download_home"] = [items[0]["frame"], items[0]["command"], items[0]["x"] == home.latitude,
                          items[0]["y"] == home.longitude, abs(items[0]["z"] - home.altitude / 1000) < 0.02]
    t["download_items"] = items[1:]
    t["download_as_stored"] = items[1:] == [stored_form(r) for r in FULL[1:]]
    cur = peer.current()
    t["current_full"] = [cur.total, cur.mission_state, cur.mission_mode, ext_u32(cur, 6)]
    t["set_current_3"] = peer.command(M.MAV_CMD_DO_SET_MISSION_CURRENT, 3)
    t["current_after_3"] = peer.current(lambda m: m.seq == 3, "MISSION_CURRENT seq 3").mission_state
    t["set_current_99"] = peer.command(M.MAV_CMD_DO_SET_MISSION_CURRENT, 99)
    t["current_after_99"] = peer.current().seq
    t["set_current_0"] = peer.command(M.MAV_CMD_DO_SET_MISSION_CURRENT, 0)
    peer.collect(2)
    t["current_after_0"] = peer.current().seq

    # Fly it: GUIDED, arm, MISSION_START; then set current in flight.
    t["guided_2"] = peer.command(M.MAV_CMD_DO_SET_MODE, 1, 4)
    t["arm"] = peer.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    t["mission_start"] = peer.command(M.MAV_CMD_MISSION_START, 0, 0)
    # Caught while still climbing to 15 m (about 4 s of vehicle time above 5 m).
    peer.wait(lambda m: m.get_type() == "GLOBAL_POSITION_INT" and m.relative_alt > 5000, "climb above 5 m")
    t["takeoff_landed_state"] = peer.wait(lambda m: m.get_type() == "EXTENDED_SYS_STATE", "EXTENDED_SYS_STATE").landed_state
    cur = peer.current()
    t["current_flying"] = [cur.seq, cur.mission_state, cur.mission_mode]
    t["flying_mode"] = _mode(peer)
    t["flying_status"] = peer.last_hb.system_status
    t["set_current_4_flying"] = peer.command(M.MAV_CMD_DO_SET_MISSION_CURRENT, 4)
    t["current_4_flying"] = peer.current(lambda m: m.seq == 4, "MISSION_CURRENT seq 4").mission_state
    t["set_current_99_flying"] = peer.command(M.MAV_CMD_DO_SET_MISSION_CURRENT, 99)
    t["after_99_flying"] = [peer.current().seq, *_mode(peer)]
    t["disarm_flying"] = peer.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 0)

    # Replace the mission in flight (what a re-plan does), and try to clear it.
    t["upload_flying"] = peer.upload(REPLAN)
    peer.collect(SETTLE)
    cur = peer.current()
    t["after_upload_flying"] = [cur.seq, cur.total, cur.mission_state, *_mode(peer)]
    t["set_current_2_after_upload"] = peer.command(M.MAV_CMD_DO_SET_MISSION_CURRENT, 2)
    # from 4 back to 2 proves the jump; a stalled machine may first hear it once the copter is on
    # to 3 (MISSION_CURRENT is streamed, not sent on the change), so either counts
    t["current_2_after_upload"] = peer.current(lambda m: m.seq in (2, 3), "MISSION_CURRENT seq 2 (or 3)").mission_state
    peer.conn.mav.mission_clear_all_send(peer.ts, 1, 0)
    t["clear_flying"] = peer.wait(lambda m: m.get_type() == "MISSION_ACK", "MISSION_ACK").type
    t["rtl"] = peer.command(M.MAV_CMD_DO_SET_MODE, 1, 6)
    t["rtl_mode"] = _mode(peer)
    return t


# -- PX4 ------------------------------------------------------------------------------------------

PX4_BUILT = tuple(k for k in TELEMETRY if k not in ("ATTITUDE", "VFR_HUD"))  # (the mock builds no attitude: README)
PX4_MODES = {"LOITER": (4, 3), "MISSION": (4, 4), "RTL": (4, 5)}  # px4_custom_mode.h (main, AUTO sub mode)
PX4_FULL = _mission([
    (6, 22, (3.5, 1.5, 2.5, math.nan), _offset(0, 0), 10.0),  # NAV_TAKEOFF, odd params
    (2, 178, (1, 7.5, -1, 0.5), (0, 0), 0.0),  # DO_CHANGE_SPEED
    (6, 16, (2.7, 2.0, 1.5, 45), _offset(25, 10), 12.34),  # NAV_WAYPOINT, hold 2.7 s, radius 2
    (5, 16, (0, 3, 0, 0), _offset(30, -10), 601.237),  # absolute altitude
    (3, 16, (0, 5, 0, math.nan), _offset(10, 20), 15.0),  # non-_INT relative frame
    (6, 17, (1, 2, 12, 4), _offset(-20, 0), 11.0),  # NAV_LOITER_UNLIM radius 12
    (6, 19, (5.5, 2, -3, 0.5), _offset(5, 5), 12.0),  # NAV_LOITER_TIME
    (6, 21, (2.5, 3, 4, -1), _offset(0, 0), 0.0),  # NAV_LAND
    (2, 20, (1, 2, 3, 4), (0, 0), 0.0),  # RTL in MAV_FRAME_MISSION
])
PX4_RTL_GLOBAL = _mission([(6, 20, (0, 0, 0, 0), (0, 0), 0.0)])  # refused: RTL in a global frame
PX4_FLY = _mission([
    (6, 22, (0, 0, 0, math.nan), _offset(0, 0), 10.0),
    (6, 16, (0, 2, 0, math.nan), _offset(30, 0), 10.0),
    (6, 16, (0, 2, 0, math.nan), _offset(250, 0), 10.0),  # far: still item 2 when the re-plan comes
    (6, 16, (0, 2, 0, math.nan), _offset(300, 0), 10.0),
    (2, 20, (0, 0, 0, 0), (0, 0), 0.0),
])
PX4_REPLAN = _mission([  # uploaded while flying item 2: its item 2 is RTL
    (2, 178, (1, 5, -1, 0), (0, 0), 0.0),
    (6, 16, (0, 2, 0, math.nan), _offset(250, -100), 10.0),  # far, so neither vehicle reaches it
    (2, 20, (0, 0, 0, 0), (0, 0), 0.0),
])


def _px4_mode(peer: Peer, name: str) -> list:
    """DO_SET_MODE to a PX4 mode by (main, sub): ACK result and, two heartbeats later, custom mode and armed."""
    main, sub = PX4_MODES[name]
    result = peer.command(M.MAV_CMD_DO_SET_MODE, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, main, sub)[0]
    return [result, *_mode(peer)]


def _current(peer: Peer, opaque: int) -> list:
    cur = peer.current()
    return [cur.seq, cur.total, cur.mission_state, ext_u32(cur, 6) == opaque]


def _px4_set_current(peer: Peer, seq: int, opaque: int) -> list:
    """PX4 takes the legacy MISSION_SET_CURRENT message (the command is UNSUPPORTED: ``set_current_cmd``):
    MISSION_CURRENT two heartbeats later."""
    peer.conn.mav.mission_set_current_send(peer.ts, 1, seq)
    peer.collect(SETTLE)
    return _current(peer, opaque)


def converse_px4(peer: Peer, t: dict) -> dict:
    """The PX4 conversation (same peer and transfers; PX4's modes, refusals and in-flight behaviour)."""
    hb = peer.first_heartbeat()
    t["heartbeat"] = [hb.type, hb.autopilot]
    t["unasked"] = _types(peer.collect(3), PX4_BUILT)
    refusals = []
    for _ in range(60):   # PX4 refuses while its heading estimate settles (about 5 s after start)
        result, _ = peer.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        if result == M.MAV_RESULT_ACCEPTED:
            break
        refusals.append(result)
    t["armable_refusals"] = len(refusals)
    t["arm_refusals_temporarily_rejected"] = all(r == M.MAV_RESULT_TEMPORARILY_REJECTED for r in refusals)
    t["armed_on_ground"] = _mode(peer)[1]
    t["disarm"] = peer.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 0)[0]
    for name in ("LOITER", "RTL", "MISSION"):  # disarmed, on the ground
        t[f"mode_{name.lower()}_disarmed"] = _px4_mode(peer, name)
    t["mode_bad"] = [peer.command(M.MAV_CMD_DO_SET_MODE, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 99, 0)[0], *_mode(peer)]
    t["unknown_command"] = peer.command(31999)[0]
    t["start_no_mission"] = peer.command(M.MAV_CMD_MISSION_START, 0, 0)[0]
    t["current_empty"] = _current(peer, 0)[:3]

    # A mission of odd items: stored form, MISSION_CURRENT, set current on the ground.
    up = peer.upload(PX4_FULL)
    t["upload_full"] = [up[0], up[1] != 0]
    t["upload_request_types"] = sorted(peer.request_types)
    items, opaque = peer.download()
    t["download_count"] = [len(items), opaque == up[1]]
    t["download_current_flags"] = [it.pop("current") for it in items]  # SITL flagged seq 0 in one run, none in another
    t["download_items"] = items
    peer.collect(SETTLE)   # PX4 shows the new total a beat before the new state
    t["current_full"] = _current(peer, up[1])
    t["set_current_cmd"] = peer.command(M.MAV_CMD_DO_SET_MISSION_CURRENT, 3)
    t["current_after_3"] = _px4_set_current(peer, 3, up[1])
    t["current_after_99"] = _px4_set_current(peer, 99, up[1])
    t["upload_rtl_global"] = peer.upload(PX4_RTL_GLOBAL)[0]
    t["after_refused_upload"] = [len(peer.download()[0]), _current(peer, up[1])[1:]]

    # Fly: GUIDED (AUTO.LOITER), arm, MISSION_START; then replace the mission in flight.
    fly = peer.upload(PX4_FLY)
    t["upload_fly"] = fly[0]
    t["guided"] = _px4_mode(peer, "LOITER")[0]
    t["arm"] = peer.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)[0]
    t["mission_start"] = peer.command(M.MAV_CMD_MISSION_START, 0, 0)[0]
    peer.wait(lambda m: m.get_type() == "GLOBAL_POSITION_INT" and m.relative_alt > 5000, "climb above 5 m")
    t["flying_mode"] = _mode(peer)
    peer.current(lambda m: m.seq == 1, "MISSION_CURRENT seq 1 (takeoff done)")
    t["current_flying"] = _current(peer, fly[1])
    t["set_current_cmd_flying"] = peer.command(M.MAV_CMD_DO_SET_MISSION_CURRENT, 2)
    t["current_2_flying"] = _px4_set_current(peer, 2, fly[1])
    t["current_99_flying"] = _px4_set_current(peer, 99, fly[1])
    replan = peer.upload(PX4_REPLAN)
    t["upload_flying"] = replan[0]
    peer.collect(SETTLE)
    t["after_upload_flying"] = [*_current(peer, replan[1]), *_mode(peer)]  # item 2 of the new mission is RTL
    t["current_1_after_rtl"] = _px4_set_current(peer, 1, replan[1])
    t["mission_after_rtl"] = _px4_mode(peer, "MISSION")
    t["current_after_rtl"] = _current(peer, replan[1])[:3]
    t["rtl"] = _px4_mode(peer, "RTL")
    return t


def main(argv: list[str]) -> int:
    dialect = argv[2] if len(argv) > 2 else "ardupilot"
    peer = Peer.open(argv[1], dialect)
    try:
        print(json.dumps(converse(peer, dialect=dialect), indent=1))
    finally:
        peer.close()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
