"""One ground station, several links and vehicles; lost links; COMMAND_INT (real UDP on 127.0.0.1)."""
import asyncio
import dataclasses
import os
import threading
import time

import pytest

from mtsp_mav.adapters.link import commands
from mtsp_mav.adapters.link.commands import CommandError
from mtsp_mav.adapters.link.connection import mavlink
from mtsp_mav.adapters.link.mission_client import same_items, upload, upload_all
from mtsp_mav.adapters.link.telemetry import StreamKeeper
from mtsp_mav.adapters.link.station import GroundStation
from mtsp_mav.core.scenario import scenario_from_dict
from sitl_mocks.fleet import MockFleet

from link_helpers import free_udp_port, sample_items

pytestmark = pytest.mark.udp   # real MAVLink over loopback UDP

os.environ["MAVLINK20"] = "1"
from pymavlink import mavutil  # noqa: E402


def _scenario(name, vehicles):
    return scenario_from_dict({"name": name, "origin": {"lat": 47.397742, "lon": 8.545594, "alt": 488.0},
                               "vehicles": vehicles,
                               "targets": [{"id": "T", "position": [100.0, 0.0], "velocity": [0.0, 1.0]}]})


AP = _scenario("multi-a", [{"id": "a", "sysid": 3, "speed": 10.0, "autopilot": "ardupilot"}])
PX = _scenario("multi-b", [{"id": "b", "sysid": 4, "speed": 10.0, "autopilot": "px4"}])
BOTH = _scenario("multi-ab", [{"id": "a", "sysid": 5, "speed": 10.0, "autopilot": "ardupilot"},
                              {"id": "b", "sysid": 6, "speed": 10.0, "start": [10.0, 0.0], "autopilot": "px4"}])


def run(coro, timeout=60):
    return asyncio.run(asyncio.wait_for(coro, timeout))


def stored(fleet, vid):
    return [dataclasses.asdict(i) for i in fleet.stored_items(vid)]


def test_two_urls_two_fleets_both_seen_and_uploaded():
    """Two separate processes' worth of vehicles, each on its own port, one GroundStation with two URLs."""
    with MockFleet(AP, speedup=1.0, seed=5) as fa, MockFleet(PX, speedup=1.0, seed=6) as fb:
        missions = {3: sample_items(20), 4: sample_items(33)[1:]}

        async def go():
            async with GroundStation([fa.endpoints["a"].url, fb.endpoints["b"].url]) as gs:
                await gs.wait_vehicle(3, 10)
                await gs.wait_vehicle(4, 10)
                links = {s: gs.vehicles[s].link.url for s in (3, 4)}
                return links, await upload_all(gs, missions)

        links, results = run(go())
        assert links == {3: fa.endpoints["a"].url, 4: fb.endpoints["b"].url}   # each reached over its own link
        assert all(not isinstance(r, Exception) for r in results.values()), results
        assert same_items(missions[3], stored(fa, "a"), "ardupilot")
        assert same_items([{**it, "seq": i} for i, it in enumerate(missions[4])], stored(fb, "b"), "px4")


def test_one_udpin_port_receiving_a_pushing_fleet():
    """Like SITL's --out: the fleet pushes to our port; vehicles are told apart by source sysid."""
    port = free_udp_port()
    with MockFleet(BOTH, speedup=1.0, seed=7, gcs=("127.0.0.1", port)) as fleet:
        first, second = sample_items(15), sample_items(28)[1:]

        async def go():
            async with GroundStation([f"udpin:127.0.0.1:{port}"]) as gs:
                await gs.wait_vehicle(5, 10)
                await gs.wait_vehicle(6, 10)
                assert gs.vehicles[5].link is gs.vehicles[6].link
                ra = await upload(gs, 5, first)
                rb = await upload(gs, 6, second)
                return gs.vehicles[5].dialect, gs.vehicles[6].dialect, ra, rb

        da, db, ra, rb = run(go())
        assert (da, db) == ("ardupilot", "px4")
        assert ra.count == 15 and rb.count == 27 and ra.opaque_id != rb.opaque_id
        assert same_items(first, stored(fleet, "a"), "ardupilot")
        assert same_items([{**it, "seq": i} for i, it in enumerate(second)], stored(fleet, "b"), "px4")


@pytest.mark.parametrize("how", ["heartbeat_stops", "link_dies"])
def test_lost_after_silence_and_back_when_heartbeats_return(how):
    with MockFleet(BOTH, speedup=1.0, seed=8) as fleet:
        async def go():
            async with GroundStation([fleet.endpoints["a"].url, fleet.endpoints["b"].url],
                                     link_timeout_s=1.5) as gs, StreamKeeper(gs):   # (telemetry is asked for)
                await gs.wait_vehicle(5, 10)
                await gs.wait_vehicle(6, 10)
                assert not gs.link_lost(gs.vehicles[5])
                t0 = time.monotonic()
                if how == "heartbeat_stops":
                    fleet.stop_heartbeat_at("a")          # telemetry goes on; only HEARTBEAT stops
                else:
                    fleet.kill_link_at("a")
                # Measured from the last heartbeat (up to a period before t0), at the moment `lost` is
                # first seen: inside the predicate, which runs on the wake-up `_mark_lost` schedules,
                # before the reader can take another packet. (Measured after wait_for returned, as
                # before, a heartbeat processed in between moved last_heartbeat_s and gave ~0 s.)
                seen: list[float] = []

                def lost_now() -> bool:
                    v = gs.vehicles[5]
                    if gs.link_lost(v) and not seen:
                        seen.append(time.monotonic() - v.last_heartbeat_s)
                    return gs.link_lost(v)
                assert await gs.wait_for(lost_now, 5.0)
                lost_after = seen[0]
                if how == "heartbeat_stops":   # telemetry goes on: some packet comes after the stop
                    heard_meanwhile = await gs.wait_for(lambda: gs.heard_since(5, t0 + 0.2), 5.0)
                else:                          # nothing at all after the link died
                    heard_meanwhile = gs.heard_since(5, t0 + 0.2)
                assert not gs.link_lost(gs.vehicles[6])              # the other vehicle is unaffected
                if how == "heartbeat_stops":
                    fleet._call(lambda: setattr(fleet.vehicles["a"], "heartbeat_stop_at", None))
                else:
                    fleet.restore_link("a")
                assert await gs.wait_for(lambda: not gs.link_lost(gs.vehicles[5]), 5.0)
                return lost_after, heard_meanwhile, gs.link_lost(gs.vehicles[6])

        lost_after, heard_meanwhile, other_lost = run(go())
        assert lost_after >= 1.5 - 0.01   # never before link_timeout_s after the last heartbeat (and within 5 s: wait_for)
        assert heard_meanwhile == (how == "heartbeat_stops")
        assert not other_lost


class _FakeVehicle:
    """A raw pymavlink vehicle that records COMMAND_INTs, drops the first one, ACKs the rest."""

    def __init__(self, sysid=9, result=mavlink.MAV_RESULT_ACCEPTED):
        self.port = free_udp_port()
        self.conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{self.port}", source_system=sysid,
                                               source_component=1)
        self.sysid, self.result = sysid, result
        self.got = []
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)

    def _run(self):
        next_hb = 0.0
        while not self.stop.is_set():
            if time.monotonic() >= next_hb and self.conn.clients:
                self.conn.mav.heartbeat_send(mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_GENERIC, 0, 0, 4)
                next_hb = time.monotonic() + 0.2
            msg = self.conn.recv_match(type="COMMAND_INT", blocking=True, timeout=0.05)
            if msg is None or msg.target_system != self.sysid:
                continue
            self.got.append(msg)
            if len(self.got) > 1:
                self.conn.mav.command_ack_send(msg.command, self.result)

    def __enter__(self):
        self.thread.start()
        return self

    def __exit__(self, *exc):
        self.stop.set()
        self.thread.join(5)
        self.conn.close()


@pytest.mark.parametrize("result", [mavlink.MAV_RESULT_ACCEPTED, mavlink.MAV_RESULT_DENIED])
def test_command_int_reposition_exact_position_and_retry(result):
    lat, lon = 473977421, 85455943          # 1e-7 degree steps a float32 COMMAND_LONG could not carry

    async def go():
        async with GroundStation([f"udpout:127.0.0.1:{fake.port}"]) as gs:
            await gs.wait_vehicle(9, 10)
            return await commands.reposition(gs, 9, lat, lon, 42.5, speed_mps=7.0, timeout_s=0.3, retries=3)

    with _FakeVehicle(result=result) as fake:
        if result == mavlink.MAV_RESULT_ACCEPTED:
            assert run(go()) == mavlink.MAV_RESULT_ACCEPTED
        else:
            with pytest.raises(CommandError) as err:
                run(go())
            assert err.value.result == result and "MAV_CMD_DO_REPOSITION refused" in str(err.value)
        got = list(fake.got)
    assert len(got) == 2                                      # first one dropped, resent, answered
    for m in got:
        assert (m.command, m.frame, m.x, m.y) == (mavlink.MAV_CMD_DO_REPOSITION,
                                                  mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, lat, lon)
        assert m.z == pytest.approx(42.5) and m.param1 == pytest.approx(7.0)
        assert int(m.param2) == mavlink.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE


def test_command_int_against_mock_autopilot():
    """The mock treats COMMAND_INT like COMMAND_LONG: a known command is accepted, an unknown one refused."""
    with MockFleet(AP, speedup=1.0, seed=9) as fleet:
        async def go():
            async with GroundStation([fleet.endpoints["a"].url]) as gs:
                await gs.wait_vehicle(3, 10)
                ok = await commands.command_int(gs, 3, mavlink.MAV_CMD_DO_CHANGE_SPEED, (1.0, 12.0, -1.0))
                with pytest.raises(CommandError) as err:
                    await commands.reposition(gs, 3, 473977420, 85455940, 30.0)
                return ok, err.value.result

        ok, refused = run(go())
        speed = fleet.vehicle("a").speed
    assert ok == mavlink.MAV_RESULT_ACCEPTED and refused == mavlink.MAV_RESULT_UNSUPPORTED
    assert speed == pytest.approx(12.0)                          # the mock really took the new speed


def test_lost_final_acks_are_settled_by_download_under_loss():
    """At 30% loss some final ACKs are lost: ArduPilot answers the resent last item with ERROR (as
    it does after storing), and the check by download (itself under loss, with those stale ERRORs
    still arriving) must settle every such upload as stored, never as a failure."""
    with MockFleet(AP, speedup=1.0, seed=12) as fleet:
        async def go():
            out = []
            async with GroundStation([fleet.endpoints["a"].url]) as gs:
                await gs.wait_vehicle(3, 10)
                for k in range(40):
                    mission = sample_items(4 + k % 3)
                    fleet.set_link_faults("a", loss=0.3)
                    report = await upload(gs, 3, mission)
                    fleet.clear_faults("a")
                    out.append((report, same_items(mission, stored(fleet, "a"), "ardupilot")))
                    if sum(r.verified_by_download for r, _ in out) >= 2:
                        break
            return out

        results = run(go(), timeout=90)
    assert all(ok for _, ok in results)
    assert sum(r.verified_by_download for r, _ in results) >= 2, [r.verified_by_download for r, _ in results]
