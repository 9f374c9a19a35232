"""The planners' entry point for the shell: `core.planners.solve` on the wall clock.

The core reads no clock, so whoever calls it makes the stop rule; this is that caller for
everyone who only gives a time limit (the CLI, the supervisor, scripts)."""
from __future__ import annotations

from dataclasses import replace

from ..core.plan import Plan
from ..core.planners import SolveParams
from ..core.planners import solve as solve_with_rule
from ..core.problem import Problem
from .stop_rules import MaxRuntime


def solve(problem: Problem, params: SolveParams) -> Plan:
    """Plan as `core.planners.solve` does, under `params.stop`, or else a MaxRuntime of
    `params.time_limit_s` on the wall clock, started now."""
    if params.stop is None:
        params = replace(params, stop=MaxRuntime(params.time_limit_s))
    return solve_with_rule(problem, params)
