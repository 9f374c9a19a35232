"""Pure catch confirmation: which passes over a tick's fixes are catches, which reports confirm one,
which passes release a pursuit before they are confirmed (and which of those stayed unconfirmed),
which intercept points reached were misses, and which vehicle is home.

The supervisor gathers the state (the vehicles' position fixes, the targets' estimates as `TargetNow`
with their sigmas, the targets' recent reports) and applies what these functions return (journal
records, the outcome, re-plan reasons). The tests of a single pass and its probability are
`catch.py`; this module decides which passes to put to them and on what evidence. No clocks: every
time is an argument.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import AbstractSet, Container, Mapping, Sequence

from . import catch as catch_test
from .catch import CatchRule, Fix, Sighting
from .replan import TargetNow, closest_approach
from .target_report import TargetReport

MISS_GRACE_S = 1.0        # after reaching an intercept point, how long a catch may still come
HOME_RADIUS_M = 3.0       # a vehicle with nothing left to catch this close to its home point is home
PASS_CONFIRM_S = 2.0      # a pass that released a pursuit and is not confirmed this long after is a miss
FULL_WINDOW = 0.75        # reports spanning this much of a fit window judge whether a target's catch is provable


@dataclass(frozen=True)
class Catch:
    """A pass judged a catch (or the confirmation of one): which target, by which vehicle, how far from
    the evidence (metres), when (mission seconds, the time of the pass), and how likely it is, on that
    evidence, that the vehicle came within the capture radius (at least the rule's probability)."""

    target: str
    vehicle: str
    distance_m: float
    t_s: float
    probability: float


@dataclass(frozen=True)
class Evidence:
    """What a tick's passes are judged against: every target still to catch at its estimate, the
    estimate's per-axis sigma (None: never heard, prior only), each target's recent reports, and
    the catch rule."""

    targets: Mapping[str, TargetNow]
    sigmas: Mapping[str, float | None]
    sightings: Mapping[str, Sequence[Sighting]]
    rule: CatchRule


@dataclass(frozen=True)
class Flown:
    """A started vehicle still heard, whose flown path may confirm a catch: its fixes up to the last
    one swept."""

    id: str
    speed_mps: float
    fixes: tuple[Fix, ...]


@dataclass(frozen=True)
class Reached:
    """The intercept points a vehicle reached and whose catch may still come (target -> when reached),
    and the targets it missed: reached MISS_GRACE_S ago or more with no catch."""

    waiting: Mapping[str, float]
    missed: tuple[str, ...]


def new_fixes(track: Sequence[Fix], last_swept_s: float | None) -> list[Fix]:
    """The fixes after the last one swept (all of them: a tick held up by an upload still judges every
    pass); with none swept yet (the start, or after a silence) only the latest."""
    if last_swept_s is None:
        return list(track)[-1:]
    return [fx for fx in track if fx[0] > last_swept_s]


def sweep_start(last: Fix | None, fix: Fix, step_s: float) -> Fix:
    """Where the sweep to `fix` begins: the previous fix, but a straight line is drawn only over a short
    gap (a vehicle unseen for longer than MAX_SWEEP_S may have flown around a target); without one, the
    fix itself a step earlier."""
    if last is not None and fix[0] - last[0] <= catch_test.MAX_SWEEP_S:
        return last
    return (fix[0] - step_s, fix[1], fix[2])


def reports_judge(sightings: Sequence[Sighting], t_s: float) -> bool:
    """Whether the target's reports around t_s are enough for a fit, which then judges the pass
    (`by_reports`) instead of the estimate: a fit measures its own scatter, and a filter lagging a
    manoeuvre does not know its bias (stress seed 8: a pass 2.65 m from the estimate within 3 m,
    really 4.19 m from the target)."""
    return len(catch_test.fit_window(sightings, t_s)) >= catch_test.MIN_FIT_REPORTS


def swept_catches(vehicle: str, prev: Fix, fix: Fix, speed_mps: float, evidence: Evidence,
                  caught: Container[str]) -> list[Catch]:
    """The catches on prediction of one sweep from `prev` to `fix`: each target not yet caught whose
    estimate the chord passed close enough (`catch.caught`, the sweep allowed for), unless its reports
    are enough to judge the pass by a fit."""
    p0, p1 = (prev[1], prev[2]), (fix[1], fix[2])
    sweep = catch_test.sweep_allowance(p0, p1, fix[0] - prev[0], speed_mps)
    out = []
    for tid, est in evidence.targets.items():
        if tid in caught:
            continue
        sigma = evidence.sigmas.get(tid)
        d = closest_approach(p0, p1, est.at(prev[0]), est.at(fix[0]))
        judged = catch_test.Pass(d, sweep, sigma if sigma is not None else math.inf)
        if not reports_judge(evidence.sightings.get(tid, ()), fix[0]) and catch_test.caught(judged, evidence.rule):
            out.append(Catch(tid, vehicle, d, fix[0], catch_test.pass_probability(judged, evidence.rule.radius_m)))
    return out


def sweep(vehicle: str, last: Fix | None, fixes: Sequence[Fix], *, started: bool, step_s: float, speed_mps: float,
          evidence: Evidence, caught: AbstractSet[str]) -> tuple[Fix | None, list[Catch]]:
    """Sweep a vehicle's new fixes one after the other: the last fix swept, and the catches on
    prediction made over them in order (a target caught on one sweep is not caught again on the next).
    A vehicle not started keeps its fixes but catches nothing."""
    done = set(caught)
    out: list[Catch] = []
    for fix in fixes:
        prev, last = sweep_start(last, fix, step_s), fix
        if not started:
            continue
        for c in swept_catches(vehicle, prev, fix, speed_mps, evidence, done):
            done.add(c.target)
            out.append(c)
    return last, out


def fit_ends(times_s: Sequence[float]) -> list[float]:
    """The ends of the fit windows that cover a tick's report times (one per FIT_WINDOW_S / 2: a tick
    held up brings many seconds of them)."""
    ends: list[float] = []
    begun = -math.inf
    for t in sorted(times_s):
        if t - begun >= catch_test.FIT_WINDOW_S / 2:
            begun = t
            ends.append(t)
        else:
            ends[-1] = t
    return ends


def _since(fixes: Sequence[Fix], since_s: float) -> list[Fix]:
    return [fx for fx in fixes if since_s <= fx[0]]


def by_fit(tid: str, end_s: float, sightings: Sequence[Sighting], flown: Sequence[Flown],
           rule: CatchRule, judge_after_s: float = catch_test.JUDGE_AFTER_S) -> Catch | None:
    """The first vehicle whose path the target's reports in the fit window ending at `end_s`, fitted
    with a line (`catch.fit_reports`, its scatter measured), put within the rule's radius with at
    least its probability, over a pass with `judge_after_s` of those reports after it; None without
    enough reports for a fit, or with no such pass."""
    fit = catch_test.fit_reports(catch_test.fit_window(sightings, end_s))
    if fit is None:
        return None
    since = fit.t_first_s - catch_test.MAX_SWEEP_S
    for f in flown:
        near = catch_test.fit_near_path(_since(f.fixes, since), fit, f.speed_mps, rule.radius_m, judge_after_s)
        if near is not None and near.probability >= rule.probability:
            return Catch(tid, f.id, near.distance_m, near.t_s, near.probability)
    return None


def by_report(r: TargetReport, vel_en: tuple[float, float], noise_m: float, flown: Sequence[Flown],
              rule: CatchRule) -> Catch | None:
    """The first vehicle whose path passed within the radius of one report, carried along the
    estimated velocity, with the report's own noise as sigma (`catch.report_near_path`)."""
    since = r.t_s - catch_test.REPORT_WINDOW_S - catch_test.MAX_SWEEP_S
    for f in flown:
        near = catch_test.report_near_path(_since(f.fixes, since), r.t_s, (r.east_m, r.north_m), vel_en, f.speed_mps)
        if near is None:
            continue
        probability = catch_test.pass_probability(catch_test.Pass(near[0], 0.0, noise_m), rule.radius_m)
        if probability >= rule.probability:
            return Catch(r.target, f.id, max(0.0, near[0]), near[1], probability)
    return None


def by_reports(fresh: Sequence[TargetReport], flown: Sequence[Flown], *, sightings: Mapping[str, Sequence[Sighting]],
               caught_by: Mapping[str, str], settled: Container[str], velocity: Mapping[str, tuple[float, float]],
               noise_m: Mapping[str, float], rule: CatchRule) -> list[Catch]:
    """The catches a tick's reports confirm, one at most per target, in the order the targets were
    first reported: reports near a started vehicle's flown path make a catch confirmed by a report, or
    one made on prediction so (then only the vehicle that made it can confirm it). The recent reports
    fitted with a line judge first; failing that, each report alone with its source's noise. A target
    `settled` (dropped, or already confirmed by a report) is passed over; a target without an estimate
    velocity is taken as still."""
    out = []
    for tid in dict.fromkeys(r.target for r in fresh):
        if tid in settled:
            continue
        reports = [r for r in fresh if r.target == tid]
        by = caught_by.get(tid)
        may = [f for f in flown if by is None or f.id == by]
        found = next((c for end in fit_ends([r.t_s for r in reports])
                      if (c := by_fit(tid, end, sightings.get(tid, ()), may, rule)) is not None), None)
        if found is None:
            vel = velocity.get(tid, (0.0, 0.0))
            found = next((c for r in reports
                          if (c := by_report(r, vel, noise_m[r.source], may, rule)) is not None), None)
        if found is not None:
            out.append(found)
    return out


def pursuit_passes(fresh: Sequence[TargetReport], flown: Sequence[Flown], pursuing: Mapping[str, str], *,
                   sightings: Mapping[str, Sequence[Sighting]], rule: CatchRule) -> list[Catch]:
    """The passes that end a close-in pursuit before they are confirmed: a pursuing vehicle (`pursuing`:
    vehicle -> target) whose path this tick's reports of its target, fitted with a line, put within
    the rule's radius with at least its probability, the pass judged on the reports up to it (no
    reports after it yet). Such a pass releases the vehicle to its next target; it is a catch only
    once `by_reports` confirms it with JUDGE_AFTER_S of reports after it (a turn made at the pass
    shows in them)."""
    out = []
    for f in flown:
        tid = pursuing.get(f.id)
        times = [] if tid is None else [r.t_s for r in fresh if r.target == tid]
        if not times:
            continue
        found = next((c for end in fit_ends(times)
                      if (c := by_fit(tid, end, sightings.get(tid, ()), [f], rule, 0.0)) is not None), None)
        if found is not None:
            out.append(found)
    return out


@dataclass(frozen=True)
class Unprovable:
    """A target whose latest reports scatter so much (`scatter_m` per axis, measured by a fit) that
    no pass within the radius could be confirmed with the rule's probability: at best
    `best_probability`."""

    scatter_m: float
    best_probability: float
    rule: CatchRule

    def why(self) -> str:
        """The phrase for the summary and the log: what stops the catch, and what would allow it."""
        return (f"its latest reports scatter {self.scatter_m:.1f} m per axis: no pass within "
                f"{self.rule.radius_m:g} m could be confirmed on them at P {self.rule.probability:g} (at best "
                f"{self.best_probability:.2f}); a larger mission.capture_radius or a lower "
                f"mission.confirm_probability would allow it")


def unprovable(sightings: Mapping[str, Sequence[Sighting]], targets: Sequence[str], rule: CatchRule
               ) -> dict[str, Unprovable | None]:
    """For each of `targets` whose reports fill the fit window ending at its latest report (they span
    at least FULL_WINDOW of it): an `Unprovable` when even a pass right through the fitted line
    could not reach the rule's probability (`catch.best_probability`), else None. Targets with
    fewer reports are left out: a fit of a few reports is vague whatever their noise."""
    out: dict[str, Unprovable | None] = {}
    for tid in targets:
        rows = sightings.get(tid, ())
        if not rows:
            continue
        end = rows[-1][0]
        fit = catch_test.fit_reports(catch_test.fit_window(rows, end))
        if fit is None or fit.t_last_s - fit.t_first_s < FULL_WINDOW * catch_test.FIT_WINDOW_S:
            continue
        best = catch_test.best_probability(fit, rule.radius_m)
        out[tid] = Unprovable(fit.resid_sigma_m, best, rule) if best < rule.probability else None
    return out


def unconfirmed(passed: Mapping[str, tuple[str, float]], t_s: float) -> list[str]:
    """The passes (target -> (vehicle, mission time it released the pursuit)) still not confirmed
    PASS_CONFIRM_S later. At 2 Hz the report that completes JUDGE_AFTER_S after the pass comes
    0.5-1 s after it; the rest is slack for a report lost on the way."""
    return [tid for tid, (_vid, at) in passed.items() if t_s - at >= PASS_CONFIRM_S]


def misses(waiting: Mapping[str, float], reached: Sequence[str], t_s: float, *, caught: Container[str],
           targets: Container[str], pursuing: str | None) -> Reached:
    """An intercept point reached with no catch MISS_GRACE_S later is a miss (the target goes back into
    the plan). `reached`: the targets of the intercept items newly reached at `t_s`. A target caught,
    gone, or being pursued is no longer waited for."""
    now = dict(waiting)
    for tid in reached:
        if tid not in caught and tid in targets:
            now[tid] = t_s
    keep: dict[str, float] = {}
    missed = []
    for tid, at in now.items():
        if tid in caught or tid not in targets or tid == pursuing:
            continue
        if t_s - at >= MISS_GRACE_S:   # it passed the point and the target was not there
            missed.append(tid)
        else:
            keep[tid] = at
    return Reached(keep, tuple(missed))


def home(started: bool, has_work: bool, position: tuple[float, float], home_point: Sequence[float]) -> bool:
    """Home: started, nothing left to catch on its route, and back within HOME_RADIUS_M of its home point."""
    return started and not has_work and math.dist(position, home_point) <= HOME_RADIUS_M
