"""Two autopilots answering as one sysid (an impostor beside the real vehicle, or two component ids
claiming the autopilot) are reported on the vehicle's state and uploads are refused meanwhile."""
from __future__ import annotations

import asyncio
import socket

import pytest

from link_helpers import free_udp_port, sample_items
from mtsp_mav.adapters.link.connection import mavlink as M
from mtsp_mav.adapters.link.mission_client import MissionError, upload
from mtsp_mav.adapters.link.station import GroundStation
from test_transfer_restart import FAST, SYSID, ForgetfulReceiver

pytestmark = pytest.mark.udp   # real MAVLink over loopback UDP


class Faithful(ForgetfulReceiver):
    forget_after = 10 ** 6   # never forgets: an honest vehicle


def _heartbeat(compid: int) -> bytes:
    mav = M.MAVLink(None, srcSystem=SYSID, srcComponent=compid)
    return bytes(M.MAVLink_heartbeat_message(M.MAV_TYPE_QUADROTOR, M.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, 0, 4, 3).pack(mav))


@pytest.mark.parametrize("same_address", [False, True])
def test_impostor_is_reported_and_uploads_refused_until_it_is_gone(same_address):
    async def go():
        port = free_udp_port()
        items = sample_items(5)
        async with GroundStation([f"udpin:127.0.0.1:{port}"], link_timeout_s=0.5) as gs:
            loop = asyncio.get_running_loop()
            transport, real = await loop.create_datagram_endpoint(lambda: Faithful(port, items),
                                                                  local_addr=("127.0.0.1", 0))
            beat = asyncio.create_task(real.beat())
            other = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            other.bind(("127.0.0.1", 0))
            # the impostor: another address with the autopilot's compid, or the same address with compid 2
            send = ((lambda d: transport.sendto(d, ("127.0.0.1", port))) if same_address
                    else (lambda d: other.sendto(d, ("127.0.0.1", port))))
            impostor_compid = 2 if same_address else 1

            async def impostor():
                while True:
                    send(_heartbeat(impostor_compid))
                    await asyncio.sleep(0.02)
            fake = asyncio.create_task(impostor())
            try:
                v = await gs.wait_vehicle(SYSID, 10.0)
                assert await gs.wait_for(lambda: v.conflict is not None, 10.0)
                assert f"sysid {SYSID} is claimed by 2 autopilots" in v.conflict
                with pytest.raises(MissionError, match="upload refused: .*claimed by 2 autopilots"):
                    await upload(gs, SYSID, items, timeouts=FAST)
                assert real.transactions == 0   # nothing was sent to either
                fake.cancel()
                assert await gs.wait_for(lambda: v.conflict is None, 10.0)
                report = await upload(gs, SYSID, items, timeouts=FAST)
                assert report.count == 5 and len(real.stored) == 5
            finally:
                fake.cancel()
                beat.cancel()
                transport.close()
                other.close()

    asyncio.run(go())
