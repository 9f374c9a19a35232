"""Against MAVSDK's vehicle side through a relay of our own: MAVSDK drops a download whose requests
stop coming (its own timeout) and ignores later requests for it; the client must start again."""
from __future__ import annotations

import asyncio

import pytest

pytestmark = pytest.mark.udp   # real MAVLink over loopback UDP

pytest.importorskip("mavsdk")
from link_helpers import free_udp_port, sample_items  # noqa: E402
from lossy_relay import LossyRelay  # noqa: E402
from mavsdk_helpers import mavsdk_vehicle  # noqa: E402
from mtsp_mav.adapters.link.mission_client import download, same_items, upload  # noqa: E402
from mtsp_mav.adapters.link.station import GroundStation  # noqa: E402

BLACKOUT_S = 4.0   # our requests lost this long: well past MAVSDK's transfer timeout


def test_download_survives_mavsdk_dropping_the_transfer():
    port = free_udp_port()
    with mavsdk_vehicle(port):
        items = sample_items(25)

        async def run():
            relay = LossyRelay(("127.0.0.1", port), loss=0.0, dup=0.0, jitter_s=0.0)
            rport = await relay.start()
            try:
                async with GroundStation([f"udpout:127.0.0.1:{rport}"]) as gs:
                    assert await gs.wait_for(lambda: bool(gs.vehicles), 20.0)
                    (sysid,) = list(gs.vehicles)
                    await upload(gs, sysid, items, vehicle="mavsdk")
                    blackouts = []
                    station_handler = gs.links[0].on_message

                    def on_message(link, msg):
                        if msg.get_type() == "MISSION_ITEM_INT" and msg.seq == 10 and not blackouts:
                            blackouts.append(msg.seq)   # once: lose our requests from item 11 on, for a while
                            relay.mute_client = True
                            asyncio.get_running_loop().call_later(BLACKOUT_S, setattr, relay, "mute_client", False)
                        station_handler(link, msg)
                    gs.links[0].on_message = on_message
                    return await download(gs, sysid, vehicle="mavsdk"), blackouts
            finally:
                relay.close()

        got, blackouts = asyncio.run(asyncio.wait_for(run(), 90))
        assert blackouts == [10] and same_items(items, got)
