"""Local east/north/up metres <-> WGS84, anchored at a scenario origin.

A thin layer over pymap3d's ENU conversions (ellipsoidal, not flat-earth), so that
every module converts the same way and the anchor travels as one small value.
"""
from __future__ import annotations

from dataclasses import dataclass

import pymap3d


@dataclass(frozen=True)
class Origin:
    """Geodetic anchor of the local frame: degrees and metres above mean sea level."""

    lat: float
    lon: float
    alt: float = 0.0

    def to_geodetic(self, east_m: float, north_m: float, up_m: float = 0.0) -> tuple[float, float, float]:
        """Local ENU metres -> (lat deg, lon deg, alt m AMSL)."""
        lat, lon, alt = pymap3d.enu2geodetic(east_m, north_m, up_m, self.lat, self.lon, self.alt)
        return float(lat), float(lon), float(alt)

    def to_local(self, lat: float, lon: float, alt: float | None = None) -> tuple[float, float, float]:
        """(lat deg, lon deg, alt m AMSL) -> local ENU metres; alt defaults to the origin's."""
        e, n, u = pymap3d.geodetic2enu(lat, lon, self.alt if alt is None else alt, self.lat, self.lon, self.alt)
        return float(e), float(n), float(u)


def to_e7(deg: float) -> int:
    """Degrees -> MAVLink degE7 integer (rounded, not truncated)."""
    return int(round(deg * 1e7))


def from_e7(value_e7: int) -> float:
    """MAVLink degE7 integer -> degrees."""
    return value_e7 / 1e7
