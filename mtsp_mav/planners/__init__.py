"""Planner entry point: `solve(problem, params)` picks and runs a method.

The model (a Problem) is kept apart from the solve parameters (SolveParams), as in
OR-Tools and HiGHS, so the same problem can be re-solved with other limits or methods.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

from ..plan import Plan
from ..problem import Problem
from .exact import MAX_TARGETS, solve_exact

METHODS = ("auto", "exact", "milp", "paper", "heuristic")

Progress = Callable[[str, float, float], None]   # (stage, incumbent value, proven lower bound)


class PlannerError(ValueError):
    """A method that cannot run on this problem (too large, not available): one line."""


@dataclass(frozen=True)
class SolveParams:
    """How to solve, independent of what is solved."""

    method: str = "auto"
    time_limit_s: float = 30.0
    solver: str = "highs"
    breakpoints: int = 6
    gap: float = 1e-6
    seed: int = 0
    warm_start: Plan | None = None
    progress: Progress | None = None


def params_from_scenario(scenario, **overrides) -> SolveParams:
    """Solve parameters from a scenario's `planner` section, with CLI overrides (None = keep)."""
    p = scenario.planner
    base = dict(method=p.method, time_limit_s=p.time_limit_s, solver=p.solver, breakpoints=p.breakpoints,
                gap=p.gap, seed=p.seed)
    base.update({k: v for k, v in overrides.items() if v is not None})
    return SolveParams(**base)


def choose_method(problem: Problem) -> str:
    """The method `auto` uses for this size."""
    return "exact" if problem.n <= 12 else "unavailable"


def solve(problem: Problem, params: SolveParams) -> Plan:
    """Plan with the requested method; `auto` says in plan.extra['auto'] what it chose."""
    method = params.method
    if method not in METHODS:
        raise PlannerError(f"planner.method: unknown method {method!r} (choose from {', '.join(METHODS)})")
    chosen = choose_method(problem) if method == "auto" else method
    if chosen == "exact":
        if problem.n > MAX_TARGETS:
            raise PlannerError(f"--method exact: {problem.n} targets is beyond the exact solver's limit of {MAX_TARGETS}")
        try:
            plan = solve_exact(problem)
        except ValueError as exc:
            raise PlannerError(str(exc)) from None
    else:
        raise PlannerError(f"--method {chosen if method != 'auto' else 'auto'}: not available yet for "
                           f"{problem.n} targets (only the exact solver, up to 12 targets under auto)")
    if method == "auto":
        plan = Plan(**{**plan.__dict__, "extra": {**plan.extra, "auto": chosen}})
    return plan
