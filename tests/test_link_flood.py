"""A garbage flood at the ground station's port (issue 17: 10k datagrams/s for 6 s marked a healthy
vehicle lost, for good, and then our RTL went to the flooder): losing a vehicle takes silence
from that vehicle; garbage from others is not evidence, and gets none of our packets."""
from __future__ import annotations

import asyncio
import sys

import pytest

from link_helpers import free_udp_port
from loopback_peers import SYSID, Peer
from mtsp_mav.adapters.link.connection import mavlink as M
from mtsp_mav.adapters.link.station import GroundStation

pytestmark = pytest.mark.udp   # real MAVLink over loopback UDP

FLOODER = r"""
import random, socket, sys, time
port, count, rate, kind = int(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3]), sys.argv[4]
rng = random.Random(7)
junk = [bytes(rng.getrandbits(8) for _ in range(200)) for _ in range(64)]
if kind == "magic":   # MAVLink 2 magic and a plausible length, then junk: it reaches the parser
    junk = [bytes([0xFD, 188]) + j[2:] for j in junk]
s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
s.bind(("127.0.0.1", 0))
s.sendto(b"hello", ("127.0.0.1", port))
print(s.getsockname()[1], flush=True)
got = 0
s.setblocking(False)
t0, n = time.monotonic(), 0
while n < count:
    due = min(count, int((time.monotonic() - t0) * rate) + 1)
    while n < due:
        s.sendto(junk[n % 64], ("127.0.0.1", port))
        n += 1
    try:
        while True:
            s.recv(65536)
            got += 1
    except BlockingIOError:
        pass
    time.sleep(0.001)
print(got, flush=True)
"""


class Beating(Peer):
    """A healthy vehicle: a heartbeat every 50 ms; counts the heartbeats it has sent."""

    def __init__(self, gcs_port: int, items: list[dict]) -> None:
        super().__init__(gcs_port, items)
        self.beats = 0

    def on_message(self, msg) -> None:
        pass

    async def beat(self) -> None:
        while True:
            self.send(M.MAVLink_heartbeat_message(M.MAV_TYPE_QUADROTOR, M.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, 0, 4, 3))
            self.beats += 1
            await asyncio.sleep(0.05)


@pytest.mark.parametrize("kind", ["random", "magic"])
def test_a_garbage_flood_does_not_lose_a_healthy_vehicle(kind):
    async def go():
        port = free_udp_port()
        async with GroundStation([f"udpin:127.0.0.1:{port}"], link_timeout_s=1.0) as gs:
            events = []
            gs.on_vehicle_event(lambda v, e: events.append(e))
            loop = asyncio.get_running_loop()
            transport, peer = await loop.create_datagram_endpoint(lambda: Beating(port, []),
                                                                  local_addr=("127.0.0.1", 0))
            beat = asyncio.create_task(peer.beat())
            try:
                await gs.wait_vehicle(SYSID, 10.0)
                proc = await asyncio.create_subprocess_exec(
                    sys.executable, "-c", FLOODER, str(port), "60000", "10000", kind, stdout=asyncio.subprocess.PIPE)
                await proc.stdout.readline()          # its port: it is flooding now
                heard_during = []
                flood = asyncio.create_task(proc.stdout.readline())
                while not flood.done():                # the vehicle stays, every moment of the flood
                    await gs.wait_for(lambda: gs.link_lost(gs.vehicles[SYSID]) or flood.done(), 0.2)
                    heard_during.append(not gs.link_lost(gs.vehicles[SYSID]))
                got_back = int((await flood).strip())
                await proc.wait()
                return events, heard_during, got_back, gs.link_lost(gs.vehicles[SYSID])
            finally:
                beat.cancel()
                transport.close()

    events, heard_during, flooder_got, lost_at_end = asyncio.run(asyncio.wait_for(go(), 120))
    assert events == ["discovered"]                  # never lost, so never "reconnected"
    assert heard_during and all(heard_during) and not lost_at_end
    assert flooder_got == 0                          # none of our heartbeats went to the flooder
