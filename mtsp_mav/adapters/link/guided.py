"""Guided setpoints: SET_POSITION_TARGET_GLOBAL_INT, for a vehicle flown point by point.

No acknowledgement exists for a setpoint: the next one follows a tick later, and the vehicle's
telemetry shows whether it is followed. ArduCopter takes them in GUIDED mode; position and
velocity are both used (velocity as feed-forward), yaw is left to the vehicle.

PX4 takes such setpoints only in OFFBOARD, which it enters only after a setpoint stream; its
own way to fly to a point from hold (AUTO.LOITER, what "GUIDED" maps to) is
MAV_CMD_DO_REPOSITION. Measured on PX4 SITL: accepted as COMMAND_INT in MAV_FRAME_GLOBAL_INT
(altitude AMSL) only; MAV_FRAME_GLOBAL_RELATIVE_ALT_INT and MAV_FRAME_GLOBAL are refused
(result 9, unsupported frame). `steer` sends whichever the vehicle's dialect takes, one a
tick, without waiting for the reposition's COMMAND_ACK (the next tick's replaces it).
"""
from __future__ import annotations

from .connection import mavlink
from .station import GroundStation, VehicleState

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


def send_reposition(gs: GroundStation, sysid: int, lat_e7: int, lon_e7: int, alt_amsl_m: float, speed_mps: float,
                    *, compid: int = 1) -> None:
    """One MAV_CMD_DO_REPOSITION (COMMAND_INT, MAV_FRAME_GLOBAL_INT: altitude AMSL) at `speed_mps`,
    switching to hold, yaw left to the vehicle; the ACK is not awaited."""
    mav = gs.mav(sysid)
    gs.send(sysid, mav.command_int_encode(
        sysid, compid, mavlink.MAV_FRAME_GLOBAL_INT, mavlink.MAV_CMD_DO_REPOSITION, 0, 0,
        float(speed_mps), float(mavlink.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE), 0.0, float("nan"),
        int(lat_e7), int(lon_e7), float(alt_amsl_m)))


def steer(gs: GroundStation, v: VehicleState, lat_e7: int, lon_e7: int, alt_m: float, vel_north_mps: float,
          vel_east_mps: float, *, speed_mps: float, home_alt_amsl_m: float) -> None:
    """Fly `v` at the point (altitude `alt_m` above home) for one tick, as its dialect takes it."""
    if v.dialect == "px4":
        home_alt = v.home_e7[2] if v.home_e7 is not None else home_alt_amsl_m
        send_reposition(gs, v.sysid, lat_e7, lon_e7, home_alt + alt_m, speed_mps)
    else:
        send_position_target(gs, v.sysid, lat_e7, lon_e7, alt_m, vel_north_mps, vel_east_mps)
