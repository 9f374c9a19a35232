"""Where the loop's target reports come from: live, as they reach the ground station, or
recorded (CSV, .tlog), released as mission time reaches them."""
from __future__ import annotations

from typing import Protocol, Sequence

from ..core.target_report import TargetReport
from .link.station import GroundStation


class ReportSource(Protocol):
    def take(self, now_s: float) -> list[TargetReport]: ...


class LiveReports:
    """Target reports as they arrive at the ground station."""

    def __init__(self, gs: GroundStation) -> None:
        self.gs = gs

    def take(self, now_s: float) -> list[TargetReport]:
        out = []
        while not self.gs.target_reports.empty():
            out.append(self.gs.target_reports.get_nowait())
        return out


class RecordedReports:
    """Recorded reports (CSV or .tlog) released when mission time reaches them."""

    def __init__(self, reports: Sequence[TargetReport]) -> None:
        self.pending = sorted(reports, key=lambda r: r.t_s)
        self.i = 0

    def take(self, now_s: float) -> list[TargetReport]:
        j = self.i
        while j < len(self.pending) and self.pending[j].t_s <= now_s:
            j += 1
        out, self.i = self.pending[self.i:j], j
        return out
