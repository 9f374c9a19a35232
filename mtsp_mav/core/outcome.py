"""Pure end-of-run judgement: what a run came to, as its summary reports it.

The supervisor describes the run as it stopped (`RunEnd`: the targets caught, dropped, flagged or set
aside, the flying plan, each vehicle's end as `VehicleEnd`); these functions say why each target not
caught was not, in what state each vehicle ended, and the realised makespan. No clocks: the time the
run stopped is an argument.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import AbstractSet, Any, Iterable, Mapping

from .plan import Plan


@dataclass(frozen=True)
class VehicleEnd:
    """One vehicle at the end of a run."""

    id: str
    flown: bool                       # the run flew it: started, or armed (a start cut short is still a flight)
    lost: bool = False
    unusable: str | None = None       # why the plan stopped counting on it
    home_time: float | None = None
    returned: str | None = None       # its state after being sent home ("returning", "landed", ...), if it was


@dataclass(frozen=True)
class RunEnd:
    """A run as it stopped, at `t_s`: every target known (in the order first known) and what became of it."""

    t_s: float
    targets: tuple[str, ...]
    caught: Mapping[str, tuple[str, float]]   # target -> (vehicle, mission time)
    evidence: Mapping[str, str]               # target -> "report" | "prediction"
    probability: Mapping[str, float]          # target -> how likely the catch's evidence puts its pass within the radius
    dropped: Mapping[str, float]
    flagged: Mapping[str, float]
    suspended: AbstractSet[str]               # flagged for silence, set aside until heard again
    heard: AbstractSet[str]                   # targets with an accepted report
    plan: Plan | None
    vehicles: tuple[VehicleEnd, ...]
    unprovable: Mapping[str, str] = field(default_factory=dict)   # target -> why its reports cannot confirm one


def planned_for(plan: Plan | None, tid: str) -> str | None:
    """The vehicle the plan sends after `tid` (None: no plan, or none does)."""
    return next((r.vehicle for r in (plan.routes if plan else ()) if any(x.target == tid for x in r.visits)), None)


def why_not_caught(end: RunEnd, tid: str) -> str:
    """One phrase for the summary: why the run ended with this target not caught."""
    if tid in end.flagged and tid in end.dropped:
        return "dropped: every report rejected"
    if tid in end.dropped or tid in end.suspended:
        what = "dropped" if tid in end.dropped else "flagged"
        return f"{what}: silent" if tid in end.heard else f"{what}: never heard"
    owner = planned_for(end.plan, tid)
    f = next((v for v in end.vehicles if v.id == owner), None)
    if f is not None and f.unusable:
        return f"its vehicle {f.id} cannot be used: {f.unusable}"
    if f is not None and f.lost:
        return f"link to its vehicle {f.id} lost"
    if not any(not g.lost and g.unusable is None for g in end.vehicles):
        return "no usable vehicle left"
    if tid in end.unprovable:
        return end.unprovable[tid]
    return f"not caught when the run stopped at {end.t_s:.0f} s" + (f" (planned for {owner})" if owner else "")


def end_state(v: VehicleEnd) -> str:
    """How a vehicle ended: "home", its state once sent home, else "flying" or "not flown"."""
    if v.home_time is not None:
        return "home"
    if v.returned is not None:
        return v.returned
    return "flying" if v.flown else "not flown"


def target_rows(end: RunEnd) -> list[dict[str, Any]]:
    """The summary's row of each target: who caught it when, on what evidence and how surely, or why not."""
    return [{"id": t, "caught_by": end.caught[t][0] if t in end.caught else None,
             "time": end.caught[t][1] if t in end.caught else None,
             **({"evidence": end.evidence[t]} if t in end.evidence else {"why": why_not_caught(end, t)}),
             **({"probability": end.probability[t]} if t in end.probability else {}),
             **({"dropped_at": end.dropped[t]} if t in end.dropped else {}),
             **({"flagged_at": end.flagged[t]} if t in end.flagged else {})}
            for t in end.targets]


def vehicle_rows(end: RunEnd) -> list[dict[str, Any]]:
    """The summary's row of each vehicle: when home, lost, flown, its end state, and why unusable."""
    return [{"id": v.id, "home_time": v.home_time, "lost": v.lost, "flown": v.flown, "state": end_state(v),
             **({"unusable": v.unusable} if v.unusable else {})}
            for v in end.vehicles]


def expected_false(probabilities: Iterable[float]) -> float:
    """How many of a run's catches its own evidence expects to be false: the sum of 1 - p (a catch
    claimed at 0.9 is a pass outside the radius one time in ten, if the evidence's model is right)."""
    return sum(1.0 - p for p in probabilities)


def makespan_realised(end: RunEnd) -> float | None:
    """The last vehicle home (None: none came home)."""
    return max((v.home_time for v in end.vehicles if v.home_time is not None), default=None)
