"""Parameter micro-service: read and set one onboard parameter by name.

PARAM_REQUEST_READ is answered with PARAM_VALUE; PARAM_SET is answered with the PARAM_VALUE the
vehicle now holds, which is the only confirmation the protocol has (so a set is checked by
comparing it with what was asked). A name the vehicle does not have is simply not answered
(ArduCopter SITL): after the retries that is a `ParamError` saying so, never a hang.
"""
from __future__ import annotations

import asyncio
import math
import time

from ...core.errors import OperationError
from .station import GroundStation
from .waiting import within


class ParamError(OperationError, RuntimeError):
    """A parameter that could not be read or set: one line naming the vehicle and the parameter."""


async def _exchange(gs: GroundStation, sysid: int, name: str, send, timeout_s: float, retries: int,
                    want: float | None = None) -> tuple[float, int]:
    """Send until a PARAM_VALUE for `name` arrives (holding `want`, if given: an answer to an
    earlier request may still be on its way); its (value, type)."""
    seen: float | None = None
    with gs.listen(sysid, "PARAM_VALUE") as q:
        for _ in range(retries + 1):
            send()
            deadline = time.monotonic() + timeout_s
            while (left := deadline - time.monotonic()) > 0:
                try:
                    msg = await within(q.get(), left)
                except asyncio.TimeoutError:
                    break
                if msg.param_id == name:
                    seen = float(msg.param_value)
                    if want is None or math.isclose(seen, want, rel_tol=1e-6, abs_tol=1e-6):
                        return seen, int(msg.param_type)
    if seen is not None:
        raise ParamError(f"vehicle sysid {sysid}: parameter {name}: asked for {want:g}, the vehicle holds {seen:g}")
    raise ParamError(f"vehicle sysid {sysid}: parameter {name}: no PARAM_VALUE after {retries + 1} requests "
                     f"(the vehicle may not have it)")


async def get_param(gs: GroundStation, sysid: int, name: str, *, compid: int = 1, timeout_s: float = 1.0,
                    retries: int = 3) -> float:
    """The value of parameter `name` (as a float, as the protocol carries it)."""
    mav = gs.mav(sysid)
    value, _ = await _exchange(gs, sysid, name, lambda: gs.send(
        sysid, mav.param_request_read_encode(sysid, compid, name.encode(), -1)), timeout_s, retries)
    return value


async def set_param(gs: GroundStation, sysid: int, name: str, value: float, *, compid: int = 1,
                    timeout_s: float = 1.0, retries: int = 3) -> float:
    """Set parameter `name` to `value` and return what the vehicle now holds; ParamError if that differs."""
    mav = gs.mav(sysid)
    _, ptype = await _exchange(gs, sysid, name, lambda: gs.send(
        sysid, mav.param_request_read_encode(sysid, compid, name.encode(), -1)), timeout_s, retries)
    held, _ = await _exchange(gs, sysid, name, lambda: gs.send(
        sysid, mav.param_set_encode(sysid, compid, name.encode(), float(value), ptype)), timeout_s, retries,
        want=float(value))
    return held
