"""Plan, Route and Visit: the planner's result as plain immutable data, and its JSON form."""
from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from typing import Any


@dataclass(frozen=True)
class Visit:
    """A catch: which target, when, and where (local metres)."""

    target: str
    time_s: float
    position: tuple[float, float]


@dataclass(frozen=True)
class Route:
    """One vehicle's visiting order with exact times; `path` is every point it passes."""

    vehicle: str
    visits: tuple[Visit, ...]
    return_time_s: float
    path: tuple[tuple[float, float, float], ...]   # (east, north, time): start, corners, catches, home


@dataclass(frozen=True)
class Plan:
    """Who catches which target, in what order and when, with what is proven about it."""

    scenario: str
    objective: str
    value: float
    lower_bound: float
    status: str                      # "optimal" only when proven, else "feasible"
    method: str
    solve_seconds: float
    routes: tuple[Route, ...]
    extra: dict[str, Any] = field(default_factory=dict)   # e.g. model_value, iterations, chosen method

    def __post_init__(self) -> None:
        if self.status == "optimal" and not math.isfinite(self.value):
            raise ValueError(f"plan: status optimal with value {self.value} (only a finite value can be proven)")

    @property
    def orders(self) -> dict[str, list[str]]:
        return {r.vehicle: [v.target for v in r.visits] for r in self.routes}

    @property
    def gap(self) -> float:
        """Relative gap between value and proven lower bound."""
        if self.value == 0:
            return 0.0
        return max(0.0, (self.value - self.lower_bound) / abs(self.value))


def _num(x: float) -> float | None:
    return None if (isinstance(x, float) and not math.isfinite(x)) else x


def plan_to_dict(plan: Plan) -> dict[str, Any]:
    """The plan document (`mtsp-mav plan --json`); non-finite numbers become null."""
    doc: dict[str, Any] = {
        "scenario": plan.scenario, "objective": plan.objective, "value": _num(plan.value),
        "lower_bound": _num(plan.lower_bound), "status": plan.status, "method": plan.method,
        "solve_seconds": round(plan.solve_seconds, 6),
        "routes": [
            {"vehicle": r.vehicle, "return_time": r.return_time_s,
             "visits": [{"target": v.target, "time": v.time_s, "position": list(v.position)} for v in r.visits],
             "path": [list(p) for p in r.path]}
            for r in plan.routes
        ],
    }
    doc.update({k: (_num(v) if isinstance(v, float) else v) for k, v in plan.extra.items()})
    return doc


_CORE = {"scenario", "objective", "value", "lower_bound", "status", "method", "solve_seconds", "routes"}


def plan_from_dict(doc: dict[str, Any]) -> Plan:
    """Read a plan document back (inverse of plan_to_dict)."""
    def fin(x: Any) -> float:
        return math.nan if x is None else float(x)

    def ident(x: Any, where: str) -> str:   # ids are looked up and become file names: strings only
        if not isinstance(x, str):
            raise TypeError(f"{where} is {type(x).__name__}, not a string id")
        return x
    routes = tuple(
        Route(
            vehicle=ident(r["vehicle"], f"routes[{i}].vehicle"),
            visits=tuple(Visit(ident(v["target"], f"routes[{i}].visits[{j}].target"), float(v["time"]),
                               (float(v["position"][0]), float(v["position"][1])))
                         for j, v in enumerate(r["visits"])),
            return_time_s=float(r["return_time"]),
            path=tuple((float(p[0]), float(p[1]), float(p[2])) for p in r["path"]),
        )
        for i, r in enumerate(doc["routes"])
    )
    return Plan(doc["scenario"], doc["objective"], fin(doc["value"]), fin(doc["lower_bound"]), doc["status"],
                doc["method"], float(doc["solve_seconds"]), routes,
                {k: v for k, v in doc.items() if k not in _CORE})


def plan_to_json(plan: Plan) -> str:
    return json.dumps(plan_to_dict(plan), indent=2, allow_nan=False)
