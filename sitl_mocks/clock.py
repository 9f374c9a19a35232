"""One simulation clock shared by every mock in a process.

Simulation time is a float in seconds that starts at ``start`` (0.0) and only moves
forward in discrete steps: the clock owns a heap of timers keyed by (sim time, order
of scheduling) and simulation time jumps from one timer to the next, so every timer
sees ``now()`` equal to the time it was scheduled for. Two ways to drive it:

* free-running (``SimClock(speedup=20)``): a driver task in the event loop fires the
  timers when wall time reaches ``start + sim_t / speedup``. If the loop falls more
  than ``max_lag_s`` of wall time behind (a loaded machine), the clock slips instead
  of firing a burst, so simulation time never outruns the physics.
* stepped (``SimClock(stepped=True)``): time only moves when a driver calls
  ``clock.advance(dt)`` (or ``advance_to(t)``); all timers up to the new time fire
  synchronously, in order, inside that call. With physics in fixed steps and seeded
  noise, the same sequence of inputs and ``advance`` calls gives identical
  trajectories.

API (all times in simulation seconds):

* ``now() -> float``: current simulation time.
* ``call_at(t, fn) -> Timer`` / ``call_later(dt, fn) -> Timer``: run ``fn()`` once;
  ``Timer.cancel()`` cancels it.
* ``call_every(period, fn, first=None) -> Timer``: run ``fn()`` every ``period``,
  starting at ``first`` (default now + period); cancel with ``Timer.cancel()``.
* ``await sleep(dt)`` / ``await sleep_until(t)``: suspend a coroutine on the clock.
* ``advance(dt)`` / ``advance_to(t)``: stepped mode only; callable from the loop's
  thread or from any other thread (it then runs in the loop and waits for it).
* ``wall_to_sim(seconds)``: how much simulation time a wall-clock span is worth.

Protocol retransmission timers (mission re-requests, upload give-up) deliberately
run on wall time, as the peer's own timeouts do; everything that models the world
(physics, telemetry and heartbeat rates, fault times) runs on this clock.
"""
from __future__ import annotations

import asyncio
import heapq
import itertools
import threading
import time
from typing import Callable


class Timer:
    """Handle of a scheduled callback; ``cancel()`` stops it (also a periodic one)."""

    __slots__ = ("when", "fn", "period", "cancelled", "first", "count")

    def __init__(self, when: float, fn: Callable[[], None], period: float | None) -> None:
        self.when = when
        self.fn = fn
        self.period = period
        self.cancelled = False
        self.first = when  # periodic times are first + k * period: no drift from summing
        self.count = 0

    def cancel(self) -> None:
        self.cancelled = True


class SimClock:
    """Simulation clock: free-running with a speed-up factor, or stepped by a driver."""

    def __init__(self, speedup: float = 1.0, *, stepped: bool = False, start: float = 0.0,
                 max_lag_s: float = 0.25) -> None:
        if not (speedup > 0):
            raise ValueError("speedup: must be > 0")
        self.speedup = float(speedup)
        self.stepped = stepped
        self.max_lag_s = max_lag_s
        self._now = float(start)
        self._heap: list[tuple[float, int, Timer]] = []
        self._order = itertools.count()
        self._loop: asyncio.AbstractEventLoop | None = None
        self._wake: asyncio.Event | None = None
        self._wall_anchor = 0.0
        self._sim_anchor = self._now
        self._driver: asyncio.Task[None] | None = None

    # -- reading -----------------------------------------------------------------
    def now(self) -> float:
        """Current simulation time in seconds."""
        return self._now

    def wall_to_sim(self, wall_s: float) -> float:
        """Simulation seconds that pass in ``wall_s`` wall seconds (free-running mode)."""
        return wall_s * self.speedup

    # -- scheduling --------------------------------------------------------------
    def call_at(self, when: float, fn: Callable[[], None]) -> Timer:
        return self._push(Timer(max(when, self._now), fn, None))

    def call_later(self, delay: float, fn: Callable[[], None]) -> Timer:
        return self.call_at(self._now + max(delay, 0.0), fn)

    def call_every(self, period: float, fn: Callable[[], None], first: float | None = None) -> Timer:
        if not (period > 0):
            raise ValueError("period: must be > 0")
        return self._push(Timer(self._now + period if first is None else max(first, self._now), fn, period))

    async def sleep_until(self, when: float) -> None:
        if when <= self._now:
            await asyncio.sleep(0)
            return
        fut = asyncio.get_running_loop().create_future()
        timer = self.call_at(when, lambda: fut.done() or fut.set_result(None))
        try:
            await fut
        finally:
            timer.cancel()

    async def sleep(self, delay: float) -> None:
        await self.sleep_until(self._now + delay)

    def _push(self, timer: Timer) -> Timer:
        heapq.heappush(self._heap, (timer.when, next(self._order), timer))
        if self._wake is not None and self._loop is not None:
            if _in_loop_thread(self._loop):
                self._wake.set()
            else:
                self._loop.call_soon_threadsafe(self._wake.set)
        return timer

    def _fire_until(self, until: float) -> None:
        """Fire every due timer with when <= until, in order, then set now = until."""
        until_eps = until + 1e-9
        while self._heap and self._heap[0][0] <= until_eps:
            when, _, timer = heapq.heappop(self._heap)
            if timer.cancelled:
                continue
            self._now = max(self._now, when)
            if timer.period is not None:
                timer.count += 1
                timer.when = timer.first + timer.count * timer.period
                heapq.heappush(self._heap, (timer.when, next(self._order), timer))
            timer.fn()
        self._now = max(self._now, until)

    # -- stepped driving ----------------------------------------------------------
    def advance(self, dt: float) -> float:
        """Stepped mode: move simulation time forward by dt, firing due timers; returns now()."""
        return self.advance_to(self._now + dt)

    def advance_to(self, when: float) -> float:
        if not self.stepped:
            raise RuntimeError("advance: the clock is free-running (create it with stepped=True)")
        loop = self._loop
        if loop is None or _in_loop_thread(loop) or not loop.is_running():
            self._fire_until(when)
            return self._now
        done = threading.Event()
        box: list[BaseException] = []

        def run() -> None:
            try:
                self._fire_until(when)
            except BaseException as exc:  # pragma: no cover - surfaced to the caller
                box.append(exc)
            finally:
                done.set()

        loop.call_soon_threadsafe(run)
        if not done.wait(30.0):
            raise TimeoutError("advance: the event loop did not run the step within 30 s")
        if box:
            raise box[0]
        return self._now

    # -- free-running driving ------------------------------------------------------
    def attach(self, loop: asyncio.AbstractEventLoop) -> None:
        """Bind to the loop that runs the mocks; free-running mode starts its driver there."""
        self._loop = loop
        if not self.stepped:
            self._wake = asyncio.Event()
            self._wall_anchor = time.monotonic()
            self._sim_anchor = self._now
            self._driver = loop.create_task(self._drive(), name="sim-clock")

    async def close(self) -> None:
        if self._driver is not None:
            self._driver.cancel()
            try:
                await self._driver
            except asyncio.CancelledError:
                pass
            self._driver = None

    def _sim_from_wall(self, wall: float) -> float:
        return self._sim_anchor + (wall - self._wall_anchor) * self.speedup

    async def _drive(self) -> None:
        assert self._wake is not None
        while True:
            self._wake.clear()
            wall = time.monotonic()
            target = self._sim_from_wall(wall)
            if target - self._now > self.max_lag_s * self.speedup:
                # Too far behind: slip (re-anchor) rather than burst.
                self._sim_anchor = self._now + self.max_lag_s * self.speedup
                self._wall_anchor = wall
                target = self._sim_anchor
            self._fire_until(target)
            if self._heap:
                next_sim = self._heap[0][0]
                delay = max((next_sim - self._sim_anchor) / self.speedup + self._wall_anchor - time.monotonic(), 0.0)
            else:
                delay = 1.0
            try:
                await asyncio.wait_for(self._wake.wait(), timeout=delay)
            except asyncio.TimeoutError:
                pass


def _in_loop_thread(loop: asyncio.AbstractEventLoop) -> bool:
    try:
        return asyncio.get_running_loop() is loop
    except RuntimeError:
        return False
