"""Link faults injected between a mock's protocol logic and its UDP socket.

``LinkFaults`` is the plain description (rates and latency); ``FaultPipe`` applies
it to a stream of datagrams in one direction with its own seeded RNG, so a given
sequence of packets meets the same fate on every run. Scheduling of delayed packets
is left to the caller (``deliver(packet, delay_s)``), which keeps this module free
of sockets and event loops.

Reordering holds a packet back and releases it right after the next one (or after
``reorder_hold_s`` if no next packet comes), so two packets swap places.
"""
from __future__ import annotations

import random
from dataclasses import dataclass, replace
from typing import Callable


@dataclass(frozen=True)
class LinkFaults:
    """Per-link fault rates. Probabilities are per datagram; latency is wall seconds."""

    loss: float = 0.0
    duplicate: float = 0.0
    reorder: float = 0.0
    latency_s: float = 0.0
    jitter_s: float = 0.0

    def __post_init__(self) -> None:
        for name in ("loss", "duplicate", "reorder"):
            value = getattr(self, name)
            if not (0.0 <= value < 1.0):
                raise ValueError(f"{name}: must be in [0, 1), got {value!r}")
        for name in ("latency_s", "jitter_s"):
            value = getattr(self, name)
            if not (0.0 <= value <= 10.0):
                raise ValueError(f"{name}: must be in [0, 10] seconds, got {value!r}")

    @property
    def clean(self) -> bool:
        return self == LinkFaults()

    def updated(self, **changes: float) -> "LinkFaults":
        return replace(self, **changes)


Deliver = Callable[[bytes, float], None]


class FaultPipe:
    """Applies LinkFaults to datagrams going one way; calls deliver(packet, delay_s)."""

    def __init__(self, faults: LinkFaults, seed: int, reorder_hold_s: float = 0.05) -> None:
        self.faults = faults
        self.rng = random.Random(seed)
        self.reorder_hold_s = reorder_hold_s
        self._held: bytes | None = None
        self.stats = {"in": 0, "dropped": 0, "duplicated": 0, "reordered": 0}

    def push(self, packet: bytes, deliver: Deliver) -> bool:
        """Pass one datagram through the faults; True if it was held back (call flush_held later)."""
        f = self.faults
        self.stats["in"] += 1
        if f.clean and self._held is None:
            deliver(packet, 0.0)
            return False
        rng = self.rng
        if f.loss and rng.random() < f.loss:
            self.stats["dropped"] += 1
            return False
        copies = 2 if f.duplicate and rng.random() < f.duplicate else 1
        if copies == 2:
            self.stats["duplicated"] += 1
        delay = f.latency_s + (rng.uniform(0.0, f.jitter_s) if f.jitter_s else 0.0)
        if self._held is None and f.reorder and rng.random() < f.reorder:
            # Held back; released right after the next packet, or by flush_held().
            self.stats["reordered"] += 1
            self._held = packet
            return True
        for _ in range(copies):
            deliver(packet, delay)
        if self._held is not None:
            self._release(self._held, deliver, delay)
        return False

    def _release(self, packet: bytes, deliver: Deliver, delay: float) -> None:
        if self._held is packet:
            self._held = None
            deliver(packet, delay)

    def flush_held(self, deliver: Deliver) -> None:
        """Release a held (reordered) packet; the owner calls this after reorder_hold_s."""
        if self._held is not None:
            self._release(self._held, deliver, self.faults.latency_s)

    @property
    def holding(self) -> bool:
        return self._held is not None
