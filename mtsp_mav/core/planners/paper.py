"""The paper-faithful mode: fixed piecewise-linear catch costs on non-uniform breakpoints, solved once.

As in Qu, Xi, Girard (sec. II.B), each time-dependent cost c_ij(t_i) is replaced by a
piecewise-linear function of the departure time on `breakpoints` non-uniform points:
dense where the curve bends (its valley), sparse where it is nearly straight, placed at
equal steps of the accumulated change of slope. The interpolant of a convex function is
convex, so it equals the maximum of its pieces and eq. 6 becomes one big-M constraint
per piece (no SOS2 needed). The linearisation overestimates between breakpoints and may
underestimate outside the window, so the model's objective (`extra['model_value']`) is no
bound; the routes it picks are timed exactly by the evaluator (`value`), and
`lower_bound` is only what is proven (a cheap direct-catch bound).

Extension point (sec. III obstacles): `build_paper_model` returns the model (PuLP problem
in `.prob`, variables in `.variables`) before it is solved, and `solve_paper(..., hook=f)`
calls `f(model)` so a caller can add its own variables and constraints first.
"""
from __future__ import annotations

import math
from typing import Callable, Sequence

import numpy as np

from ..evaluate import build_plan, orders_value
from ..plan import Plan
from ..problem import Problem
from ..stop import NO_LIMIT, StopRule
from .arcs import home_time, horizon, simple_lower_bound, tau
from .milp import ArcModel, Progress

Hook = Callable[[ArcModel], None]


def breakpoints_for(f: Callable[[np.ndarray], np.ndarray], lo: float, hi: float, count: int,
                    samples: int = 65) -> np.ndarray:
    """`count` non-uniform points on [lo, hi], at equal steps of the accumulated change of slope of f."""
    if hi <= lo or count <= 2:
        return np.array([lo, hi]) if hi > lo else np.array([lo, lo + 1.0])
    ts = np.linspace(lo, hi, samples)
    fs = f(ts)
    slope = np.diff(fs) / np.diff(ts)
    turn = np.concatenate([[0.0], np.cumsum(np.abs(np.diff(slope)))])   # at interior sample points
    mids = ts[1:-1] if len(ts) > 2 else ts
    turn = turn[: len(mids)]
    if turn[-1] <= 1e-12:
        return np.linspace(lo, hi, count)
    levels = np.linspace(0, turn[-1], count)[1:-1]
    inner = np.interp(levels, turn, mids)
    pts = np.unique(np.concatenate([[lo], inner, [hi]]))
    if len(pts) < count:   # flat stretches collapse points: top up uniformly
        pts = np.unique(np.concatenate([pts, np.linspace(lo, hi, count - len(pts) + 2)[1:-1]]))
    return pts


def _pieces(f, pts: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    vals = f(pts)
    slope = np.diff(vals) / np.diff(pts)
    return vals[:-1], slope, pts[:-1]


def build_paper_model(problem: Problem, breakpoints: int = 6, upper: float | None = None,
                      incumbent: Sequence[Sequence[int]] | None = None) -> ArcModel:
    """The paper's MILP with fixed piecewise-linear costs, not yet solved.

    `upper` sets the time window the costs are linearised on (default: 1.5 x the value of
    a quick regret-insertion plan)."""
    if upper is None:
        if incumbent is None:
            from .heuristic import heuristic_orders
            incumbent, _ = heuristic_orders(problem, NO_LIMIT, max_iterations=0)
        upper = 1.5 * orders_value(problem, incumbent)
    hz = horizon(problem, upper)
    model = ArcModel(problem, hz, "mtsp_paper")
    n = problem.n
    for c, ks in enumerate(model.classes):
        k = ks[0]
        for i in range(n):
            lo, hi = float(hz.lo[i]), float(hz.hi[i])
            for j in range(n):
                if i == j:
                    continue
                f = lambda t, i=i, j=j: tau(problem, k, i, j, t)   # noqa: E731
                val, slope, at = _pieces(f, breakpoints_for(f, lo, hi, breakpoints))
                model.add_arc_lines(c, i, j, val, slope, at)
            g = lambda t, i=i: home_time(problem, k, i, t)   # noqa: E731
            val, slope, at = _pieces(g, breakpoints_for(g, lo, hi, breakpoints))
            model.add_home_lines(c, i, val, slope, at)
    return model


def solve_paper(problem: Problem, stop: StopRule, *, solver: str = "highs", breakpoints: int = 6,
                hook: Hook | None = None, progress: Progress | None = None, seed: int = 0) -> Plan:
    """Solve the paper's linearised MILP once, until `stop` says stop, and time its routes exactly."""
    if problem.use_all_vehicles and problem.n < problem.k:
        raise ValueError(f"planner.use_all_vehicles: {problem.k} vehicles cannot all be used with "
                         f"{problem.n} targets")
    from .heuristic import heuristic_orders
    fallback, _ = heuristic_orders(problem, stop.sub(1.0), seed=seed, max_iterations=0)
    lb = simple_lower_bound(problem)
    if problem.n == 0:
        return build_plan(problem, fallback, method="paper", lower_bound=lb, solve_seconds=stop.elapsed_s())
    model = build_paper_model(problem, breakpoints, incumbent=fallback)
    if hook is not None:
        hook(model)
    orders, model_value, note, subtours = None, math.nan, "", 0
    while stop.remaining_s() > 0.05:
        res = model.solve(solver, stop.remaining_s(), gap_rel=1e-6)
        if res.orders is None:
            note = f"solver: {res.status}"
            break
        if res.cycles:   # eq. 7, added lazily for the subloops the solution has
            subtours += len(res.cycles)
            for cyc in res.cycles:
                model.add_subtour_cut(cyc)
            continue
        orders, model_value = res.orders, res.objective
        if res.status != "optimal":
            note = "time limit"
        break
    extra = {"model_value": model_value, "breakpoints": breakpoints, "solver": solver, "subtour_cuts": subtours}
    if orders is None:
        orders = fallback
        extra["fallback"] = "regret insertion (the MILP returned no routes" + (f": {note})" if note else ")")
    elif note:
        extra["stopped"] = note
    if progress:
        progress("paper", orders_value(problem, orders), lb)
    return build_plan(problem, orders, method="paper", lower_bound=lb, solve_seconds=stop.elapsed_s(),
                      extra=extra)
