"""UDP endpoints: where the pure mocks meet sockets, the clock and the fault pipes.

``UdpLink`` is one MAVLink 2 system on one UDP port of 127.0.0.1. Like a ``udpin:``
endpoint it answers whoever sends to it (every source address it has heard from is a
peer); with ``gcs=(host, port)`` it also pushes everything there, as SITL's ``--out``
does. Outgoing and incoming datagrams pass through a ``FaultPipe`` each; a lost link
(``link_lost_at``, sim time) drops both ways. With a signing key, outgoing packets are
signed and unsigned or badly signed incoming ones are ignored.

``MockVehicle`` and ``MockTarget`` schedule the pure models on the simulation clock:
physics in fixed steps, HEARTBEAT at 1 Hz, every streamed message at the interval its
``Streams`` says (``streams.py``: what was requested, or PX4's defaults), target reports
at their rate (all in simulation time).
"""
from __future__ import annotations

import asyncio
import time
from typing import Callable

from .clock import SimClock, Timer
from .faults import FaultPipe, LinkFaults
from .signing import verifier
from .targets import TargetSim
from .vehicle import VehicleSim
from .wire import mavlink

M = mavlink
Addr = tuple[str, int]
MAX_PEERS = 16


class UdpLink(asyncio.DatagramProtocol):
    """One system's UDP socket with faults, peers and optional signing."""

    def __init__(self, name: str, sysid: int, compid: int, clock: SimClock, *, faults: LinkFaults = LinkFaults(),
                 seed: int = 0, gcs: Addr | None = None, signing_key: bytes | None = None,
                 on_message: Callable[[M.MAVLink_message], None] | None = None) -> None:
        self.name, self.sysid, self.compid, self.clock = name, sysid, compid, clock
        self.gcs = gcs
        self.signing_key = signing_key
        self.on_message = on_message or (lambda msg: None)
        self.tx_pipe = FaultPipe(faults, seed * 2 + 1)
        self.rx_pipe = FaultPipe(faults, seed * 2 + 2)
        self.link_lost_at: float | None = None
        self.peers: dict[Addr, float] = {}
        self.transport: asyncio.DatagramTransport | None = None
        self.port = 0
        self.packer = M.MAVLink(None, srcSystem=sysid, srcComponent=compid)
        self.packer.robust_parsing = True
        if signing_key is not None:
            self._sign(self.packer, outgoing=True)
        self._parsers: dict[Addr, M.MAVLink] = {}
        self._stream_timestamps: dict[tuple[int, int, int], int] = {}   # shared by every peer's parser
        self.rejected_unsigned = 0
        self.sent = 0
        self.received = 0

    def _sign(self, mav: M.MAVLink, outgoing: bool) -> None:
        mav.signing.secret_key = self.signing_key
        mav.signing.sign_outgoing = outgoing
        mav.signing.allow_unsigned_callback = lambda _mav, _msgid: False
        mav.signing.link_id = 0
        mav.signing.timestamp = int((max(time.time(), 1420070400) - 1420070400) * 100_000)
        if not outgoing:
            # replay protection is per stream (link id, sysid, compid), not per socket: bytes
            # accepted from one port are old from any other; signatures are checked first
            mav.signing.stream_timestamps = self._stream_timestamps
            verifier(mav, self._stream_timestamps)

    def set_faults(self, faults: LinkFaults) -> None:
        self.tx_pipe.faults = faults
        self.rx_pipe.faults = faults

    @property
    def faults(self) -> LinkFaults:
        return self.tx_pipe.faults

    async def open(self, host: str = "127.0.0.1", port: int = 0) -> int:
        loop = asyncio.get_running_loop()
        transport, _ = await loop.create_datagram_endpoint(lambda: self, local_addr=(host, port))
        self.transport = transport  # type: ignore[assignment]
        self.port = transport.get_extra_info("sockname")[1]
        return self.port

    def close(self) -> None:
        if self.transport is not None:
            self.transport.close()
            self.transport = None

    def lost(self) -> bool:
        return self.link_lost_at is not None and self.clock.now() >= self.link_lost_at

    # -- sending --------------------------------------------------------------------
    def send(self, msg: M.MAVLink_message) -> None:
        if self.transport is None or self.lost():
            return
        data = msg.pack(self.packer)
        dests = list(self.peers)
        if self.gcs is not None and self.gcs not in self.peers:
            dests.append(self.gcs)
        for dest in dests:
            deliver = self._deliverer(lambda pkt, d=dest: self._sendto(pkt, d))
            if self.tx_pipe.push(data, deliver):
                asyncio.get_running_loop().call_later(self.tx_pipe.reorder_hold_s, self.tx_pipe.flush_held, deliver)

    def _sendto(self, packet: bytes, dest: Addr) -> None:
        if self.transport is not None and not self.lost():
            self.sent += 1
            self.transport.sendto(packet, dest)

    @staticmethod
    def _deliverer(fn: Callable[[bytes], None]) -> Callable[[bytes, float], None]:
        def deliver(packet: bytes, delay: float) -> None:
            if delay > 0:
                asyncio.get_running_loop().call_later(delay, fn, packet)
            else:
                fn(packet)
        return deliver

    # -- receiving --------------------------------------------------------------------
    def datagram_received(self, data: bytes, addr: Addr) -> None:  # type: ignore[override]
        if self.lost():
            return
        addr = (addr[0], addr[1])
        # Like a udpin socket (and ArduPilot's UDP driver), the reply address is learned
        # from any datagram; signing then decides which messages are obeyed.
        if addr not in self.peers and len(self.peers) >= MAX_PEERS:
            self.peers.pop(next(iter(self.peers)))
        self.peers[addr] = time.monotonic()
        deliver = self._deliverer(lambda pkt: self._parse(pkt, addr))
        if self.rx_pipe.push(data, deliver):
            asyncio.get_running_loop().call_later(self.rx_pipe.reorder_hold_s, self.rx_pipe.flush_held, deliver)

    def _parse(self, data: bytes, addr: Addr) -> None:
        if self.lost():
            return
        parser = self._parsers.get(addr)
        if parser is None:
            parser = M.MAVLink(None, srcSystem=self.sysid, srcComponent=self.compid)
            parser.robust_parsing = True
            if self.signing_key is not None:
                self._sign(parser, outgoing=False)
            self._parsers[addr] = parser
        try:
            msgs = parser.parse_buffer(data) or []
        except M.MAVError:
            return
        for msg in msgs:
            if msg.get_type() == "BAD_DATA":
                if self.signing_key is not None:
                    self.rejected_unsigned += 1
                continue
            if msg.get_srcSystem() == self.sysid:
                continue
            self.received += 1
            self.on_message(msg)


class MockVehicle:
    """A VehicleSim scheduled on the clock and wired to a UdpLink."""

    def __init__(self, sim: VehicleSim, link: UdpLink, clock: SimClock, physics_dt: float) -> None:
        self.sim, self.link, self.clock, self.dt = sim, link, clock, physics_dt
        self.heartbeat_stop_at: float | None = None
        self._timers: list[Timer] = []
        self._streams: dict[int, tuple[float, Timer]] = {}
        self._streams_version = -1
        self._poll_handle: asyncio.TimerHandle | None = None
        link.on_message = self._on_message

    def start(self) -> None:
        c = self.clock
        self._timers = [c.call_every(self.dt, self._physics), c.call_every(1.0, self._heartbeat, first=c.now())]
        self._sync_streams()

    def stop(self) -> None:
        for t in self._timers:
            t.cancel()
        for _, timer in self._streams.values():
            timer.cancel()
        self._streams = {}
        if self._poll_handle:
            self._poll_handle.cancel()

    def _sync_streams(self) -> None:
        """One timer per streamed message at its interval (sim time), after any request changed them."""
        streams = self.sim.streams
        if streams.version == self._streams_version:
            return
        self._streams_version = streams.version
        wanted = streams.intervals()
        for msgid, (interval, timer) in list(self._streams.items()):
            if wanted.get(msgid) != interval:
                timer.cancel()
                del self._streams[msgid]
        build = self.sim.builders()
        for msgid, interval in wanted.items():
            if msgid not in self._streams:
                send = (lambda b=build[msgid]: self.link.send(b()))
                self._streams[msgid] = (interval, self.clock.call_every(interval, send, first=self.clock.now()))

    def _physics(self) -> None:
        for msg in self.sim.step(self.dt, self.clock.now()):
            self.link.send(msg)

    def _heartbeat(self) -> None:
        stop = self.heartbeat_stop_at
        if stop is None or self.clock.now() < stop:
            self.link.send(self.sim.heartbeat())

    def _on_message(self, msg: M.MAVLink_message) -> None:
        out = self.sim.handle(msg, self.clock.now(), time.monotonic())
        for reply in out:
            self.link.send(reply)
        self._sync_streams()
        if self.sim.mission.uploading and self._poll_handle is None:
            self._poll_handle = asyncio.get_running_loop().call_later(0.05, self._poll)

    def _poll(self) -> None:
        self._poll_handle = None
        for msg in self.sim.mission.poll(time.monotonic()):
            self.link.send(msg)
        if self.sim.mission.uploading:
            self._poll_handle = asyncio.get_running_loop().call_later(0.05, self._poll)


class MockTarget:
    """A TargetSim reporting on the clock through a UdpLink."""

    def __init__(self, sim: TargetSim, link: UdpLink, clock: SimClock, rate_hz: float, heartbeat: bool = True,
                 silent_at: float | None = None) -> None:
        self.sim, self.link, self.clock = sim, link, clock
        self.rate_hz, self.heartbeat, self.silent_at = rate_hz, heartbeat, silent_at
        self._timers: list[Timer] = []
        self.reports_sent = 0

    def start(self) -> None:
        c = self.clock
        self._timers = [c.call_every(1.0 / self.rate_hz, self._report, first=c.now())]
        if self.heartbeat:
            self._timers.append(c.call_every(1.0, self._heartbeat, first=c.now()))

    def stop(self) -> None:
        for t in self._timers:
            t.cancel()

    def silent(self) -> bool:
        return self.silent_at is not None and self.clock.now() >= self.silent_at

    def _report(self) -> None:
        if self.silent():
            return
        self.reports_sent += 1
        for msg in self.sim.report(self.clock.now()):
            self.link.send(msg)

    def _heartbeat(self) -> None:
        if not self.silent():
            self.link.send(self.sim.heartbeat())
