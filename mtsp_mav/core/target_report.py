"""A target's reported position: one value, whichever way it arrived (MAVLink on a link, a
recorded CSV or .tlog), in the local frame; what the estimator and the loop consume."""
from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class TargetReport:
    """A target's position (and velocity when the message has one) in the local frame, timestamped."""

    target: str
    sysid: int
    t_s: float
    east_m: float
    north_m: float
    vel_east_mps: float | None
    vel_north_mps: float | None
    source: str
