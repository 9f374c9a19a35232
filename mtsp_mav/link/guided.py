"""Guided setpoints: SET_POSITION_TARGET_GLOBAL_INT, for a vehicle flown point by point.

No acknowledgement exists for a setpoint: the next one follows a tick later, and the vehicle's
telemetry shows whether it is followed. ArduCopter takes them in GUIDED mode; position and
velocity are both used (velocity as feed-forward), yaw is left to the vehicle.
"""
from __future__ import annotations

from .connection import mavlink
from .station import GroundStation

# use position and velocity; ignore acceleration, yaw and yaw rate
POSITION_VELOCITY_MASK = (mavlink.POSITION_TARGET_TYPEMASK_AX_IGNORE | mavlink.POSITION_TARGET_TYPEMASK_AY_IGNORE
                          | mavlink.POSITION_TARGET_TYPEMASK_AZ_IGNORE | mavlink.POSITION_TARGET_TYPEMASK_YAW_IGNORE
                          | mavlink.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE)


def send_position_target(gs: GroundStation, sysid: int, lat_e7: int, lon_e7: int, alt_m: float,
                         vel_north_mps: float, vel_east_mps: float, *, compid: int = 1) -> None:
    """One setpoint: fly to (lat, lon, alt above home) with this horizontal velocity (m/s, NED)."""
    mav = gs.mav(sysid)
    gs.send(sysid, mav.set_position_target_global_int_encode(
        0, sysid, compid, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, POSITION_VELOCITY_MASK,
        int(lat_e7), int(lon_e7), float(alt_m), float(vel_north_mps), float(vel_east_mps), 0.0,
        0.0, 0.0, 0.0, 0.0, 0.0))
