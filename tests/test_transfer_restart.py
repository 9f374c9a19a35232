"""Mission transfers against hand-written peers on loopback that behave as real ones do: a peer
that drops a transaction after its own timeout (as MAVSDK's vehicle side does) and ignores further
requests until a new MISSION_REQUEST_LIST / MISSION_COUNT, and a peer sending impossible items."""
from __future__ import annotations

import asyncio
import math

import pytest

from link_helpers import sample_items
from loopback_peers import FAST, SYSID, Peer, with_peer
from mtsp_mav.adapters.link.connection import mavlink as M
from mtsp_mav.adapters.link.mission_client import MissionError, MissionTimeout, download, upload

pytestmark = pytest.mark.udp   # real MAVLink over loopback UDP


class ForgetfulServer(Peer):
    """Serves its mission, but in its first transaction stops answering after item `forget_after`."""

    forget_after = 2

    def on_message(self, msg) -> None:
        kind = msg.get_type()
        if kind == "MISSION_REQUEST_LIST":
            self.transactions += 1
            self.send(M.MAVLink_mission_count_message(255, 190, len(self.items), 0))
        elif kind in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
            if self.transactions == 1 and msg.seq > self.forget_after:
                return   # timed out on its side: this transfer is over for it
            self.send_item(msg.seq)


class ForgetfulReceiver(Peer):
    """Takes an upload, but in its first transaction stops requesting after item `forget_after`."""

    forget_after = 2

    def __init__(self, gcs_port: int, items: list[dict]) -> None:
        super().__init__(gcs_port, items)
        self.count = 0
        self.stored: list = []
        self.done = False

    def on_message(self, msg) -> None:
        kind = msg.get_type()
        if kind == "MISSION_REQUEST_LIST":   # what it holds: the last complete upload (none yet)
            self.send(M.MAVLink_mission_count_message(255, 190, len(self.items) if self.done else 0, 0))
        elif kind == "MISSION_REQUEST_INT" and self.done:
            self.send_item(msg.seq)
        elif kind == "MISSION_COUNT":
            self.transactions += 1
            self.count, self.stored = msg.count, []
            self.send(M.MAVLink_mission_request_int_message(255, 190, 0, 0))
        elif kind == "MISSION_ITEM_INT" and msg.seq == len(self.stored):
            if self.transactions == 1 and msg.seq >= self.forget_after:
                return
            self.stored.append(msg)
            if len(self.stored) == self.count:
                self.done = True
                self.send(M.MAVLink_mission_ack_message(255, 190, M.MAV_MISSION_ACCEPTED, 0))
            else:
                self.send(M.MAVLink_mission_request_int_message(255, 190, len(self.stored), 0))


def test_download_restarts_a_transaction_the_peer_dropped():
    items = sample_items(6)
    got, peer = asyncio.run(with_peer(ForgetfulServer, items, lambda gs: download(gs, SYSID, timeouts=FAST)))
    assert [(g["seq"], g["command"], g["x"], g["y"]) for g in got] == \
        [(i["seq"], i["command"], i["x"], i["y"]) for i in items]
    assert peer.transactions == 2


def test_upload_restarts_a_transaction_the_peer_dropped():
    items = sample_items(6)
    report, peer = asyncio.run(with_peer(ForgetfulReceiver, items, lambda gs: upload(gs, SYSID, items, timeouts=FAST)))
    assert report.count == 6 and peer.transactions == 2
    assert [(m.seq, m.command, m.x, m.y) for m in peer.stored] == [(i["seq"], i["command"], i["x"], i["y"]) for i in items]


def test_restarts_are_bounded():
    class Forgets(ForgetfulServer):
        def on_message(self, msg):
            if msg.get_type() == "MISSION_REQUEST_LIST":
                self.transactions += 1
                self.send(M.MAVLink_mission_count_message(255, 190, len(self.items), 0))
            elif msg.seq <= self.forget_after:   # every transaction is dropped
                self.send_item(msg.seq)

    async def action(gs):
        with pytest.raises(MissionTimeout, match="item 3.*restarted 2 times"):
            await download(gs, SYSID, timeouts=FAST)

    _, peer = asyncio.run(with_peer(Forgets, sample_items(6), action))
    assert peer.transactions == 1 + FAST.restarts


@pytest.mark.parametrize("field,value,legacy", [("x", math.nan, True), ("y", math.inf, True), ("z", math.nan, False),
                                                ("z", -math.inf, False), ("param1", math.inf, False)])
def test_download_of_impossible_items_is_a_one_line_error(field, value, legacy):
    class Bad(ForgetfulServer):
        def on_message(self, msg):
            if msg.get_type() == "MISSION_REQUEST_LIST":
                self.send(M.MAVLink_mission_count_message(255, 190, 3, 0))
            elif msg.seq != 1:
                self.send_item(msg.seq)
            else:
                vals = {"param1": 0.0, "x": 47.39, "y": 8.54, "z": 30.0, field: value}
                cls = M.MAVLink_mission_item_message if legacy else M.MAVLink_mission_item_int_message
                xy = (vals["x"], vals["y"]) if legacy else (473900000 if field != "x" else 0, 85400000)
                self.send(cls(255, 190, 1, 6, 16, 0, 1, vals["param1"], 0.0, 0.0, math.nan, *xy, vals["z"], 0))

    async def action(gs):
        with pytest.raises(MissionError, match=f"^vehicle sysid {SYSID}: mission download item 1: field {field} is"):
            await download(gs, SYSID, timeouts=FAST)

    asyncio.run(with_peer(Bad, sample_items(3), action))
