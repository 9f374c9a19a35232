"""Geofence micro-service, ground-station side: upload a fence and check it by download.

The fence travels by the mission protocol with mission_type FENCE (`mission_client`'s transfer,
parameterised by mission type, so retries, restarts and refusals are those of missions). It is
then downloaded back and compared item by item in the form the firmware stores
(`geofence.stored_fence_item`); a fence that does not come back as sent is an error, never a
silent skip. The vehicle's mission (mission_type MISSION) is a separate store and is not touched.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

from ...core.geofence import FENCE, FencePolygon, fence_items, polygons_of_items
from .mission_client import MissionError, Timeouts, download, download_settled, upload
from .station import GroundStation


@dataclass(frozen=True)
class FenceReport:
    """What a fence upload achieved: polygons and items sent, whether checked by download."""

    vehicle: str
    polygons: int
    items: int
    seconds: float
    verified: bool

    def line(self) -> str:
        check = ", verified by download" if self.verified else ""
        return f"fence: {self.polygons} polygons ({self.items} vertices){check}"


async def download_fence(gs: GroundStation, sysid: int, *, vehicle: str | None = None,
                         timeouts: Timeouts = Timeouts()) -> tuple[FencePolygon, ...]:
    """The vehicle's stored fence polygons; MissionError when its items are not whole polygons."""
    got = await download(gs, sysid, mission_type=FENCE, timeouts=timeouts, vehicle=vehicle)
    try:
        return polygons_of_items(got)
    except ValueError as exc:
        raise MissionError(vehicle or f"sysid {sysid}", f"downloaded fence: {exc}") from None


async def upload_fence(gs: GroundStation, sysid: int, polygons: Sequence[FencePolygon], *, verify: bool = True,
                       vehicle: str | None = None, timeouts: Timeouts = Timeouts()) -> FenceReport:
    """Upload `polygons` as the vehicle's fence (replacing the one it has) and, with `verify`,
    download it back and compare; MissionError naming the vehicle on any failure."""
    name = vehicle or f"sysid {sysid}"
    if not polygons:   # an empty upload would clear the vehicle's own fence: callers leave it alone instead
        raise MissionError(name, "no fence polygons to upload")
    try:
        items = fence_items(polygons)
    except ValueError as exc:
        raise MissionError(name, str(exc)) from None
    report = await upload(gs, sysid, items, mission_type=FENCE, timeouts=timeouts, vehicle=name)
    if verify and not report.verified_by_download:
        got, _, same = await download_settled(gs, sysid, items, mission_type=FENCE, timeouts=timeouts, vehicle=name,
                                              expect_opaque=report.opaque_id)
        if not same:
            raise MissionError(name, f"fence uploaded ({len(items)} vertices), but the fence downloaded back "
                                     f"differs ({len(got)} items)")
    return FenceReport(name, len(polygons), len(items), report.seconds, verify)
