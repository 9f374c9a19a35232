"""A lossy UDP relay on loopback: drops, duplicates and delays datagrams each way (seeded)."""
from __future__ import annotations

import asyncio
import random


class _Side(asyncio.DatagramProtocol):
    def __init__(self, relay: "LossyRelay", front: bool) -> None:
        self.relay, self.front = relay, front
        self.transport: asyncio.DatagramTransport | None = None

    def connection_made(self, transport) -> None:
        self.transport = transport

    def datagram_received(self, data: bytes, addr) -> None:
        self.relay.forward(data, addr, self.front)


class LossyRelay:
    """Clients send to `port`; the relay passes their datagrams to `target` and the answers back to
    the last client, each copy lost with `loss`, doubled with `dup`, delayed up to `jitter_s`."""

    def __init__(self, target: tuple[str, int], *, loss: float = 0.2, dup: float = 0.1, jitter_s: float = 0.02,
                 seed: int = 0) -> None:
        self.target, self.loss, self.dup, self.jitter_s = target, loss, dup, jitter_s
        self.rng = random.Random(seed)
        self.client: tuple[str, int] | None = None
        self.front: _Side | None = None
        self.back: _Side | None = None
        self.port = 0
        self.passed = self.dropped = 0
        self.mute_client = False   # drop everything from the client (the answers still come back)

    async def start(self) -> int:
        loop = asyncio.get_running_loop()
        _, self.front = await loop.create_datagram_endpoint(lambda: _Side(self, True), local_addr=("127.0.0.1", 0))
        _, self.back = await loop.create_datagram_endpoint(lambda: _Side(self, False), local_addr=("127.0.0.1", 0))
        self.port = self.front.transport.get_extra_info("sockname")[1]
        return self.port

    def forward(self, data: bytes, addr, from_client: bool) -> None:
        if from_client:
            self.client = addr
        dest, side = (self.target, self.back) if from_client else (self.client, self.front)
        if dest is None or (from_client and self.mute_client):
            return
        copies = 2 if self.rng.random() < self.dup else 1
        for _ in range(copies):
            if self.rng.random() < self.loss:
                self.dropped += 1
                continue
            self.passed += 1
            asyncio.get_running_loop().call_later(self.rng.uniform(0, self.jitter_s), self._send, side, data, dest)

    @staticmethod
    def _send(side: _Side, data: bytes, dest) -> None:
        if side.transport is not None and not side.transport.is_closing():
            side.transport.sendto(data, dest)

    def close(self) -> None:
        for side in (self.front, self.back):
            if side is not None and side.transport is not None:
                side.transport.close()
