"""Mission time for the loop: a `Driver` moves it on, one tick at a time. Live vehicles tick on
their own clock (or the wall); mock vehicles on a stepped simulation clock that waits for them."""
from __future__ import annotations

import asyncio
from typing import Any, Protocol, Sequence

from .link.station import GroundStation
from .link.vehicle_clock import VehicleClock


class Driver(Protocol):
    """Moves mission time on: the supervisor's only notion of time."""

    step_s: float
    rate: float      # mission seconds per wall second
    waits_for_loop: bool   # the clock stands still while the loop works (planning takes no mission time)

    def now(self) -> float: ...

    async def tick(self) -> float: ...


class LiveDriver:
    """Ticks for real vehicles: mission time is the given clock (wall seconds since the start, or
    the vehicles' own seconds), one step of it per tick whatever its rate against the wall."""

    waits_for_loop = False

    def __init__(self, step_s: float, clock: Any = None) -> None:
        self.step_s = step_s
        self.clock = clock if clock is not None else VehicleClock()

    @property
    def rate(self) -> float:
        return self.clock.rate

    def now(self) -> float:
        return self.clock.now()

    async def tick(self) -> float:
        await asyncio.sleep(self.step_s / self.clock.rate)
        return self.now()


class SteppedDriver:
    """Mock vehicles on a stepped simulation clock: advance one step, then wait until every
    responsive vehicle has reported its position from within that step (a barrier; the step
    is the telemetry period), so a run does not depend on how fast the machine is."""

    waits_for_loop = True

    def __init__(self, clock: Any, gs: GroundStation, sysids: Sequence[int], step_s: float,
                 barrier_s: float = 1.0) -> None:
        self.clock, self.gs, self.sysids, self.step_s, self.barrier_s = clock, gs, list(sysids), step_s, barrier_s
        self.unresponsive: set[int] = set()
        self.rate = 1.0   # (the clock waits for the loop: planning takes no mission time, budgets stay as set)

    def now(self) -> float:
        return self.clock.now()

    def expect(self, sysids: Sequence[int]) -> None:
        """Wait for these vehicles at the barrier again (from the next step), responsive or not before."""
        self.unresponsive.difference_update(sysids)

    async def tick(self) -> float:
        t = round(self.clock.now() + self.step_s, 9)
        self.clock.advance_to(t)
        want = int(round((t - self.step_s) * 1000)) + 1   # the position report due within this step
        waiting = [s for s in self.sysids if s not in self.unresponsive]

        def reported(s: int) -> bool:
            v = self.gs.vehicles.get(s)
            return v is not None and v.position_boot_ms is not None and v.position_boot_ms >= want
        await self.gs.wait_for(lambda: all(reported(s) for s in waiting), self.barrier_s)
        for s in self.sysids:   # a vehicle that misses a barrier is not waited for again until it reports
            (self.unresponsive.discard if reported(s) else self.unresponsive.add)(s)
        return t
