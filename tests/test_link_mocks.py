"""The link layer against the project's mock autopilots over real UDP: clean and faulty links."""
import asyncio
import time

import pytest

from mtsp_mav.adapters.link import commands
from mtsp_mav.adapters.link.commands import CommandError
from mtsp_mav.adapters.link.connection import mavlink
from mtsp_mav.adapters.link.mission_client import (MissionResultError, MissionTimeout, Timeouts, download, same_items,
                                          set_current, upload, upload_all)
from mtsp_mav.adapters.link.signing import Signing
from mtsp_mav.adapters.link.station import GroundStation
from sitl_mocks.fleet import MockFleet

from link_helpers import ardupilot_and_px4, sample_items

pytestmark = pytest.mark.udp   # real MAVLink over loopback UDP

SCENARIO = ardupilot_and_px4("link-test")


def as_dicts(items):
    from dataclasses import asdict
    return [asdict(i) for i in items]


async def station(fleet, *ids, **kw):
    gs = GroundStation([fleet.endpoints[i].url for i in ids], **kw)
    await gs.start()
    for i in ids:
        await gs.wait_vehicle(fleet.endpoints[i].sysid, 10)
    return gs


def run(coro, timeout=90):
    return asyncio.run(asyncio.wait_for(coro, timeout))


async def upload_to_ap(fleet, items):
    """Upload `items` to the ArduPilot mock through a ground station of its own."""
    gs = await station(fleet, "ap")
    try:
        return await upload(gs, 1, items, vehicle="ap")
    finally:
        await gs.close()


@pytest.fixture
def fleet():
    with MockFleet(SCENARIO, speedup=1.0, seed=1) as f:
        yield f


def test_clean_upload_download_and_ground_truth(fleet):
    items = sample_items(40)

    async def go():
        gs = await station(fleet, "ap")
        try:
            report = await upload(gs, 1, items, vehicle="ap")
            back = await download(gs, 1, vehicle="ap")
            return report, back
        finally:
            await gs.close()

    report, back = run(go())
    assert report.count == 40 and report.resends == 0 and not report.verified_by_download
    assert same_items(items, back, "ardupilot")
    assert same_items(items, as_dicts(fleet.stored_items("ap")), "ardupilot")   # what the vehicle really stores
    assert report.opaque_id == 0   # ArduCopter (the SITL build) has no opaque mission ids


def test_upload_survives_loss_duplication_reordering(fleet):
    fleet.set_link_faults("ap", loss=0.3, duplicate=0.2, reorder=0.2)
    items = sample_items(60)

    report = run(upload_to_ap(fleet, items))
    assert report.resends > 0
    fleet.clear_faults("ap")
    assert same_items(items, as_dicts(fleet.stored_items("ap")), "ardupilot")


def test_rejected_upload_names_vehicle_and_result_and_keeps_old_mission(fleet):
    first, second = sample_items(10), sample_items(20)

    async def go():
        gs = await station(fleet, "ap")
        try:
            await upload(gs, 1, first, vehicle="ap")
            fleet.reject_next_upload("ap", mavlink.MAV_MISSION_DENIED)   # (a NO_SPACE alone is retried)
            with pytest.raises(MissionResultError) as err:
                await upload(gs, 1, second, vehicle="ap")
            return err.value
        finally:
            await gs.close()

    err = run(go())
    assert err.result == mavlink.MAV_MISSION_DENIED
    assert "vehicle ap" in str(err) and "MAV_MISSION_DENIED" in str(err)
    assert same_items(first, as_dicts(fleet.stored_items("ap")), "ardupilot")


def test_vehicle_silent_mid_upload_times_out_without_hanging(fleet):
    old, new = sample_items(8), sample_items(150)
    quick = Timeouts(step_s=0.3, item_s=0.1, retries=3)

    async def go():
        gs = await station(fleet, "ap")
        try:
            await upload(gs, 1, old, vehicle="ap")
            with gs.listen(1, "MISSION_REQUEST_INT", "MISSION_REQUEST") as q:   # (ArduPilot asks with the legacy one)
                task = asyncio.create_task(upload(gs, 1, new, vehicle="ap", timeouts=quick))
                while (await q.get()).seq < 20:
                    pass
                fleet.kill_link_at("ap")
                t0 = time.monotonic()
                with pytest.raises(MissionTimeout) as err:
                    await task
                return time.monotonic() - t0, err.value
        finally:
            await gs.close()

    elapsed, err = run(go(), timeout=30)
    assert elapsed < 5.0
    assert "vehicle ap" in str(err) and "timed out" in str(err)
    fleet.restore_link("ap")
    assert same_items(old, as_dicts(fleet.stored_items("ap")), "ardupilot")   # never left without a valid mission


def test_parallel_uploads_to_two_vehicles(fleet):
    missions = {1: sample_items(30), 2: sample_items(45)[1:]}   # PX4 has no home item

    async def go():
        gs = await station(fleet, "ap", "px")
        try:
            return await upload_all(gs, missions, names={1: "ap", 2: "px"})
        finally:
            await gs.close()

    results = run(go())
    assert all(not isinstance(r, Exception) for r in results.values()), results
    assert same_items([{**it, "seq": i} for i, it in enumerate(missions[1])], as_dicts(fleet.stored_items("ap")), "ardupilot")
    assert same_items([{**it, "seq": i} for i, it in enumerate(missions[2])], as_dicts(fleet.stored_items("px")), "px4")


def test_commands_modes_and_refusals(fleet):
    async def go():
        gs = await station(fleet, "ap", "px")
        try:
            # no mission yet: MISSION_START is refused, as a real autopilot refuses it
            await commands.set_mode(gs, 1, "GUIDED", vehicle="ap")
            await commands.arm(gs, 1, vehicle="ap")
            with pytest.raises(CommandError) as refused:
                await commands.mission_start(gs, 1, vehicle="ap")
            await upload(gs, 1, sample_items(6), vehicle="ap")
            await commands.mission_start(gs, 1, vehicle="ap")
            await gs.wait_for(lambda: commands.mode_name(gs.vehicles[1]) == "AUTO", 5)
            await set_current(gs, 1, 4, vehicle="ap")
            await commands.set_mode(gs, 2, "LOITER", vehicle="px")
            await gs.wait_for(lambda: commands.mode_name(gs.vehicles[2]) == "LOITER", 5)
            return refused.value, commands.mode_name(gs.vehicles[1]), commands.mode_name(gs.vehicles[2]), \
                gs.vehicles[1].armed, gs.vehicles[1].mission_seq
        finally:
            await gs.close()

    refused, ap_mode, px_mode, armed, seq = run(go())
    assert refused.result is not None and "MAV_CMD_MISSION_START" in str(refused)
    assert ap_mode == "AUTO" and px_mode == "LOITER" and armed
    assert fleet.vehicle("px").mode is not None
    assert seq == 4 or fleet.vehicle("ap").current_seq >= 4


def test_px4_set_current_without_confirm_sends_the_message_and_the_vehicle_takes_it(fleet):
    """PX4 answers the set-current command UNSUPPORTED (as PX4 SITL): with confirm=False the one
    MISSION_SET_CURRENT goes out and the call returns; the vehicle's MISSION_CURRENT then shows it."""
    async def go():
        gs = await station(fleet, "px")
        try:
            await upload(gs, 2, sample_items(6), vehicle="px")
            await set_current(gs, 2, 3, vehicle="px", confirm=False)
            shown = await gs.wait_for(lambda: gs.vehicles[2].mission_seq == 3, 10)
            return shown, fleet.vehicle("px").current_seq
        finally:
            await gs.close()

    assert run(go()) == (True, 3)


def test_signed_vehicle_ignores_unsigned_upload_but_accepts_signed():
    key = bytes(range(32))
    with MockFleet(SCENARIO, speedup=1.0, seed=2, signing_keys={"ap": key}) as fleet:
        items = sample_items(12)
        quick = Timeouts(step_s=0.3, item_s=0.1, retries=2, patience=3)

        async def unsigned():
            gs = GroundStation([fleet.endpoints["ap"].url])
            await gs.start()
            try:
                await gs.wait_for(lambda: 1 in gs.vehicles, 2.0)
                with pytest.raises(MissionTimeout):
                    await upload(gs, 1, items, vehicle="ap", timeouts=quick)
            finally:
                await gs.close()

        async def signed():
            gs = await station(fleet, "ap", signing=Signing(key))
            try:
                return await upload(gs, 1, items, vehicle="ap")
            finally:
                await gs.close()

        run(unsigned())
        assert len(fleet.stored_items("ap")) == 0
        run(signed())
        assert same_items(items, as_dicts(fleet.stored_items("ap")), "ardupilot")


def test_no_space_while_storage_starts_is_retried_by_the_link(fleet):
    """ArduCopter answers NO_SPACE for a second or two after boot (measured on SITL); one such
    refusal must not fail the upload, and the stored mission is the one sent."""
    fleet.reject_next_upload("ap", 4)
    items = sample_items(5)

    report = run(upload_to_ap(fleet, items))
    assert report.count == 5
    assert same_items(items, as_dicts(fleet.stored_items("ap")), "ardupilot")


def test_px4_mock_refuses_an_early_arm_as_px4_sitl_and_the_reason_is_one_reassembled_line():
    """PX4 SITL (tests/test_sitl_px4.py): TEMPORARILY_REJECTED, then "Arming denied: Resolve system
    health failures first" in two chunks and the failing check; the start code reports both."""
    from mtsp_mav.adapters.link.start import StartError, arm_when_able
    from mtsp_mav.core.scenario import scenario_from_dict

    sc = scenario_from_dict({"name": "px4-early", "origin": {"lat": 47.397742, "lon": 8.545594, "alt": 488.0},
                             "vehicles": [{"id": "px", "sysid": 2, "speed": 10.0, "autopilot": "px4"}],
                             "targets": [{"id": "T", "position": [100.0, 0.0]}],
                             "sim": {"vehicles": {"px": {"armable_after": 600.0}}}})

    async def go(f):
        gs = await station(f, "px")
        try:
            with pytest.raises(CommandError) as refused:
                await commands.arm(gs, 2, retries=0)
            with pytest.raises(StartError) as exc:
                await arm_when_able(gs, 2, vehicle="px", timeout_s=1.0)
            return refused.value.result, str(exc.value)
        finally:
            await gs.close()
    with MockFleet(sc, speedup=1.0, seed=1) as f:
        result, line = run(go(f))
    assert result == mavlink.MAV_RESULT_TEMPORARILY_REJECTED
    assert line == ("vehicle px: not armable after 1 s: Arming denied: Resolve system health failures first; "
                    "Preflight Fail: heading estimate not stable")


@pytest.mark.parametrize("rejections, ready_s, started", [(3, 30.0, True), (1000, 3.0, False)])
def test_a_px4_mission_start_temporarily_rejected_is_tried_again_until_the_ready_deadline(rejections, ready_s,
                                                                                           started):
    """PX4 SITL under load answered MISSION_START with TEMPORARILY_REJECTED ("Switching to Mission is
    currently not available"); MAVLink says retrying later should work, so the start tries again until
    its deadline and only then reports the vehicle's reason."""
    from mtsp_mav.adapters.link.start import StartError, start_mission
    from mtsp_mav.core.scenario import scenario_from_dict

    sc = scenario_from_dict({"name": "px4-busy", "origin": {"lat": 47.397742, "lon": 8.545594, "alt": 488.0},
                             "vehicles": [{"id": "px", "sysid": 2, "speed": 10.0, "autopilot": "px4"}],
                             "targets": [{"id": "T", "position": [100.0, 0.0]}],
                             "sim": {"vehicles": {"px": {"start_rejections": rejections, "disarm_delay": 0.0}}}})

    async def go(f):
        gs = await station(f, "px")
        try:
            await upload(gs, 2, sample_items(6), vehicle="px")
            try:
                await start_mission(gs, 2, vehicle="px", ready_timeout_s=ready_s)
            except StartError as exc:
                return str(exc)
            return None
        finally:
            await gs.close()
    with MockFleet(sc, speedup=1.0, seed=1) as f:
        error = run(go(f))
        truth = f.vehicle("px")
    if started:
        assert error is None and truth.armed and truth.mode == "AUTO"
    else:
        assert error == "vehicle px: mission start refused: Switching to Mission is currently not available"
        assert truth.mode != "AUTO"
