"""Target motion models and the reports a target broadcasts about itself.

Motion models are pure functions of simulation time, ``position(t) -> (east, north)``
and ``velocity(t)``, in local metres:

* ``ConstantVelocity``: the scenario's position at t = 0 plus velocity * t.
* ``Legs``: velocity changes at given times (turns, stops, speed-ups), integrated from
  the scenario position at t = 0.
* ``Track``: timed points, linear in between, holding still before the first and after
  the last point (scripted tracks and recorded CSV files both become one).

``TargetSim`` turns true positions into ADSB_VEHICLE and GLOBAL_POSITION_INT reports
with Gaussian position noise from its own seeded RNG.
"""
from __future__ import annotations

import bisect
import csv
import math
import random
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol, Sequence

from mtsp_mav.core.geodesy import Origin

from .wire import mavlink

M = mavlink
Vec = tuple[float, float]


class Motion(Protocol):
    def position(self, t: float) -> Vec: ...

    def velocity(self, t: float) -> Vec: ...


@dataclass(frozen=True)
class ConstantVelocity:
    start: Vec
    vel: Vec

    def position(self, t: float) -> Vec:
        return (self.start[0] + self.vel[0] * t, self.start[1] + self.vel[1] * t)

    def velocity(self, t: float) -> Vec:
        return self.vel


@dataclass(frozen=True)
class Legs:
    """Piecewise-constant velocity: legs[i] = (start time, velocity), times increasing from 0."""

    start: Vec
    legs: tuple[tuple[float, Vec], ...]

    def _index(self, t: float) -> int:
        return max(0, bisect.bisect_right([lt for lt, _ in self.legs], t) - 1)

    def position(self, t: float) -> Vec:
        e, n = self.start
        for i, (t0, (ve, vn)) in enumerate(self.legs):
            if t <= t0:
                break
            t1 = self.legs[i + 1][0] if i + 1 < len(self.legs) else math.inf
            span = min(t, t1) - t0
            e, n = e + ve * span, n + vn * span
        return (e, n)

    def velocity(self, t: float) -> Vec:
        return self.legs[self._index(t)][1] if t >= self.legs[0][0] else (0.0, 0.0)


@dataclass(frozen=True)
class Track:
    """Timed points (t, east, north), linear in between, holding at the ends."""

    points: tuple[tuple[float, float, float], ...]

    def _seg(self, t: float) -> int:
        return bisect.bisect_right([p[0] for p in self.points], t) - 1

    def position(self, t: float) -> Vec:
        pts = self.points
        i = self._seg(t)
        if i < 0:
            return (pts[0][1], pts[0][2])
        if i >= len(pts) - 1:
            return (pts[-1][1], pts[-1][2])
        (t0, e0, n0), (t1, e1, n1) = pts[i], pts[i + 1]
        f = (t - t0) / (t1 - t0)
        return (e0 + (e1 - e0) * f, n0 + (n1 - n0) * f)

    def velocity(self, t: float) -> Vec:
        pts = self.points
        i = self._seg(t)
        if i < 0 or i >= len(pts) - 1:
            return (0.0, 0.0)
        (t0, e0, n0), (t1, e1, n1) = pts[i], pts[i + 1]
        return ((e1 - e0) / (t1 - t0), (n1 - n0) / (t1 - t0))


class TrackCsvError(ValueError):
    """A recorded track file is unreadable or malformed (message names file and row)."""


def read_track_csv(path: Path, target_id: str, origin: Origin) -> Track:
    """Rows of `time,target,lat,lon` or `time,target,east,north` for one target."""
    try:
        with open(path, newline="", encoding="utf-8-sig") as fh:   # (a leading BOM is no part of the header)
            rows = list(csv.DictReader(fh))
            header = set(rows[0].keys()) if rows else set()
    except OSError as exc:
        raise TrackCsvError(f"{path}: cannot read track file ({exc.strerror})") from None
    geo = {"time", "target", "lat", "lon"} <= header
    local = {"time", "target", "east", "north"} <= header
    if not (geo or local):
        raise TrackCsvError(f"{path}: needs columns time,target,lat,lon or time,target,east,north")
    points: list[tuple[float, float, float]] = []
    for row_no, row in enumerate(rows, start=2):
        if row["target"].strip() != target_id:
            continue
        try:
            t = float(row["time"])
            if geo:
                e, n, _ = origin.to_local(float(row["lat"]), float(row["lon"]))
            else:
                e, n = float(row["east"]), float(row["north"])
        except (TypeError, ValueError):
            raise TrackCsvError(f"{path}: row {row_no}: not a number") from None
        if not all(math.isfinite(v) for v in (t, e, n)):
            raise TrackCsvError(f"{path}: row {row_no}: not a finite number")
        if points and t <= points[-1][0]:
            raise TrackCsvError(f"{path}: row {row_no}: time {t:g} does not increase for target {target_id}")
        points.append((t, e, n))
    if not points:
        raise TrackCsvError(f"{path}: no rows for target {target_id}")
    return Track(tuple(points))


@dataclass
class TargetSim:
    """A target's motion plus what it reports (no I/O)."""

    id: str
    sysid: int
    motion: Motion
    origin: Origin
    altitude_m: float = 0.0
    noise_m: float = 0.0
    reports: Sequence[str] = ("adsb",)
    seed: int = 0
    compid: int = M.MAV_COMP_ID_ADSB if hasattr(M, "MAV_COMP_ID_ADSB") else 156
    rng: random.Random = field(init=False)

    def __post_init__(self) -> None:
        self.rng = random.Random(self.seed)

    def true_position(self, t: float) -> Vec:
        return self.motion.position(t)

    def heartbeat(self) -> M.MAVLink_message:
        return M.MAVLink_heartbeat_message(M.MAV_TYPE_ADSB, M.MAV_AUTOPILOT_INVALID, 0, 0, M.MAV_STATE_ACTIVE, 3)

    def report(self, t: float) -> list[M.MAVLink_message]:
        """Reports for sim time t (one noise draw per axis, shared by both message kinds)."""
        e, n = self.motion.position(t)
        if self.noise_m > 0:
            e += self.rng.gauss(0.0, self.noise_m)
            n += self.rng.gauss(0.0, self.noise_m)
        ve, vn = self.motion.velocity(t)
        lat, lon, alt = self.origin.to_geodetic(e, n, self.altitude_m)
        lat7, lon7 = round(lat * 1e7), round(lon * 1e7)
        speed = math.hypot(ve, vn)
        hdg = int(round(math.degrees(math.atan2(ve, vn)) % 360.0 * 100)) % 36000 if speed > 0 else 0
        out: list[M.MAVLink_message] = []
        if "adsb" in self.reports:
            flags = (M.ADSB_FLAGS_VALID_COORDS | M.ADSB_FLAGS_VALID_ALTITUDE | M.ADSB_FLAGS_VALID_HEADING
                     | M.ADSB_FLAGS_VALID_VELOCITY | M.ADSB_FLAGS_VALID_CALLSIGN)
            callsign = self.id.encode("ascii", "replace")[:8]
            out.append(M.MAVLink_adsb_vehicle_message(
                0xA00000 + self.sysid, lat7, lon7, M.ADSB_ALTITUDE_TYPE_GEOMETRIC, round(alt * 1000), hdg,
                round(speed * 100), 0, callsign, M.ADSB_EMITTER_TYPE_NO_INFO, 1, flags, 0))
        if "global_position_int" in self.reports:
            out.append(M.MAVLink_global_position_int_message(
                int(t * 1000) & 0xFFFFFFFF, lat7, lon7, round(alt * 1000), round(self.altitude_m * 1000),
                round(vn * 100), round(ve * 100), 0, hdg if speed > 0 else 65535))
        return out
