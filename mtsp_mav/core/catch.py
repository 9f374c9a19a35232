"""Pure catch test: did a vehicle pass within the capture radius of a target, and on what evidence?

The loop sees the vehicle only at its position fixes (every `supervisor.step` of mission time)
and the target only through its estimate (a Kalman filter on noisy reports). Both blur a real
pass, so the test allows for exactly what they can hide and no more:

- *Sweep*: between two fixes `c` metres apart a vehicle flying at `s` m/s for `dt` s covered at
  most `L = s dt`; any path of length L between the fixes stays within
  `sqrt((L/2)^2 - (c/2)^2)` of the chord (the ellipse with the fixes as foci). On a straight leg
  L = c and the allowance is 0; through a turn at a waypoint's acceptance radius it is what the
  chord cut off (at 10 m/s and 5 Hz at most 1 m).
- *Estimate*: the target is where the filter says within `ESTIMATE_SIGMAS` of its per-axis
  sigma.

Evidence (issue 17, false catches): a catch needs a *confirmed* estimate, one made from reports
whose sigma is at most the capture radius; a target never heard, or silent so long that its
sigma has grown past that, cannot be caught by prediction however close its guess is. A
report near the vehicle's flown path (the report's position carried along the estimated
velocity over the fixes around its time) upgrades a predicted catch to one confirmed by a
report. No clocks, no sockets: every time and position is an argument.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

from .replan import closest_approach

ESTIMATE_SIGMAS = 2.0     # a target is where its estimate says within this many sigma (per axis RMS)
REPORT_WINDOW_S = 1.0     # a report within this long of a pass may confirm it
MAX_SWEEP_S = 1.0         # mission seconds between two fixes over which a pass may be interpolated

Fix = tuple[float, float, float]   # (t, east, north) of a vehicle


@dataclass(frozen=True)
class Pass:
    """A vehicle's closest approach to a target's estimate over one sweep, and what it may be off by."""

    distance_m: float
    sweep_m: float      # what the chord between the fixes may hide
    sigma_m: float      # the estimate's per-axis sigma at the time


def sweep_allowance(p0: Sequence[float], p1: Sequence[float], dt_s: float, speed_mps: float) -> float:
    """How far the flown path between two fixes may stray from the straight line joining them."""
    half_path, half_chord = speed_mps * max(0.0, dt_s) / 2.0, math.dist(p0[:2], p1[:2]) / 2.0
    return math.sqrt(max(0.0, half_path * half_path - half_chord * half_chord))


def confirmed_estimate(sigma_m: float | None, capture_radius_m: float) -> bool:
    """An estimate that can confirm a catch: made from reports and no vaguer than the capture radius."""
    return sigma_m is not None and math.isfinite(sigma_m) and sigma_m <= capture_radius_m


def within(p: Pass, capture_radius_m: float) -> bool:
    """Whether the pass is consistent with the vehicle having come within the capture radius."""
    return p.distance_m <= capture_radius_m + p.sweep_m + ESTIMATE_SIGMAS * p.sigma_m


def caught(p: Pass, capture_radius_m: float) -> bool:
    """The catch test: a confirmed estimate, passed within the capture radius and the uncertainty."""
    return confirmed_estimate(p.sigma_m, capture_radius_m) and within(p, capture_radius_m)


def report_near_path(fixes: Sequence[Fix], report_t: float, report_en: Sequence[float],
                     vel_en: Sequence[float], speed_mps: float, capture_radius_m: float,
                     report_sigma_m: float) -> tuple[float, float] | None:
    """The least distance (allowances subtracted) between a report, carried along the estimated
    velocity, and the vehicle's path over the fixes within REPORT_WINDOW_S of the report, with the
    time of the nearer fix of that sweep; None when no such fix pair exists (fixes further apart
    than MAX_SWEEP_S are not a sweep). A distance <=
    capture_radius_m confirms a catch by report."""
    best: tuple[float, float] | None = None

    def carried(t: float) -> tuple[float, float]:
        return report_en[0] + vel_en[0] * (t - report_t), report_en[1] + vel_en[1] * (t - report_t)
    for (t0, e0, n0), (t1, e1, n1) in zip(fixes, fixes[1:]):
        if t1 < report_t - REPORT_WINDOW_S or t0 > report_t + REPORT_WINDOW_S or not 0 < t1 - t0 <= MAX_SWEEP_S:
            continue   # (over a longer gap the vehicle may have flown anywhere near the report)
        q0, q1 = carried(t0), carried(t1)
        d = closest_approach((e0, n0), (e1, n1), q0, q1)
        d -= sweep_allowance((e0, n0), (e1, n1), t1 - t0, speed_mps) + ESTIMATE_SIGMAS * report_sigma_m
        at = t0 if math.dist((e0, n0), q0) <= math.dist((e1, n1), q1) else t1
        if best is None or d < best[0]:
            best = (d, at)
    return best
