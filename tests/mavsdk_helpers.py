"""MAVSDK's vehicle side (MissionRawServer) on a loopback port, for tests and bench scripts."""
from __future__ import annotations

import contextlib
from typing import Iterator

from mavsdk import ComponentType, Configuration, Mavsdk
from mavsdk.plugins.mission_raw_server.mission_raw_server import MissionRawServer


@contextlib.contextmanager
def mavsdk_vehicle(port: int, on_mission=None) -> Iterator[MissionRawServer]:
    """A quiet MAVSDK autopilot listening on udpin 127.0.0.1:`port` that accepts missions
    (`on_mission(result, plan, user_data)` is told of each one)."""
    import mavsdk
    mavsdk.log_subscribe(lambda *args: True)
    sdk = Mavsdk(Configuration.create_with_component_type(ComponentType.AUTOPILOT))
    try:
        sdk.add_any_connection(f"udpin://127.0.0.1:{port}")
        server = MissionRawServer(sdk.server_component())
        server.subscribe_incoming_mission(on_mission or (lambda *_: None))
        yield server
    finally:
        sdk.destroy()
