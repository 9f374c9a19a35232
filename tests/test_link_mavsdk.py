"""The link layer against a real third-party MAVLink implementation: MAVSDK's MissionRawServer."""
import asyncio
import threading

import pytest

pytestmark = pytest.mark.udp   # real MAVLink over loopback UDP

mavsdk = pytest.importorskip("mavsdk")
from mavsdk import ComponentType, Configuration, Mavsdk  # noqa: E402
from mavsdk.plugins.mission_raw_server.mission_raw_server import MissionRawServer, MissionRawServerResult  # noqa: E402

from mtsp_mav.adapters.link.mission_client import upload  # noqa: E402
from mtsp_mav.adapters.link.station import GroundStation  # noqa: E402

from link_helpers import free_udp_port, sample_items  # noqa: E402

FIELDS = ("seq", "frame", "command", "current", "autocontinue", "param1", "param2", "param3", "param4", "x", "y",
          "z", "mission_type")


@pytest.fixture(scope="module", autouse=True)
def quiet_mavsdk():
    mavsdk.log_subscribe(lambda *args: True)
    yield


def test_upload_to_mavsdk_mission_raw_server():
    port = free_udp_port()
    sdk = Mavsdk(Configuration.create_with_component_type(ComponentType.AUTOPILOT))
    received: list = []
    got = threading.Event()
    try:
        sdk.add_any_connection(f"udpin://127.0.0.1:{port}")
        server = MissionRawServer(sdk.server_component())

        def on_mission(result, plan, _ud):
            received.append((result, plan))
            got.set()

        server.subscribe_incoming_mission(on_mission)
        items = sample_items(25)

        async def run():
            async with GroundStation([f"udpout:127.0.0.1:{port}"]) as gs:
                # MAVSDK learns our address from our heartbeat, then answers with its own
                await gs.wait_for(lambda: any(v.autopilot == 0 for v in gs.vehicles.values()), 10.0)
                (sysid,) = [s for s, v in gs.vehicles.items()]
                assert gs.vehicles[sysid].dialect == "generic"
                report = await upload(gs, sysid, items, vehicle="mavsdk")
                return report

        report = asyncio.run(asyncio.wait_for(run(), 60))
        assert got.wait(10), "MAVSDK never reported an incoming mission"
        assert report.count == 25
        result, plan = received[-1]
        assert result == MissionRawServerResult.SUCCESS, result
        assert len(plan.mission_items) == len(items)
        for sent, item in zip(items, plan.mission_items):
            for f in FIELDS:
                a, b = sent[f], getattr(item, f)
                if isinstance(a, float):
                    assert abs(a - b) <= 1e-6 * max(1.0, abs(a)), (sent["seq"], f, a, b)
                elif f != "current":
                    assert a == b, (sent["seq"], f, a, b)
    finally:
        sdk.destroy()
