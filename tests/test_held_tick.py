"""A tick held up (an upload waiting out a vehicle that died, a slow planner) must not hide a pass:
the catch test sweeps every position fix the station received since the last tick, at the
vehicle's own times, and never draws a line across a gap. The truth is hand geometry: a vehicle
flying east at 10 m/s along north = 0 passes a still target at (50, 0) at t = 5 s."""
from __future__ import annotations

import math

from mtsp_mav.adapters.journal import Journal
from mtsp_mav.adapters.link.station import GroundStation, VehicleState
from mtsp_mav.core.target_report import TargetReport
from mtsp_mav.core.scenario import scenario_from_dict
from mtsp_mav.adapters.report_sources import RecordedReports
from mtsp_mav.app.supervisor import Supervisor

ORIGIN = {"lat": 47.397742, "lon": 8.545594, "alt": 488.0}


class HeldClock:
    """A driver whose ticks the test places by hand."""

    step_s, rate, waits_for_loop = 0.2, 1.0, True

    def __init__(self) -> None:
        self.t = 0.0

    def now(self) -> float:
        return self.t

    async def tick(self) -> float:
        return self.t


def _supervisor(tmp_path, reports):
    scn = scenario_from_dict({
        "name": "held", "origin": ORIGIN,
        "vehicles": [{"id": "a", "sysid": 1, "speed": 10.0, "start": [0, 0]}],
        "targets": [{"id": "T", "sysid": 101, "position": [50, 0], "velocity": [0, 0]}],
        "mission": {"capture_radius": 2.0}})
    driver = HeldClock()
    gs = GroundStation([], origin=scn.anchor, clock=driver.now)   # (the station keeps mission time, as in a run)
    v = VehicleState(sysid=1, compid=1, autopilot=3, mav_type=2, link=None)
    v.relative_alt_m = 10.0
    gs.vehicles[1] = v
    sup = Supervisor(scn, gs, driver, RecordedReports(reports), Journal(tmp_path / "j.jsonl"), mode="run")
    sup.fly["a"].started = True

    def tick_at(t: float, seen: list[tuple[float, float, float]]) -> None:
        """The station received `seen` (t, e, n) since the last tick; the loop ticks at t."""
        for fix in seen:
            v.track.append(fix)
            v.east_m, v.north_m = fix[1], fix[2]
            v.last_heartbeat_s = fix[0]
        driver.t = sup.t = t
        sup._observe()
        sup._confirm()
    return sup, tick_at


def _reports(until_s: float) -> list[TargetReport]:
    return [TargetReport("T", 101, k / 2, 50.0, 0.0, 0.0, 0.0, "test") for k in range(int(until_s * 2) + 1)]


def _flight(t0: float, t1: float, hz: float = 5.0) -> list[tuple[float, float, float]]:
    return [(t, 10.0 * t, 0.0) for t in (t0 + k / hz for k in range(int(round((t1 - t0) * hz)) + 1))]


def test_a_pass_made_while_the_tick_was_held_is_caught_at_its_own_time(tmp_path):
    sup, tick_at = _supervisor(tmp_path, _reports(12))
    tick_at(0.0, _flight(0.0, 0.0))
    tick_at(10.0, _flight(0.2, 10.0))        # one tick, ten seconds later: fifty fixes came meanwhile
    assert "T" in sup.out.caught
    vehicle, at = sup.out.caught["T"]
    assert vehicle == "a" and math.isclose(at, 5.0, abs_tol=0.2 + 1e-9)   # the fix nearest the pass


def test_no_line_is_drawn_across_a_gap_in_the_fixes(tmp_path):
    """Fixes at 4.0 s (40, 0) and 6.0 s (60, 0) only: the chord crosses the target, but over 2 s the
    vehicle might have flown anywhere within 10 m of it; no catch, neither by sweep nor by report."""
    sup, tick_at = _supervisor(tmp_path, _reports(12))
    tick_at(0.0, _flight(0.0, 4.0))
    tick_at(6.0, [(6.0, 60.0, 0.0)])
    tick_at(6.2, [(6.2, 62.0, 0.0)])
    assert "T" not in sup.out.caught


def test_a_report_made_while_the_tick_was_held_still_confirms_the_pass(tmp_path):
    """The report of the target at 5 s arrives with the held tick at 10 s: it is matched against the
    fixes around 5 s, not only the last few seconds before the tick, so the catch is confirmed by a
    report and not left on prediction."""
    sup, tick_at = _supervisor(tmp_path, _reports(12))
    tick_at(0.0, _flight(0.0, 0.0))
    tick_at(10.0, _flight(0.2, 10.0))
    assert sup.out.caught["T"][0] == "a" and sup.out.evidence["T"] == "report"
