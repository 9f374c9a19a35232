"""Stop rules on a clock (`core.stop.StopRule`): the planners' time limit on the wall clock, and a
clock that steps at every read, so that where a planner stops does not depend on the machine."""
from __future__ import annotations

import time
from typing import Callable


class MaxRuntime:
    """Stop once `limit_s` seconds have passed on `clock` (the wall clock unless another is given)
    since the rule was made: make it when the solve starts, one rule per solve."""

    def __init__(self, limit_s: float, clock: Callable[[], float] = time.perf_counter) -> None:
        self.limit_s = float(limit_s)
        self.clock = clock
        self.start_s = clock()
        self.deadline_s = self.start_s + self.limit_s

    def remaining_s(self) -> float:
        return self.deadline_s - self.clock()

    def elapsed_s(self) -> float:
        return self.clock() - self.start_s

    def sub(self, limit_s: float) -> MaxRuntime:
        return MaxRuntime(limit_s, self.clock)


class StepClock:
    """A clock that moves `step_s` on at every read (from 0): a MaxRuntime of n steps on it lets n
    reads after its own start pass and stops at the next, however fast the machine is."""

    def __init__(self, step_s: float = 1.0) -> None:
        self.step_s = step_s
        self.now_s = 0.0   # the last reading

    def __call__(self) -> float:
        self.now_s += self.step_s
        return self.now_s
