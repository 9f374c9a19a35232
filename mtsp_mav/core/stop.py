"""Stop rules: how long a planner may go on, asked between steps of its work.

The core reads no clock. A planner is handed a `StopRule` and asks it how many seconds are
left; the shell makes the rule (`adapters.stop_rules.MaxRuntime`, on the wall clock, of
`SolveParams.time_limit_s`), as PyVRP passes a stopping criterion into `solve`. A rule on a
clock that steps at every read stops a planner at the same point on any machine.
"""
from __future__ import annotations

import math
from typing import Protocol


class StopRule(Protocol):
    """A budget of seconds a solve spends: what is left, what has gone, and budgets for parts of it."""

    limit_s: float   # the budget it was set to (math.inf: none); warm starts take shares of it

    def remaining_s(self) -> float:
        """Seconds left: negative once the budget is spent (the planners stop), math.inf without one."""
        ...

    def elapsed_s(self) -> float:
        """Seconds since the rule was made: a plan's solve_seconds."""
        ...

    def sub(self, limit_s: float) -> StopRule:
        """A rule for one part of the work (a warm start, a bisection): `limit_s` seconds from now on
        the same clock, not bounded by this rule (a caller that wants the bound passes less). With
        math.inf it only times that part."""
        ...


class NoLimit:
    """Never stops and reads no clock, so it measures nothing (elapsed 0): the default of the exact
    DPs and the pricing, which run to the end unless their caller bounds them."""

    limit_s = math.inf

    def remaining_s(self) -> float:
        return math.inf

    def elapsed_s(self) -> float:
        return 0.0

    def sub(self, limit_s: float) -> StopRule:
        """No limit again for no limit; a finite one cannot be timed without a clock, so it is refused
        (a warm start under it would never stop)."""
        if limit_s == math.inf:
            return self
        raise ValueError(f"a part of {limit_s:g} s needs a clock: NoLimit has none; "
                         "pass a timed rule (adapters.stop_rules.MaxRuntime, math.inf for no limit)")


NO_LIMIT = NoLimit()
