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


def plan_misfit(problem: Problem, plan: Plan, tol_s: float = 1e-6) -> str | None:
    """Why `plan` is not a plan of `problem` as it is now, or None when it is: every route for a vehicle
    of the problem (one each), every target caught once, and the catch and return times the plan
    gives are those its orders take in the problem (a plan read from a file, for a scenario edited
    since: a vehicle moved or slower, a target with another velocity or added)."""
    vehicles = {vid: k for k, vid in enumerate(problem.vehicle_ids)}
    index = {tid: j for j, tid in enumerate(problem.target_ids)}
    seen_vehicles: set[str] = set()
    caught: dict[str, str] = {}
    for r in plan.routes:
        if r.vehicle not in vehicles:
            return f"route for vehicle {r.vehicle!r}, which scenario {problem.name} does not have"
        if r.vehicle in seen_vehicles:
            return f"two routes for vehicle {r.vehicle}"
        seen_vehicles.add(r.vehicle)
        for v in r.visits:
            if v.target not in index:
                return f"vehicle {r.vehicle} catches target {v.target!r}, which scenario {problem.name} does not have"
            if v.target in caught:
                return f"target {v.target} is caught twice (by {caught[v.target]} and {r.vehicle})"
            caught[v.target] = r.vehicle
    missing = [tid for tid in problem.target_ids if tid not in caught]
    if missing:
        return f"target {missing[0]} of scenario {problem.name} is caught by no route"
    orders = orders_from_plan(problem, plan)
    for r in plan.routes:
        times, t_home = route_times(problem, vehicles[r.vehicle], orders[vehicles[r.vehicle]])
        planned = [(f"catches {v.target}", v.time_s) for v in r.visits] + [("is home", r.return_time_s)]
        for (what, t_plan), t_now in zip(planned, [*times, t_home]):
            if not abs(t_now - t_plan) <= tol_s * max(1.0, abs(t_now)):
                return (f"vehicle {r.vehicle} {what} at {t_plan:.6g} s in the plan but at {t_now:.6g} s in scenario "
                        f"{problem.name} (its vehicles or targets changed since the plan was made)")
    return None
