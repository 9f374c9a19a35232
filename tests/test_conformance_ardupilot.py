"""Conformance: the ArduPilot mock answers the scripted conversation as ArduCopter SITL does, and the
PX4 mock as PX4 SITL does (the same conversation module, ``dialect="px4"``).

``ardupilot_conversation.converse`` is one MAVLink conversation in raw pymavlink (connect,
request streams, upload, download, set current, parameters, mode/arm/takeoff refusals and
acceptances, a short flight). The transcript of the real firmware must equal the mock's,
key by key (``test_sitl_and_mock_answer_alike``, marker ``sitl``). Without the binary the
mock's transcript is still checked against the firmware's rules the conversation encodes
(``stored_form``) and the answers SITL gave when this test was written.
"""
from __future__ import annotations

from pathlib import Path

import pytest

from ardupilot_conversation import FULL, HOME, M, Peer, converse, stored_form
from mocks_helpers import scenario
from mtsp_mav.adapters.sitl import Px4Fleet, SitlError, SitlFleet, SitlSpec, find_launcher, find_px4_launcher, px4_install_problem
from sitl_mocks import MockFleet

pytestmark = pytest.mark.udp   # real MAVLink over loopback UDP

ROOT = Path(__file__).resolve().parent.parent
ARMABLE_AFTER = 20.0  # mock: sim seconds before arming is accepted (SITL: about 20-40 s)
PX4_ARMABLE_AFTER = 3.0  # the PX4 mock's (PX4 SITL: about 5 s after start, 1-2 s after its first heartbeat)


def sitl_transcript(launcher: Path) -> dict:
    """Start one ArduCopter SITL (instance 20-39, locked; UDP 15000+N) and converse with it."""
    spec = SitlSpec(1, *HOME)
    with SitlFleet([spec], launcher=launcher, speedup=10, instances=range(20, 40)) as fleet:
        peer = Peer.open(fleet.vehicles[0].url)
        try:
            return converse(peer)
        finally:
            peer.close()


def px4_sitl_transcript(launcher: Path) -> dict:
    """Start one PX4 SITL (instance 40-49, locked; UDP 18570+N) and converse with it (PX4 script)."""
    with Px4Fleet([SitlSpec(1, *HOME)], launcher=launcher, instances=range(40, 50)) as fleet:
        peer = Peer.open(fleet.vehicles[0].url, "px4")
        t: dict = {}
        try:
            return converse(peer, t, dialect="px4")
        except TimeoutError as exc:
            raise TimeoutError(f"{exc}; transcript so far: {t}") from exc
        finally:
            peer.close()


def mock_transcript(dialect: str = "ardupilot") -> dict:
    """The same conversation with the mock of `dialect`, which pushes to our udpin port like SITL's --out."""
    peer = Peer.open("udpin:127.0.0.1:0", dialect)
    port = peer.conn.port.getsockname()[1]
    lat, lon, alt = HOME
    armable = ARMABLE_AFTER if dialect == "ardupilot" else PX4_ARMABLE_AFTER
    sc = scenario([{"id": "uav1", "sysid": 1, "speed": 10.0, "autopilot": dialect}],
                  sim={"vehicles": {"uav1": {"armable_after": armable}}}, origin={"lat": lat, "lon": lon, "alt": alt})
    try:
        with MockFleet(sc, speedup=8, seed=0, gcs=f"udp:127.0.0.1:{port}"):
            return converse(peer, dialect=dialect)
    finally:
        peer.close()


# What ArduCopter SITL (master 2025-07) answered when this test was written; the mock must too.
FAILED, DENIED, ACCEPTED = M.MAV_RESULT_FAILED, M.MAV_RESULT_DENIED, M.MAV_RESULT_ACCEPTED
FIRMWARE = {
    "heartbeat": [M.MAV_TYPE_QUADROTOR, M.MAV_AUTOPILOT_ARDUPILOTMEGA, 0],
    "unasked": [],
    "arm_early": [FAILED, True],
    "takeoff_disarmed": [FAILED, []],
    "mode_bad": FAILED,
    "auto_no_mission": [ACCEPTED, []],  # disarmed: accepted, and the empty mission is COMPLETE
    "rtl_disarmed": [ACCEPTED, []],
    "land_disarmed": [ACCEPTED, []],
    "start_no_mission": [ACCEPTED, []],
    "unknown_command": M.MAV_RESULT_UNSUPPORTED,
    "back_to_stabilize": [ACCEPTED, []],
    "mode_after": [0, False],
    "stream_extended_status": ["GPS_RAW_INT", "MISSION_CURRENT", "SYS_STATUS"],
    "stream_plus_position": ["GLOBAL_POSITION_INT", "GPS_RAW_INT", "MISSION_CURRENT", "SYS_STATUS"],
    "stream_all_stopped": [],
    "interval_acks": [ACCEPTED] * 5,
    "interval_types": ["EXTENDED_SYS_STATE", "GLOBAL_POSITION_INT", "GPS_RAW_INT", "MISSION_CURRENT", "SYS_STATUS"],
    "gpi_period_ok": True,
    "landed_state": M.MAV_LANDED_STATE_ON_GROUND,
    "sys_status_prearm_present": True,
    "current_empty": [0, 0, M.MISSION_STATE_NO_MISSION, 0, 0],
    "interval_stop_ack": ACCEPTED,
    "after_stop": ["EXTENDED_SYS_STATE", "GLOBAL_POSITION_INT", "MISSION_CURRENT", "SYS_STATUS"],
    "interval_default_ack": ACCEPTED,
    "after_default": ["EXTENDED_SYS_STATE", "MISSION_CURRENT", "SYS_STATUS"],
    "param_radius": ["WPNAV_RADIUS", 200.0, M.MAV_PARAM_TYPE_REAL32],
    "param_radius_index": 65535,
    "param_speed": ["WPNAV_SPEED", 1000.0, M.MAV_PARAM_TYPE_REAL32],
    "param_unknown": None,
    "param_new_name": None,
    "param_set": ["WPNAV_RADIUS", 150.0, M.MAV_PARAM_TYPE_REAL32],
    "param_set_index": 65535,
    "param_after_set": ["WPNAV_RADIUS", 150.0, M.MAV_PARAM_TYPE_REAL32],
    "param_set_unknown": None,
    "param_index0_consistent": True,
    "param_index0_index": 0,
    "upload_no_takeoff": [M.MAV_MISSION_ACCEPTED, 0],
    "current_no_takeoff": [0, 2, M.MISSION_STATE_COMPLETE, 0, 0],  # an upload keeps the state
    "auto_disarmed": [ACCEPTED, []],
    "arm_in_auto": [FAILED, ["Arm: AUTO mode not armable"]],
    "guided": [ACCEPTED, []],
    "armable_refusals": "not compared",
    "gps_fix_3d_when_armable": True,
    "auto_missing_takeoff": [FAILED, ["Auto: Missing Takeoff Cmd", "Mode change to AUTO failed: init failed"]],
    "start_missing_takeoff": [FAILED, ["Auto: Missing Takeoff Cmd", "Mode change to AUTO failed: init failed"]],
    "disarm": [ACCEPTED, []],
    "upload_full": [M.MAV_MISSION_ACCEPTED, 0],
    "upload_request_types": ["MISSION_REQUEST"],
    "download_count": [len(FULL), 0],
    "download_home": [0, M.MAV_CMD_NAV_WAYPOINT, True, True, True],
    "download_items": [stored_form(r) for r in FULL[1:]],
    "download_as_stored": True,
    "current_full": [len(FULL) - 1, M.MISSION_STATE_NOT_STARTED, 0, 0],
    "set_current_3": [ACCEPTED, []],
    "current_after_3": M.MISSION_STATE_NOT_STARTED,
    "set_current_99": [DENIED, []],
    "current_after_99": 3,
    "set_current_0": [ACCEPTED, []],
    "current_after_0": 1,
    "guided_2": [ACCEPTED, []],
    "arm": [ACCEPTED, []],
    "mission_start": [ACCEPTED, []],
    "takeoff_landed_state": M.MAV_LANDED_STATE_TAKEOFF,
    "current_flying": [1, M.MISSION_STATE_ACTIVE, 1],
    "flying_mode": [3, True],
    "flying_status": M.MAV_STATE_ACTIVE,
    "set_current_4_flying": [ACCEPTED, []],
    "current_4_flying": M.MISSION_STATE_ACTIVE,
    "set_current_99_flying": [DENIED, []],
    "after_99_flying": [4, 3, True],
    "disarm_flying": [FAILED, []],
    "upload_flying": [M.MAV_MISSION_ACCEPTED, 0],
    "after_upload_flying": [4, 4, M.MISSION_STATE_ACTIVE, 3, True],  # index kept, still AUTO
    "set_current_2_after_upload": [ACCEPTED, []],
    "current_2_after_upload": M.MISSION_STATE_ACTIVE,
    "clear_flying": M.MAV_MISSION_ERROR,
    "rtl": [ACCEPTED, []],
    "rtl_mode": [6, True],
}
# What PX4 SITL (main 2026-03, SIH quad X) answered to the PX4 script when it was written; the PX4 mock must too.
_PX4_AUTO, _PX4_LOITER, _PX4_RTL = (4 << 16) | (4 << 24), (4 << 16) | (3 << 24), (4 << 16) | (5 << 24)
_E7 = {"x": -353632610, "y": 1491652300}


def _px4_item(seq, frame, command, params, x=0, y=0, z=0.0):
    return {"seq": seq, "frame": frame, "command": command, "autocontinue": 1, "params": params, "x": x, "y": y, "z": z}


PX4_FIRMWARE = {
    "heartbeat": [M.MAV_TYPE_QUADROTOR, M.MAV_AUTOPILOT_PX4],
    "unasked": ["EXTENDED_SYS_STATE", "GLOBAL_POSITION_INT", "GPS_RAW_INT", "MISSION_CURRENT", "SYS_STATUS"],
    "arm_refusals_temporarily_rejected": True, "armed_on_ground": True, "disarm": ACCEPTED,
    "mode_loiter_disarmed": [ACCEPTED, _PX4_LOITER, False], "mode_rtl_disarmed": [ACCEPTED, _PX4_RTL, False],
    "mode_mission_disarmed": [ACCEPTED, _PX4_AUTO, False],
    "mode_bad": [ACCEPTED, _PX4_AUTO, False],  # an unknown main mode: accepted, nothing changes
    "unknown_command": M.MAV_RESULT_UNSUPPORTED, "start_no_mission": DENIED,
    "current_empty": [0, 65535, M.MISSION_STATE_NO_MISSION],
    "upload_full": [M.MAV_MISSION_ACCEPTED, True], "upload_request_types": ["MISSION_REQUEST_INT"],
    "download_count": [9, True],
    "download_items": [
        _px4_item(0, 6, 22, [0.0, 0.0, 0.0, None], _E7["x"], _E7["y"], 10.0),
        _px4_item(1, 2, 178, [1.0, 7.5, -1.0, 0.5]),
        _px4_item(2, 6, 16, [2.7, 2.0, 0.0, 45.0], -353630364, 1491653402, 12.34),
        _px4_item(3, 5, 16, [0.0, 3.0, 0.0, 0.0], -353629915, 1491651198, 601.237),
        _px4_item(4, 6, 16, [0.0, 5.0, 0.0, None], -353631712, 1491654503, 15.0),
        _px4_item(5, 6, 17, [0.0, 0.0, 12.0, 4.0], -353634407, 1491652300, 11.0),
        _px4_item(6, 6, 19, [5.5, 1.0, -3.0, 1.0], -353632161, 1491652851, 12.0),
        _px4_item(7, 6, 21, [0.0, 3.0, 0.0, 359.0], _E7["x"], _E7["y"], 0.0),
        _px4_item(8, 2, 20, [1.0, 2.0, 3.0, 4.0])],
    "current_full": [0, 9, M.MISSION_STATE_ACTIVE, True],  # ACTIVE: in mission mode, disarmed
    "set_current_cmd": [M.MAV_RESULT_UNSUPPORTED, []],
    "current_after_3": [3, 9, M.MISSION_STATE_ACTIVE, True], "current_after_99": [3, 9, M.MISSION_STATE_ACTIVE, True],
    "upload_rtl_global": M.MAV_MISSION_UNSUPPORTED, "after_refused_upload": [9, [9, M.MISSION_STATE_ACTIVE, True]],
    "upload_fly": M.MAV_MISSION_ACCEPTED, "guided": ACCEPTED, "arm": ACCEPTED, "mission_start": ACCEPTED,
    "flying_mode": [_PX4_AUTO, True], "current_flying": [1, 5, M.MISSION_STATE_ACTIVE, True],
    "set_current_cmd_flying": [M.MAV_RESULT_UNSUPPORTED, []],
    "current_2_flying": [2, 5, M.MISSION_STATE_ACTIVE, True], "current_99_flying": [2, 5, M.MISSION_STATE_ACTIVE, True],
    "upload_flying": M.MAV_MISSION_ACCEPTED,
    "after_upload_flying": [2, 3, M.MISSION_STATE_COMPLETE, True, _PX4_RTL, True],  # its RTL at the kept index
    "current_1_after_rtl": [1, 3, M.MISSION_STATE_COMPLETE, True],
    "mission_after_rtl": [ACCEPTED, _PX4_AUTO, True], "current_after_rtl": [1, 3, M.MISSION_STATE_ACTIVE],
    "rtl": [ACCEPTED, _PX4_RTL, True],
}
NOT_COMPARED = {"armable_refusals",  # how many refusals depends on when the test reaches that point
                "download_current_flags"}  # PX4 SITL flagged seq 0 current in one run and in none in another


def _differences(got: dict, want: dict) -> list[str]:
    keys = sorted((set(got) | set(want)) - NOT_COMPARED)
    return [f"{k}: got {got.get(k, '<missing>')!r}, want {want.get(k, '<missing>')!r}"
            for k in keys if got.get(k, "<missing>") != want.get(k, "<missing>")]


def test_stored_form_rules_match_the_firmware_measurement():
    """The conversation's stored_form, checked against the download SITL gave for two rows by hand."""
    takeoff, wp_abs = stored_form(FULL[1]), stored_form(FULL[4])
    assert takeoff["params"] == [3.0, 0.0, 0.0, 0.0] and takeoff["frame"] == 3 and takeoff["z"] == 15.0
    assert wp_abs["params"] == [300.0, 0.0, 0.0, 0.0] and wp_abs["frame"] == 0 and wp_abs["z"] == 601.23


def test_mock_answers_as_the_firmware_did():
    diff = _differences(mock_transcript(), FIRMWARE)
    assert not diff, "\n".join(diff)


def test_px4_mock_answers_as_the_firmware_did():
    diff = _differences(mock_transcript("px4"), PX4_FIRMWARE)
    assert not diff, "\n".join(diff)


@pytest.mark.sitl
def test_sitl_and_mock_answer_alike():
    launcher = find_launcher(repo_root=ROOT)
    if launcher is None:
        pytest.skip("no ArduCopter SITL: set MTSP_ARDUPILOT_SITL or put it at ../shared/sitl/ardupilot-sitl")
    try:
        real = sitl_transcript(launcher)
    except SitlError as exc:
        pytest.skip(str(exc))  # every instance number 20-39 is taken by other runs
    assert not _differences(real, FIRMWARE), "\n".join(_differences(real, FIRMWARE))
    diff = _differences(mock_transcript(), real)
    assert not diff, "\n".join(diff)


@pytest.mark.sitl
def test_px4_sitl_and_mock_answer_alike():
    launcher = find_px4_launcher(repo_root=ROOT)
    why = "no PX4 SITL: set MTSP_PX4_SITL or put it at ../shared/sitl/px4-sitl" if launcher is None \
        else px4_install_problem(launcher)
    if why:
        pytest.skip(why)
    try:
        real = px4_sitl_transcript(launcher)
    except SitlError as exc:
        pytest.skip(str(exc))  # every instance number 40-49 is taken by other runs
    assert not _differences(real, PX4_FIRMWARE), "\n".join(_differences(real, PX4_FIRMWARE))
    diff = _differences(mock_transcript("px4"), real)
    assert not diff, "\n".join(diff)
