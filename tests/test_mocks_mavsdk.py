"""A real third-party MAVLink implementation (MAVSDK's C++ core) as the ground station."""
from __future__ import annotations

import math
import socket
import time

import pytest

pytestmark = pytest.mark.udp   # real MAVLink over loopback UDP

mavsdk = pytest.importorskip("mavsdk")
from mavsdk import ComponentType, Configuration, Mavsdk  # noqa: E402
from mavsdk.plugins.mission_raw import MissionItem, MissionRaw  # noqa: E402
from mavsdk.plugins.telemetry import Telemetry  # noqa: E402

from mocks_helpers import scenario  # noqa: E402
from mtsp_mav.core.geodesy import Origin  # noqa: E402
from sitl_mocks import MockFleet  # noqa: E402

ORIGIN = Origin(47.397742, 8.545594, 488.0)
FIELDS = ("seq", "frame", "command", "current", "autocontinue", "param1", "param2", "param3", "param4", "x", "y", "z",
          "mission_type")

mavsdk.log_subscribe(lambda level, message, file, line: True)


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _items():
    out = [MissionItem(0, 6, 22, 1, 1, 0.0, 0.0, 0.0, float("nan"), 0, 0, 20.0, 0),
           MissionItem(1, 2, 178, 0, 1, 1.0, 6.0, -1.0, 0.0, 0, 0, 0.0, 0)]
    for k in range(2, 6):
        lat, lon, _ = ORIGIN.to_geodetic(40.0 * k, 15.0 * k)
        out.append(MissionItem(k, 6, 16, 0, 1, 0.0, 2.0, 0.0, float("nan"), round(lat * 1e7), round(lon * 1e7),
                               20.0 + k, 0))
    out.append(MissionItem(6, 2, 20, 0, 1, 0.0, 0.0, 0.0, 0.0, 0, 0, 0.0, 0))
    return out


def _value(item, f):
    return getattr(item, f)


def _same(a, b) -> bool:
    return a == b or (isinstance(a, float) and math.isnan(a) and math.isnan(b))


@pytest.mark.parametrize("how", ["gcs-push", "udpout"])
def test_mavsdk_uploads_downloads_and_reads_position(how):
    port = _free_udp_port()
    sc = scenario([{"id": "uav1", "speed": 10.0, "autopilot": "px4", "start": [30.0, -40.0]}])
    with MockFleet(sc, speedup=5, seed=0, gcs=("127.0.0.1", port) if how == "gcs-push" else None) as fleet:
        sdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
        try:
            url = f"udpin://127.0.0.1:{port}" if how == "gcs-push" else fleet.endpoints["uav1"].mavsdk_url
            assert sdk.add_any_connection(url).name == "SUCCESS"
            system = sdk.first_autopilot(10.0)
            assert system is not None
            mission = MissionRaw(system)
            sent = _items()
            mission.upload_mission(sent)
            truth = fleet.vehicle("uav1")
            got = mission.download_mission()
            assert len(got) == len(sent) == len(truth.items)
            for s, g, t in zip(sent, got, truth.items):
                for f in FIELDS:
                    assert _same(_value(s, f), _value(g, f)), (s.seq, f)
                    assert _same(_value(s, f), getattr(t, f)), (s.seq, f)
            telemetry = Telemetry(system)
            positions = []
            telemetry.subscribe_position(lambda p, _ud: positions.append(p))
            deadline = time.monotonic() + 10
            while len(positions) < 3 and time.monotonic() < deadline:
                time.sleep(0.05)
            assert len(positions) >= 3
            p = positions[-1]
            lat, lon, alt = ORIGIN.to_geodetic(30.0, -40.0, 0.0)
            assert p.latitude_deg == pytest.approx(lat, abs=2e-7)
            assert p.longitude_deg == pytest.approx(lon, abs=2e-7)
            assert p.relative_altitude_m == pytest.approx(0.0, abs=0.01)
            assert p.absolute_altitude_m == pytest.approx(alt, abs=0.01)
        finally:
            sdk.destroy()


def test_mavsdk_against_ardupilot_dialect_sees_home_at_seq_0():
    port = _free_udp_port()
    sc = scenario([{"id": "uav1", "speed": 10.0, "autopilot": "ardupilot"}])
    with MockFleet(sc, speedup=5, seed=0, gcs=("127.0.0.1", port)) as fleet:
        sdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
        try:
            sdk.add_any_connection(f"udpin://127.0.0.1:{port}")
            system = sdk.first_autopilot(10.0)
            assert system is not None
            mission = MissionRaw(system)
            sent = _items()
            sent[0] = MissionItem(0, 0, 16, 1, 1, 0.0, 0.0, 0.0, 0.0, 0, 0, 0.0, 0)  # placeholder home
            mission.upload_mission(sent)
            got = mission.download_mission()
            assert len(got) == len(sent)
            assert (got[0].x, got[0].y) == (round(ORIGIN.lat * 1e7), round(ORIGIN.lon * 1e7))  # vehicle's home
            for s, g in zip(sent[2:6], got[2:6]):
                assert (g.frame, g.command, g.x, g.y, g.z) == (3, 16, s.x, s.y, s.z)  # 6 -> 3 on download
            assert [(g.command, g.param2) for g in got[1:2]] == [(178, 6.0)]
            assert fleet.vehicle("uav1").items[1].command == 178
        finally:
            sdk.destroy()
