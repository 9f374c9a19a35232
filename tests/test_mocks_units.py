"""Pure, socket-free tests of the mock building blocks: clock, faults, mission server,
kinematics, vehicle logic (dialects), target motion and the sim: schema."""
from __future__ import annotations

import math
import time

import pytest

from mocks_helpers import M, item, scenario
from mtsp_mav.core.geodesy import Origin
from mtsp_mav.core.scenario import ScenarioError
from sitl_mocks.clock import SimClock
from sitl_mocks.config import sim_config, target_sysid_of
from sitl_mocks.faults import FaultPipe, LinkFaults
from sitl_mocks.kinematics import PointMass
from sitl_mocks.mission_server import MissionServer
from sitl_mocks.targets import Legs, Track, TargetSim, TrackCsvError, read_track_csv
from sitl_mocks.vehicle import VehicleSim
from sitl_mocks.wire import extension_u32

ORIGIN = Origin(47.397742, 8.545594, 488.0)
GCS = (255, 190)


def _from_gcs(msg, sysid=255, compid=190):
    """Give a constructed message a source, as if it had been received."""
    mav = M.MAVLink(None, srcSystem=sysid, srcComponent=compid)
    buf = msg.pack(mav)
    return M.MAVLink(None).decode(bytearray(buf))


def _types(out):
    return [m.get_type() for m in out]


# -- clock ----------------------------------------------------------------------------------
def test_stepped_clock_fires_in_order_and_only_when_advanced():
    c = SimClock(stepped=True)
    seen = []
    c.call_at(0.3, lambda: seen.append(("a", c.now())))
    c.call_every(0.1, lambda: seen.append(("tick", round(c.now(), 9))))
    c.call_at(0.3, lambda: seen.append(("b", c.now())))
    assert seen == [] and c.now() == 0.0
    c.advance(0.3)
    names = [s[0] for s in seen]
    assert names == ["tick", "tick", "a", "b", "tick"]  # same time: order of scheduling
    assert [s[1] for s in seen if s[0] == "tick"] == [0.1, 0.2, 0.3]
    assert c.now() == pytest.approx(0.3)


def test_free_running_clock_runs_at_speedup():
    import asyncio

    async def run():
        c = SimClock(speedup=50)
        c.attach(asyncio.get_running_loop())
        t0 = time.monotonic()
        await c.sleep(5.0)  # 5 sim s = 0.1 s wall
        wall = time.monotonic() - t0
        await c.close()
        return wall, c.now()

    wall, now = asyncio.run(run())
    assert now >= 5.0
    assert 0.08 <= wall < 2.0


def test_stepped_clock_refuses_free_running_advance():
    with pytest.raises(RuntimeError):
        SimClock(speedup=2).advance(1.0)


# -- faults ----------------------------------------------------------------------------------
def _through(pipe, n):
    out = []
    for i in range(n):
        if pipe.push(bytes([i % 256, i // 256]), lambda p, d: out.append(p)):
            pass
    pipe.flush_held(lambda p, d: out.append(p))
    return out


def test_fault_pipe_is_seeded_and_roughly_right():
    f = LinkFaults(loss=0.3, duplicate=0.2, reorder=0.2)
    a, b = _through(FaultPipe(f, 7), 5000), _through(FaultPipe(f, 7), 5000)
    assert a == b
    assert _through(FaultPipe(f, 8), 5000) != a
    distinct = len(set(a))
    assert 0.65 * 5000 < distinct < 0.75 * 5000  # about 30 % lost
    assert len(a) - distinct > 500  # duplicates
    order = [p[0] + 256 * p[1] for p in a]
    assert any(x > y for x, y in zip(order, order[1:]))  # reordered


def test_clean_pipe_passes_everything_in_order():
    assert _through(FaultPipe(LinkFaults(), 1), 100) == [bytes([i, 0]) for i in range(100)]


def test_link_faults_validate():
    with pytest.raises(ValueError):
        LinkFaults(loss=1.0)


# -- mission server -----------------------------------------------------------------------------
def _items(n, lat=47.3978, lon=8.5457):
    return [item(i, 16, lat + 1e-4 * i, lon, 20.0 + i, p1=1.5, p2=3.0) for i in range(n)]


def _request_type(dialect):
    """ArduCopter asks for items with the legacy MISSION_REQUEST (measured on SITL), PX4 with _INT."""
    return "MISSION_REQUEST" if dialect == "ardupilot" else "MISSION_REQUEST_INT"


def _upload(server, items, now=0.0, mission_type=0):
    out = server.handle(_from_gcs(M.MAVLink_mission_count_message(1, 1, len(items), mission_type)), now)
    for it in items:
        assert _types(out)[-1] == _request_type(server.dialect) and out[-1].seq == it.seq
        it.target_system, it.target_component = 1, 1
        out = server.handle(_from_gcs(it), now)
    return out


def test_upload_in_order_then_download_identical_px4():
    s = MissionServer(1, 1, "px4")
    sent = _items(5)
    out = _upload(s, sent)
    assert _types(out) == ["MISSION_ACK"] and out[0].type == M.MAV_MISSION_ACCEPTED
    assert out[0].opaque_id == s.opaque_id() != 0
    count = s.handle(_from_gcs(M.MAVLink_mission_request_list_message(1, 1, 0)), 1.0)[0]
    assert count.count == 5 and count.opaque_id == s.opaque_id()
    for i, it in enumerate(sent):
        got = s.handle(_from_gcs(M.MAVLink_mission_request_int_message(1, 1, i, 0)), 1.0)[0]
        assert got.get_type() == "MISSION_ITEM_INT"
        assert (got.seq, got.x, got.y, got.z, got.param1, got.param2) == (it.seq, it.x, it.y, it.z, it.param1,
                                                                           it.param2)
    legacy = s.handle(_from_gcs(M.MAVLink_mission_request_message(1, 1, 2, 0)), 1.0)[0]
    assert legacy.get_type() == "MISSION_ITEM" and legacy.x == pytest.approx(sent[2].x / 1e7)


def test_opaque_id_changes_with_content():
    s = MissionServer(1, 1, "px4")
    _upload(s, _items(3))
    first = s.opaque_id()
    _upload(s, _items(3))
    assert s.opaque_id() == first
    _upload(s, _items(3, lat=47.39))
    assert s.opaque_id() != first


@pytest.mark.parametrize("dialect", ["px4", "ardupilot"])
def test_out_of_sequence_items_are_dropped_and_rerequested(dialect):
    s = MissionServer(1, 1, dialect)
    items = _items(4)
    for it in items:
        it.target_system = it.target_component = 1
    s.handle(_from_gcs(M.MAVLink_mission_count_message(1, 1, 4, 0)), 0.0)
    s.handle(_from_gcs(items[0]), 0.0)
    out = s.handle(_from_gcs(items[2]), 0.0)  # skipped seq 1
    nacks = [m for m in out if m.get_type() == "MISSION_ACK"]
    assert [m.type for m in nacks] == ([M.MAV_MISSION_INVALID_SEQUENCE] if dialect == "ardupilot" else [])
    assert out[-1].get_type() == _request_type(dialect) and out[-1].seq == 1
    dup = s.handle(_from_gcs(items[0]), 0.0)  # duplicate of an earlier one: no re-request
    assert _request_type(dialect) not in _types(dup)
    for it in items[1:]:
        out = s.handle(_from_gcs(it), 0.0)
    assert out[-1].type == M.MAV_MISSION_ACCEPTED
    assert s.uploading is False


def test_upload_rerequest_then_cancel_keeps_old_mission():
    s = MissionServer(1, 1, "ardupilot", rerequest_s=0.25, upload_timeout_s=8.0)
    _upload(s, _items(3))
    old = s.items()
    s.handle(_from_gcs(M.MAVLink_mission_count_message(1, 1, 5, 0)), 10.0)
    assert s.poll(10.1) == []
    again = s.poll(10.3)
    assert _types(again) == ["MISSION_REQUEST"] and again[0].seq == 0
    cancel = s.poll(18.5)
    assert cancel[0].type == M.MAV_MISSION_OPERATION_CANCELLED
    assert s.items() == old and not s.uploading


def test_repeated_count_continues_with_expected_item():
    s = MissionServer(1, 1, "px4")
    items = _items(3)
    for it in items:
        it.target_system = it.target_component = 1
    s.handle(_from_gcs(M.MAVLink_mission_count_message(1, 1, 3, 0)), 0.0)
    s.handle(_from_gcs(items[0]), 0.0)
    out = s.handle(_from_gcs(M.MAVLink_mission_count_message(1, 1, 3, 0)), 0.1)
    assert out[-1].seq == 1


@pytest.mark.parametrize("result", [M.MAV_MISSION_NO_SPACE, M.MAV_MISSION_DENIED])
def test_reject_next_upload(result):
    s = MissionServer(1, 1, "px4")
    s.reject_next = result
    out = s.handle(_from_gcs(M.MAVLink_mission_count_message(1, 1, 3, 0)), 0.0)
    assert _types(out) == ["MISSION_ACK"] and out[0].type == result
    assert s.items() == () and s.reject_next is None


def test_too_many_items_is_no_space_and_zero_clears():
    s = MissionServer(1, 1, "px4", max_items=3)
    _upload(s, _items(2))
    out = s.handle(_from_gcs(M.MAVLink_mission_count_message(1, 1, 4, 0)), 0.0)
    assert out[0].type == M.MAV_MISSION_NO_SPACE and len(s.items()) == 2
    out = s.handle(_from_gcs(M.MAVLink_mission_count_message(1, 1, 0, 0)), 0.0)
    assert out[0].type == M.MAV_MISSION_ACCEPTED and s.items() == ()


def test_resent_final_item_px4_reacks_ardupilot_errors():
    for dialect, expected in (("px4", M.MAV_MISSION_ACCEPTED), ("ardupilot", M.MAV_MISSION_ERROR)):
        s = MissionServer(1, 1, dialect)
        items = _items(3)
        _upload(s, items)
        again = s.handle(_from_gcs(items[-1]), 0.5)
        assert again[0].get_type() == "MISSION_ACK" and again[0].type == expected, dialect


def test_ardupilot_home_item_and_compact_storage():
    home = lambda: __import__("sitl_mocks").Item(0, 0, 16, 0, 1, 0, 0, 0, 0, 473977420, 85455940, 488.0)  # noqa: E731
    s = MissionServer(1, 1, "ardupilot", home_item=home)
    assert s.count() == 1  # home only
    _upload(s, [item(0, 16, 1.0, 1.0, 5.0)] + _items(3)[1:])
    got = s.items()
    assert (got[0].x, got[0].y, got[0].z, got[0].frame) == (473977420, 85455940, 488.0, 0)  # overwritten home
    assert all(g.frame == 3 for g in got[1:])  # 6 -> 3
    assert all((g.param1, g.param2) == (1.0, 0.0) for g in got[1:])  # whole-second hold only


def test_ardupilot_refuses_clear_while_flying_auto():
    s = MissionServer(1, 1, "ardupilot", can_clear=lambda t: False)
    _upload(s, _items(3))
    out = s.handle(_from_gcs(M.MAVLink_mission_clear_all_message(1, 1, 0)), 0.0)
    assert out[0].type == M.MAV_MISSION_ERROR and s.count() == 3


def test_extension_ids_reach_the_wire():
    s = MissionServer(1, 1, "px4")
    ack = _upload(s, _items(2))[0]
    wire = M.MAVLink(None).decode(bytearray(ack.pack(M.MAVLink(None, 1, 1))))
    assert extension_u32(wire) == s.opaque_id()


# -- kinematics -----------------------------------------------------------------------------------
def test_point_mass_covers_distance_at_speed():
    b = PointMass()
    steps = 0
    while not b.step_toward((30.0, 40.0, 0.0), 10.0, 3.0, 1.5, 0.05):
        steps += 1
    assert steps * 0.05 == pytest.approx(5.0, abs=0.051)
    assert (b.e, b.n) == (30.0, 40.0)


# -- vehicle logic ---------------------------------------------------------------------------------
def _vehicle(dialect, airborne=True):
    return VehicleSim("uav1", 1, dialect, ORIGIN, (0.0, 0.0), (0.0, 0.0), 10.0, 20.0, airborne)


def _local_item(seq, e, n, alt=20.0, cmd=16):
    lat, lon, _ = ORIGIN.to_geodetic(e, n)
    return item(seq, cmd, lat, lon, alt)


def _feed(v, items, now=0.0):
    out = v.mission.handle(_from_gcs(M.MAVLink_mission_count_message(1, 1, len(items), 0)), now)
    for it in items:
        it.target_system = it.target_component = 1
        out = v.mission.handle(_from_gcs(it), now)
    assert out[-1].type == M.MAV_MISSION_ACCEPTED


def _run(v, seconds, dt=0.05, t0=None):
    t = v.now if t0 is None else t0
    for _ in range(int(round(seconds / dt))):
        t += dt
        v.step(dt, t)


def _cmd(v, cmd, *p):
    p = list(p) + [0.0] * (7 - len(p))
    return v.command(cmd, p)


@pytest.mark.parametrize("dialect", ["ardupilot", "px4"])
def test_mission_start_refused_without_mission(dialect):
    v = _vehicle(dialect)
    expected = M.MAV_RESULT_FAILED if dialect == "ardupilot" else M.MAV_RESULT_DENIED
    assert _cmd(v, M.MAV_CMD_MISSION_START) == expected
    # ArduCopter SITL answers an out-of-range seq DENIED; PX4 SITL answers the command UNSUPPORTED whatever
    # the seq (it takes MISSION_SET_CURRENT): tests/test_conformance_ardupilot.py
    out_of_range = M.MAV_RESULT_DENIED if dialect == "ardupilot" else M.MAV_RESULT_UNSUPPORTED
    assert _cmd(v, M.MAV_CMD_DO_SET_MISSION_CURRENT, 3) == out_of_range


def test_ardupilot_refusals_on_ground():
    v = _vehicle("ardupilot", airborne=False)
    _feed(v, [_local_item(0, 0, 0), _local_item(1, 50, 0)])  # no takeoff at seq 1
    assert _cmd(v, M.MAV_CMD_DO_SET_MODE, 1, 4) == M.MAV_RESULT_ACCEPTED
    assert _cmd(v, M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_ACCEPTED
    assert _cmd(v, M.MAV_CMD_MISSION_START) == M.MAV_RESULT_FAILED  # "Missing Takeoff Cmd"
    assert _cmd(v, M.MAV_CMD_COMPONENT_ARM_DISARM, 0) == M.MAV_RESULT_ACCEPTED
    assert _cmd(v, M.MAV_CMD_DO_SET_MODE, 1, 3) == M.MAV_RESULT_ACCEPTED  # AUTO while disarmed is allowed
    assert _cmd(v, M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_FAILED  # but not arming in AUTO


def test_ardupilot_keeps_flying_old_command_after_reupload():
    v = _vehicle("ardupilot")
    _feed(v, [_local_item(0, 0, 0), _local_item(1, 200, 0), _local_item(2, 200, 200)])
    assert _cmd(v, M.MAV_CMD_MISSION_START) == M.MAV_RESULT_ACCEPTED
    _run(v, 3.0)
    assert v.current_seq == 1
    _feed(v, [_local_item(0, 0, 0), _local_item(1, -200, 0), _local_item(2, -200, -200)], now=3.0)
    _run(v, 3.0)
    assert v.body.e > 50 and v.active.item.y != v.items[1].y  # still flying the old item 1
    assert _cmd(v, M.MAV_CMD_DO_SET_MISSION_CURRENT, 1) == M.MAV_RESULT_ACCEPTED
    assert v.mode == "AUTO"
    e_before = v.body.e
    _run(v, 2.0)
    assert v.body.e < e_before  # now heading west to the new item 1


def test_px4_keeps_its_index_after_reupload_and_flies_the_new_item_there():
    """As PX4 SITL does (tests/test_sitl_px4.py: index 1 kept across an in-flight upload);
    a new mission too short for the index starts over at 0."""
    v = _vehicle("px4")
    _feed(v, [_local_item(0, 100, 0), _local_item(1, 100, 100), _local_item(2, 0, 100)])
    assert _cmd(v, M.MAV_CMD_MISSION_START, 0) == M.MAV_RESULT_ACCEPTED
    _run(v, 15.0)
    assert v.current_seq == 1 and [s for s, _ in v.reached] == [0]
    _feed(v, [_local_item(0, -100, 0), _local_item(1, -100, -100)], now=15.0)
    assert v.current_seq == 1 and v.active.item.y == v.items[1].y
    _feed(v, [_local_item(0, 50, 50)], now=16.0)
    assert v.current_seq == 0 and v.active.item.y == v.items[0].y


def test_vehicle_runs_are_deterministic():
    def trace():
        v = _vehicle("px4", airborne=False)
        _feed(v, [_local_item(0, 0, 0, cmd=22), _local_item(1, 30, 40), _local_item(2, 0, 80, cmd=21)])
        _cmd(v, M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        _cmd(v, M.MAV_CMD_MISSION_START, 0)
        pts = []
        for k in range(800):
            v.step(0.05, (k + 1) * 0.05)
            pts.append((v.body.e, v.body.n, v.body.u))
        return pts, v.reached, v.armed

    a, b = trace(), trace()
    assert a == b
    assert [s for s, _ in a[1]] == [0, 1, 2] and a[2] is False  # landed and disarmed


def test_rtl_returns_home_and_lands():
    v = _vehicle("ardupilot")
    v.body.e, v.body.n = 60.0, 80.0
    assert _cmd(v, M.MAV_CMD_NAV_RETURN_TO_LAUNCH) == M.MAV_RESULT_ACCEPTED
    _run(v, 40.0)
    assert (v.body.e, v.body.n, v.body.u) == (0.0, 0.0, 0.0) and not v.armed


# -- targets ---------------------------------------------------------------------------------------
def test_legs_and_track_motion():
    legs = Legs((0.0, 0.0), ((0.0, (1.0, 0.0)), (10.0, (0.0, 0.0)), (20.0, (0.0, 2.0))))
    assert legs.position(5.0) == (5.0, 0.0)
    assert legs.position(15.0) == (10.0, 0.0)
    assert legs.position(25.0) == (10.0, 10.0)
    assert legs.velocity(25.0) == (0.0, 2.0)
    tr = Track(((0.0, 0.0, 0.0), (10.0, 10.0, 0.0), (20.0, 10.0, 10.0)))
    assert tr.position(5.0) == (5.0, 0.0) and tr.position(15.0) == (10.0, 5.0) and tr.position(99.0) == (10.0, 10.0)
    assert tr.velocity(15.0) == (0.0, 1.0)


def test_track_csv_both_forms(tmp_path):
    lat, lon, _ = ORIGIN.to_geodetic(100.0, 50.0)
    geo = tmp_path / "geo.csv"
    geo.write_text(f"time,target,lat,lon\n0,A,{ORIGIN.lat},{ORIGIN.lon}\n0,B,0,0\n10,A,{lat:.9f},{lon:.9f}\n")
    tr = read_track_csv(geo, "A", ORIGIN)
    e, n = tr.position(10.0)
    assert e == pytest.approx(100.0, abs=0.01) and n == pytest.approx(50.0, abs=0.01)
    loc = tmp_path / "loc.csv"
    loc.write_text("time,target,east,north\n0,A,1,2\n5,A,x,2\n")
    with pytest.raises(TrackCsvError, match="row 3"):
        read_track_csv(loc, "A", ORIGIN)


def test_track_csv_with_a_byte_order_mark_reads_as_without(tmp_path):
    # Excel's "CSV UTF-8" starts the file with EF BB BF; the header must still be time,target,...
    text = "time,target,east,north\n0,A,1,2\n10,A,21,2\n"
    plain, marked = tmp_path / "plain.csv", tmp_path / "bom.csv"
    plain.write_text(text)
    marked.write_bytes(b"\xef\xbb\xbf" + text.encode())
    assert read_track_csv(marked, "A", ORIGIN) == read_track_csv(plain, "A", ORIGIN)
    assert read_track_csv(marked, "A", ORIGIN).position(5.0) == (11.0, 2.0)


def test_target_reports_flags_and_noise_seeded():
    motion = Legs((0.0, 0.0), ((0.0, (3.0, 4.0)),))
    a = TargetSim("A", 101, motion, ORIGIN, noise_m=2.0, reports=("adsb", "global_position_int"), seed=3)
    b = TargetSim("A", 101, motion, ORIGIN, noise_m=2.0, reports=("adsb", "global_position_int"), seed=3)
    ra, rb = a.report(1.0), b.report(1.0)
    assert [m.pack(M.MAVLink(None, 101, 156)) for m in ra] == [m.pack(M.MAVLink(None, 101, 156)) for m in rb]
    adsb = ra[0]
    assert adsb.flags & M.ADSB_FLAGS_VALID_COORDS and adsb.flags & M.ADSB_FLAGS_VALID_VELOCITY
    assert adsb.hor_velocity == 500 and adsb.heading == round(math.degrees(math.atan2(3, 4)) * 100)


# -- sim: schema -----------------------------------------------------------------------------------
def _sc(sim):
    return scenario([{"id": "uav1", "speed": 10.0}], [{"id": "A", "position": [0.0, 0.0]}], sim=sim)


@pytest.mark.parametrize("sim, field", [
    ({"vehicles": {"uav1": {"faults": {"loss": 1.5}}}}, "sim.vehicles.uav1.faults.loss"),
    ({"vehicles": {"uav9": {}}}, "sim.vehicles.uav9"),
    ({"targets": {"A": {"track": [{"t": 5, "pos": [0, 0]}, {"t": 2, "pos": [1, 1]}]}}}, "track[1].t"),
    ({"targets": {"A": {"legs": [{"t": 0, "velocity": [1, 0]}], "file": "x.csv"}}}, "sim.targets.A"),
    ({"targets": {"A": {"rate": 2}}}, "sim.targets.A.rate: unknown key"),
    ({"vehicles": {"uav1": {"signing_key": "abc"}}}, "sim.vehicles.uav1.signing_key"),
    ({"vehicles": {"uav1": {"faults": {"reject_upload": "nope"}}}}, "sim.vehicles.uav1.faults.reject_upload"),
    ({"vehicles": {"uav1": {"max_speed": 5}}}, "sim.vehicles.uav1.max_speed"),
    ({"targets": {"A": {"file": "missing.csv"}}}, "sim.targets.A.file"),
])
def test_sim_section_errors_are_one_line_naming_the_field(sim, field):
    with pytest.raises(ScenarioError) as info:
        sim_config(_sc(sim))
    text = str(info.value)
    assert field in text and "\n" not in text


def test_sim_section_accepts_full_example():
    cfg = sim_config(_sc({
        "seed": 4, "speedup": 20,
        "vehicles": {"uav1": {"max_speed": 15, "faults": {"loss": 0.1, "reject_upload": "no_space",
                                                          "heartbeat_stop_at": 30}}},
        "targets": {"A": {"legs": [{"t": 0, "velocity": [1, 0]}, {"t": 10, "velocity": [0, 0]}],
                          "rate_hz": 2, "noise_m": 1, "reports": ["adsb", "global_position_int"]}}}))
    assert cfg.vehicle("uav1").faults.reject_result == M.MAV_MISSION_NO_SPACE
    assert cfg.target("A").rate_hz == 2


def test_target_sysids_are_free_and_deterministic():
    sc = scenario([{"id": "u1", "speed": 10.0, "sysid": 101}],
                  [{"id": "A", "position": [0.0, 0.0]}, {"id": "B", "position": [0.0, 0.0], "sysid": 102},
                   {"id": "C", "position": [0.0, 0.0]}])
    assert target_sysid_of(sc) == {"A": 103, "B": 102, "C": 104}
