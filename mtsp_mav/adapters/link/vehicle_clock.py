"""Mission time that follows the vehicles' own clocks.

A SITL vehicle run with `--speedup S` lives S times faster than the wall: its telemetry rates,
its flight and its timers are in its own seconds. Mission time must be those seconds, or the
loop would see targets move S times too slowly and the journal would be wrong. Each vehicle's
`time_boot_ms` (from GLOBAL_POSITION_INT) gives its time; the clock follows the furthest
vehicle, runs on at the measured rate for a moment between packets (then waits for the next),
never goes backwards, and re-anchors a vehicle that rebooted. Before any vehicle is heard it is wall
time since the clock was made. It never runs on without the vehicles (a machine that starves
SITL stops their time too); how long none has been heard is `quiet_s`, in wall seconds.
"""
from __future__ import annotations

import time
from collections import deque
from dataclasses import dataclass, field
from typing import Callable, Iterable

REBOOT_BACKSTEP_S = 1.0   # a boot time this far behind its last value means the vehicle restarted
RATE_WINDOW_S = 5.0       # wall seconds of samples the rate is measured over
MIN_RATE_SPAN_S = 0.5     # the rate is measured once samples span this much wall time
MAX_RATE = 1000.0
MAX_AHEAD_S = 0.3         # wall seconds the clock may run on past the latest stamp of its furthest vehicle


@dataclass
class _Track:
    offset_s: float                      # mission time = boot seconds + offset
    last_t: float = 0.0
    last_at: float = 0.0
    samples: deque = field(default_factory=deque)   # (wall, mission time)
    rate: float = 1.0


class VehicleClock:
    """`now()` in vehicle seconds since the clock was made; `rate` vehicle seconds per wall second."""

    def __init__(self, wall: Callable[[], float] = time.monotonic, sysids: Iterable[int] | None = None) -> None:
        self.wall = wall
        self.sysids = None if sysids is None else frozenset(sysids)   # whose clocks count (None: every vehicle)
        self.t0 = wall()
        self._tracks: dict[int, _Track] = {}
        self._last = 0.0

    @property
    def rate(self) -> float:
        return max((tr.rate for tr in self._tracks.values()), default=1.0)

    def observe(self, sysid: int, boot_ms: int) -> None:
        """A timestamp from vehicle `sysid` (its time_boot_ms), received now."""
        if self.sysids is not None and sysid not in self.sysids:
            return   # another system on the link (a target's emitter, a second ground station's vehicle)
        at = self.wall()
        boot_s = boot_ms / 1000.0
        tr = self._tracks.get(sysid)
        if tr is None or boot_s + tr.offset_s < tr.last_t - REBOOT_BACKSTEP_S:
            tr = self._tracks[sysid] = _Track(offset_s=self.now() - boot_s)
        t = boot_s + tr.offset_s
        if t < tr.last_t:
            return   # reordered or duplicated packet
        tr.last_t, tr.last_at = t, at
        tr.samples.append((at, t))
        while tr.samples and at - tr.samples[0][0] > RATE_WINDOW_S:
            tr.samples.popleft()
        span = at - tr.samples[0][0]
        if span >= MIN_RATE_SPAN_S:
            tr.rate = min(MAX_RATE, max(1e-3, (t - tr.samples[0][1]) / span))

    def quiet_s(self) -> float:
        """Wall seconds since any counted vehicle's stamp came (0 before the first): while every
        vehicle is silent mission time stands still, and this is how long it has."""
        if not self._tracks:
            return 0.0
        return max(0.0, self.wall() - max(tr.last_at for tr in self._tracks.values()))

    def now(self) -> float:
        at = self.wall()
        if self._tracks:
            # between packets it runs on, but never more than MAX_AHEAD_S of wall past a vehicle's latest
            # stamp: packets come in bursts on a busy machine, and time gained by guessing is never given back
            t = max(tr.last_t + min(at - tr.last_at, MAX_AHEAD_S) * tr.rate for tr in self._tracks.values())
        else:
            t = at - self.t0
        self._last = max(self._last, t)
        return self._last
