"""Exact timing of given visiting orders: the one scorer that every planner's routes go through.

The model (the seed paper's, see mtsp_mav.core.fifo): a route is a visiting order, every target
is caught at the earliest moment after the previous catch, then the vehicle flies home. With
targets slower than the vehicles that is also the best catch (leaving a target later never
reaches the next one earlier) unless a target walks through a no-fly zone.
"""
from __future__ import annotations

import math
from typing import Any, Sequence

from .plan import Plan, Route, Visit
from .problem import Problem


def route_times(problem: Problem, k: int, order: Sequence[int]) -> tuple[list[float], float]:
    """Catch times of vehicle k's targets in `order`, and its return time."""
    x, y = (float(c) for c in problem.start[k])
    t = float(problem.start_time[k])
    times: list[float] = []
    for j in order:
        t = float(problem.catch(k, j, x, y, t))
        x, y = (float(c) for c in problem.target_at(j, t))
        times.append(t)
    return times, float(problem.go_home(k, x, y, t))


def combine(objective: str, return_times: Sequence[float]) -> float:
    """Objective value of the vehicles' return times: makespan = max, total = sum."""
    return float(max(return_times) if objective == "makespan" else sum(return_times))


def orders_value(problem: Problem, orders: Sequence[Sequence[int]]) -> float:
    """Exact objective value of one visiting order per vehicle (inf if use_all_vehicles is violated)."""
    if problem.use_all_vehicles and any(len(o) == 0 for o in orders):
        return float("inf")
    return combine(problem.objective, [route_times(problem, k, o)[1] for k, o in enumerate(orders)])


def build_plan(
    problem: Problem, orders: Sequence[Sequence[int]], *, method: str, lower_bound: float,
    solve_seconds: float, status: str | None = None, extra: dict[str, Any] | None = None, rel_gap: float = 1e-9,
) -> Plan:
    """Evaluate `orders` exactly and wrap them as a Plan; optimal only if the bound meets a finite value.

    A plan whose value is infinite or NaN (a vehicle left unused under use_all_vehicles, a target
    never caught) is never optimal, whatever status or bound the caller passes."""
    routes = []
    returns = []
    for k, order in enumerate(orders):
        times, t_home = route_times(problem, k, order)
        returns.append(t_home)
        routes.append(_route(problem, k, order, times, t_home))
    value = combine(problem.objective, returns)
    if problem.use_all_vehicles and any(len(o) == 0 for o in orders):
        value = float("inf")
    lower_bound = min(lower_bound, value)
    if not math.isfinite(value):
        status = "feasible"
    elif status is None:
        status = "optimal" if value - lower_bound <= rel_gap * max(1.0, abs(value)) else "feasible"
    return Plan(problem.name, problem.objective, value, lower_bound, status, method, solve_seconds,
                tuple(routes), dict(extra or {}))


def _route(problem: Problem, k: int, order: Sequence[int], times: list[float], t_home: float) -> Route:
    x, y = (float(c) for c in problem.start[k])
    t = float(problem.start_time[k])
    path = [(x, y, t)]
    visits = []
    for j, tc in zip(order, times):
        qx, qy = (float(c) for c in problem.target_at(j, tc))
        path.extend(problem.corners(k, (x, y), t, (qx, qy), tc))
        path.append((qx, qy, tc))
        visits.append(Visit(problem.target_ids[j], tc, (qx, qy)))
        x, y, t = qx, qy, tc
    hx, hy = (float(c) for c in problem.home[k])
    path.extend(problem.corners(k, (x, y), t, (hx, hy), t_home))
    if (hx, hy, t_home) != path[-1]:
        path.append((hx, hy, t_home))
    return Route(problem.vehicle_ids[k], tuple(visits), t_home, tuple(path))


def orders_from_plan(problem: Problem, plan: Plan) -> list[list[int]]:
    """Index form of a plan's visiting orders, in the problem's vehicle order (warm starts)."""
    index = {tid: j for j, tid in enumerate(problem.target_ids)}
    by_vehicle = {r.vehicle: [index[v.target] for v in r.visits if v.target in index] for r in plan.routes}
    return [by_vehicle.get(vid, []) for vid in problem.vehicle_ids]



