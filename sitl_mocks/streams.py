"""Which telemetry a mock vehicle sends, and how often: ArduPilot's rules, as measured on SITL.

ArduCopter sends only HEARTBEAT until a ground station asks. Two ways to ask, both
per link (``Streams`` is pure; the endpoint turns its intervals into timers):

* ``MAV_CMD_SET_MESSAGE_INTERVAL(msgid, us)``: us > 0 sets that interval, -1 stops the
  message, 0 returns it to its default, which is the rate of the REQUEST_DATA_STREAM
  group it belongs to (none if the group is off or it is in no group).
* ``REQUEST_DATA_STREAM(stream, rate_hz, start)``: sets the group's rate (0 or
  start = 0: off) and drops the per-message intervals of its messages; stream 0 (ALL)
  sets every group. Groups as ArduCopter maps them, restricted to the messages the mock
  builds: EXTENDED_STATUS (2) = SYS_STATUS, GPS_RAW_INT, MISSION_CURRENT; POSITION (6)
  = GLOBAL_POSITION_INT. EXTENDED_SYS_STATE and HOME_POSITION are in no group.

PX4 streams unasked: its defaults (``px4_defaults``) are on from the start, and the same
two requests change them.
"""
from __future__ import annotations

from dataclasses import dataclass, field

GLOBAL_POSITION_INT, SYS_STATUS, GPS_RAW_INT, MISSION_CURRENT = 33, 1, 24, 42
EXTENDED_SYS_STATE, HOME_POSITION = 245, 242
GROUPS: dict[int, tuple[int, ...]] = {2: (SYS_STATUS, GPS_RAW_INT, MISSION_CURRENT), 6: (GLOBAL_POSITION_INT,)}
STREAMABLE = frozenset({GLOBAL_POSITION_INT, SYS_STATUS, GPS_RAW_INT, MISSION_CURRENT, EXTENDED_SYS_STATE,
                        HOME_POSITION})
MIN_INTERVAL_S = 0.02  # 50 Hz at most


def px4_defaults(telemetry_hz: float) -> dict[int, float]:
    """What the PX4 mock streams unasked: position at its telemetry rate; MISSION_CURRENT, SYS_STATUS,
    EXTENDED_SYS_STATE and GPS_RAW_INT at 1 Hz (PX4 SITL also streams ATTITUDE, VFR_HUD, ..., not built here)."""
    return {GLOBAL_POSITION_INT: 1.0 / telemetry_hz, MISSION_CURRENT: 1.0, SYS_STATUS: 1.0, EXTENDED_SYS_STATE: 1.0,
            GPS_RAW_INT: 1.0}


@dataclass
class Streams:
    """Per-message intervals (s) and group rates (Hz); ``version`` counts changes."""

    explicit: dict[int, float | None] = field(default_factory=dict)  # None: stopped (-1)
    group_hz: dict[int, float] = field(default_factory=dict)
    defaults: dict[int, float] = field(default_factory=dict)
    version: int = 0

    def set_interval(self, msgid: int, interval_us: float) -> bool:
        """SET_MESSAGE_INTERVAL; False for a message the mock cannot send."""
        if msgid not in STREAMABLE:
            return False
        if interval_us < 0:
            self.explicit[msgid] = None
        elif interval_us == 0:
            self.explicit.pop(msgid, None)
        else:
            self.explicit[msgid] = max(interval_us / 1e6, MIN_INTERVAL_S)
        self.version += 1
        return True

    def request_stream(self, stream: int, rate_hz: float, start: int) -> None:
        """REQUEST_DATA_STREAM for one group or (0) all of them."""
        hz = rate_hz if start and rate_hz > 0 else 0.0
        for group in (GROUPS if stream == 0 else [stream] if stream in GROUPS else []):
            self.group_hz[group] = hz
            for msgid in GROUPS[group]:
                self.explicit.pop(msgid, None)
        self.version += 1

    def interval(self, msgid: int) -> float | None:
        """Seconds between sends of ``msgid``, or None if it is not sent."""
        if msgid in self.explicit:
            return self.explicit[msgid]
        if msgid in self.defaults:
            return self.defaults[msgid]
        for group, members in GROUPS.items():
            if msgid in members and self.group_hz.get(group, 0.0) > 0:
                return max(1.0 / self.group_hz[group], MIN_INTERVAL_S)
        return None

    def intervals(self) -> dict[int, float]:
        """Every message that is sent, with its interval."""
        out = {m: self.interval(m) for m in STREAMABLE}
        return {m: s for m, s in out.items() if s is not None}
