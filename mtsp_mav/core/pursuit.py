"""Close-in pursuit: the last metres to a target flown on guidance, not on waypoints.

Pure. A real copter brakes at waypoints and accelerates out of them, so a mission waypoint at
a predicted intercept is reached late, and a re-plan that moves it a few metres on (the target
has gone on) only restarts the braking: on ArduCopter SITL a copter crawled behind a 0.5 m/s
target for tens of seconds that way. Inside `range_m` of its next target the vehicle is
instead given, every tick, the target's predicted position at the catch (the closed-form
earliest catch from where the vehicle is now) with a velocity along the line to it at full
speed, so it flies through the target instead of stopping short of a point.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from .intercept import catch_delay
from .replan import TargetNow


@dataclass(frozen=True)
class Aim:
    """Where a pursuing vehicle is sent now: the predicted catch point and the velocity to fly."""

    target: str
    east_m: float
    north_m: float
    vel_east_mps: float
    vel_north_mps: float
    time_to_go_s: float


def aim(vehicle_en: tuple[float, float], speed_mps: float, target: TargetNow, t_s: float) -> Aim:
    """The catch point of `target` from `vehicle_en` at `t_s`, and full speed towards it."""
    te, tn = target.at(t_s)
    dx, dy = te - vehicle_en[0], tn - vehicle_en[1]
    tgo = float(catch_delay(dx, dy, target.vel_east_mps, target.vel_north_mps, speed_mps))
    pe, pn = target.at(t_s + tgo)
    ex, ny = pe - vehicle_en[0], pn - vehicle_en[1]
    d = math.hypot(ex, ny)
    ve, vn = (ex / d * speed_mps, ny / d * speed_mps) if d > 1e-9 else (target.vel_east_mps, target.vel_north_mps)
    return Aim(target.id, pe, pn, ve, vn, tgo)


def in_range(vehicle_en: tuple[float, float], target: TargetNow, t_s: float, range_m: float) -> bool:
    """Whether the target is close enough for pursuit to take over from the mission."""
    return range_m > 0 and math.dist(vehicle_en, target.at(t_s)) <= range_m
