"""Vehicle side of the MAVLink mission protocol, as one explicit state machine.

``MissionServer.handle(msg, now)`` takes a decoded message and the wall time and
returns the messages to send back; ``poll(now)`` runs the retransmission and give-up
timers. No sockets, no clocks: the caller owns both, which keeps this testable.

Behaviour follows the real autopilots (see /work/shared/MAVLINK_NOTES.md):

* upload: MISSION_COUNT -> MISSION_REQUEST_INT(0..n-1) (ArduPilot: legacy MISSION_REQUEST)
  -> MISSION_ACK(opaque id);
  accepts MISSION_ITEM_INT and legacy MISSION_ITEM; an item out of sequence is dropped
  (a duplicate of an earlier one silently, or with a MISSION_ACK INVALID_SEQUENCE on
  ArduPilot; a later one re-requests the expected item); the expected item is
  re-requested after ``rerequest_s`` of silence and the upload is cancelled
  (OPERATION_CANCELLED) after ``upload_timeout_s``. The new mission replaces the stored
  one only when complete; an error keeps the old one.
* a resent last item after the final ACK: PX4 re-ACKs ACCEPTED, ArduPilot answers ERROR.
* download: MISSION_REQUEST_LIST -> MISSION_COUNT(opaque id); MISSION_REQUEST_INT is
  answered with MISSION_ITEM_INT and legacy MISSION_REQUEST with MISSION_ITEM.
* MISSION_CLEAR_ALL -> MISSION_ACK (ArduPilot refuses, ERROR, while flying AUTO).
* fences (mission_type 1): checked and stored as the firmware does (``fence_store``).
* dialects: ArduPilot stores HOME at seq 0 (overwritten by the vehicle) and returns items
  in its stored form (``ardupilot_stored``: per-command params, frames 3/0/10 for
  6/5/11, cm altitudes, non-positional items in frame 0 at 0,0,0), with opaque id 0;
  PX4 returns items in its stored form (``px4_stored``, read off PX4 SITL downloads: the
  params it has no field for are 0, float frames come back as their INT twins), with a
  CRC32 opaque id.
"""
from __future__ import annotations

import math
import struct
import zlib
from dataclasses import dataclass, field, replace
from typing import Callable, Literal

import numpy as np

from . import fence_store
from .wire import mavlink, mission_ack, mission_count

Dialect = Literal["ardupilot", "px4"]
M = mavlink

GLOBAL_FRAMES = {0, 3, 5, 6, 10, 11}
SUPPORTED_FRAMES = GLOBAL_FRAMES | {2}
ARDUPILOT_FRAME_MAP = {5: 0, 6: 3, 11: 10}
NAN_P4_COMMANDS = {16, 21, 22}
POSITIONAL = {16, 17, 18, 19, 21, 22, 31, 82}  # commands ArduPilot stores with a location
_U16 = (0.0, 65535.0)


@dataclass(frozen=True)
class Item:
    """One stored mission item, in MISSION_ITEM_INT form (x, y degE7 for global frames)."""

    seq: int
    frame: int
    command: int
    current: int
    autocontinue: int
    param1: float
    param2: float
    param3: float
    param4: float
    x: int
    y: int
    z: float
    mission_type: int = 0

    @classmethod
    def from_msg(cls, msg: M.MAVLink_message) -> "Item":
        """From MISSION_ITEM_INT, or legacy MISSION_ITEM (float degrees -> degE7)."""
        if msg.get_type() == "MISSION_ITEM" and msg.frame in GLOBAL_FRAMES:
            x, y = int(round(msg.x * 1e7)), int(round(msg.y * 1e7))
        else:
            x, y = int(round(msg.x)), int(round(msg.y))
        return cls(msg.seq, msg.frame, msg.command, msg.current, msg.autocontinue, float(msg.param1),
                   float(msg.param2), float(msg.param3), float(msg.param4), x, y, float(msg.z),
                   getattr(msg, "mission_type", 0))

    def to_int_msg(self, ts: int, tc: int) -> M.MAVLink_message:
        return M.MAVLink_mission_item_int_message(ts, tc, self.seq, self.frame, self.command, self.current,
                                                  self.autocontinue, self.param1, self.param2, self.param3,
                                                  self.param4, self.x, self.y, self.z, self.mission_type)

    def to_float_msg(self, ts: int, tc: int) -> M.MAVLink_message:
        scale = 1e-7 if self.frame in GLOBAL_FRAMES else 1.0
        return M.MAVLink_mission_item_message(ts, tc, self.seq, self.frame, self.command, self.current,
                                              self.autocontinue, self.param1, self.param2, self.param3,
                                              self.param4, self.x * scale, self.y * scale, self.z, self.mission_type)

    def packed(self) -> bytes:
        """Canonical bytes of the content (not seq/current), for the opaque id."""
        return struct.pack("<BHBffffiif", self.frame, self.command, self.autocontinue, self.param1, self.param2,
                           self.param3, self.param4, self.x, self.y, self.z)


def _trunc(value: float, lo: float, hi: float) -> float:
    """A float kept in an integer field: clamped, truncated toward zero (NaN -> 0)."""
    return 0.0 if math.isnan(value) else float(int(min(max(value, lo), hi)))


def _trunc_u16(value: float) -> float:
    return _trunc(value, *_U16)


def _cm(z: float) -> float:
    """An altitude as ArduPilot keeps it: int32 centimetres of the float32 metres, truncated."""
    return float(np.float32(int(np.float32(z) * np.float32(100.0))) / np.float32(100.0))


def _sign(value: float) -> float:
    return -1.0 if value < 0 else 1.0


def _stored_params(item: Item) -> tuple[float, float, float, float]:
    """Per command, the params ArduCopter keeps (and in which integer fields), read off SITL downloads."""
    p1, p2, p3, p4 = item.param1, item.param2, item.param3, item.param4
    cmd = item.command
    if cmd in (M.MAV_CMD_NAV_WAYPOINT, M.MAV_CMD_NAV_TAKEOFF):
        return _trunc_u16(p1), 0.0, 0.0, 0.0  # hold time / pitch, whole units
    if cmd == M.MAV_CMD_DO_CHANGE_SPEED:
        return _trunc(p1, 0, 255), p2, p3, 0.0  # speed type is a uint8, throttle a float
    if cmd == M.MAV_CMD_NAV_LAND:
        return _trunc_u16(p1), 0.0, 0.0, _sign(p4)
    if cmd == M.MAV_CMD_NAV_LOITER_UNLIM:
        return 0.0, 0.0, _trunc(p3, -32768, 32767), 0.0  # radius, sign = direction
    if cmd == M.MAV_CMD_NAV_LOITER_TIME:
        return _trunc_u16(p1), 0.0, _sign(p3), 1.0 if p4 > 0 else 0.0  # time, direction, xtrack flag
    if cmd == M.MAV_CMD_CONDITION_DELAY:
        return p1, 0.0, 0.0, 0.0
    if cmd == M.MAV_CMD_DO_JUMP:
        return _trunc_u16(p1), _trunc(p2, -32768, 32767), 0.0, 0.0  # target, repeat count
    if cmd == M.MAV_CMD_NAV_RETURN_TO_LAUNCH:
        return 0.0, 0.0, 0.0, 0.0
    return p1, p2, p3, p4  # NAV_DELAY and the rest: as sent


def ardupilot_stored(item: Item) -> Item:
    """The item as an ArduCopter download returns it: current 0, autocontinue 1, per-command
    params, positional items at cm resolution in frame 3 (relative) or 0 (absolute), the
    others in frame 0 with x = y = z = 0."""
    if item.command in POSITIONAL:
        frame, x, y, z = ARDUPILOT_FRAME_MAP.get(item.frame, item.frame), item.x, item.y, _cm(item.z)
    else:
        frame, x, y, z = 0, 0, 0, 0.0
    p1, p2, p3, p4 = _stored_params(item)
    return replace(item, frame=frame, current=0, autocontinue=1, param1=p1, param2=p2, param3=p3, param4=p4,
                   x=x, y=y, z=z)


PX4_INT_FRAME = {3: 6, 0: 5, 10: 11}


def _px4_params(item: Item) -> tuple[float, float, float, float]:
    """Per command, the params PX4's mission_item_s keeps (read off PX4 SITL downloads)."""
    p1, p2, p3, p4 = item.param1, item.param2, item.param3, item.param4
    cmd = item.command
    if cmd == M.MAV_CMD_NAV_WAYPOINT:
        return p1, p2, 0.0, p4            # no pass radius
    if cmd == M.MAV_CMD_NAV_TAKEOFF:
        return 0.0, 0.0, 0.0, p4
    if cmd == M.MAV_CMD_NAV_LAND:
        return 0.0, p2, 0.0, p4 % 360.0 if math.isfinite(p4) else p4   # yaw kept in [0, 360): -1 is 359
    if cmd == M.MAV_CMD_NAV_LOITER_UNLIM:
        return 0.0, 0.0, p3, p4
    if cmd == M.MAV_CMD_NAV_LOITER_TIME:
        return p1, 1.0 if p2 > 0 else 0.0, p3, 1.0 if p4 != 0 else 0.0   # heading required, exit xtrack: flags
    return p1, p2, p3, p4                  # DO_CHANGE_SPEED, RTL, DO_JUMP, CONDITION_DELAY: as sent


def px4_stored(item: Item) -> Item:
    """The item as a PX4 download returns it (MISSION_REQUEST_INT): INT frames, per-command params."""
    p1, p2, p3, p4 = _px4_params(item)
    return replace(item, frame=PX4_INT_FRAME.get(item.frame, item.frame), param1=p1, param2=p2, param3=p3,
                   param4=p4)


@dataclass
class _Upload:
    partner: tuple[int, int]
    mission_type: int
    count: int
    started: float
    items: list[Item] = field(default_factory=list)
    last_rx: float = 0.0
    last_tx: float = 0.0

    @property
    def expected(self) -> int:
        return len(self.items)


@dataclass(frozen=True)
class _Completed:
    partner: tuple[int, int]
    mission_type: int
    count: int
    at: float


class MissionServer:
    """Mission storage and the vehicle side of upload/download/clear."""

    def __init__(self, sysid: int, compid: int, dialect: Dialect, *, max_items: int = 500,
                 home_item: Callable[[], Item] | None = None, can_clear: Callable[[int], bool] | None = None,
                 storage_ready: Callable[[], bool] | None = None,
                 on_replaced: Callable[[int, tuple[Item, ...]], None] | None = None,
                 rerequest_s: float = 0.25, upload_timeout_s: float = 8.0) -> None:
        self.sysid, self.compid, self.dialect = sysid, compid, dialect
        self.max_items = max_items
        self.home_item = home_item or (lambda: Item(0, 0, 16, 0, 1, 0, 0, 0, 0, 0, 0, 0.0))
        self.can_clear = can_clear or (lambda mission_type: True)
        self.storage_ready = storage_ready or (lambda: True)
        self.on_replaced = on_replaced or (lambda mission_type, items: None)
        self.rerequest_s, self.upload_timeout_s = rerequest_s, upload_timeout_s
        self._stored: dict[int, tuple[Item, ...]] = {0: (), 1: (), 2: ()}
        self._upload: _Upload | None = None
        self._completed: _Completed | None = None
        self.reject_next: int | None = None
        # PX4 SITL once answered the download right after an accepted upload with the mission that
        # upload replaced: the next `stale_downloads` downloads after the next upload see the old mission
        self.stale_downloads = 0
        self._stale: tuple[int, tuple[Item, ...], int] | None = None   # (downloads left, items, opaque id)
        self._serving: tuple[Item, ...] | None = None                   # the stale items of this download
        self.log: list[str] = []

    # -- state -------------------------------------------------------------------------
    @property
    def has_home_item(self) -> bool:
        return self.dialect == "ardupilot"

    def items(self, mission_type: int = 0) -> tuple[Item, ...]:
        """Items as a download returns them (ArduPilot: seq 0 is the current home)."""
        stored = self._stored[mission_type]
        if mission_type == 0 and self.has_home_item:
            return (replace(self.home_item(), seq=0, mission_type=0),) + stored[1:]
        return stored

    def stored(self, mission_type: int = 0) -> tuple[Item, ...]:
        """The uploaded plan as stored (ArduPilot: seq 0 replaced by home); () if none."""
        items = self._stored[mission_type]
        return self.items(mission_type) if items else ()

    def count(self, mission_type: int = 0) -> int:
        return len(self.items(mission_type))

    def opaque_id(self, mission_type: int = 0) -> int:
        """PX4: changes whenever the stored plan changes (CRC32 of the items, never 0).
        ArduCopter (this build): 0, "not supported", in MISSION_ACK, MISSION_COUNT and MISSION_CURRENT."""
        if self.dialect == "ardupilot":
            return 0
        stored = self._stored[mission_type]
        body = stored[1:] if mission_type == 0 and self.has_home_item else stored
        crc = zlib.crc32(bytes([mission_type, len(body) & 0xFF]) + b"".join(i.packed() for i in body))
        return crc or 1

    @property
    def uploading(self) -> bool:
        return self._upload is not None

    # -- protocol ------------------------------------------------------------------------
    def handle(self, msg: M.MAVLink_message, now: float) -> list[M.MAVLink_message]:
        kind = msg.get_type()
        partner = (msg.get_srcSystem(), msg.get_srcComponent())
        handler = getattr(self, "_on_" + kind.lower(), None)
        return handler(msg, partner, now) if handler else []

    def poll(self, now: float) -> list[M.MAVLink_message]:
        up = self._upload
        if up is None:
            return []
        if now - up.last_rx > self.upload_timeout_s:
            self._upload = None
            self.log.append(f"upload cancelled after {self.upload_timeout_s:g} s of silence")
            return [self._ack(up.partner, M.MAV_MISSION_OPERATION_CANCELLED, up.mission_type)]
        if now - max(up.last_rx, up.last_tx) >= self.rerequest_s:
            return [self._request(up, now)]
        return []

    def _ack(self, partner: tuple[int, int], result: int, mission_type: int, opaque: int = 0) -> M.MAVLink_message:
        return mission_ack(partner[0], partner[1], result, mission_type, opaque)

    def _request(self, up: _Upload, now: float) -> M.MAVLink_message:
        up.last_tx = now
        if self.dialect == "ardupilot":  # ArduCopter asks with the legacy message (and takes _INT answers)
            return M.MAVLink_mission_request_message(up.partner[0], up.partner[1], up.expected, up.mission_type)
        return M.MAVLink_mission_request_int_message(up.partner[0], up.partner[1], up.expected, up.mission_type)

    def _on_mission_count(self, msg, partner, now):
        mtype = getattr(msg, "mission_type", 0)
        if mtype not in self._stored:
            return [self._ack(partner, M.MAV_MISSION_UNSUPPORTED, mtype)]
        up = self._upload
        if up is not None and now - up.last_rx <= self.upload_timeout_s:
            if up.partner != partner:
                return [self._ack(partner, M.MAV_MISSION_DENIED, mtype)]
            if up.count == msg.count and up.mission_type == mtype:
                up.last_rx = now  # a repeated COUNT: carry on with the expected item
                return [self._request(up, now)]
        self._upload = None
        if not self.storage_ready():  # ArduPilot right after boot
            return [self._ack(partner, M.MAV_MISSION_NO_SPACE, mtype)]
        if self.reject_next is not None:
            result, self.reject_next = self.reject_next, None
            self.log.append(f"upload rejected by fault injection ({result})")
            return [self._ack(partner, result, mtype)]
        if msg.count == 0:
            return self._store(partner, mtype, (), now)
        if msg.count > self.max_items:
            return [self._ack(partner, M.MAV_MISSION_NO_SPACE, mtype)]
        self._upload = _Upload(partner, mtype, msg.count, now, last_rx=now)
        return [self._request(self._upload, now)]

    def _on_mission_item_int(self, msg, partner, now):
        up = self._upload
        mtype = getattr(msg, "mission_type", 0)
        if up is None or up.partner != partner or up.mission_type != mtype:
            done = self._completed
            if done and done.partner == partner and done.mission_type == mtype and msg.seq == done.count - 1:
                if self.dialect == "px4" and now - done.at < self.upload_timeout_s:
                    return [self._ack(partner, M.MAV_MISSION_ACCEPTED, mtype, self.opaque_id(mtype))]
                return [self._ack(partner, M.MAV_MISSION_ERROR, mtype)]
            return [self._ack(partner, M.MAV_MISSION_ERROR, mtype)] if self.dialect == "ardupilot" else []
        up.last_rx = now
        if msg.seq != up.expected:
            out = [self._ack(partner, M.MAV_MISSION_INVALID_SEQUENCE, mtype)] if self.dialect == "ardupilot" else []
            if msg.seq > up.expected:
                out.append(self._request(up, now))
            return out
        item = Item.from_msg(msg)
        problem = fence_store.check_item(item, self.dialect) if mtype == M.MAV_MISSION_TYPE_FENCE else self._check(item)
        if problem is not None:
            self._upload = None
            self.log.append(f"upload refused at seq {item.seq}: result {problem}")
            return [self._ack(partner, problem, mtype)]
        up.items.append(replace(item, mission_type=mtype))
        if up.expected < up.count:
            return [self._request(up, now)]
        self._upload = None
        return self._store(partner, mtype, tuple(up.items), now)

    _on_mission_item = _on_mission_item_int

    def _check(self, item: Item) -> int | None:
        if item.frame not in SUPPORTED_FRAMES:
            return M.MAV_MISSION_UNSUPPORTED_FRAME
        if self.dialect == "px4" and item.command == M.MAV_CMD_NAV_RETURN_TO_LAUNCH and item.frame in GLOBAL_FRAMES:
            return M.MAV_MISSION_UNSUPPORTED   # PX4 SITL: "IGN MISSION_ITEM: Invalid item", the old mission kept
        if self.dialect == "ardupilot":
            params = (item.param1, item.param2, item.param3, item.param4)
            for n, value in enumerate(params, start=1):
                if math.isnan(value) and not (n == 4 and item.command in NAN_P4_COMMANDS):
                    return M.MAV_MISSION_INVALID_PARAM1 + n - 1
        return None

    def _store(self, partner, mtype, items: tuple[Item, ...], now) -> list[M.MAVLink_message]:
        if mtype == M.MAV_MISSION_TYPE_FENCE:
            if self.dialect == "ardupilot" and not fence_store.valid_fence(items):
                self.log.append("fence refused: validation failed")   # ArduPilot: "Fence validation failed"
                return [self._ack(partner, M.MAV_MISSION_ERROR, mtype)]
            items = tuple(fence_store.stored(i, self.dialect) for i in items)
        elif self.dialect == "ardupilot" and mtype == 0:
            items = tuple(self._ardupilot_form(i) for i in items)
        elif mtype == 0:
            items = tuple(px4_stored(i) for i in items)
        if mtype == 0 and self.stale_downloads:
            self._stale = (self.stale_downloads, self.items(0), self.opaque_id(0))
            self.stale_downloads = 0
        self._stored[mtype] = items
        self._completed = _Completed(partner, mtype, len(items), now)
        self.log.append(f"mission type {mtype} stored: {len(items)} items")
        self.on_replaced(mtype, self.items(mtype))
        return [self._ack(partner, M.MAV_MISSION_ACCEPTED, mtype, self.opaque_id(mtype))]

    @staticmethod
    def _ardupilot_form(item: Item) -> Item:
        """How ArduCopter stores an item (AP_Mission::mission_cmd_to_mavlink_int, checked on SITL)."""
        return ardupilot_stored(item)

    def _on_mission_request_list(self, msg, partner, now):
        mtype = getattr(msg, "mission_type", 0)
        if mtype not in self._stored:
            return [self._ack(partner, M.MAV_MISSION_UNSUPPORTED, mtype)]
        self._serving = None
        if mtype == 0 and self._stale is not None:
            left, items, opaque = self._stale
            self._stale = (left - 1, items, opaque) if left > 1 else None
            self._serving = items
            self.log.append(f"download answered with the replaced mission ({len(items)} items)")
            return [mission_count(partner[0], partner[1], len(items), mtype, opaque)]
        return [mission_count(partner[0], partner[1], self.count(mtype), mtype, self.opaque_id(mtype))]

    def _item_for(self, msg, partner):
        mtype = getattr(msg, "mission_type", 0)
        if mtype not in self._stored:
            return None, self._ack(partner, M.MAV_MISSION_UNSUPPORTED, mtype)
        items = self._serving if mtype == 0 and self._serving is not None else self.items(mtype)
        if not 0 <= msg.seq < len(items):
            return None, self._ack(partner, M.MAV_MISSION_INVALID_SEQUENCE, mtype)
        return items[msg.seq], None

    def _on_mission_request_int(self, msg, partner, now):
        item, err = self._item_for(msg, partner)
        return [err] if item is None else [item.to_int_msg(*partner)]

    def _on_mission_request(self, msg, partner, now):
        item, err = self._item_for(msg, partner)
        return [err] if item is None else [item.to_float_msg(*partner)]

    def _on_mission_clear_all(self, msg, partner, now):
        mtype = getattr(msg, "mission_type", 0)
        types = list(self._stored) if mtype == M.MAV_MISSION_TYPE_ALL else [mtype]
        if any(t not in self._stored for t in types):
            return [self._ack(partner, M.MAV_MISSION_UNSUPPORTED, mtype)]
        if not all(self.can_clear(t) for t in types):
            return [self._ack(partner, M.MAV_MISSION_ERROR, mtype)]
        self._upload = None
        for t in types:
            self._stored[t] = ()
            self.on_replaced(t, self.items(t))
        return [self._ack(partner, M.MAV_MISSION_ACCEPTED, mtype, self.opaque_id(types[0]))]
