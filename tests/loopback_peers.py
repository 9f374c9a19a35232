"""Hand-written vehicles on loopback for mission-transfer tests: a `Peer` speaks raw pymavlink,
heartbeats every 20 ms and serves or takes missions as its subclass's `on_message` says, so a
test can play a vehicle that behaves as a real or a hostile one does (independent of mtsp_mav's
mission code)."""
from __future__ import annotations

import asyncio

from link_helpers import free_udp_port
from mtsp_mav.adapters.link.connection import mavlink as M
from mtsp_mav.adapters.link.mission_client import Timeouts
from mtsp_mav.adapters.link.station import GroundStation

SYSID = 7
FAST = Timeouts(step_s=1.0, item_s=0.1, retries=3, patience=10, adaptive=False)


class Peer(asyncio.DatagramProtocol):
    """A vehicle on loopback: heartbeats every 20 ms, mission served/stored by `on_message`."""

    sysid = SYSID

    def __init__(self, gcs_port: int, items: list[dict]) -> None:
        self.mav = M.MAVLink(None, srcSystem=self.sysid, srcComponent=1)
        self.parser = M.MAVLink(None)
        self.dest = ("127.0.0.1", gcs_port)
        self.items = items
        self.transactions = 0
        self.transport = None

    def connection_made(self, transport) -> None:
        self.transport = transport

    def send(self, msg) -> None:
        self.transport.sendto(msg.pack(self.mav), self.dest)

    def datagram_received(self, data, addr) -> None:
        for msg in self.parser.parse_buffer(data) or []:
            if msg.get_type() != "BAD_DATA":
                self.on_message(msg)

    def on_message(self, msg) -> None:
        raise NotImplementedError

    def send_item(self, seq: int) -> None:
        it = self.items[seq]
        self.send(M.MAVLink_mission_item_int_message(255, 190, seq, it["frame"], it["command"], 0, 1, it["param1"],
                                                     it["param2"], it["param3"], it["param4"], it["x"], it["y"],
                                                     it["z"], 0))

    async def beat(self) -> None:
        while True:
            self.send(M.MAVLink_heartbeat_message(M.MAV_TYPE_QUADROTOR, M.MAV_AUTOPILOT_GENERIC, 0, 0, 4, 3))
            await asyncio.sleep(0.02)


async def with_peer(peer_cls, items, action, timeouts=FAST):
    port = free_udp_port()
    async with GroundStation([f"udpin:127.0.0.1:{port}"]) as gs:
        loop = asyncio.get_running_loop()
        transport, peer = await loop.create_datagram_endpoint(lambda: peer_cls(port, items),
                                                              local_addr=("127.0.0.1", 0))
        beat = asyncio.create_task(peer.beat())
        try:
            await gs.wait_vehicle(SYSID, 10.0)
            return await action(gs), peer
        finally:
            beat.cancel()
            transport.close()


