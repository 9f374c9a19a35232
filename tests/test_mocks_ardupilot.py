"""Unit tests of the ArduPilot mock's firmware-like behaviour (streams, parameters, stored form,
refusals, arming window, landed state). The truths are the rules measured on ArduCopter SITL,
written independently in tests/ardupilot_conversation.py and checked against SITL there."""
from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ardupilot_conversation import Row, stored_form
from mocks_helpers import M, item
from mtsp_mav.core.geodesy import Origin
from sitl_mocks.mission_server import Item, ardupilot_stored
from sitl_mocks.params import ParamTable
from sitl_mocks.streams import GLOBAL_POSITION_INT, GPS_RAW_INT, MISSION_CURRENT, SYS_STATUS, Streams
from sitl_mocks.vehicle import VehicleParams, VehicleSim

ORIGIN = Origin(47.397742, 8.545594, 488.0)


def _from_gcs(msg):
    buf = msg.pack(M.MAVLink(None, srcSystem=255, srcComponent=190))
    return M.MAVLink(None).decode(bytearray(buf))


def _vehicle(**params):
    return VehicleSim("uav1", 1, "ardupilot", ORIGIN, (0.0, 0.0), (0.0, 0.0), 10.0, 20.0, False,
                      VehicleParams(**params))


def _cmd(v, cmd, *p, now=None):
    msg = _from_gcs(M.MAVLink_command_long_message(1, 1, cmd, 0, *(list(p) + [0.0] * (7 - len(p)))))
    out = v.handle(msg, v.now if now is None else now, 0.0)
    ack = next(m for m in out if m.get_type() == "COMMAND_ACK")
    texts = [m.text for m in out if m.get_type() == "STATUSTEXT"]
    return ack.result, texts


def _feed(v, items):
    """Upload items to the vehicle's mission server, as a ground station would."""
    v.mission.handle(_from_gcs(M.MAVLink_mission_count_message(1, 1, len(items), 0)), 0.0)
    for it in items:
        it.target_system = it.target_component = 1
        out = v.mission.handle(_from_gcs(it), 0.0)
    assert out[-1].type == M.MAV_MISSION_ACCEPTED


def _run(v, seconds, dt=0.05):
    out = []
    for _ in range(int(round(seconds / dt))):
        out += v.step(dt, v.now + dt)
    return out


# -- streams ------------------------------------------------------------------------------------
def test_nothing_streams_unasked_and_intervals_follow_the_request():
    s = Streams()
    assert s.intervals() == {}
    s.set_interval(GLOBAL_POSITION_INT, 200_000)
    assert s.intervals() == {GLOBAL_POSITION_INT: 0.2}
    s.set_interval(GLOBAL_POSITION_INT, -1)
    assert s.intervals() == {}
    s.set_interval(GLOBAL_POSITION_INT, 0)  # default: its group's rate, and that group is off
    assert s.intervals() == {}
    assert not s.set_interval(30, 100_000)  # ATTITUDE: the mock cannot build it


def test_data_stream_groups_as_arducopter_maps_them():
    s = Streams()
    s.request_stream(M.MAV_DATA_STREAM_EXTENDED_STATUS, 4, 1)
    assert s.intervals() == {SYS_STATUS: 0.25, GPS_RAW_INT: 0.25, MISSION_CURRENT: 0.25}
    s.request_stream(M.MAV_DATA_STREAM_POSITION, 2, 1)
    assert s.interval(GLOBAL_POSITION_INT) == 0.5
    s.set_interval(GLOBAL_POSITION_INT, 100_000)
    assert s.interval(GLOBAL_POSITION_INT) == 0.1  # a per-message interval wins ...
    s.set_interval(GLOBAL_POSITION_INT, 0)
    assert s.interval(GLOBAL_POSITION_INT) == 0.5  # ... and 0 returns to the group's rate
    s.request_stream(M.MAV_DATA_STREAM_ALL, 0, 0)
    assert s.intervals() == {}


def test_vehicle_answers_get_message_interval():
    v = _vehicle()
    assert _cmd(v, M.MAV_CMD_SET_MESSAGE_INTERVAL, GLOBAL_POSITION_INT, 250_000)[0] == M.MAV_RESULT_ACCEPTED
    out = v.handle(_from_gcs(M.MAVLink_command_long_message(1, 1, M.MAV_CMD_GET_MESSAGE_INTERVAL, 0,
                                                            GLOBAL_POSITION_INT, 0, 0, 0, 0, 0, 0)), 0.0, 0.0)
    reply = next(m for m in out if m.get_type() == "MESSAGE_INTERVAL")
    assert (reply.message_id, reply.interval_us) == (GLOBAL_POSITION_INT, 250_000)


# -- parameters ----------------------------------------------------------------------------------
def test_parameter_protocol_by_name_index_set_and_unknown():
    t = ParamTable({"WPNAV_RADIUS": 200.0, "WPNAV_SPEED": 1000.0})
    by_name = t.handle(_from_gcs(M.MAVLink_param_request_read_message(1, 1, b"WPNAV_SPEED", -1)))
    assert [(m.param_id, m.param_value, m.param_index, m.param_count) for m in by_name] == [
        ("WPNAV_SPEED", 1000.0, 65535, 2)]
    by_index = t.handle(_from_gcs(M.MAVLink_param_request_read_message(1, 1, b"", 1)))
    assert [(m.param_id, m.param_index) for m in by_index] == [("WPNAV_SPEED", 1)]
    assert t.handle(_from_gcs(M.MAVLink_param_request_read_message(1, 1, b"NOPE", -1))) == []
    assert t.handle(_from_gcs(M.MAVLink_param_request_read_message(1, 1, b"", 2))) == []
    assert t.handle(_from_gcs(M.MAVLink_param_set_message(1, 1, b"NOPE", 1.0, 9))) == []
    (ack,) = t.handle(_from_gcs(M.MAVLink_param_set_message(1, 1, b"WPNAV_RADIUS", 350.0, 9)))
    assert (ack.param_value, ack.param_index) == (350.0, 65535) and t.get("WPNAV_RADIUS") == 350.0
    listed = t.handle(_from_gcs(M.MAVLink_param_request_list_message(1, 1)))
    assert [(m.param_id, m.param_index) for m in listed] == [("WPNAV_RADIUS", 0), ("WPNAV_SPEED", 1)]


def test_waypoint_acceptance_uses_wpnav_radius_not_param2():
    """A waypoint 30 m east, param2 = 50 m: reached only within WPNAV_RADIUS (set to 5 m)."""
    v = _vehicle(climb_rate=10.0)
    v.param_table.handle(_from_gcs(M.MAVLink_param_set_message(1, 1, b"WPNAV_RADIUS", 500.0, 9)))
    lat, lon, _ = ORIGIN.to_geodetic(30.0, 0.0)
    items = [item(0, 16), item(1, 22, alt=10.0), item(2, 16, lat, lon, 10.0, p2=50.0)]
    _feed(v, items)
    assert _cmd(v, M.MAV_CMD_DO_SET_MODE, 1, 4)[0] == M.MAV_RESULT_ACCEPTED
    assert _cmd(v, M.MAV_CMD_COMPONENT_ARM_DISARM, 1)[0] == M.MAV_RESULT_ACCEPTED
    assert _cmd(v, M.MAV_CMD_MISSION_START)[0] == M.MAV_RESULT_ACCEPTED
    dist_at_reached = None
    for _ in range(400):
        for msg in v.step(0.05, v.now + 0.05):
            if msg.get_type() == "MISSION_ITEM_REACHED" and msg.seq == 2:
                dist_at_reached = math.hypot(v.body.e - 30.0, v.body.n)
        if dist_at_reached is not None:
            break
    assert dist_at_reached is not None and 4.0 < dist_at_reached <= 5.0 + 1e-9


# -- stored form ----------------------------------------------------------------------------------
COMMANDS = [16, 22, 178, 21, 17, 20, 93, 19, 112, 177]
_param = st.floats(-1000, 1000, allow_nan=False).map(lambda x: round(x, 3))


@settings(max_examples=200, deadline=None)
@given(cmd=st.sampled_from(COMMANDS), frame=st.sampled_from([0, 3, 5, 6]),
       p=st.tuples(_param, _param, _param, _param), z=st.floats(-50, 3000, allow_nan=False),
       x=st.integers(-900_000_000, 900_000_000), y=st.integers(-1_800_000_000, 1_800_000_000))
def test_stored_form_agrees_with_the_conversations_reading_of_the_firmware(cmd, frame, p, z, x, y):
    if cmd in (16, 22, 21, 19, 177, 178):
        p = (abs(p[0]),) + p[1:]  # hold time, pitch, abort altitude, turns, jump target, speed type: >= 0
    if cmd == 178:
        p = (p[0] % 255,) + p[1:]  # speed type is a uint8 (out of its range the two readings may differ)
    row = Row(1, frame if cmd in (16, 22, 17, 21, 19) else 2, cmd, p, x, y, z)
    got = ardupilot_stored(Item(1, row.frame, cmd, 1, 0, *p, x, y, z))
    want = stored_form(row)
    assert [got.seq, got.frame, got.command, got.current, got.autocontinue] == [
        want["seq"], want["frame"], want["command"], want["current"], want["autocontinue"]]
    assert [got.param1, got.param2, got.param3, got.param4] == pytest.approx(want["params"], rel=1e-6, abs=1e-5)
    assert (got.x, got.y) == (want["x"], want["y"]) and round(got.z, 4) == want["z"]


def test_uploads_get_no_space_while_booting():
    """As SITL right after start: heartbeat MAV_STATE_BOOT and MISSION_ACK NO_SPACE, then accepted."""
    v = _vehicle(boot_s=2.0)
    count = _from_gcs(M.MAVLink_mission_count_message(1, 1, 1, 0))
    assert v.heartbeat().system_status == M.MAV_STATE_BOOT
    assert [m.type for m in v.mission.handle(count, 0.0)] == [M.MAV_MISSION_NO_SPACE]
    _run(v, 2.0)
    assert v.heartbeat().system_status == M.MAV_STATE_STANDBY
    assert [m.get_type() for m in v.mission.handle(count, 0.0)] == ["MISSION_REQUEST"]


def test_home_item_is_zero_until_the_vehicle_has_a_position():
    v = _vehicle(armable_after=30.0)
    assert (v.mission.items()[0].x, v.mission.items()[0].z) == (0, 0.0)
    _run(v, 30.0)
    home = v.mission.items()[0]
    assert home.frame == 0 and home.x == round(ORIGIN.lat * 1e7) and home.z == pytest.approx(ORIGIN.alt)


# -- arming, refusals, landed state ---------------------------------------------------------------
def test_not_armable_for_the_configured_time_then_arms():
    v = _vehicle(armable_after=20.0)
    assert _cmd(v, M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == (M.MAV_RESULT_FAILED, ["Arm: Need Position Estimate"])
    assert not v.sys_status().onboard_control_sensors_health & M.MAV_SYS_STATUS_PREARM_CHECK
    assert v.gps_raw_int().fix_type < 3
    _run(v, 20.0)
    assert v.sys_status().onboard_control_sensors_health & M.MAV_SYS_STATUS_PREARM_CHECK
    assert v.gps_raw_int().fix_type >= 3
    assert _cmd(v, M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == (M.MAV_RESULT_ACCEPTED, ["Arming motors"])


def test_arducopter_refusals_and_their_texts():
    v = _vehicle()
    items = [item(0, 16), item(1, 16, 47.3978, 8.5456, 10.0)]  # no takeoff at seq 1
    _feed(v, items)
    assert _cmd(v, M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 10) == (M.MAV_RESULT_FAILED, [])
    assert _cmd(v, M.MAV_CMD_DO_SET_MODE, 1, 3) == (M.MAV_RESULT_ACCEPTED, [])  # AUTO, disarmed
    assert _cmd(v, M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == (M.MAV_RESULT_FAILED, ["Arm: AUTO mode not armable"])
    assert _cmd(v, M.MAV_CMD_DO_SET_MODE, 1, 4)[0] == M.MAV_RESULT_ACCEPTED
    assert _cmd(v, M.MAV_CMD_COMPONENT_ARM_DISARM, 1)[0] == M.MAV_RESULT_ACCEPTED
    missing = (M.MAV_RESULT_FAILED, ["Auto: Missing Takeoff Cmd", "Mode change to AUTO failed: init failed"])
    assert _cmd(v, M.MAV_CMD_DO_SET_MODE, 1, 3) == missing
    assert _cmd(v, M.MAV_CMD_MISSION_START) == missing
    assert _cmd(v, M.MAV_CMD_DO_SET_MISSION_CURRENT, 99)[0] == M.MAV_RESULT_DENIED
    assert _cmd(v, M.MAV_CMD_DO_SET_MODE, 1, 99)[0] == M.MAV_RESULT_FAILED


TAKEOFF, WP, SPEED, DELAY = M.MAV_CMD_NAV_TAKEOFF, M.MAV_CMD_NAV_WAYPOINT, M.MAV_CMD_DO_CHANGE_SPEED, M.MAV_CMD_NAV_DELAY


@pytest.mark.parametrize("first, starts", [
    ([TAKEOFF, WP], True),
    ([SPEED, TAKEOFF, WP], True),            # flown on ArduCopter SITL (2026-12-17): the speed, then the takeoff
    ([DELAY, SPEED, TAKEOFF, WP], True),     # flown on SITL too: NAV_DELAY is passed over
    ([WP, TAKEOFF], False),                  # SITL: "Auto: Missing Takeoff Cmd"
    ([SPEED, WP, TAKEOFF], False),
])
def test_auto_on_the_ground_needs_the_first_navigation_command_to_be_the_takeoff(first, starts):
    """ArduPilot's rule (AP_Mission::starts_with_takeoff_cmd): DO and CONDITION commands and NAV_DELAY
    before the takeoff do not count against it; the mock took only a takeoff at item 1."""
    v = _vehicle(armable_after=0.0)
    _feed(v, [item(0, 16)] + [item(i + 1, cmd, 47.3978, 8.5456, 10.0, p1=1.0 if cmd == DELAY else 0.0)
                              for i, cmd in enumerate(first)])
    assert _cmd(v, M.MAV_CMD_DO_SET_MODE, 1, 4)[0] == M.MAV_RESULT_ACCEPTED
    assert _cmd(v, M.MAV_CMD_COMPONENT_ARM_DISARM, 1)[0] == M.MAV_RESULT_ACCEPTED
    missing = (M.MAV_RESULT_FAILED, ["Auto: Missing Takeoff Cmd", "Mode change to AUTO failed: init failed"])
    assert _cmd(v, M.MAV_CMD_MISSION_START) == ((M.MAV_RESULT_ACCEPTED, []) if starts else missing)
    if starts:   # and it flies: up to the takeoff's 10 m (after the 1 s delay, where there is one)
        _run(v, 12.0)
        assert v.body.u == pytest.approx(10.0, abs=0.5)


def test_disarms_itself_after_disarm_delay_on_the_ground():
    v = _vehicle(disarm_delay=10.0)
    assert _cmd(v, M.MAV_CMD_DO_SET_MODE, 1, 4)[0] == M.MAV_RESULT_ACCEPTED
    assert _cmd(v, M.MAV_CMD_COMPONENT_ARM_DISARM, 1)[0] == M.MAV_RESULT_ACCEPTED
    _run(v, 9.9)
    assert v.armed
    texts = [m.text for m in _run(v, 0.2) if m.get_type() == "STATUSTEXT"]
    assert not v.armed and texts == ["Disarming motors"]


def test_landed_state_through_takeoff_flight_and_landing():
    v = _vehicle(climb_rate=2.0, descent_rate=2.0)
    assert v.extended_sys_state().landed_state == M.MAV_LANDED_STATE_ON_GROUND
    assert v.heartbeat().system_status == M.MAV_STATE_STANDBY
    items = [item(0, 16), item(1, 22, alt=10.0), item(2, 16, 47.3978, 8.5456, 10.0, p1=100)]
    _feed(v, items)
    _cmd(v, M.MAV_CMD_DO_SET_MODE, 1, 4)
    _cmd(v, M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert _cmd(v, M.MAV_CMD_MISSION_START)[0] == M.MAV_RESULT_ACCEPTED
    _run(v, 2.0)  # 4 m up, climbing to 10
    assert v.extended_sys_state().landed_state == M.MAV_LANDED_STATE_TAKEOFF
    assert v.heartbeat().system_status == M.MAV_STATE_ACTIVE
    _run(v, 4.0)
    assert v.extended_sys_state().landed_state == M.MAV_LANDED_STATE_IN_AIR
    assert _cmd(v, M.MAV_CMD_DO_SET_MODE, 1, 9)[0] == M.MAV_RESULT_ACCEPTED  # LAND
    assert v.extended_sys_state().landed_state == M.MAV_LANDED_STATE_LANDING
    _run(v, 6.0)
    assert v.extended_sys_state().landed_state == M.MAV_LANDED_STATE_ON_GROUND and not v.armed
