"""The mocks over real UDP on loopback, driven by the test's own raw-pymavlink ground station."""
from __future__ import annotations

import math
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from mocks_helpers import (FIELDS, M, MiniGcs, item, positions_stamped_after, scenario, sends_nothing_for,
                           wait_for)
from mtsp_mav.core.geodesy import Origin
from sitl_mocks import MockFleet

pytestmark = pytest.mark.udp   # real MAVLink over loopback UDP

ORIGIN = Origin(47.397742, 8.545594, 488.0)
ROOT = Path(__file__).resolve().parents[1]


def _same(a: float, b: float) -> bool:
    return a == b or (math.isnan(a) and math.isnan(b))


def _assert_items_equal(expected, got):
    assert len(expected) == len(got)
    for e, g in zip(expected, got):
        for f in FIELDS:
            ev, gv = getattr(e, f), getattr(g, f)
            assert _same(ev, gv) if isinstance(ev, float) else ev == gv, (e.seq, f, ev, gv)


def _mission(n: int):
    """n varied items: takeoff, speed change, waypoints with params, a NaN yaw, loiter, RTL."""
    out = [item(0, 22, alt=25.0), item(1, 178, p1=1.0, p2=7.5, frame=2)]   # (PX4 refuses RTL in a global frame)
    for k in range(2, n - 1):
        lat, lon, _ = ORIGIN.to_geodetic(13.0 * k, -7.0 * k)
        out.append(item(k, 16, lat, lon, 20.0 + k, p1=float(k % 3), p2=2.5, p4=float("nan") if k % 4 == 0 else 90.0))
    out.append(item(n - 1, 20, frame=2))
    for i, it in enumerate(out):
        it.seq = i
    return out


def _ardupilot_stored(it):
    """ArduCopter's stored form as measured on SITL (tests/ardupilot_conversation.py): current 0,
    positional items in frame 3 (from 6) at cm altitude, NAV_WAYPOINT and NAV_TAKEOFF keep only
    param1 in whole units, DO_CHANGE_SPEED p1-p3, the others frame 0 at 0,0,0."""
    positional = it.command in (16, 22)
    keep = {16: (int(it.param1), 0, 0, 0), 22: (int(it.param1), 0, 0, 0),
            178: (it.param1, it.param2, it.param3, 0)}.get(it.command, (it.param1, it.param2, it.param3, it.param4))
    out = item(it.seq, it.command, frame=(3 if it.frame == 6 else it.frame) if positional else 0,
               p1=keep[0], p2=keep[1], p3=keep[2], p4=keep[3])
    if positional:
        out.x, out.y, out.z = it.x, it.y, math.trunc(round(it.z * 100, 3)) / 100
    return out


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_upload_survives_loss_duplication_reordering(autopilot):
    sc = scenario([{"id": "uav1", "speed": 10.0, "autopilot": autopilot}])
    sent = _mission(12)
    with MockFleet(sc, speedup=5, seed=3) as fleet:
        ep = fleet.endpoints["uav1"]
        gcs = MiniGcs(ep.url, ep.sysid)
        try:
            gcs.hello()
            fleet.set_link_faults("uav1", loss=0.3, duplicate=0.2, reorder=0.2)
            result, opaque, sends = gcs.upload(sent, timeout=40)
            truth = fleet.vehicle("uav1")
            got, download_id = gcs.download(timeout=40)
            link = fleet.vehicles["uav1"].link
            stats = (link.tx_pipe.stats, link.rx_pipe.stats)
        finally:
            gcs.close()
    assert stats[0]["dropped"] > 0 and stats[1]["dropped"] > 0 and stats[0]["duplicated"] > 0
    assert sends > len(sent)  # something really had to be resent
    if autopilot == "px4":
        assert result == M.MAV_MISSION_ACCEPTED and opaque == truth.opaque_id
        expected = sent
    else:
        # ArduPilot may answer a resent final item with ERROR: verify by download (as the notes say).
        assert result in (M.MAV_MISSION_ACCEPTED, M.MAV_MISSION_ERROR)
        expected = [_ardupilot_stored(it) for it in sent]
        expected[0] = item(0, 16, ORIGIN.lat, ORIGIN.lon, ORIGIN.alt, frame=0)  # home overwrites seq 0
    _assert_items_equal(expected, truth.items)  # what the vehicle really stores
    _assert_items_equal(expected, got)  # and what it gives back
    assert download_id == truth.opaque_id


def test_three_waypoint_flight_reports_reached_in_order_at_speed():
    sc = scenario([{"id": "uav1", "speed": 10.0, "autopilot": "ardupilot"}],
                  sim={"vehicles": {"uav1": {"max_speed": 15, "climb_rate": 4, "acceptance_radius": 2}}})
    wps = [(100.0, 0.0), (100.0, 100.0), (0.0, 100.0)]
    mission = [item(0, 16), item(1, 22, alt=20.0), item(2, 178, p1=1, p2=8.0)]
    for k, (e, n) in enumerate(wps):
        lat, lon, _ = ORIGIN.to_geodetic(e, n)
        mission.append(item(3 + k, 16, lat, lon, 20.0))
    with MockFleet(sc, speedup=25, seed=0) as fleet:
        ep = fleet.endpoints["uav1"]
        gcs = MiniGcs(ep.url, ep.sysid)
        try:
            gcs.hello()
            gcs.stream(M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, 5.0)
            assert gcs.upload(mission)[0] == M.MAV_MISSION_ACCEPTED
            assert gcs.command(M.MAV_CMD_DO_SET_MODE, 1, 4) == M.MAV_RESULT_ACCEPTED  # GUIDED
            assert gcs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_ACCEPTED
            t_before = fleet.clock.now()
            assert gcs.command(M.MAV_CMD_MISSION_START, 0, 0) == M.MAV_RESULT_ACCEPTED
            t_after = fleet.clock.now()
            seen, last_time_ms = [], 0
            deadline = time.monotonic() + 30
            while len([s for s, _ in seen if s >= 3]) < 3 and time.monotonic() < deadline:
                msg = gcs.recv(("MISSION_ITEM_REACHED", "GLOBAL_POSITION_INT"), 1.0)
                if msg is None:
                    continue
                if msg.get_type() == "GLOBAL_POSITION_INT":
                    last_time_ms = msg.time_boot_ms
                else:
                    seen.append((msg.seq, last_time_ms / 1000.0))
            truth = fleet.vehicle("uav1")
        finally:
            gcs.close()
    assert [s for s, _ in seen if s >= 3] == [3, 4, 5]
    reached = dict(truth.reached)
    assert [s for s, _ in truth.reached] == [1, 2, 3, 4, 5]
    # Independent timing: climb 20 m at 4 m/s, then each leg at 8 m/s, stopping r = 2 m short.
    r, v = 2.0, 8.0
    assert t_before + 20.0 / 4.0 - 0.11 <= reached[1] <= t_after + 20.0 / 4.0 + 0.11
    assert reached[2] == reached[1]  # DO_CHANGE_SPEED completes at once
    legs = [math.dist((0.0, 0.0), wps[0]), math.dist(wps[0], wps[1]), math.dist(wps[1], wps[2])]
    prev = reached[2]
    for k, leg in enumerate(legs):
        dt = reached[3 + k] - prev
        assert leg / v - 2 * r / v - 0.11 <= dt <= leg / v + 0.11, (k, dt)
        prev = reached[3 + k]
    # The ground station's view of the times agrees with the truth (telemetry every 0.2 s).
    for seq, t_gcs in seen:
        if seq >= 3:
            assert abs(t_gcs - reached[seq]) <= 0.5


@pytest.mark.parametrize("autopilot, refusal", [("ardupilot", M.MAV_RESULT_FAILED), ("px4", M.MAV_RESULT_DENIED)])
def test_commands_refused_like_the_real_autopilot(autopilot, refusal):
    sc = scenario([{"id": "uav1", "speed": 10.0, "autopilot": autopilot}])
    with MockFleet(sc, speedup=5, seed=0) as fleet:
        ep = fleet.endpoints["uav1"]
        gcs = MiniGcs(ep.url, ep.sysid)
        try:
            hb = gcs.hello()
            assert hb.type == M.MAV_TYPE_QUADROTOR
            assert hb.autopilot == (M.MAV_AUTOPILOT_ARDUPILOTMEGA if autopilot == "ardupilot" else M.MAV_AUTOPILOT_PX4)
            assert not hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
            # no mission: PX4 refuses; ArduCopter (SITL) accepts it disarmed, the empty mission "completes"
            no_mission = M.MAV_RESULT_ACCEPTED if autopilot == "ardupilot" else refusal
            assert gcs.command(M.MAV_CMD_MISSION_START, 0, 0) == no_mission
            if autopilot == "ardupilot":  # that left it in AUTO, where it refuses to arm
                assert gcs.command(M.MAV_CMD_DO_SET_MODE, 1, 4) == M.MAV_RESULT_ACCEPTED
            # as SITL answers: ArduCopter DENIED; PX4 takes only the MISSION_SET_CURRENT message (UNSUPPORTED)
            out_of_range = M.MAV_RESULT_DENIED if autopilot == "ardupilot" else M.MAV_RESULT_UNSUPPORTED
            assert gcs.command(M.MAV_CMD_DO_SET_MISSION_CURRENT, 5) == out_of_range
            assert gcs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_ACCEPTED
            hb = gcs.recv("HEARTBEAT", 3.0, lambda m: m.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED)
            assert hb is not None and fleet.vehicle("uav1").armed
            assert gcs.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 15.0) in (M.MAV_RESULT_ACCEPTED,
                                                                                  M.MAV_RESULT_FAILED)
            assert gcs.command(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_HOME_POSITION) == M.MAV_RESULT_ACCEPTED
            home = gcs.recv("HOME_POSITION", 3.0)
            assert home is not None and home.latitude == round(ORIGIN.lat * 1e7)
            gcs.stream(M.MAVLINK_MSG_ID_MISSION_CURRENT, 1.0)  # PX4 sends it unasked anyway
            current = gcs.recv("MISSION_CURRENT", 3.0)
            assert current is not None and current.mission_state == M.MISSION_STATE_NO_MISSION
        finally:
            gcs.close()


def test_px4_custom_modes_and_mission_current():
    sc = scenario([{"id": "uav1", "speed": 10.0, "autopilot": "px4", "airborne": True}])
    with MockFleet(sc, speedup=10, seed=0) as fleet:
        ep = fleet.endpoints["uav1"]
        gcs = MiniGcs(ep.url, ep.sysid)
        try:
            gcs.hello()
            lat, lon, _ = ORIGIN.to_geodetic(300.0, 0.0)
            assert gcs.upload([item(0, 16, lat, lon, 30.0), item(1, 16, lat, lon + 1e-3, 30.0)])[0] == 0
            assert gcs.command(M.MAV_CMD_DO_SET_MODE, 1, 4, 4) == M.MAV_RESULT_ACCEPTED  # AUTO.MISSION
            hb = gcs.recv("HEARTBEAT", 3.0, lambda m: m.custom_mode == (4 << 16 | 4 << 24))
            assert hb is not None
            cur = gcs.recv("MISSION_CURRENT", 3.0, lambda m: m.mission_state == M.MISSION_STATE_ACTIVE)
            assert cur is not None and cur.total == 2
            assert gcs.command(M.MAV_CMD_DO_SET_MISSION_CURRENT, 1) == M.MAV_RESULT_UNSUPPORTED   # as PX4 SITL
            gcs.conn.mav.mission_set_current_send(gcs.ts, gcs.tc, 1)                          # what PX4 takes
            cur = gcs.recv("MISSION_CURRENT", 3.0, lambda m: m.seq == 1)
            assert cur is not None and fleet.vehicle("uav1").mode == "AUTO"
        finally:
            gcs.close()


def test_targets_broadcast_true_positions_and_can_be_silenced():
    sc = scenario([{"id": "uav1", "speed": 10.0}],
                  [{"id": "A", "position": [10.0, 20.0], "velocity": [1.0, -2.0]},
                   {"id": "B", "position": [0.0, 0.0], "sysid": 102}],
                  sim={"targets": {"A": {"rate_hz": 4, "reports": ["adsb", "global_position_int"]},
                                   "B": {"legs": [{"t": 0, "velocity": [0, 3]}, {"t": 5, "velocity": [0, 0]}]}}})
    with MockFleet(sc, speedup=10, seed=0) as fleet:
        assert fleet.target_sysid("A") == 101 and fleet.target_sysid("B") == 102
        ep = fleet.endpoints["A"]
        gcs = MiniGcs(ep.url, ep.sysid)
        try:
            gcs.heartbeat()
            gpi = gcs.recv("GLOBAL_POSITION_INT", 5.0)
            adsb = gcs.recv("ADSB_VEHICLE", 5.0)
            assert gpi is not None and adsb is not None
            t = gpi.time_boot_ms / 1000.0
            e, n, _ = ORIGIN.to_local(gpi.lat / 1e7, gpi.lon / 1e7)
            te, tn = fleet.target_position("A", t)
            assert math.hypot(e - te, n - tn) < 0.05
            assert adsb.flags & M.ADSB_FLAGS_VALID_COORDS and adsb.flags & M.ADSB_FLAGS_VALID_VELOCITY
            assert adsb.hor_velocity == round(math.hypot(1, 2) * 100)
            assert fleet.target_position("B", 20.0) == (0.0, 15.0)  # stopped after 5 s at 3 m/s
            fleet.silence_target("A")
            silent_at = fleet._call(lambda: fleet.targets["A"].silent_at)
            # the mock's own count over 5 s of its clock, and nothing stamped after the silence arrives
            assert sends_nothing_for(fleet, "A", 5.0)
            assert positions_stamped_after(gcs, silent_at) == []
        finally:
            gcs.close()


def test_heartbeat_stop_and_lost_link():
    sc = scenario([{"id": "uav1", "speed": 10.0}])
    with MockFleet(sc, speedup=10, seed=0) as fleet:
        ep = fleet.endpoints["uav1"]
        gcs = MiniGcs(ep.url, ep.sysid)
        try:
            gcs.hello()
            gcs.stream(M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, 5.0)
            stop = fleet.clock.now()
            fleet.stop_heartbeat_at("uav1", stop)
            # In arrival order (one socket to one socket on loopback keeps it): once a position stamped
            # after the stop has arrived, no HEARTBEAT may follow, through 3 s (3 periods) of the
            # vehicle's own clock; positions keep coming (the rest still flows).
            after_stop = False
            while True:
                msg = gcs.recv(("HEARTBEAT", "GLOBAL_POSITION_INT"), 10.0)
                assert msg is not None, "telemetry stopped with the heartbeat"
                if msg.get_type() == "HEARTBEAT":
                    assert not after_stop, "a HEARTBEAT sent after the stop"
                elif msg.time_boot_ms > stop * 1000 + 1:
                    after_stop = True
                    if msg.time_boot_ms >= (stop + 3.0) * 1000:
                        break
            fleet.kill_link_at("uav1")
            lost_at = fleet._call(lambda: fleet.vehicles["uav1"].link.link_lost_at)
            assert sends_nothing_for(fleet, "uav1", 5.0)
            assert positions_stamped_after(gcs, lost_at) == []
        finally:
            gcs.close()


def test_signed_vehicle_ignores_unsigned_packets():
    key = bytes(range(32))
    sc = scenario([{"id": "uav1", "speed": 10.0, "autopilot": "px4"}])
    with MockFleet(sc, speedup=5, seed=0, signing_keys={"uav1": key}) as fleet:
        ep = fleet.endpoints["uav1"]
        stranger = MiniGcs(ep.url, ep.sysid)
        friend = MiniGcs(ep.url, ep.sysid, sysid=254, signing_key=key)
        try:
            with pytest.raises(TimeoutError):
                stranger.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1, timeout=1.5)
            assert not fleet.vehicle("uav1").armed
            friend.hello()
            assert friend.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_ACCEPTED
            assert fleet.vehicle("uav1").armed
            assert fleet.vehicles["uav1"].link.rejected_unsigned > 0
        finally:
            stranger.close()
            friend.close()


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_gcs_address_receives_the_whole_fleet():
    port = _free_udp_port()
    listener = MiniGcs(f"udpin:127.0.0.1:{port}", 0)
    sc = scenario([{"id": "uav1", "speed": 10.0}, {"id": "uav2", "speed": 10.0}],
                  [{"id": "A", "position": [0.0, 0.0]}])
    try:
        with MockFleet(sc, speedup=10, seed=0, gcs=f"udp:127.0.0.1:{port}") as fleet:
            want = {fleet.sysids["uav1"], fleet.sysids["uav2"], fleet.sysids["A"]}
            seen: set[int] = set()
            deadline = time.monotonic() + 10
            while seen != want and time.monotonic() < deadline:
                msg = listener.conn.recv_match(type="HEARTBEAT", blocking=True, timeout=0.5)
                if msg is not None:
                    seen.add(msg.get_srcSystem())
            assert seen == want
    finally:
        listener.close()


def test_stepped_fleet_only_moves_when_advanced():
    sc = scenario([{"id": "uav1", "speed": 10.0, "airborne": True}], [{"id": "A", "position": [0.0, 0.0],
                                                                        "velocity": [2.0, 0.0]}])
    with MockFleet(sc, stepped=True, seed=0) as fleet:
        time.sleep(0.2)
        assert fleet.clock.now() == 0.0
        fleet.advance(10.0)
        state = fleet.vehicle("uav1")
        assert state.t == pytest.approx(10.0) and fleet.clock.now() == pytest.approx(10.0)
        assert fleet.target_position("A") == pytest.approx((20.0, 0.0))


def _cli(*args: str, **kw):
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.Popen([sys.executable, "-m", "sitl_mocks", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env, cwd=ROOT, **kw)


@pytest.mark.subprocess
def test_cli_prints_endpoints_and_stops_on_ctrl_c():
    proc = _cli("--scenario", "configs/paper_two_uav.yaml", "--speedup", "20", "--base-port", "0")
    try:
        lines = [proc.stdout.readline().strip() for _ in range(5)]
        assert lines[0].startswith("uav1 sysid=1 udp:127.0.0.1:")
        assert lines[2].startswith("A sysid=101 udp:127.0.0.1:")
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=10) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
    assert "Traceback" not in proc.stderr.read()


@pytest.mark.subprocess
def test_cli_bad_sim_section_is_one_line_exit_2(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text((ROOT / "configs/paper_single_uav.yaml").read_text() + "sim: {vehicles: {uav1: {faults: {loss: 2}}}}\n")
    proc = _cli("--scenario", str(bad), "--base-port", "0")
    out, err = proc.communicate(timeout=30)
    assert proc.returncode == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "sim.vehicles.uav1.faults.loss" in lines[0] and "Traceback" not in err
