"""Signing: nothing unauthenticated changes signing state, replays are refused across a restart
(timestamps persisted per stream) and, in the mocks, across source ports."""
from __future__ import annotations

import asyncio
import socket
import time

from link_helpers import free_udp_port
from mtsp_mav.adapters.link.connection import Link, mavlink
from mtsp_mav.adapters.link.signing import Signing, load_timestamps
from sitl_mocks.clock import SimClock
from sitl_mocks.endpoint import UdpLink
import pytest

pytestmark = pytest.mark.udp   # real MAVLink over loopback UDP

KEY = bytes(range(32))
OTHER_KEY = bytes(range(1, 33))
TS_MAX = 2 ** 48 - 1


def _now_ts() -> int:
    return int((time.time() - 1420070400) * 100_000)


def _signer(key: bytes, sysid: int = 1, timestamp: int | None = None) -> mavlink.MAVLink:
    mav = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=1)
    mav.signing.secret_key = key
    mav.signing.sign_outgoing = True
    mav.signing.link_id = 0
    mav.signing.timestamp = _now_ts() if timestamp is None else timestamp
    return mav


def _heartbeat(mav: mavlink.MAVLink, custom_mode: int = 0) -> bytes:
    return bytes(mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA,
                                                   0, custom_mode, 4, 3).pack(mav))


class _Peer:
    """A UDP socket on its own port, sending raw datagrams to `port`."""

    def __init__(self, port: int) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.dest = ("127.0.0.1", port)

    def send(self, data: bytes) -> None:
        self.sock.sendto(data, self.dest)

    def close(self) -> None:
        self.sock.close()


async def _received(link_url: str, signing: Signing, datagrams: list[tuple[_Peer | None, bytes]],
                    marker_mode: int, peers: list[_Peer] | None = None) -> list[int]:
    """Open a Link, send `datagrams` (peer None: the first peer), then a marker heartbeat with
    custom_mode `marker_mode`; the custom modes of the heartbeats the link accepted until the marker."""
    got: list[int] = []
    marker = asyncio.Event()

    def on_message(_link, msg):
        if msg.get_type() == "HEARTBEAT":
            got.append(msg.custom_mode)
            if msg.custom_mode == marker_mode:
                marker.set()

    link = Link(link_url, signing=signing, on_message=on_message)
    link.start(asyncio.get_running_loop())
    try:
        for peer, data in datagrams:
            peer.send(data)
        await asyncio.wait_for(marker.wait(), 10.0)
    finally:
        link.close()
    return got


def test_forged_max_timestamp_does_not_lock_out_the_real_vehicle():
    port = free_udp_port()
    vehicle, forger = _Peer(port), _Peer(port)
    real = _signer(KEY)
    forged = _heartbeat(_signer(OTHER_KEY, timestamp=TS_MAX), custom_mode=666)   # no valid key, from another port
    seq = [(vehicle, _heartbeat(real, 1)), (forger, forged)] + [(vehicle, _heartbeat(real, m)) for m in (2, 3, 4)]
    try:
        got = asyncio.run(_received(f"udpin:127.0.0.1:{port}", Signing(KEY), seq, marker_mode=4))
    finally:
        vehicle.close()
        forger.close()
    assert got == [1, 2, 3, 4]


def test_replay_after_a_restart_is_refused(tmp_path):
    path = tmp_path / "stamps.json"
    port = free_udp_port()
    vehicle = _Peer(port)
    real = _signer(KEY)
    capture = [_heartbeat(real, m) for m in (1, 2, 3)]
    try:
        first = asyncio.run(_received(f"udpin:127.0.0.1:{port}", Signing(KEY, timestamps_path=path),
                                      [(vehicle, d) for d in capture], marker_mode=3))
        assert first == [1, 2, 3] and load_timestamps(path)   # saved on close
        # the station restarts; an attacker replays the capture, then the vehicle sends a new packet
        second = asyncio.run(_received(f"udpin:127.0.0.1:{port}", Signing(KEY, timestamps_path=path),
                                       [(vehicle, d) for d in capture] + [(vehicle, _heartbeat(real, 9))],
                                       marker_mode=9))
    finally:
        vehicle.close()
    assert second == [9]


def test_mock_refuses_signed_bytes_replayed_from_another_port():
    async def go() -> list[int]:
        got: list[int] = []
        marker = asyncio.Event()

        def on_message(msg):
            if msg.get_type() == "HEARTBEAT":
                got.append(msg.custom_mode)
                marker.set() if msg.custom_mode == 9 else None

        link = UdpLink("ap", 1, 1, SimClock(), signing_key=KEY, on_message=on_message)
        port = await link.open()
        gcs, attacker = _Peer(port), _Peer(port)
        try:
            gcs_mav = _signer(KEY, sysid=255)
            arm = _heartbeat(gcs_mav, 1)   # stands for any command: a signed packet the mock obeys
            gcs.send(arm)
            attacker.send(arm)              # the same bytes from a new port
            gcs.send(_heartbeat(gcs_mav, 9))
            await asyncio.wait_for(marker.wait(), 10.0)
        finally:
            gcs.close()
            attacker.close()
            link.close()
        return got

    assert asyncio.run(go()) == [1, 9]
