"""The parameter protocol of the ArduPilot mock: a small table answered as ArduCopter does.

Measured on ArduCopter SITL (master 2025-07):

* PARAM_REQUEST_READ by name (param_index -1) is answered with PARAM_VALUE whose
  param_index is 65535 (the firmware echoes the requested index); by index it carries
  that index. An unknown name or index gets no answer at all.
* PARAM_SET of a known name stores the value and answers PARAM_VALUE (index 65535);
  an unknown name gets nothing.
* PARAM_REQUEST_LIST sends every parameter with its index.
* Values are REAL32 (type 9) here; WPNAV_RADIUS is in cm (this build has no
  WP_RADIUS_M), WPNAV_SPEED in cm/s.

``ParamTable`` is pure: ``handle(msg)`` returns the PARAM_VALUE messages to send.
"""
from __future__ import annotations

from dataclasses import dataclass, field

from .wire import mavlink

M = mavlink
REAL32 = M.MAV_PARAM_TYPE_REAL32
NO_INDEX = 65535


@dataclass
class ParamTable:
    """Named REAL32 parameters in a fixed order (the index is the position)."""

    values: dict[str, float] = field(default_factory=dict)

    def get(self, name: str) -> float:
        return self.values[name]

    def _value(self, name: str, index: int) -> M.MAVLink_message:
        return M.MAVLink_param_value_message(name.encode(), float(self.values[name]), REAL32, len(self.values), index)

    def handle(self, msg: M.MAVLink_message) -> list[M.MAVLink_message]:
        kind = msg.get_type()
        names = list(self.values)
        if kind == "PARAM_REQUEST_READ":
            if msg.param_index >= 0:
                return [self._value(names[msg.param_index], msg.param_index)] if msg.param_index < len(names) else []
            name = _name(msg.param_id)
            return [self._value(name, NO_INDEX)] if name in self.values else []
        if kind == "PARAM_SET":
            name = _name(msg.param_id)
            if name not in self.values or msg.param_value != msg.param_value:  # unknown, or NaN
                return []
            self.values[name] = float(msg.param_value)
            return [self._value(name, NO_INDEX)]
        if kind == "PARAM_REQUEST_LIST":
            return [self._value(name, i) for i, name in enumerate(names)]
        return []


def _name(raw: str | bytes) -> str:
    text = raw.decode("ascii", "replace") if isinstance(raw, bytes) else raw
    return text.split("\x00", 1)[0]
