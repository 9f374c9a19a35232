"""Mission transfers that must end, and end right, whatever the peer does: a lost final ACK, ACKs
left over from an earlier transaction, and hostile vehicles (endless or out-of-range requests, a
request every few milliseconds forever), alone and beside a healthy vehicle (issue 17, "A hostile
vehicle stalls the fleet" and the 65535-item / 20 %-loss false failures; issue 12, the lost final
ACK that took ~20 s). Each peer counts what it was sent: that count is the truth checked."""
from __future__ import annotations

import asyncio

import pytest

from link_helpers import free_udp_port, sample_items
from loopback_peers import FAST, SYSID, Peer, with_peer
from mtsp_mav.adapters.link.connection import mavlink as M
from mtsp_mav.adapters.link.mission_client import (FINAL_ACK_RESENDS, STALE_ACKS, MissionError, MissionResultError,
                                          MissionTimeout, Timeouts, download, upload, upload_all)
from mtsp_mav.adapters.link.station import GroundStation

pytestmark = pytest.mark.udp   # real MAVLink over loopback UDP

SAFETY_S = 60.0   # a test-side deadline only: a transfer that never ends fails the test instead of hanging it


def run(coro):
    return asyncio.run(asyncio.wait_for(coro, SAFETY_S))


async def until(predicate) -> None:
    """Let the loop run until `predicate()` holds (bounded by the test's SAFETY_S)."""
    while not predicate():
        await asyncio.sleep(0.005)


class Receiver(Peer):
    """Takes an upload item by item and keeps it; `final_ack` False plays a final ACK that is always
    lost (and, as MAVSDK's side, ignores items after it stored the mission). Serves downloads."""

    final_ack = True

    def __init__(self, gcs_port: int, items: list[dict]) -> None:
        super().__init__(gcs_port, items)
        self.count, self.stored, self.done = 0, [], False
        self.item_sends: dict[int, int] = {}
        self.acks_in: list[int] = []
        Receiver.latest = self

    def on_message(self, msg) -> None:
        kind = msg.get_type()
        if kind == "MISSION_COUNT":
            self.count, self.stored, self.done = msg.count, [], False
            self.request(0)
        elif kind == "MISSION_ITEM_INT":
            self.item_sends[msg.seq] = self.item_sends.get(msg.seq, 0) + 1
            self.take(msg)
        elif kind == "MISSION_REQUEST_LIST":
            self.send(M.MAVLink_mission_count_message(255, 190, len(self.items), 0))
        elif kind == "MISSION_REQUEST_INT" and 0 <= msg.seq < len(self.items):
            self.send_item(msg.seq)
        elif kind == "MISSION_ACK":
            self.acks_in.append(msg.type)

    def request(self, seq: int) -> None:
        self.send(M.MAVLink_mission_request_int_message(255, 190, seq, 0))

    def take(self, msg) -> None:
        if self.done or msg.seq != len(self.stored):
            return
        self.stored.append(msg)
        if len(self.stored) < self.count:
            self.request(len(self.stored))
            return
        self.done = True
        self.items = [{k: getattr(m, k) for k in ("frame", "command", "param1", "param2", "param3", "param4",
                                                  "x", "y", "z")} for m in self.stored]
        if self.final_ack:
            self.send(M.MAVLink_mission_ack_message(255, 190, M.MAV_MISSION_ACCEPTED, 0))


class LostFinalAck(Receiver):
    final_ack = False


def test_an_upload_whose_final_ack_is_lost_is_settled_by_download_after_a_few_resends():
    items = sample_items(5)
    report, peer = run(with_peer(LostFinalAck, [], lambda gs: upload(gs, SYSID, items, timeouts=Timeouts())))
    assert report.verified_by_download and report.count == 5
    assert len(peer.stored) == 5
    # the last item went once, then at most FINAL_ACK_RESENDS more times before the check (was 20+)
    assert peer.item_sends[4] <= 1 + FINAL_ACK_RESENDS


LEFTOVERS = (M.MAV_MISSION_ERROR, M.MAV_MISSION_ERROR, M.MAV_MISSION_INVALID_SEQUENCE, M.MAV_MISSION_NO_SPACE,
             M.MAV_MISSION_OPERATION_CANCELLED, M.MAV_MISSION_ACCEPTED, M.MAV_MISSION_INVALID_PARAM1,
             M.MAV_MISSION_ERROR)


class LeftoverAcks(Receiver):
    """Holds a mission; before it answers the first MISSION_REQUEST_LIST, the ACKs of an earlier
    upload's resent items are still on their way (as ArduPilot's ERRORs after a lossy upload)."""

    def on_message(self, msg) -> None:
        if msg.get_type() == "MISSION_REQUEST_LIST" and not self.transactions:
            self.transactions += 1
            for result in LEFTOVERS:
                self.send(M.MAVLink_mission_ack_message(255, 190, result, 0))
        super().on_message(msg)


def test_acks_left_over_from_an_earlier_transfer_do_not_fail_a_download():
    items = sample_items(5)
    got, _ = run(with_peer(LeftoverAcks, items, lambda gs: download(gs, SYSID, timeouts=FAST)))
    assert [(g["seq"], g["command"], g["x"], g["y"], g["z"]) for g in got] == \
        [(i["seq"], i["command"], i["x"], i["y"], i["z"]) for i in items]


class Refuses(Receiver):
    """Answers every MISSION_REQUEST_LIST with DENIED: a real refusal, not a leftover."""

    def on_message(self, msg) -> None:
        if msg.get_type() == "MISSION_REQUEST_LIST":
            self.transactions += 1
            self.send(M.MAVLink_mission_ack_message(255, 190, M.MAV_MISSION_DENIED, 0))


def test_a_refusal_repeated_to_every_request_still_ends_the_download():
    async def action(gs):
        with pytest.raises(MissionResultError, match="DENIED"):
            await download(gs, SYSID, timeouts=FAST)

    _, peer = run(with_peer(Refuses, [], action))
    assert peer.transactions == STALE_ACKS + 1


class EndlessRequests(Receiver):
    """Asks for item 0 again after every item it gets: the upload never advances."""

    def take(self, msg) -> None:
        self.request(0)


class OutOfRange(Receiver):
    """Asks for an item beyond the count it was given."""

    def on_message(self, msg) -> None:
        if msg.get_type() == "MISSION_COUNT":
            self.count = msg.count
            self.request(msg.count + 3)
            return
        super().on_message(msg)


def test_a_vehicle_that_requests_forever_gets_a_bounded_number_of_items():
    async def action(gs):
        with pytest.raises(MissionError, match="asked for .* items of a 5-item mission") as err:
            await upload(gs, SYSID, sample_items(5), timeouts=FAST)
        await until(lambda: Receiver.latest.acks_in)
        return err.value

    err, peer = run(with_peer(EndlessRequests, [], action))
    assert not isinstance(err, MissionTimeout)          # ended, not retried
    bound = FAST.max_requests(5)
    assert f"asked for {bound + 1} items" in str(err)   # every request up to the bound answered, then ended
    # the items the peer got: those answers, plus any our own resends added when an answer was slow
    # to come back (a loaded machine: 112 once); each resent item draws a request that counts toward
    # the bound, so there are at most as many again
    assert bound <= sum(peer.item_sends.values()) <= 2 * bound
    assert peer.acks_in and peer.acks_in[-1] != M.MAV_MISSION_ACCEPTED   # told the transfer is over


def test_an_out_of_range_request_is_answered_with_an_error_and_ends_the_upload():
    async def action(gs):
        with pytest.raises(MissionError, match="asked for item 8 of a 5-item mission"):
            await upload(gs, SYSID, sample_items(5), timeouts=FAST)
        await until(lambda: Receiver.latest.acks_in)

    _, peer = run(with_peer(OutOfRange, [], action))
    assert peer.item_sends == {}
    assert peer.acks_in == [M.MAV_MISSION_INVALID_SEQUENCE]


class Dribbles(Receiver):
    """Asks for item 0 every 10 ms, forever, whatever it gets (each request looks like progress)."""

    async def beat(self) -> None:
        n = 0
        while True:
            if self.count:
                self.request(0)
            if n % 2 == 0:
                self.send(M.MAVLink_heartbeat_message(M.MAV_TYPE_QUADROTOR, M.MAV_AUTOPILOT_GENERIC, 0, 0, 4, 3))
            n += 1
            await asyncio.sleep(0.01)

    def take(self, msg) -> None:
        pass


def test_every_upload_has_a_bound_in_wall_time():
    patient = Timeouts(step_s=1.0, item_s=0.1, retries=3, patience=10, adaptive=False, requests_per_item=10 ** 6,
                       bound_s=1.0, per_item_s=0.0)

    async def action(gs):
        with pytest.raises(MissionTimeout, match="did not finish within 1 s, its bound for 5 items"):
            await upload(gs, SYSID, sample_items(5), timeouts=patient)
        await until(lambda: Receiver.latest.acks_in)

    _, peer = run(with_peer(Dribbles, [], action))
    assert peer.acks_in[-1:] == [M.MAV_MISSION_OPERATION_CANCELLED]


class CountsOnly(Receiver):
    """Heartbeats and answers MISSION_REQUEST_LIST with a count of 5, but never sends an item: alive, so
    every transaction that times out is restarted."""

    def on_message(self, msg) -> None:
        if msg.get_type() == "MISSION_REQUEST_LIST":
            self.transactions += 1
            self.send(M.MAVLink_mission_count_message(255, 190, 5, 0))
        elif msg.get_type() == "MISSION_ACK":
            self.acks_in.append(msg.type)


def test_every_download_has_a_bound_in_wall_time_restarts_included():
    """The bound of a download is the whole transfer's, as an upload's (README, "Timeouts and retries"):
    it was each transaction's, so restarts multiplied it (a vehicle that heartbeats but never answers
    held `mtsp-mav download` 79 s against a bound of 30 s)."""
    import time
    patient = Timeouts(step_s=1.0, item_s=0.1, retries=3, patience=10, adaptive=False, restarts=5,
                       bound_s=1.0, per_item_s=0.1)

    async def action(gs):
        t0 = time.monotonic()
        with pytest.raises(MissionTimeout, match="download did not finish within 1.5 s, its bound for 5 items"):
            await download(gs, SYSID, timeouts=patient)
        took = time.monotonic() - t0
        await until(lambda: Receiver.latest.acks_in)
        return took

    took, peer = run(with_peer(CountsOnly, [], action))
    assert took < patient.transfer_bound_s(5) + 0.5, took
    assert peer.transactions >= 2                      # it was restarted, and the bound still held
    assert peer.acks_in[-1:] == [M.MAV_MISSION_OPERATION_CANCELLED]


class Healthy(Receiver):
    sysid = 8


def test_a_hostile_vehicle_does_not_hold_up_the_upload_to_another():
    """Two vehicles on one port: the endless requester's upload ends at its bound, the healthy one's
    mission is stored whole, and `upload_all` returns both outcomes."""
    async def go():
        port = free_udp_port()
        async with GroundStation([f"udpin:127.0.0.1:{port}"]) as gs:
            loop = asyncio.get_running_loop()
            peers, beats, transports = [], [], []
            for cls in (EndlessRequests, Healthy):
                transport, peer = await loop.create_datagram_endpoint(lambda cls=cls: cls(port, []),
                                                                      local_addr=("127.0.0.1", 0))
                peers.append(peer)
                transports.append(transport)
                beats.append(asyncio.create_task(peer.beat()))
            try:
                for p in peers:
                    await gs.wait_vehicle(p.sysid, 10.0)
                missions = {SYSID: sample_items(5), Healthy.sysid: sample_items(7)}
                return await upload_all(gs, missions, timeouts=FAST), peers
            finally:
                for b in beats:
                    b.cancel()
                for t in transports:
                    t.close()

    results, (hostile, healthy) = run(go())
    assert isinstance(results[SYSID], MissionError) and "asked for" in str(results[SYSID])
    assert results[Healthy.sysid].count == 7 and not isinstance(results[Healthy.sysid], Exception)
    assert [(m.seq, m.x, m.y) for m in healthy.stored] == [(i["seq"], i["x"], i["y"]) for i in sample_items(7)]
