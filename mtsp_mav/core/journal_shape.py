"""The shape of the journal records that `report` reads, checked before anything uses them.

A journal is JSON lines, and valid JSON of the wrong shape (`{"event": "catch", "t": 1}`, a
summary value of 1e309) used to reach the report as KeyError, TypeError or an inf that
`--json` cannot print. Each event kind the report reads has a model of the fields it uses
(other fields are allowed: the journal carries more than the report needs), every number in
every record must be finite, and ids are strings. The first problem is one line naming the
record, the event and the field.
"""
from __future__ import annotations

import math
from typing import Annotated, Any

from pydantic import BaseModel, ConfigDict, Field, Strict, ValidationError

from .errors import InputError
from .scenario import describe_error

Num = Annotated[float, Strict(), Field(allow_inf_nan=False)]
Probability = Annotated[float, Strict(), Field(allow_inf_nan=False, ge=0.0, le=1.0)]
Id = Annotated[str, Strict()]
Pair = Annotated[list[Num], Field(min_length=2)]
Point = Annotated[list[Num], Field(min_length=2, max_length=2)]   # a vertex, drawn as east, north
PathPoint = Annotated[list[Num], Field(min_length=3)]


class _Open(BaseModel):
    """Fields beyond those the report uses are allowed: the journal carries more."""

    model_config = ConfigDict(extra="allow")


class _Record(_Open):
    vehicle: Id | None = None


class _Targeted(_Record):
    target: Id


class _Position(_Open):
    east: Num | None = None
    north: Num | None = None


class _StartVehicle(_Open):
    id: Id
    home: Pair | None = None


class _Obstacle(_Open):
    id: Id
    polygon: Annotated[list[Point], Field(min_length=1)]


class Start(_Record):
    scenario: Id | None = None
    vehicles: list[_StartVehicle] | None = None
    targets: list[Id] | None = None
    obstacles: list[_Obstacle] | None = None


class Report(_Targeted, _Position):
    pass


class VehicleAt(_Position, _Record):
    vehicle: Id


class Catch(_Position):   # (not a _Targeted: its vehicle is required, and named after target and t)
    target: Id
    t: Num
    vehicle: Id
    probability: Probability | None = None


class CatchConfirmed(_Targeted):
    probability: Probability | None = None


class Home(_Record):
    vehicle: Id
    t: Num


class LinkLost(_Record):
    vehicle: Id


class _Route(_Open):
    vehicle: Id
    path: list[PathPoint] | None = None


class PlanEvent(_Record):
    routes: list[_Route] | None = None
    value: Num | None = None


class Replan(_Record):
    t: Num
    reasons: list[Id] | None = None


class _SummaryTarget(_Open):
    id: Id
    caught_by: Id | None = None
    time: Num | None = None
    probability: Probability | None = None


class _SummaryVehicle(_Open):
    id: Id
    home_time: Num | None = None
    lost: bool = False


class _SummaryReplan(_Open):
    t: Num | None = None
    reasons: list[Id] | None = None


class Summary(_Record):
    scenario: Id | None = None
    targets: list[_SummaryTarget]
    vehicles: list[_SummaryVehicle]
    replans: list[_SummaryReplan] | None = None
    makespan_planned: Num | None = None
    makespan_realised: Num | None = None
    expected_false_catches: Num | None = None


MODELS: dict[str, type[BaseModel]] = {
    "start": Start, "report": Report, "estimate": _Targeted, "miss": _Targeted, "target_timeout": _Targeted,
    "vehicle": VehicleAt, "catch": Catch, "catch_confirmed": CatchConfirmed, "home": Home, "link_lost": LinkLost,
    "link_back": LinkLost, "plan": PlanEvent, "replan": Replan, "summary": Summary,
}


def record_problem(record: dict[str, Any]) -> str | None:
    """What is wrong with one record for the report (field and problem), or None."""
    bad = _non_finite(record)
    if bad is not None:
        return f"{bad}: not a finite number (out of range or NaN)"
    model = MODELS.get(record["event"], _Record)
    try:
        model.model_validate(record)
    except ValidationError as exc:
        return describe_error(exc.errors()[0])
    return None


def _non_finite(doc: Any, where: str = "") -> str | None:
    """The path of the first float that is inf or NaN (json reads 1e309 as inf), or None."""
    stack: list[tuple[Any, str]] = [(doc, where)]
    while stack:
        node, at = stack.pop()
        if isinstance(node, float) and not math.isfinite(node):
            return at or "value"
        if isinstance(node, dict):
            stack.extend((v, f"{at}.{k}" if at else str(k)) for k, v in node.items())
        elif isinstance(node, list):
            stack.extend((v, f"{at}[{i}]") for i, v in enumerate(node))
    return None


class RecordShapeError(InputError, ValueError):
    """A journal record without the shape the report reads: one line naming the record and the field."""


def check_records(records: list[dict[str, Any]], source: str) -> list[dict[str, Any]]:
    """`records` themselves when each has the shape the report reads; else RecordShapeError in one line."""
    for number, record in enumerate(records, start=1):
        problem = record_problem(record)
        if problem is not None:
            raise RecordShapeError(f"{source}: record {number} ({record['event']}): {problem}")
    return records
