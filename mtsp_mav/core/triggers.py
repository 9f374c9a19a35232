"""Pure re-plan triggers: why the loop plans again, said as `Reason`s.

The supervisor describes each vehicle as the triggers need it (`Flight`) and the targets still to
catch at their estimates (`TargetNow`); these functions say which intercepts drifted, which catches
are overdue, which vehicle runs late or is not flying at its next target, which upload is to be
retried, and which target has been silent too long. The supervisor journals the reasons and
re-plans. No clocks: every time is an argument.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Container, Mapping, Sequence

from .plan import Plan, Route
from .replan import TargetNow, at_mission_altitude, drifted

OVERDUE_S = 2.0           # a planned catch this far in the past without a catch calls for a new plan
LATE_S = 0.5              # a vehicle this far off its planned time is late (else it is the target that drifted)
RETURN_MODES = frozenset({"RTL", "LAND"})   # the modes of a vehicle on its way home


@dataclass(frozen=True)
class Reason:
    """Why a re-plan happens; `forced` events (the problem itself changed) adopt the new plan even if
    the flying one, re-timed, looks as good: it no longer describes the world."""

    text: str
    forced: bool = False


@dataclass(frozen=True)
class Flight:
    """One vehicle as the triggers see it: what the supervisor tracks of it and what its telemetry says."""

    id: str
    speed_mps: float
    lost: bool = False
    unusable: bool = False              # the plan no longer counts on it
    started: bool = False
    pursuing: str | None = None         # the target it is flown at on guidance
    position: tuple[float, float] | None = None   # None: no fix yet
    rel_alt_m: float | None = None
    mission_alt_m: float = 0.0          # its mission's altitude (0 without a mission)
    route: Route | None = None          # the route it flies, as the plan has it
    aimed: tuple[tuple[str, float, float], ...] = ()   # (target, east, north) of its uploaded intercepts
    upload_failed: bool = False
    confirming: bool = False            # a current item set, not yet confirmed by MISSION_CURRENT
    flew_past: bool = False             # not flying at its next target (`flew_past`)
    mode: str | None = None
    item: int | None = None             # its current mission item

    @property
    def usable(self) -> bool:
        return not self.lost and not self.unusable


def flew_past(next_seq: int | None, mode: str | None, item: int | None) -> bool:
    """Not flying at its next target (the item `next_seq` intercepts): its current item is past that
    intercept (it flew by, or was set further on), or it is returning or landing with targets left."""
    if next_seq is None:
        return False
    if mode in RETURN_MODES:
        return True
    return item is not None and item > next_seq + 1   # (+1: its run-out, flown while the catch may come)


def aimed(flights: Sequence[Flight]) -> dict[str, tuple[float, float]]:
    """Target -> the intercept point its vehicle really flies at: as uploaded and acknowledged."""
    return {tid: (e, n) for f in flights if not f.lost for tid, e, n in f.aimed}


def late(f: Flight, t_s: float, targets: Mapping[str, TargetNow], caught: Container[str],
         threshold_m: float) -> Reason | None:
    """A started vehicle at mission altitude, not in pursuit, whose arrival at its next intercept point
    (flying its route from where it is at full speed) would miss the target by more than the threshold,
    and is more than LATE_S off the planned time (else it is the target that drifted)."""
    if f.lost or f.route is None or f.position is None or not f.started or f.pursuing:
        return None
    if not at_mission_altitude(f.rel_alt_m, f.mission_alt_m):
        return None   # still climbing: its horizontal flight has not begun
    nxt = next((x for x in f.route.visits if x.target not in caught and x.time_s >= t_s), None)
    if nxt is None or nxt.target not in targets:
        return None
    dist, here = 0.0, f.position
    for p in f.route.path:
        if t_s <= p[2] <= nxt.time_s:
            dist += math.dist(here, p[:2])
            here = p[:2]
    eta = t_s + dist / f.speed_mps
    e, n = targets[nxt.target].at(eta)
    miss = math.hypot(e - nxt.position[0], n - nxt.position[1])
    if miss > threshold_m and abs(eta - nxt.time_s) > LATE_S:
        return Reason(f"{f.id} would reach {nxt.target}'s intercept {eta - nxt.time_s:+.1f} s off plan ({miss:.1f} m)")
    return None


def replan_reasons(t_s: float, plan: Plan | None, targets: Mapping[str, TargetNow], flights: Sequence[Flight], *,
                   caught: Container[str], drift_threshold_m: float) -> list[Reason]:
    """The reasons to re-plan at `t_s`, once the re-plan interval has passed: no plan yet; an intercept
    drifted from the point its vehicle flies at (not one pursued: pursuit follows the target wherever
    it goes); a planned catch overdue by OVERDUE_S; a vehicle running late (`late`); a vehicle not
    flying at its next target; a failed upload to retry."""
    reasons = []
    if plan is None:
        reasons.append(Reason("no plan yet", forced=True))
    else:
        pursued = {f.pursuing for f in flights if f.pursuing is not None}
        for tid, d in drifted(plan, targets, drift_threshold_m, t_s, aimed(flights)):
            if tid not in pursued:
                reasons.append(Reason(f"intercept of {tid} drifted {d:.1f} m"))
        by_id = {f.id: f for f in flights}
        for r in plan.routes:
            for x in r.visits:
                if x.target in targets and x.target not in pursued and x.time_s < t_s - OVERDUE_S \
                        and by_id[r.vehicle].usable:
                    reasons.append(Reason(f"{x.target} not caught at its planned {x.time_s:.1f} s"))
        reasons += [why for f in flights if (why := late(f, t_s, targets, caught, drift_threshold_m)) is not None]
    for f in flights:
        if f.usable and not f.confirming and f.flew_past:
            reasons.append(Reason(f"{f.id} is not flying at its next target (mode {f.mode}, item {f.item})"))
    if any(f.upload_failed and f.usable for f in flights):
        reasons.append(Reason("retry failed upload", forced=True))
    return reasons


def silent_targets(t_s: float, remaining: Sequence[str], last_heard: Mapping[str, float], counting_from: float,
                   flagged: Container[str], timeout_s: float) -> list[tuple[str, float]]:
    """The targets silent for longer than the timeout, with how long (seconds); one never heard counts
    from `counting_from`, when the vehicles started (issue 17: silent from t = 0, all were "caught"
    against their predicted positions). A target already flagged is not judged again."""
    out = []
    for tid in remaining:
        if tid in flagged:
            continue
        silent = t_s - last_heard.get(tid, counting_from)
        if silent > timeout_s:
            out.append((tid, silent))
    return out
