"""A minimal, independent ground station written with raw pymavlink, for the mock tests.

Deliberately separate from mtsp_mav's link code: it is the test's own reading of the
protocol. Every wait has an explicit deadline.
"""
from __future__ import annotations

import os
import time
from typing import Iterable

os.environ["MAVLINK20"] = "1"

from pymavlink import mavutil  # noqa: E402

from mtsp_mav.core.scenario import scenario_from_dict  # noqa: E402

M = mavutil.mavlink


def scenario(vehicles: list[dict], targets: list[dict] | None = None, sim: dict | None = None, **extra):
    doc = {"name": "mocktest", "origin": {"lat": 47.397742, "lon": 8.545594, "alt": 488.0},
           "vehicles": vehicles, "targets": targets or [{"id": "T1", "position": [100.0, 0.0]}]}
    if sim is not None:
        doc["sim"] = sim
    doc.update(extra)
    return scenario_from_dict(doc)


def item(seq: int, command: int, lat: float = 0.0, lon: float = 0.0, alt: float = 0.0, p1: float = 0.0,
         p2: float = 0.0, p3: float = 0.0, p4: float = 0.0, frame: int = 6, current: int = 0):
    """A MISSION_ITEM_INT message (target ids filled in on sending)."""
    return M.MAVLink_mission_item_int_message(0, 0, seq, frame, command, current, 1, p1, p2, p3, p4,
                                              int(round(lat * 1e7)), int(round(lon * 1e7)), alt, 0)


FIELDS = ("seq", "frame", "command", "current", "autocontinue", "param1", "param2", "param3", "param4", "x", "y",
          "z", "mission_type")


def fields(obj) -> tuple:
    return tuple(getattr(obj, f) for f in FIELDS)


class MiniGcs:
    """One pymavlink udpout connection to one mock system."""

    def __init__(self, url: str, target_system: int, target_component: int = 1, sysid: int = 255,
                 signing_key: bytes | None = None) -> None:
        self.conn = mavutil.mavlink_connection(url, source_system=sysid, source_component=190,
                                               dialect="ardupilotmega")
        self.ts, self.tc = target_system, target_component
        if signing_key is not None:
            self.conn.setup_signing(signing_key, sign_outgoing=True)

    def close(self) -> None:
        self.conn.close()

    def send(self, msg) -> None:
        self.conn.mav.send(msg)

    def heartbeat(self) -> None:
        self.conn.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0)

    def recv(self, types: str | Iterable[str], timeout: float, cond=None):
        """Next message of these types from the target system, or None at the deadline."""
        deadline = time.monotonic() + timeout
        types = [types] if isinstance(types, str) else list(types)
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                return None
            msg = self.conn.recv_match(type=types, blocking=True, timeout=min(left, 0.2))
            if msg is None:
                continue
            if msg.get_srcSystem() != self.ts:
                continue
            if cond is None or cond(msg):
                return msg

    def hello(self, timeout: float = 10.0):
        """Send heartbeats until the mock's heartbeat arrives (it learns our address from them)."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            self.heartbeat()
            msg = self.recv("HEARTBEAT", 0.3)
            if msg is not None:
                return msg
        raise TimeoutError("no HEARTBEAT from the mock")

    def stream(self, msgid: int, hz: float) -> None:
        """Ask for a message at a rate (ArduPilot sends nothing but HEARTBEAT unasked)."""
        assert self.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, msgid, 1e6 / hz) == M.MAV_RESULT_ACCEPTED

    def command(self, command: int, *params: float, timeout: float = 10.0) -> int:
        p = list(params) + [0.0] * (7 - len(params))
        deadline = time.monotonic() + timeout
        confirmation = 0
        while time.monotonic() < deadline:
            self.conn.mav.command_long_send(self.ts, self.tc, command, confirmation, *p)
            ack = self.recv("COMMAND_ACK", 0.5, lambda m: m.command == command)
            if ack is not None:
                return ack.result
            confirmation = min(confirmation + 1, 255)
        raise TimeoutError(f"no COMMAND_ACK for command {command}")

    def upload(self, items: list, mission_type: int = 0, timeout: float = 30.0):
        """Upload; returns (MAV_MISSION_RESULT, opaque_id, number of item sends)."""
        from sitl_mocks.wire import extension_u32

        self.conn.mav.mission_count_send(self.ts, self.tc, len(items), mission_type)
        deadline = time.monotonic() + timeout
        requested = False
        last_sent = None
        sends = 0
        while time.monotonic() < deadline:
            msg = self.recv(("MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"), 0.3)
            if msg is None:
                if not requested:
                    self.conn.mav.mission_count_send(self.ts, self.tc, len(items), mission_type)
                elif last_sent == len(items) - 1:
                    self.send(items[-1])  # the final ACK may be lost: resend the last item
                continue
            if msg.get_type() == "MISSION_ACK":
                if msg.type == M.MAV_MISSION_INVALID_SEQUENCE:
                    continue
                if msg.type != M.MAV_MISSION_ACCEPTED and last_sent == len(items) - 1:
                    # Possibly the answer to a duplicated final item; wait briefly for the real ACK.
                    ok = self.recv("MISSION_ACK", 1.0, lambda m: m.type == M.MAV_MISSION_ACCEPTED)
                    if ok is not None:
                        return ok.type, extension_u32(ok), sends
                return msg.type, extension_u32(msg), sends
            requested = True
            if not 0 <= msg.seq < len(items):
                continue
            it = items[msg.seq]
            it.target_system, it.target_component, it.mission_type = self.ts, self.tc, mission_type
            self.send(it)
            last_sent = msg.seq
            sends += 1
        raise TimeoutError("upload did not finish")

    def download(self, mission_type: int = 0, timeout: float = 30.0):
        """Download; returns (items, opaque_id)."""
        from sitl_mocks.wire import extension_u32

        deadline = time.monotonic() + timeout
        count_msg = None
        while count_msg is None:
            if time.monotonic() > deadline:
                raise TimeoutError("no MISSION_COUNT")
            self.conn.mav.mission_request_list_send(self.ts, self.tc, mission_type)
            count_msg = self.recv("MISSION_COUNT", 0.2)
        out = []
        for seq in range(count_msg.count):
            got = None
            while got is None:
                if time.monotonic() > deadline:
                    raise TimeoutError(f"no MISSION_ITEM_INT {seq}")
                self.conn.mav.mission_request_int_send(self.ts, self.tc, seq, mission_type)
                got = self.recv("MISSION_ITEM_INT", 0.2, lambda m, s=seq: m.seq == s)
            out.append(got)
        self.conn.mav.mission_ack_send(self.ts, self.tc, M.MAV_MISSION_ACCEPTED, mission_type)
        return out, extension_u32(count_msg)


def wait_for(pred, timeout: float, interval: float = 0.02, what: str = "condition"):
    """Poll a cheap predicate until true (a test-side deadline, never a hang)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = pred()
        if value:
            return value
        time.sleep(interval)
    raise TimeoutError(f"timed out waiting for {what}")


def sent_count(fleet, ident: str) -> int:
    """Datagrams the mock's link for `ident` has put on the wire so far (read in the mock's loop)."""
    link = fleet._link(ident)
    return fleet._call(lambda: link.sent)


def sends_nothing_for(fleet, ident: str, sim_s: float, timeout: float = 60.0) -> bool:
    """Whether `ident`'s mock sends nothing during the next `sim_s` seconds of the mocks' own clock:
    clock-driven, so a loaded machine only makes the wall wait longer, never the check weaker."""
    before, start = sent_count(fleet, ident), fleet.clock.now()
    wait_for(lambda: fleet.clock.now() >= start + sim_s, timeout, what=f"{sim_s:g} sim seconds")
    return sent_count(fleet, ident) == before


def positions_stamped_after(gcs: "MiniGcs", t_s: float, timeout: float = 0.5) -> list:
    """GLOBAL_POSITION_INTs from gcs's target system, read until `timeout` s of quiet, that the sender
    stamped after sim time t_s (time_boot_ms): packets still in flight from before do not count."""
    out = []
    while (msg := gcs.recv("GLOBAL_POSITION_INT", timeout)) is not None:
        if msg.time_boot_ms > t_s * 1000 + 1:
            out.append(msg)
    return out
