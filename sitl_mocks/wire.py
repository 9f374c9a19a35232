"""MAVLink 2 wire layer shared by all mocks: the dialect module and extended messages.

Every mock uses pymavlink's MAVLink 2 ``ardupilotmega`` dialect (a superset of
``common``). pymavlink 2.4's generated dialects predate the ``opaque_id`` /
``mission_id`` extension fields of MISSION_COUNT, MISSION_ACK and MISSION_CURRENT,
so this module defines subclasses that append those fields. Extensions do not change
CRC_EXTRA, so the packets stay valid for older decoders (which ignore the extra
bytes) and carry the ids to current ones (MAVSDK, QGC). ``extension_u32`` reads them
back from any received message.
"""
from __future__ import annotations

import os
import struct

os.environ.setdefault("MAVLINK20", "1")

from pymavlink.dialects.v20 import ardupilotmega as mavlink  # noqa: E402

__all__ = ["mavlink", "mission_count", "mission_ack", "mission_current", "extension_u32"]


class _MissionCountX(mavlink.MAVLink_mission_count_message):
    unpacker = struct.Struct("<HBBBI")

    def __init__(self, target_system: int, target_component: int, count: int, mission_type: int, opaque_id: int) -> None:
        super().__init__(target_system, target_component, count, mission_type)
        self.opaque_id = opaque_id

    def pack(self, mav: mavlink.MAVLink, force_mavlink1: bool = False) -> bytes:
        payload = self.unpacker.pack(self.count, self.target_system, self.target_component, self.mission_type, self.opaque_id)
        return self._pack(mav, self.crc_extra, payload, force_mavlink1=force_mavlink1)


class _MissionAckX(mavlink.MAVLink_mission_ack_message):
    unpacker = struct.Struct("<BBBBI")

    def __init__(self, target_system: int, target_component: int, type: int, mission_type: int, opaque_id: int) -> None:
        super().__init__(target_system, target_component, type, mission_type)
        self.opaque_id = opaque_id

    def pack(self, mav: mavlink.MAVLink, force_mavlink1: bool = False) -> bytes:
        payload = self.unpacker.pack(self.target_system, self.target_component, self.type, self.mission_type, self.opaque_id)
        return self._pack(mav, self.crc_extra, payload, force_mavlink1=force_mavlink1)


class _MissionCurrentX(mavlink.MAVLink_mission_current_message):
    unpacker = struct.Struct("<HHBBIII")

    def __init__(self, seq: int, total: int, mission_state: int, mission_mode: int,
                 mission_id: int, fence_id: int, rally_points_id: int) -> None:
        super().__init__(seq, total, mission_state, mission_mode)
        self.mission_id = mission_id
        self.fence_id = fence_id
        self.rally_points_id = rally_points_id

    def pack(self, mav: mavlink.MAVLink, force_mavlink1: bool = False) -> bytes:
        payload = self.unpacker.pack(self.seq, self.total, self.mission_state, self.mission_mode,
                                     self.mission_id, self.fence_id, self.rally_points_id)
        return self._pack(mav, self.crc_extra, payload, force_mavlink1=force_mavlink1)


def mission_count(ts: int, tc: int, count: int, mission_type: int, opaque_id: int) -> mavlink.MAVLink_message:
    return _MissionCountX(ts, tc, count, mission_type, opaque_id)


def mission_ack(ts: int, tc: int, result: int, mission_type: int, opaque_id: int = 0) -> mavlink.MAVLink_message:
    return _MissionAckX(ts, tc, result, mission_type, opaque_id)


def mission_current(seq: int, total: int, state: int, mode: int, mission_id: int,
                    fence_id: int = 0, rally_id: int = 0) -> mavlink.MAVLink_message:
    return _MissionCurrentX(seq, total, state, mode, mission_id, fence_id, rally_id)


# Offsets of the uint32 id extensions in the wire payload, by message id.
_EXT_OFFSETS = {
    mavlink.MAVLINK_MSG_ID_MISSION_COUNT: 5,
    mavlink.MAVLINK_MSG_ID_MISSION_ACK: 4,
    mavlink.MAVLINK_MSG_ID_MISSION_CURRENT: 6,
}


def extension_u32(msg: mavlink.MAVLink_message) -> int:
    """The opaque_id / mission_id extension of a received COUNT, ACK or CURRENT (0 if absent)."""
    buf = bytes(msg.get_msgbuf())
    offset = _EXT_OFFSETS[msg.get_msgId()]
    payload = buf[10 : 10 + buf[1]] if buf[0] == 0xFD else buf[6 : 6 + buf[1]]
    raw = (payload + bytes(offset + 4))[offset : offset + 4]
    return struct.unpack("<I", raw)[0]
