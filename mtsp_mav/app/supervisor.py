"""The mission executor: observe, plan from the present, act, confirm, and re-plan when the world drifts.

One asyncio task owns the loop. Each tick it (1) reads vehicle telemetry and target reports
(live over MAVLink, or from a recorded source) and updates the target estimates; (2) confirms
catches, misses, lost links and silent targets; (3) decides whether to re-plan (drift of a
predicted intercept, a vehicle running late, a new target, a lost link, a silent target, a
failed upload), saying why; (4) when it re-plans, plans from the present within the budget,
keeps the flying plan unless the new one is better, uploads only the missions that changed
and points each flying vehicle at the right item, confirmed through MISSION_CURRENT.

Time is mission time: the simulation clock with mock vehicles (stepped by the supervisor, so a
run is deterministic), or seconds since the start with real ones. Everything goes to the
journal as it happens.
"""
from __future__ import annotations

import asyncio
import math
from collections import deque
import time
from dataclasses import dataclass, field, replace
from typing import Any, Callable, Sequence

from ..adapters.clocks import Driver
from ..adapters.journal import Journal
from ..adapters.link import commands
from ..adapters.link.commands import CommandError
from ..adapters.link.fence import upload_fence
from ..adapters.link.guided import steer
from ..adapters.link.mission_client import MissionError, MissionTimeout, set_current, upload_all
from ..adapters.link.start import StartError, configure_waypoints, start_mission
from ..adapters.link.station import GroundStation, VehicleState
from ..adapters.link.waiting import cancelled, within
from ..adapters.planning import solve
from ..adapters.report_sources import ReportSource
from ..core import catch as catch_test
from ..core import confirm, outcome, triggers
from ..core.errors import OperationError
from ..core.evaluate import build_plan
from ..core.gate import GatedEstimator, Verdict, gate_for
from ..core.geodesy import to_e7
from ..core.geofence import polygons_from_degrees
from ..core.inflight import kept_index_layout
from ..core.mission import (MAV_CMD_NAV_TAKEOFF, InvalidMissionError, Mission, build_route_mission, fence_polygons,
                            mavlink_fields, vehicle_altitude)
from ..core.plan import Plan, Route
from ..core.planners import AUTO_EXACT_MAX, PlannerError, SolveParams, params_from_scenario
from ..core.problem import problem_from_scenario
from ..core.pursuit import aim, in_range
from ..core.replan import (TargetNow, VehicleNow, adoption_margin_s, at_mission_altitude, choose_plan,
                           flight_phase, keeps_pursuit, landed_with_work, needs_start, needs_upload,
                           present_scenario, remaining_orders)
from ..core.scenario import Scenario
from ..core.target_report import TargetReport
from ..core.triggers import RETURN_MODES, Reason

VEHICLE_LOG_PERIOD_S = 1.0   # vehicle positions go to the journal about once a second
PURSUIT_GIVE_UP_S = 30.0  # mission seconds of pursuit without a catch before the loop plans again
MIN_BUDGET_S = 0.5        # wall seconds a re-plan may always take, however fast the vehicles' clock runs
HEARD_S = 1.5             # wall seconds: a vehicle silent this long gets no upload until it is heard again
ADOPT_GAIN_S, ADOPT_GAIN_FRACTION = 1.0, 0.01   # a new plan must beat the flying one by this much (hysteresis)
START_LATE_S = 1.0        # a start this long after its plan calls for a new plan
CONFIRM_CURRENT_S = 3.0   # mission seconds to wait for MISSION_CURRENT (about 1 Hz) before setting it again
RTL_ROUNDS = 3            # RTL commands at the end of a run before a vehicle is reported not returning
RTL_CONFIRM_S = 3.0       # mission seconds for its heartbeat to show the return after an accepted RTL
MAX_FAILURES = 3          # refused uploads or starts in a row after which the plan stops counting on a vehicle
OFFSET_NOTE_M = 2.0       # a vehicle this far from its scenario start is planned from where it is, saying so


def _first_item(m: Mission) -> int:
    """The item a flying vehicle is pointed at after an upload: a vehicle still climbing goes on with
    the new mission's takeoff, one at altitude with its first waypoint."""
    return next((it.seq for it in m.items if it.command == MAV_CMD_NAV_TAKEOFF), m.first_seq)


class SupervisorError(OperationError, RuntimeError):
    """A run that cannot go on (no plan can be made at all): one line for the operator."""


def _solve_quietly(problem, params: SolveParams) -> tuple[Plan | str, float]:
    """Run a planner in a worker thread: its plan (or one-line refusal) and the wall seconds it took."""
    start = time.perf_counter()
    try:
        result: Plan | str = solve(problem, params)
    except PlannerError as exc:
        result = str(exc)
    return result, time.perf_counter() - start


@dataclass
class Flying:
    """What one vehicle is doing, as the supervisor tracks it."""

    id: str
    sysid: int
    route: Route | None = None
    mission: Mission | None = None
    lost: bool = False
    started: bool = False
    start_tried: bool = False           # a start began (it may have armed the vehicle before it was cut short)
    started_at: float | None = None     # mission time its start was accepted
    home_time: float | None = None
    last_pos: tuple[float, float] | None = None
    last_pos_t: float = 0.0             # mission time of last_pos
    reached_seen: int = 0
    upload_failed_at: float | None = None
    mission_id: int = 0                 # the vehicle's opaque id of the mission we uploaded
    expect_seq: int | None = None       # current item set after an upload, not yet confirmed by MISSION_CURRENT
    expect_since: float = 0.0
    reached_at: dict[str, float] = field(default_factory=dict)   # intercept item reached, catch not yet seen
    logged_at: float = -math.inf        # when its position last went to the journal
    pursuing: str | None = None         # the target it is flown at on guidance (close-in pursuit)
    pursuit_since: float = 0.0
    was_up: bool = False                # reached its mission altitude since its (re)start
    missed: bool = False                # missed or flew past a target since its last upload
    failures: int = 0                   # refused uploads or starts in a row
    unusable: str | None = None         # why the plan no longer counts on it
    home_en: tuple[float, float] | None = None   # where its RTL returns, when not its scenario home
    starting: asyncio.Task | None = None         # its start, run beside the loop on a live clock
    passed_over: bool = False           # a plan was adopted while it was starting: bring its mission up to date


@dataclass
class Outcome:
    """The run as the summary reports it."""

    caught: dict[str, tuple[str, float]] = field(default_factory=dict)
    evidence: dict[str, str] = field(default_factory=dict)   # target -> "report" | "prediction"
    probability: dict[str, float] = field(default_factory=dict)   # target -> the catch's, on its latest evidence
    dropped: dict[str, float] = field(default_factory=dict)
    flagged: dict[str, float] = field(default_factory=dict)
    replans: list[dict[str, Any]] = field(default_factory=list)
    makespan_planned: float | None = None


class Supervisor:
    """The closed loop over one ground station, one report source and one driver."""

    def __init__(self, scenario: Scenario, gs: GroundStation, driver: Driver, reports: ReportSource,
                 journal: Journal, *, mode: str, sysids: dict[str, int] | None = None,
                 on_tick: Callable[["Supervisor"], None] | None = None, log: Callable[[str], None] | None = None) -> None:
        self.scenario = scenario
        self.cfg = scenario.supervisor
        self.gs, self.driver, self.reports, self.journal, self.mode = gs, driver, reports, journal, mode
        ids = sysids or {v.id: v.sysid for v in scenario.vehicles}
        self.fly = {v.id: Flying(v.id, ids[v.id]) for v in scenario.vehicles}
        self.estimator = GatedEstimator(gate_for(scenario))
        self.known_targets: list[str] = [t.id for t in scenario.targets]
        self.last_report: dict[str, float] = {}
        self.plan: Plan | None = None
        self.plan_error: str | None = None
        self.out = Outcome()
        self.pending: list[Reason] = []
        self.fresh: list[TargetReport] = []   # reports of this tick (each may confirm a pass)
        self.sightings: dict[str, deque[catch_test.Sighting]] = {}   # each target's recent usable reports
        self.last_command_error: dict[str, str] = {}
        self.suspended: set[str] = set()   # flagged for silence: out of the plan until heard again
        self.passed: dict[str, tuple[str, float]] = {}   # target -> (vehicle, when): pass released a pursuit, unconfirmed
        self.unprovable: dict[str, confirm.Unprovable] = {}   # targets whose latest reports cannot confirm a catch
        self.warned_unprovable: set[str] = set()
        self.t_start = 0.0
        self.last_replan_t = -math.inf
        self.on_tick = on_tick
        self.log = log or (lambda _msg: None)
        self.t = 0.0
        self.end_states: dict[str, str] = {}   # flown vehicle -> its state once the run is over (return_all)

    # -- the loop ----------------------------------------------------------------------------------
    async def run(self) -> dict[str, Any]:
        """Run to completion (every target caught or dropped, every vehicle home or lost); the summary."""
        self.t = self.t_start = self.driver.now()
        self._journal_start()
        if self.on_tick is not None:
            self.on_tick(self)   # (once before the first plan too: what follows mission time starts with it)
        for f in self.fly.values():
            await self.gs.wait_vehicle(f.sysid, timeout_s=15.0)
        await self._upload_fences()
        if not self.driver.waits_for_loop:   # (stepped: the warm-up steps brought positions in)
            await self.gs.wait_for(lambda: all(self.gs.vehicles[f.sysid].east_m is not None
                                               for f in self.fly.values()), 15.0)
        self._observe()
        await self._replan([Reason("initial plan", forced=True)])
        if self.plan is None and self.plan_error is not None:
            raise SupervisorError(f"no plan can be made: {self.plan_error}")
        self.out.makespan_planned = self.plan.value if self.plan else None
        await self._start_vehicles()
        self.t_start = self.driver.now()   # (the loop did not listen while the starts waited: silence counts from here)
        deadline = self.t + (self.cfg.max_duration_s or 3.0 * (self.out.makespan_planned or 60.0) + 120.0)
        while not self._finished():
            self.t = await self.driver.tick()
            self._observe()
            self._confirm()
            await self._confirm_current()
            await self._pursue()
            reasons = self._triggers()
            if reasons:
                await self._replan(reasons)
                if self.out.makespan_planned is None and self.plan is not None:
                    self.out.makespan_planned = self.plan.value
                await self._start_vehicles(beside=True)   # one whose first upload failed, or that landed with work left
            if self.on_tick is not None:
                self.on_tick(self)
            if self.t > deadline:
                self.log(f"stopping: mission time {self.t:.0f} s passed the limit {deadline:.0f} s")
                return await self.finish("deadline")
        return await self.finish("done")

    async def _upload_fences(self) -> None:
        """The no-fly zones, grown by the margin (`mission.fence_polygons`), as every vehicle's
        geofence, once, before any mission starts, checked by download. A vehicle that refuses it or
        gives back another fence stops the run (SupervisorError naming it): the one safeguard the
        autopilot can enforce by itself is not skipped silently. Without zones nothing is sent and
        every vehicle keeps its own fence."""
        polygons = polygons_from_degrees(fence_polygons(self.scenario))
        if not polygons:
            return
        fleet = list(self.fly.values())
        results = await asyncio.gather(*(upload_fence(self.gs, f.sysid, polygons, vehicle=f.id) for f in fleet),
                                       return_exceptions=True)
        for f, res in zip(fleet, results):
            if isinstance(res, BaseException) and not isinstance(res, MissionError):
                raise res
            ok = not isinstance(res, BaseException)
            self.journal.write("fence", self.driver.now(), vehicle=f.id, polygons=len(polygons),
                               vertices=res.items if ok else None, ok=ok, error=None if ok else str(res))
        failed = [res for res in results if isinstance(res, MissionError)]
        if failed:
            raise SupervisorError(f"geofence not in place: {failed[0]}")

    # -- observe -----------------------------------------------------------------------------------
    def _state(self, f: Flying) -> VehicleState | None:
        return self.gs.vehicles.get(f.sysid)

    def _observe(self) -> None:
        for r in self.reports.take(self.t):
            if r.target in self.out.caught and self.out.evidence.get(r.target) == "prediction":
                self.fresh.append(r)   # a report may still confirm a catch made on prediction
                self._sighted(r)
            if r.target in self.out.caught or r.target in self.out.dropped:
                continue
            if r.target not in self.known_targets:
                self.known_targets.append(r.target)
                self.pending.append(Reason(f"new target {r.target}", forced=True))
            verdict = self.estimator.offer(r)
            if not verdict.accepted:
                self._reject(r, verdict)
                continue
            est = self.estimator.estimate(r.target)
            self.last_report[r.target] = r.t_s
            if r.target in self.suspended:
                self.suspended.discard(r.target)
                self.pending.append(Reason(f"target {r.target} heard again", forced=True))
            self.fresh.append(r)
            self._sighted(r)
            self.journal.write("report", self.t, target=r.target, east=r.east_m, north=r.north_m,
                               vel=None if r.vel_east_mps is None else [r.vel_east_mps, r.vel_north_mps],
                               source=r.source)
            self.journal.write("estimate", self.t, target=est.target, east=est.east_m, north=est.north_m,
                               vel=[est.vel_east_mps, est.vel_north_mps], sigma_m=est.pos_sigma_m)
        for f in self.fly.values():
            v = self._state(f)
            if v is None or v.east_m is None or f.lost:
                continue
            if self.t - f.logged_at >= VEHICLE_LOG_PERIOD_S - 1e-6:
                f.logged_at = self.t
                self.journal.write("vehicle", self.t, vehicle=f.id, east=v.east_m, north=v.north_m,
                                   alt=v.relative_alt_m, mode=commands.mode_name(v), armed=v.armed, seq=v.mission_seq)

    def _sighted(self, r: TargetReport) -> None:
        """Keep a usable report for the fits that confirm passes (the last MAX_FIT_SPAN_S of them)."""
        rows = self.sightings.setdefault(r.target, deque())
        rows.append((r.t_s, r.east_m, r.north_m))
        while rows and rows[0][0] < r.t_s - catch_test.MAX_FIT_SPAN_S:
            rows.popleft()

    def _reject(self, r: TargetReport, verdict: Verdict) -> None:
        """Journal a report the gate refused; a target whose reports are all refused is flagged and not chased."""
        self.journal.write("rejected", self.t, target=r.target, east=r.east_m, north=r.north_m, source=r.source,
                           reason=verdict.reason)
        if self.estimator.untrusted(r.target) and r.target not in self.out.flagged:
            self.out.flagged[r.target] = self.out.dropped[r.target] = self.t
            n = self.estimator.rejected[r.target]
            self.pending.append(Reason(f"target {r.target}: all {n} reports rejected: flagged, not chased", forced=True))

    def _targets_now(self) -> dict[str, TargetNow]:
        """Every target still to catch, at its estimate (or the scenario's prior before any report)."""
        out: dict[str, TargetNow] = {}
        for tid in self._remaining_targets():
            est = self.estimator.estimate(tid, self.t)
            if est is not None:
                out[tid] = TargetNow(tid, self.t, est.east_m, est.north_m, est.vel_east_mps, est.vel_north_mps)
            else:
                prior = next((t for t in self.scenario.targets if t.id == tid), None)
                if prior is not None:
                    e, n = prior.at(self.t)
                    out[tid] = TargetNow(tid, self.t, e, n, *prior.velocity)
        return out

    def _sigma(self, tid: str) -> float | None:
        """The per-axis sigma of a target's estimate now; None for a target never heard (prior only)."""
        est = self.estimator.estimate(tid, self.t)
        return None if est is None else est.pos_sigma_m

    def _vehicles_now(self) -> list[VehicleNow]:
        """Every vehicle the plan may count on, from where it is and what it is doing (`replan.flight_phase`)."""
        out = []
        for f in self.fly.values():
            v = self._state(f)
            if f.lost or f.unusable or v is None or v.east_m is None:
                continue
            alt = vehicle_altitude(self.scenario, f.id)
            rel = v.relative_alt_m or 0.0
            phase = flight_phase(f.started, v.armed, rel, alt, f.was_up, self.cfg.climb_rate_mps)
            out.append(VehicleNow(f.id, v.east_m, v.north_m, phase.airborne, phase.climb_s, self._home_of(f, v)))
        return out

    def _home_of(self, f: Flying, v: VehicleState) -> tuple[float, float] | None:
        """Where an RTL finish really brings the vehicle: where it armed. A vehicle whose scenario home is
        its start but that stands (or armed) elsewhere, e.g. a GPS offset of a few metres, is planned
        from there rather than having every mission refused (issue 17); said once on stderr."""
        base = self.scenario.vehicle(f.id)
        if self.scenario.mission.finish != "rtl" or math.dist(base.start, base.home_point) > 1e-6:
            return None
        if not f.started and not v.armed:
            here = (v.east_m, v.north_m)
            off = math.dist(here, base.start)
            if off <= OFFSET_NOTE_M:
                return None
            if f.home_en is None or math.dist(f.home_en, here) > OFFSET_NOTE_M:
                self.log(f"t={self.t:7.1f}s  {f.id} is {off:.1f} m from its scenario start: planned from where it "
                         f"is, its RTL home there")
                self.journal.write("vehicle_offset", self.t, vehicle=f.id, offset_m=off)
            f.home_en = here
        return f.home_en

    # -- confirm -----------------------------------------------------------------------------------
    def _confirm(self) -> None:
        """Lost and recovered links, then each vehicle's catches, misses and return home, then the catches
        this tick's reports confirm and the passes that end a pursuit, then passes left unconfirmed and
        silent targets: decided in `core.confirm`, applied here."""
        evidence = self._evidence()
        for f in self.fly.values():
            v = self._state(f)
            if v is None or v.east_m is None:
                continue
            if not f.lost and self.gs.link_lost(v):
                f.lost = True
                f.upload_failed_at = None   # (issue 17: a lost vehicle's failed upload is not retried forever)
                self.journal.write("link_lost", self.t, vehicle=f.id)
                self.pending.append(Reason(f"link to {f.id} lost", forced=True))
                continue
            if f.lost and not self._link_back(f, v):
                continue
            self._note_phase(f, v)
            self._sweep(f, v, evidence)
            self._check_reached(f, v, evidence.targets)
            self._check_home(f, (v.east_m, v.north_m))
        self._confirm_by_reports(evidence.rule)
        self._expire_passes()
        self._check_silent_targets()

    def _evidence(self) -> confirm.Evidence:
        """What this tick's passes are judged against (`confirm.Evidence`)."""
        targets = self._targets_now()
        mcfg = self.scenario.mission
        return confirm.Evidence(targets, {tid: self._sigma(tid) for tid in targets}, self.sightings,
                                catch_test.CatchRule(mcfg.capture_radius_m, mcfg.confirm_probability))

    def _sweep(self, f: Flying, v: VehicleState, evidence: confirm.Evidence) -> None:
        """Sweep the vehicle's fixes since the last one swept (`confirm.sweep`) and record its catches."""
        last = None if f.last_pos is None else (f.last_pos_t, *f.last_pos)
        fixes = confirm.new_fixes(v.track, None if f.last_pos is None else f.last_pos_t)
        last, catches = confirm.sweep(f.id, last, fixes, started=f.started, step_s=self.driver.step_s,
                                      speed_mps=self.scenario.vehicle(f.id).speed_mps, evidence=evidence,
                                      caught=self._done())
        if last is not None:
            f.last_pos, f.last_pos_t = (last[1], last[2]), last[0]
        for c in catches:
            self._record_catch(c, f, "prediction")

    def _link_back(self, f: Flying, v: VehicleState) -> bool:
        """A lost vehicle heard again (its own heartbeat within the link timeout) is used again: it
        goes back into the plan from where it is now (the station has asked for its streams again)."""
        if self.gs.link_lost(v):
            return False
        f.lost = False
        f.last_pos = None   # no catch is swept across the silence
        self.journal.write("link_back", self.t, vehicle=f.id)
        self.log(f"t={self.t:7.1f}s  link to {f.id} back")
        self.pending.append(Reason(f"link to {f.id} back", forced=True))
        return True

    def _confirm_by_reports(self, rule: catch_test.CatchRule) -> None:
        """This tick's reports near a started vehicle's flown path confirm catches (`confirm.by_reports`)."""
        fresh, self.fresh = self.fresh, []
        if not fresh:
            return
        velocity = {}
        for tid in dict.fromkeys(r.target for r in fresh):
            est = self.estimator.estimate(tid)
            if est is not None:
                velocity[tid] = (est.vel_east_mps, est.vel_north_mps)
        settled = set(self.out.dropped) | {t for t, e in self.out.evidence.items() if e == "report"}
        caught_by = {t: by for t, (by, _at) in {**self.out.caught, **self.passed}.items()}
        noise = {r.source: self.estimator.config.noise(r.source).pos_sigma_m for r in fresh}   # (a report's own)
        for c in confirm.by_reports(fresh, self._flown(), sightings=self.sightings, caught_by=caught_by,
                                    settled=settled, velocity=velocity, noise_m=noise, rule=rule):
            self._confirmed(c, self.fly[c.vehicle])
        done = self._done()
        pursuing = {f.id: f.pursuing for f in self.fly.values() if f.pursuing is not None and f.pursuing not in done}
        for c in confirm.pursuit_passes(fresh, self._flown(), pursuing, sightings=self.sightings, rule=rule):
            if c.target in self.passed:   # (two vehicles pursuing one target: the first pass counts)
                continue
            self.passed[c.target] = (c.vehicle, self.t)
            self.journal.write("pass", self.t, target=c.target, vehicle=c.vehicle, t_pass=c.t_s,
                               distance_m=c.distance_m, probability=c.probability)
        self._check_provable([t for t in dict.fromkeys(r.target for r in fresh) if t not in done], rule)

    def _check_provable(self, targets: list[str], rule: catch_test.CatchRule) -> None:
        """Keep which targets' latest reports scatter too much for any catch to be confirmed on them
        (`confirm.unprovable`; the summary says so of a target not caught), and say it the first time
        for each (journalled `unprovable`): a run that cannot credit a catch says why while it flies."""
        for tid, weak in confirm.unprovable(self.sightings, targets, rule).items():
            if weak is None:
                self.unprovable.pop(tid, None)
                continue
            if tid not in self.warned_unprovable:
                self.warned_unprovable.add(tid)
                self.journal.write("unprovable", self.t, target=tid, scatter_m=weak.scatter_m,
                                   best_probability=weak.best_probability, confirm_probability=rule.probability)
                self.log(f"t={self.t:7.1f}s  {tid}: {weak.why()}")
            self.unprovable[tid] = weak

    def _expire_passes(self) -> None:
        """A pass that released a pursuit and was not confirmed in time (`confirm.unconfirmed`) is a
        miss: the target goes back into the plan, and its vehicle's next upload is forced."""
        for tid in confirm.unconfirmed(self.passed, self.t):
            vid, _at = self.passed.pop(tid)
            self.fly[vid].missed = True
            self.journal.write("miss", self.t, target=tid, vehicle=vid, why="pass not confirmed")
            self.pending.append(Reason(f"{vid}'s pass of {tid} not confirmed", forced=True))

    def _flown(self) -> list[confirm.Flown]:
        """The started vehicles still heard, with their fixes up to the last one swept (a report may
        confirm a pass made over them)."""
        out = []
        for f in self.fly.values():
            if f.lost or not f.started:
                continue
            v = self._state(f)
            fixes = () if v is None or f.last_pos is None else tuple(fx for fx in v.track if fx[0] <= f.last_pos_t)
            out.append(confirm.Flown(f.id, self.scenario.vehicle(f.id).speed_mps, fixes))
        return out

    def _confirmed(self, c: confirm.Catch, f: Flying) -> None:
        tid = c.target
        self.passed.pop(tid, None)
        if tid not in self.out.caught:   # (journalled at the pass, which was up to a fit window ago)
            self._record_catch(c, f, "report")
        else:
            self.out.evidence[tid] = "report"
            self.out.probability[tid] = c.probability
            self.journal.write("catch_confirmed", self.t, target=tid, vehicle=f.id, by="report",
                               probability=c.probability)

    def _record_catch(self, c: confirm.Catch, f: Flying, evidence: str) -> None:
        tid, at = c.target, c.t_s
        self.out.caught[tid] = (f.id, at)
        self.out.evidence[tid] = evidence
        self.out.probability[tid] = c.probability
        self.journal.write("catch", at, target=tid, vehicle=f.id, distance_m=c.distance_m,
                           probability=c.probability, evidence=evidence)
        self.log(f"t={self.t:7.1f}s  {f.id} caught {tid} ({evidence})")
        planned = outcome.planned_for(self.plan, tid) or f.id
        if planned != f.id:
            self.pending.append(Reason(f"{tid} caught by {f.id} instead of {planned}", forced=True))

    def _has_work(self, f: Flying) -> bool:
        remaining = set(self._remaining_targets())
        return any(x.target in remaining for x in (f.route.visits if f.route else ()))

    def _note_phase(self, f: Flying, v: VehicleState) -> None:
        """Up once at mission altitude; a started vehicle back on the ground with work to do is no
        longer started (it is started again: `replan.needs_start`), and its next upload is forced."""
        rel = v.relative_alt_m or 0.0
        if f.started and v.armed and f.mission is not None and at_mission_altitude(rel, f.mission.altitude_m):
            f.was_up = True
        settled = f.started_at is not None and self.t - f.started_at > CONFIRM_CURRENT_S   # (armed shows a beat late)
        if settled and landed_with_work(f.started, v.armed, rel, f.was_up, self._has_work(f)):
            f.started, f.was_up, f.missed = False, False, True
            f.pursuing = None
            self.journal.write("landed", self.t, vehicle=f.id, armed=v.armed)
            self.pending.append(Reason(f"{f.id} landed with targets to catch: start it again", forced=True))

    def _check_reached(self, f: Flying, v: VehicleState, targets: dict[str, TargetNow]) -> None:
        """Intercept items reached with no catch are misses (`confirm.misses`): the target goes back into the plan."""
        new = v.reached[f.reached_seen:]
        f.reached_seen = len(v.reached)
        if f.mission is None:
            return
        reached = [row.target_id for seq, _t in new if (row := f.mission.target_of(seq)) is not None]
        result = confirm.misses(f.reached_at, reached, self.t, caught=self._done(), targets=targets,
                                pursuing=f.pursuing)
        f.reached_at = dict(result.waiting)
        for tid in result.missed:
            f.missed = True
            self.journal.write("miss", self.t, target=tid, vehicle=f.id)
            self.pending.append(Reason(f"{f.id} missed {tid}", forced=True))

    def _check_home(self, f: Flying, pos: tuple[float, float]) -> None:
        """Home once (`confirm.home`): nothing left to catch and back at its home point."""
        home_point = self.scenario.vehicle(f.id).home_point
        if f.home_time is None and confirm.home(f.started, self._has_work(f), pos, home_point):
            f.home_time = self.t
            self.journal.write("home", self.t, vehicle=f.id)
            self.log(f"t={self.t:7.1f}s  {f.id} home")

    def _check_silent_targets(self) -> None:
        """A target silent for the timeout (`triggers.silent_targets`) is dropped, or flagged and set aside."""
        for tid, silent in triggers.silent_targets(self.t, self._remaining_targets(), self.last_report, self.t_start,
                                                   self.out.flagged, self.cfg.target_timeout_s):
            action = self.cfg.on_target_timeout
            self.journal.write("target_timeout", self.t, target=tid, action=action)
            if action == "drop":
                self.out.dropped[tid] = self.t
                self.pending.append(Reason(f"target {tid} silent for {silent:.1f} s: dropped", forced=True))
            else:   # out of the plan until it is heard again: a target nobody hears cannot be caught
                self.out.flagged[tid] = self.t
                self.suspended.add(tid)
                self.pending.append(Reason(f"target {tid} silent for {silent:.1f} s: flagged, "
                                           f"set aside until heard again", forced=True))

    def _remaining_targets(self) -> list[str]:
        return [t for t in self.known_targets if t not in self.out.caught and t not in self.out.dropped
                and t not in self.suspended and t not in self.passed]

    def _done(self) -> set[str]:
        """The targets no vehicle is sent at: caught, or passed and being confirmed."""
        return set(self.out.caught) | set(self.passed)

    # -- decide ------------------------------------------------------------------------------------
    def _triggers(self) -> list[Reason]:
        """The events noted since the last tick, and, once the re-plan interval has passed, what the
        world says (`triggers.replan_reasons`)."""
        reasons, self.pending = self.pending, []
        if self.t - self.last_replan_t < self.cfg.min_replan_interval_s:
            return reasons
        return reasons + triggers.replan_reasons(self.t, self.plan, self._targets_now(), self._flights(),
                                                 caught=self._done(), drift_threshold_m=self.cfg.drift_threshold_m)

    def _flights(self) -> list[triggers.Flight]:
        """Every vehicle as the triggers see it."""
        out = []
        for f in self.fly.values():
            v = self._state(f)
            out.append(triggers.Flight(
                f.id, self.scenario.vehicle(f.id).speed_mps, lost=f.lost, unusable=bool(f.unusable),
                started=f.started, pursuing=f.pursuing,
                position=None if v is None or v.east_m is None else (v.east_m, v.north_m),
                rel_alt_m=None if v is None else v.relative_alt_m,
                mission_alt_m=f.mission.altitude_m if f.mission else 0.0, route=f.route,
                aimed=() if f.mission is None else tuple((t.target_id, t.east, t.north) for t in f.mission.targets),
                upload_failed=f.upload_failed_at is not None, confirming=f.expect_seq is not None,
                flew_past=self._flew_past(f), mode=None if v is None else commands.mode_name(v),
                item=None if v is None else v.mission_seq))
        return out

    # -- plan from the present ---------------------------------------------------------------------
    async def _replan(self, reasons: list[Reason]) -> None:
        self.last_replan_t = self.t
        texts = [r.text for r in reasons]
        self.journal.write("replan", self.t, reasons=texts)
        self.out.replans.append({"t": self.t, "reasons": texts})
        self.log(f"t={self.t:7.1f}s  re-plan: {'; '.join(texts)}")
        vehicles = self._vehicles_now()
        targets = list(self._targets_now().values())
        if not vehicles or not targets:
            await self._send_home_all(vehicles)
            return
        now_scn = present_scenario(self.scenario, self.t, vehicles, targets)
        problem = problem_from_scenario(now_scn)
        first = self.plan is None
        candidate = await self._solve(problem, now_scn, wait=first)
        current = self._current_from_present(problem)
        pick = choose_plan(None if current is None else current.value, None if candidate is None else candidate.value,
                           self._adoption_margin(current.value if current is not None else 0.0, vehicles, targets))
        chosen = current if pick == "current" else candidate
        if chosen is None:
            self.log("no plan could be made; vehicles keep their missions")
            return
        self.journal.write("plan", self.t, method=chosen.extra.get("auto", chosen.method), status=chosen.status,
                           value=chosen.value, lower_bound=chosen.lower_bound,
                           kept=chosen is current and chosen is not candidate,
                           candidate=None if candidate is None else candidate.value,   # (None: late or failed)
                           routes=[{"vehicle": r.vehicle,
                                    "visits": [{"target": x.target, "time": x.time_s, "position": list(x.position)}
                                               for x in r.visits],
                                    "path": [list(p) for p in r.path]} for r in chosen.routes])
        await self._act(now_scn, chosen)
        self.plan = chosen

    def _adoption_margin(self, flying_s: float, vehicles: Sequence[VehicleNow], targets: Sequence[TargetNow]) -> float:
        """Hysteresis (`replan.adoption_margin_s`): the largest estimate sigma over the closing speed."""
        sigmas = [s for s in (self._sigma(t.id) for t in targets) if s is not None]
        slowest = min(self.scenario.vehicle(v.id).speed_mps for v in vehicles)
        fastest = max(math.hypot(t.vel_east_mps, t.vel_north_mps) for t in targets)
        return adoption_margin_s(flying_s, max(sigmas, default=0.0), slowest, min(fastest, 0.98 * slowest),
                                 floor_s=ADOPT_GAIN_S, fraction=ADOPT_GAIN_FRACTION, sigmas=catch_test.ESTIMATE_SIGMAS)

    async def _solve(self, problem, now_scn: Scenario, *, wait: bool) -> Plan | None:
        """Plan within the re-plan budget, in a worker thread so the loop keeps running; on a live clock
        a solve that overruns the budget is abandoned (None: the vehicles keep the plan they fly). The
        first plan, and every plan on a clock that waits for the loop, is waited for."""
        params = params_from_scenario(now_scn)
        # mission seconds, so less wall time with SITL --speedup; but never below MIN_BUDGET_S of wall
        # (or the budget itself, if that is smaller)
        budget = max(min(MIN_BUDGET_S, self.cfg.replan_budget_s), self.cfg.replan_budget_s / self.driver.rate)
        method = params.method
        if method == "auto" and problem.n > AUTO_EXACT_MAX:
            method = "heuristic"   # the budget is short: anytime search warm-started from the flying plan
        params = replace(params, method=method, time_limit_s=max(budget, params.time_limit_s) if wait else budget,
                         warm_start=self.plan)
        # on a clock that waits for the loop a late plan is not late in mission time: it is always taken
        # (abandoning it made a replay's result depend on how loaded the machine was)
        awaited = wait or self.driver.waits_for_loop
        work = asyncio.get_running_loop().run_in_executor(None, _solve_quietly, problem, params)
        try:
            result, took_s = await (work if awaited else within(asyncio.shield(work), budget))
        except asyncio.TimeoutError:
            took_s = math.inf
        if not awaited and took_s > budget:   # (a result that beat the event loop's timer but not the budget counts as late)
            self.log(f"t={self.t:7.1f}s  planner ran past its {self.cfg.replan_budget_s:g} s budget; keeping the flying plan")
            return None
        if isinstance(result, str):
            self.plan_error = result
            self.log(f"planner failed: {result}")
            return None
        self.plan_error = None
        return result

    def _current_from_present(self, problem) -> Plan | None:
        """The flying plan, re-timed exactly from the present (None if it no longer covers the problem)."""
        if self.plan is None:
            return None
        orders = remaining_orders(self.plan, problem.vehicle_ids, problem.target_ids)
        covered = {t for o in orders.values() for t in o}
        if covered != set(problem.target_ids):
            return None
        index = {t: j for j, t in enumerate(problem.target_ids)}
        return build_plan(problem, [[index[t] for t in orders[v]] for v in problem.vehicle_ids],
                          method="kept", lower_bound=-math.inf, solve_seconds=0.0, status="feasible")

    # -- act ---------------------------------------------------------------------------------------
    async def _act(self, now_scn: Scenario, plan: Plan) -> None:
        """Upload the missions that changed and point flying vehicles at their first new item."""
        # A flying copter restarts its leg from rest when its mission is replaced (ArduCopter SITL: re-plans
        # every few seconds kept copters crawling at 2 m/s), so an intercept that moved less than half the
        # pursuit range is left to close-in pursuit, which aims at the target itself; but never more than
        # the drift threshold, which is measured from the uploaded point: a drift that re-plans must also
        # upload, or the loop re-plans every interval for nothing. On the ground any change is uploaded.
        still = max(0.5, self.scenario.mission.capture_radius_m / 2)
        moving = max(still, min(self.cfg.pursuit_range_m / 2, self.cfg.drift_threshold_m))
        changed: dict[str, Mission] = {}
        routes: dict[str, Route] = {}
        done = self._done()
        for r in plan.routes:
            f = self.fly[r.vehicle]
            if self._starting(f):   # (its start owns it; the mission follows once it is started)
                f.passed_over = True
                continue
            if not r.visits and not f.started:
                f.route = r
                continue
            flying = None if f.mission is None else [(t.target_id, t.east, t.north) for t in f.mission.targets
                                                     if t.target_id not in done]
            if not needs_upload(flying, r, moving if f.started else still, failed=f.upload_failed_at is not None,
                                missed=f.missed or self._flew_past(f)):
                f.route = r   # (its mission is unchanged within the tolerance: `triggers.aimed` keeps its points)
                continue
            try:
                changed[r.vehicle] = build_route_mission(self._mission_scenario(now_scn, f), r)
                routes[r.vehicle] = r
            except InvalidMissionError as exc:
                self.journal.write("upload", self.t, vehicle=r.vehicle, items=0, ok=False, error=str(exc))
                self._failed(f, f"its mission cannot be made: {exc}")
        for vid in [v for v in changed if not self._heard_lately(self.fly[v])]:
            # a vehicle gone quiet would hold the whole loop for the protocol's timeouts: try it later
            del changed[vid]
            self.journal.write("upload", self.t, vehicle=vid, items=0, ok=False, error="vehicle not heard lately")
            self.fly[vid].upload_failed_at = self.t   # (silence is the link timeout's to judge, not a refusal)
        if not changed:
            return
        changed = {vid: self._laid_out_for_flight(self.fly[vid], m) for vid, m in changed.items()}
        results = await upload_all(self.gs, {self.fly[v].sysid: [mavlink_fields(it, self.fly[v].sysid) for it in m.items]
                                             for v, m in changed.items()},
                                   names={self.fly[v].sysid: v for v in changed})
        for vid, m in changed.items():
            f = self.fly[vid]
            res = results[f.sysid]
            ok = not isinstance(res, Exception)
            self.journal.write("upload", self.t, vehicle=vid, items=m.count, ok=ok, error=None if ok else str(res))
            if not ok:
                self.log(f"t={self.t:7.1f}s  upload to {vid} failed: {res}")
                if isinstance(res, MissionTimeout):   # (no answer in time: the link timeout's to judge)
                    f.upload_failed_at = self.t
                else:
                    self._failed(f, f"upload failed: {res}")
                continue
            f.upload_failed_at, f.failures, f.missed = None, 0, False
            keep = keeps_pursuit(f.pursuing, routes[vid], self._done())
            if not keep:
                f.pursuing = None   # the new mission takes over (pursuit resumes if its next target is close)
            f.mission, f.route = m, routes[vid]
            if f.route.visits:
                f.home_time = None
            f.reached_seen = len(self.gs.vehicles[f.sysid].reached) if f.sysid in self.gs.vehicles else 0
            f.mission_id = res.opaque_id
            if f.started and not keep:
                await self._point_at_first_item(f)

    def _mission_scenario(self, now_scn: Scenario, f: Flying) -> Scenario:
        """The scenario a vehicle's mission is made from: a vehicle taking off again away from its home
        (it landed somewhere with targets left) would RTL to where it re-armed, so its mission flies
        home and lands there instead."""
        v = now_scn.vehicle(f.id)
        if (now_scn.mission.finish != "rtl" or v.airborne or f.started_at is None
                or math.dist(v.start, v.home_point) <= 1e-6):
            return now_scn
        return now_scn.model_copy(update={"mission": now_scn.mission.model_copy(update={"finish": "land"})})

    def _flew_past(self, f: Flying) -> bool:
        """Not flying at its next target (`triggers.flew_past`); never while pursuing or starting."""
        v = self._state(f)
        if f.mission is None or v is None or f.pursuing is not None or not f.started or self._starting(f):
            return False
        remaining = set(self._remaining_targets())
        nxt = next((t.seq for t in f.mission.targets if t.target_id in remaining), None)
        return triggers.flew_past(nxt, commands.mode_name(v), v.mission_seq)

    def _failed(self, f: Flying, why: str) -> None:
        """One more refused upload or start (or a mission that cannot be made); after MAX_FAILURES in a
        row the plan stops counting on the vehicle, says why, and gives its targets to the others
        (issue 17). A vehicle merely not heard is left to the link timeout."""
        f.failures += 1
        f.upload_failed_at = self.t
        if f.failures >= MAX_FAILURES and f.unusable is None:
            f.unusable = f"{f.failures} failures in a row, the last: {why}"
            f.upload_failed_at = None
            self.journal.write("unusable", self.t, vehicle=f.id, reason=f.unusable)
            self.log(f"t={self.t:7.1f}s  {f.id} cannot be used: {f.unusable}; its targets go to the others")
            self.pending.append(Reason(f"{f.id} cannot be used ({why})", forced=True))

    def _laid_out_for_flight(self, f: Flying, m: Mission) -> Mission:
        """A flying PX4 flies the new mission's item at its current index at once (an RTL there brakes it
        to a stop): lay the mission out so that the item it will be pointed at is at that index."""
        v = self._state(f)
        if not f.started or v is None:
            return m
        return kept_index_layout(m, _first_item(m), v.mission_seq, self.scenario.mission.max_items)

    async def _point_at_first_item(self, f: Flying) -> None:
        """After an upload to a flying vehicle: set the current item (neither ArduPilot nor PX4 does the
        right thing alone) and leave its confirmation through MISSION_CURRENT to the following ticks."""
        m = f.mission
        assert m is not None
        await self._point_at(f, _first_item(m))

    async def _point_at(self, f: Flying, seq: int) -> None:
        """Set item `seq` current (confirmed through MISSION_CURRENT on the following ticks), in AUTO."""
        f.expect_seq, f.expect_since = seq, self.t
        await self._command(f, f"set current {seq}",
                            lambda: set_current(self.gs, f.sysid, seq, vehicle=f.id, confirm=False))
        if commands.mode_name(self.gs.vehicles[f.sysid]) != "AUTO":
            await self._command(f, "mode AUTO", lambda: commands.set_mode(self.gs, f.sysid, "AUTO", vehicle=f.id))

    async def _pursue(self) -> None:
        """Close-in pursuit (`pursuit.py`): an airborne ArduPilot or PX4 vehicle within `pursuit_range` of its
        next target is flown at it in GUIDED, one setpoint a tick, until the target is caught or gone;
        then back to its mission at the next item."""
        if self.cfg.pursuit_range_m <= 0 or self.scenario.anchor is None:
            return
        targets = self._targets_now()
        for f in self.fly.values():
            v = self._state(f)
            if f.lost or not f.started or v is None or v.east_m is None or f.route is None or f.mission is None \
                    or self._starting(f):
                continue
            caught = self._done()
            if f.pursuing is not None and (f.pursuing in caught or f.pursuing not in targets):
                await self._end_pursuit(f, caught)
                continue
            if f.pursuing is not None and self.t - f.pursuit_since > PURSUIT_GIVE_UP_S:
                self.pending.append(Reason(f"{f.id} did not catch {f.pursuing} in {PURSUIT_GIVE_UP_S:g} s of "
                                           f"pursuit", forced=True))
                await self._end_pursuit(f, caught)
                continue
            if f.pursuing is None and not await self._begin_pursuit(f, v, targets, caught):
                continue
            a = aim((v.east_m, v.north_m), self.scenario.vehicle(f.id).speed_mps, targets[f.pursuing], self.t)
            lat, lon, _ = self.scenario.anchor.to_geodetic(a.east_m, a.north_m, 0.0)
            steer(self.gs, v, to_e7(lat), to_e7(lon), f.mission.altitude_m, a.vel_north_mps, a.vel_east_mps,
                  speed_mps=self.scenario.vehicle(f.id).speed_mps, home_alt_amsl_m=self.scenario.anchor.alt)

    async def _begin_pursuit(self, f: Flying, v: VehicleState, targets: dict[str, TargetNow], caught: set[str]) -> bool:
        if v.dialect not in ("ardupilot", "px4") or not at_mission_altitude(v.relative_alt_m, f.mission.altitude_m):
            return False   # (PX4: GUIDED is its hold mode, flown on DO_REPOSITION: link/guided.steer)
        nxt = next((x.target for x in f.route.visits if x.target in targets and x.target not in caught), None)
        if nxt is None or not in_range((v.east_m, v.north_m), targets[nxt], self.t, self.cfg.pursuit_range_m):
            return False
        if not await self._command(f, f"mode GUIDED (pursue {nxt})",
                                   lambda: commands.set_mode(self.gs, f.sysid, "GUIDED", vehicle=f.id)):
            return False
        f.pursuing, f.pursuit_since, f.expect_seq = nxt, self.t, None
        self.journal.write("pursuit", self.t, vehicle=f.id, target=nxt, begin=True)
        return True

    async def _end_pursuit(self, f: Flying, caught: set[str]) -> None:
        """Back to the mission: its next uncaught target's item, or its finish."""
        self.journal.write("pursuit", self.t, vehicle=f.id, target=f.pursuing, begin=False)
        f.pursuing = None
        await self._point_at(f, f.mission.next_seq_after(caught))

    async def _confirm_current(self) -> None:
        """MISSION_CURRENT must show the new mission at (or past) its first item; else set it again."""
        for f in self.fly.values():
            if f.expect_seq is None or f.lost or self._starting(f):
                continue
            v = self.gs.vehicles.get(f.sysid)
            if v is None:
                continue
            same_mission = not f.mission_id or not v.mission_id or v.mission_id == f.mission_id
            if same_mission and v.mission_seq is not None and v.mission_seq >= f.expect_seq:
                self.journal.write("command", self.t, vehicle=f.id, command=f"confirmed current {f.expect_seq}",
                                   ok=True, error=None)
                f.expect_seq = None
            elif self.t - f.expect_since > CONFIRM_CURRENT_S and f.pursuing is None:
                await self._point_at(f, f.expect_seq)

    async def _command(self, f: Flying, what: str, fn) -> bool:
        """Run one command sequence; journalled at the mission time it ended (a start can take long)."""
        try:
            await fn()
            self.journal.write("command", self.driver.now(), vehicle=f.id, command=what, ok=True, error=None)
            return True
        except (CommandError, MissionError, StartError, ValueError) as exc:
            self.journal.write("command", self.driver.now(), vehicle=f.id, command=what, ok=False, error=str(exc))
            self.last_command_error[f.id] = str(exc)
            self.log(f"t={self.t:7.1f}s  {f.id}: {what} failed: {exc}")
            return False

    async def _start_vehicles(self, *, beside: bool = False) -> None:
        """Start every vehicle that has a mission, in parallel: wait until it can arm, GUIDED, arm,
        MISSION_START (the takeoff is the mission's first item); a refusal is journalled with the
        vehicle's reason and the start is tried again after the next plan. With `beside` on a live
        clock the starts run as tasks beside the loop: waiting for one copter to become armable (half
        a minute and more on real firmware) must not stop the others' catches, pursuit and re-plans."""
        waiting = [f for f in self.fly.values() if self._needs_start(f)]
        if beside and not self.driver.waits_for_loop:
            for f in waiting:
                f.starting = asyncio.get_running_loop().create_task(self._start_one(f))
                f.starting.add_done_callback(lambda task, f=f: self._started_beside(f, task))
            return
        await asyncio.gather(*(self._start_one(f) for f in waiting))
        if any(f.started for f in waiting):
            self._replan_if_start_was_late()

    async def _start_one(self, f: Flying) -> None:
        mcfg = self.scenario.mission
        radius = mcfg.acceptance_radius_m if mcfg.acceptance_radius_m is not None else mcfg.capture_radius_m
        # a vehicle that keeps its own waypoint radius still flies; catches are judged by closest approach
        speed = self.scenario.vehicle(f.id).speed_mps
        f.start_tried = True
        await self._command(f, f"waypoint radius {radius:g} m, speed {speed:g} m/s",
                            lambda: configure_waypoints(self.gs, f.sysid, radius_m=radius, speed_mps=speed,
                                                        vehicle=f.id))
        restart = f.started_at is not None
        f.started = await self._command(f, "mission start", lambda: start_mission(
            self.gs, f.sysid, vehicle=f.id, ready_timeout_s=self.cfg.ready_timeout_s))
        if f.started:
            f.started_at, f.was_up = self.driver.now(), False
            if restart:   # (a finished mission stays finished through an upload until its item is set)
                await self._point_at_first_item(f)
        else:
            self._failed(f, f"start refused: {self._last_error(f)}")

    def _started_beside(self, f: Flying, task: asyncio.Task) -> None:
        """A start run beside the loop has ended: plans adopted meanwhile are brought to the vehicle."""
        f.starting = None
        if task.cancelled():
            return
        exc = task.exception()
        if exc is not None:
            self.log(f"t={self.t:7.1f}s  {f.id}: start failed: {exc}")
            self._failed(f, f"start failed: {exc}")
            return
        if f.started:
            self._replan_if_start_was_late()
        if f.passed_over:
            f.passed_over = False
            self.pending.append(Reason(f"{f.id} started: its mission is brought up to date", forced=True))

    def _starting(self, f: Flying) -> bool:
        return f.starting is not None and not f.starting.done()

    def _needs_start(self, f: Flying) -> bool:
        v = self._state(f)
        armed = v is not None and v.armed
        on_ground = v is None or (v.relative_alt_m or 0.0) <= 0.5
        ready = f.mission is not None and not (f.started_at is not None and f.missed)   # (a restart: once re-uploaded)
        return not self._starting(f) and needs_start(has_mission=ready, usable=not f.lost and f.unusable is None,
                           started=f.started, armed=armed, on_ground=on_ground, has_work=self._has_work(f))

    def _last_error(self, f: Flying) -> str:
        """The vehicle's last refusal as journalled by `_command`."""
        return self.last_command_error.get(f.id, "refused")

    def _heard_lately(self, f: Flying) -> bool:
        """Any packet from the vehicle within the last HEARD_S wall seconds."""
        return self.gs.heard_since(f.sysid, time.monotonic() - HEARD_S)

    def _replan_if_start_was_late(self) -> None:
        """Starting can take long (a real copter is not armable for its first half-minute): a plan
        made before that assumed the vehicles left at once, so plan again from where they are."""
        now = self.driver.now()
        if now - self.last_replan_t > START_LATE_S:
            self.pending.append(Reason(f"vehicles started {now - self.last_replan_t:.1f} s after the plan", forced=True))

    async def _send_home_all(self, vehicles: Sequence[VehicleNow]) -> None:
        for v in vehicles:
            f = self.fly[v.id]
            if f.started and f.home_time is None and f.route is not None and f.route.visits and not self._starting(f):
                f.route = Route(f.id, (), f.route.return_time_s, ())
                await self._command(f, "RTL", lambda: commands.return_to_launch(self.gs, f.sysid, vehicle=f.id))

    def flown(self, f: Flying) -> bool:
        """Whether the run flew this vehicle: started by it, or armed (a start cut short is still a flight)."""
        v = self._state(f)
        return f.started or f.start_tried or (v is not None and v.armed)

    def _returning(self, f: Flying, since: float = -math.inf) -> str | None:
        """What the vehicle's own heartbeat (one heard after `since`, station clock) says of its way
        home: "returning" (RTL, or landing), "landed" (disarmed on the ground), or None (neither, or
        not heard)."""
        v = self._state(f)
        if v is None or v.last_heartbeat_s <= since:
            return None
        if commands.mode_name(v) in RETURN_MODES:
            return "returning"
        return "landed" if not v.armed and v.landed_state in (None, 1) and (v.relative_alt_m or 0.0) < 1.0 else None

    async def return_all(self) -> dict[str, str]:
        """Every vehicle the run flew and that is not home is sent home, all at once, lost or not
        (a link back for a moment is enough): RTL until its heartbeat confirms it, at most
        RTL_ROUNDS commands (each resent by the command protocol). Each flown vehicle's state at
        the end ("home", "returning", "landed", "rtl_unconfirmed") is kept for the summary."""
        flown = [f for f in self.fly.values() if self.flown(f)]
        todo = [f for f in flown if f.home_time is None]
        since = math.inf   # no RTL sent yet: nothing is confirmed
        for _ in range(RTL_ROUNDS):
            # (a heartbeat from before the RTL does not confirm it: it may predate a start cut short)
            todo = [f for f in todo if self._returning(f, since) is None]
            if not todo:
                break
            since = self.gs.clock()
            await asyncio.gather(*(self._command(f, "RTL", lambda f=f: commands.return_to_launch(
                self.gs, f.sysid, vehicle=f.id, retries=2)) for f in todo))
            for _tick in range(max(1, round(RTL_CONFIRM_S / self.driver.step_s))):
                if all(self._returning(f, since) for f in todo):
                    break
                await self.driver.tick()   # (stepped mocks: their clock, and heartbeats, move only when ticked)
        self.end_states = {f.id: "home" if f.home_time is not None else self._returning(f, since) or "rtl_unconfirmed"
                           for f in flown}
        for vid, state in self.end_states.items():
            if state == "rtl_unconfirmed":
                self.log(f"{vid}: RTL not confirmed after {RTL_ROUNDS} tries: it may still be flying its mission")
        return self.end_states

    async def finish(self, stopped: str) -> dict[str, Any]:
        """Every way out of a run ends here: "done", "deadline", "SIGINT", "SIGTERM" or "error: ...";
        every flown vehicle not home is sent home, then the summary is written."""
        starts = [f.starting for f in self.fly.values() if f.starting is not None]
        # (a start beside the loop is cut short: the vehicle is sent home like the rest)
        await asyncio.gather(*(cancelled(task) for task in starts))
        await self.return_all()
        return self._summary(stopped)

    # -- finish ------------------------------------------------------------------------------------
    def _finished(self) -> bool:
        if (self._remaining_targets() or self.passed) and any(not f.lost and f.unusable is None
                                                               for f in self.fly.values()):
            return False
        return all(f.lost or f.unusable or f.home_time is not None or not f.started for f in self.fly.values())

    def _journal_start(self) -> None:
        origin = self.scenario.origin
        self.journal.write(
            "start", self.t, scenario=self.scenario.name, mode=self.mode,
            origin=None if origin is None else {"lat": origin.lat, "lon": origin.lon, "alt": origin.alt},
            vehicles=[{"id": v.id, "sysid": self.fly[v.id].sysid, "home": list(v.home_point)} for v in self.scenario.vehicles],
            targets=list(self.known_targets),
            obstacles=[{"id": o.id, "polygon": [list(p) for p in o.polygon]} for o in self.scenario.obstacles],
            objective=self.scenario.objective)

    def _run_end(self) -> outcome.RunEnd:
        """The run as it stopped, for its summary's judgement (`core.outcome`)."""
        vehicles = tuple(outcome.VehicleEnd(f.id, self.flown(f), f.lost, f.unusable, f.home_time,
                                            self.end_states.get(f.id)) for f in self.fly.values())
        return outcome.RunEnd(self.t, tuple(self.known_targets), self.out.caught, self.out.evidence,
                              self.out.probability, self.out.dropped,
                              self.out.flagged, self.suspended, set(self.last_report), self.plan, vehicles,
                              {tid: weak.why() for tid, weak in self.unprovable.items()})

    def _summary(self, stopped: str = "done") -> dict[str, Any]:
        """The summary of the run, journalled and returned."""
        end = self._run_end()
        summary = {
            "scenario": self.scenario.name,
            "targets": outcome.target_rows(end),
            "expected_false_catches": outcome.expected_false(end.probability.values()),   # (caught targets' only)
            "vehicles": outcome.vehicle_rows(end),
            "stopped": stopped,
            "replans": self.out.replans,
            "rejected_reports": dict(self.estimator.rejected),
            "makespan_planned": self.out.makespan_planned,
            "makespan_realised": outcome.makespan_realised(end),
            "journal": str(self.journal.path),
        }
        self.journal.write("summary", self.t, **summary)
        return summary
