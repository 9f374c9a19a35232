"""The firmware is the judge: upload, download, start, supervise and re-plan against real ArduCopter SITL.

Needs `../shared/sitl/ardupilot-sitl` (or $MTSP_ARDUPILOT_SITL); skipped, saying so, without it.
Vehicles run at SITL --speedup, so mission time is their own clock; every wait is on an event
with a generous deadline, never a sleep.
"""
from __future__ import annotations

import asyncio
import json
import math
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from mtsp_mav.core.export import wpl_loads
from mtsp_mav.core.geodesy import Origin
from mtsp_mav.adapters.link import mission_client as mc
from mtsp_mav.adapters.link.connection import mavlink
from mtsp_mav.adapters.link.params import ParamError, get_param, set_param
from mtsp_mav.adapters.link.station import GroundStation
from mtsp_mav.adapters.link.telemetry import StreamKeeper
from mtsp_mav.core.mission import mavlink_fields
from mtsp_mav.app.runner import RunOptions, run_live, targets_follow
from mtsp_mav.core.scenario import scenario_from_dict
from mtsp_mav.adapters.sitl import SitlFleet, SitlSpec, find_launcher
from flight_truth import FlightTruth
from link_helpers import free_udp_port

ROOT = Path(__file__).resolve().parents[1]
LAUNCHER = find_launcher()
pytestmark = [pytest.mark.sitl,
              pytest.mark.skipif(LAUNCHER is None, reason="no ArduCopter SITL: set MTSP_ARDUPILOT_SITL or put "
                                                          "../shared/sitl/ardupilot-sitl beside the project")]
HOME = Origin(-35.363261, 149.165230, 584.0)
SPEEDUP = 5.0
# The closed loops fly slower: ArduCopter gives an upload up to 8 s of its own time between items,
# 1.6 wall s at 5x; with a second full suite beside this one the starved ground station missed
# that, three times a re-plan, and the copters flew stale missions (the three-copter flight, twice).
FLIGHT_SPEEDUP = 2.0


def spec_at(sysid: int, east: float, north: float) -> SitlSpec:
    lat, lon, _ = HOME.to_geodetic(east, north, 0.0)
    return SitlSpec(sysid, lat, lon, HOME.alt)


def run_async(coro, timeout_s: float):
    return asyncio.run(asyncio.wait_for(coro, timeout_s))


def item(cmd, frame, p, x=0, y=0, z=0.0):
    return dict(frame=frame, command=cmd, current=0, autocontinue=1, param1=p[0], param2=p[1], param3=p[2],
                param4=p[3], x=x, y=y, z=z)


LAT, LON = 473977420, 85455940
ODD_MISSION = [
    item(16, 5, (0, 0, 0, 0), LAT, LON, 488.0),                          # home: the vehicle puts its own
    item(22, 6, (3.5, 1.5, 2.5, math.nan), LAT, LON, 30.0),              # takeoff keeps p1 only
    item(178, 2, (1, 10, -1, 0)),                                        # change speed: frame 0
    item(16, 6, (2.7, 2.0, 1.5, 45.0), LAT + 100, LON + 100, 30.0),      # waypoint: whole hold seconds
    item(16, 3, (300, 2.0, 1.5, math.nan), LAT + 200, LON + 100, 31.237),   # altitude to the centimetre
    item(16, 5, (0, 0, 0, 0), LAT + 300, LON + 100, 520.0),              # absolute altitude: frame 0
    item(17, 6, (0, 0, 5, 0), LAT + 400, LON + 100, 30.0),               # loiter: radius kept
    item(21, 6, (0, 0, 0, math.nan), LAT, LON, 0.0),                     # land: p4 becomes +1
    item(20, 6, (1, 2, 3, 4), 5, 6, 7.0),                                # RTL: nothing kept
]
ODD_MISSION = [{**it, "seq": i} for i, it in enumerate(ODD_MISSION)]


def test_download_matches_the_stored_form_and_real_differences_still_fail():
    with SitlFleet([spec_at(1, 0, 0)], launcher=LAUNCHER, speedup=SPEEDUP) as fleet:
        v = fleet.vehicles[0]

        async def go():
            async with GroundStation([v.url]) as gs:
                await gs.wait_vehicle(1, 60)
                report = await mc.upload(gs, 1, ODD_MISSION)   # (NO_SPACE while storage starts is retried)
                got = await mc.download(gs, 1)
                return report, got
        report, got = run_async(go(), 120)
    assert report.count == len(ODD_MISSION) and not report.verified_by_download
    assert mc.same_items(ODD_MISSION, got, "ardupilot")
    assert got[0]["x"] != LAT and got[3]["param2"] == 0.0 and got[2]["frame"] == 0   # what the firmware rewrote
    for seq, field, delta in [(3, "x", 1), (4, "z", 0.05), (3, "param1", 1.0), (2, "param2", 0.5),
                              (6, "param3", 1.0), (1, "z", 1.0), (8, "command", 1)]:
        changed = [dict(it) for it in ODD_MISSION]
        changed[seq][field] = changed[seq][field] + delta
        assert not mc.same_items(changed, got, "ardupilot"), (seq, field)


def test_exported_plan_and_waypoints_upload_and_come_back_identical_as_stored(tmp_path):
    exe = [sys.executable, "-m", "mtsp_mav"]
    scn = tmp_path / "s.yaml"
    scn.write_text(yaml.safe_dump(sitl_scenario(n_vehicles=1, targets=TARGETS[:3])))
    out = tmp_path / "missions"
    subprocess.run([*exe, "export", str(scn), "--format", "both", "--out", str(out)], check=True,
                   capture_output=True, timeout=120)
    with SitlFleet([spec_at(1, 0, 0)], launcher=LAUNCHER, speedup=SPEEDUP) as fleet:
        url = fleet.vehicles[0].url

        async def home_is_set() -> bool:   # (until then the vehicle's seq 0 is 0, 0, 0)
            async with GroundStation([url]) as gs, StreamKeeper(gs):
                await gs.wait_vehicle(1, 60)
                return await gs.wait_for(lambda: gs.vehicles[1].home_e7 is not None
                                         and gs.vehicles[1].home_e7[:2] != (0, 0), 90)
        assert run_async(home_is_set(), 120)
        for f in sorted(out.iterdir()):
            up = subprocess.run([*exe, "upload", str(f), "--connect", url, "--sysid", "1", "--timeout", "60"],
                                capture_output=True, text=True, timeout=300)
            assert up.returncode == 0, up.stderr            # verified by download, as the firmware stores it
            back = tmp_path / f"back-{f.stem}.waypoints"
            down = subprocess.run([*exe, "download", "--connect", url, "--sysid", "1", "--out", str(back),
                                   "--timeout", "60"], capture_output=True, text=True, timeout=300)
            assert down.returncode == 0, down.stderr
            sent = wpl_loads((out / f"{f.stem}.waypoints").read_text(), "ardupilot").items
            got = wpl_loads(back.read_text(), "ardupilot").items
            assert mc.same_items([mavlink_fields(it, 1) for it in sent], [mavlink_fields(it, 1) for it in got],
                                 "ardupilot")
            # row 0 is the vehicle's own home (SITL keeps it in float: within a couple of degE7)
            assert abs(got[0].x_lat_e7 - round(HOME.lat * 1e7)) <= 2 and abs(got[0].y_lon_e7 - round(HOME.lon * 1e7)) <= 2


def test_parameters_read_set_and_unknown():
    with SitlFleet([spec_at(1, 0, 0)], launcher=LAUNCHER, speedup=SPEEDUP) as fleet:
        async def go():
            async with GroundStation([fleet.vehicles[0].url]) as gs:
                await gs.wait_vehicle(1, 60)
                before = await get_param(gs, 1, "WPNAV_RADIUS")
                held = await set_param(gs, 1, "WPNAV_RADIUS", 350)
                after = await get_param(gs, 1, "WPNAV_RADIUS")
                with pytest.raises(ParamError, match="NO_SUCH_PARAM"):
                    await get_param(gs, 1, "NO_SUCH_PARAM", retries=1)
                return before, held, after
        before, held, after = run_async(go(), 120)
    assert before == 200.0 and held == 350.0 and after == 350.0


def test_telemetry_arrives_only_once_asked():
    with SitlFleet([spec_at(1, 0, 0)], launcher=LAUNCHER, speedup=SPEEDUP) as fleet:
        async def go():
            async with GroundStation([fleet.vehicles[0].url], origin=HOME) as gs:
                await gs.wait_vehicle(1, 60)
                await gs.wait_for(lambda: False, 2.0)   # 10 vehicle seconds of heartbeats, unasked
                unasked = gs.vehicles[1].position_heard_at
                async with StreamKeeper(gs) as keeper:
                    ok = await gs.wait_for(lambda: keeper.streaming(1) and gs.vehicles[1].gps_fix_type is not None
                                           and gs.vehicles[1].landed_state is not None, 60)
                return unasked, ok, keeper.method.get(1)
        unasked, ok, method = run_async(go(), 120)
    assert unasked is None          # ArduPilot sends only HEARTBEAT until asked
    assert ok and method == "SET_MESSAGE_INTERVAL"


# -- the closed loop ---------------------------------------------------------------------------

TARGETS = [{"id": "A", "sysid": 101, "position": [70, 50], "velocity": [0.8, 0.0]},
           {"id": "B", "sysid": 102, "position": [-60, 60], "velocity": [0.0, -0.5]},
           {"id": "C", "sysid": 103, "position": [60, -70], "velocity": [-0.5, 0.5]},
           {"id": "D", "sysid": 104, "position": [-70, -50], "velocity": [0.6, 0.3]},
           {"id": "E", "sysid": 105, "position": [10, 90], "velocity": [0.0, 0.0]}]
HOMES = [(0.0, 0.0), (25.0, 0.0), (0.0, 25.0)]


def sitl_scenario(n_vehicles: int, targets: list[dict], **sections) -> dict:
    return {
        "name": "sitl", "objective": "makespan",
        "origin": {"lat": HOME.lat, "lon": HOME.lon, "alt": HOME.alt},
        "vehicles": [{"id": f"c{i + 1}", "sysid": i + 1, "speed": 8.0, "start": list(HOMES[i]), "altitude": 15}
                     for i in range(n_vehicles)],
        "targets": targets,
        "mission": {"capture_radius": 3.0, "altitude_step": 5.0},
        "supervisor": {"drift_threshold": 8.0, "target_timeout": 30.0, "link_timeout": 5.0},
        **sections,
    }


def test_three_copters_catch_every_target_one_turning_one_copter_lost(tmp_path):
    """Three real copters, live target reports from mock targets on their own port (one target turns),
    and copter c3 killed mid-mission: its targets go to the others and everything is caught."""
    from sitl_mocks.fleet import MockFleet   # the target emitters (the test's, not the product's)

    doc = sitl_scenario(3, TARGETS)
    doc["sim"] = {"seed": 1, "targets": {t["id"]: {"rate_hz": 2, "noise_m": 0.3} for t in TARGETS}}
    doc["sim"]["targets"]["A"] = {"rate_hz": 2, "noise_m": 0.3,
                                  "legs": [{"t": 0, "velocity": [0.8, 0.0]}, {"t": 45, "velocity": [0.0, -1.5]}]}
    scn = scenario_from_dict(doc)
    # the emitters' own scenario: the same targets, and one idle mock vehicle far from the copters' sysids
    emit = scenario_from_dict({**doc, "vehicles": [{"id": "idle", "sysid": 250, "speed": 8.0, "start": [0, 0]}]})
    gcs_port = free_udp_port()   # (not a pid-derived one: two suites side by side collided)
    killed: dict[str, float] = {}
    with SitlFleet([spec_at(i + 1, *HOMES[i]) for i in range(3)], launcher=LAUNCHER, speedup=FLIGHT_SPEEDUP) as sitl, \
            MockFleet(emit, stepped=True, gcs=("127.0.0.1", gcs_port), physics_dt=1.0) as targets:

        truth = FlightTruth(targets.target_position)   # (the targets' clock is mission time)

        def on_tick(sup):
            truth.record(sup)
            c3 = sup.fly["c3"]
            if c3.started_at is not None and "c3" not in killed and sup.t - c3.started_at > 12:
                sitl.by_sysid(3).kill()
                killed["c3"] = sup.t

        opts = RunOptions("run", tmp_path / "j.jsonl", vehicle_urls={v.spec.sysid: v.url for v in sitl.vehicles},
                          target_urls=(f"udpin:127.0.0.1:{gcs_port}",), quiet=True,
                          on_tick=targets_follow(targets, on_tick))   # (targets on mission time)
        summary = run_async(run_live(scn, opts), 600)
    records = [json.loads(line) for line in (tmp_path / "j.jsonl").read_text().splitlines()]
    caught = {t["id"]: t["caught_by"] for t in summary["targets"]}
    assert all(caught.values()), summary["targets"]
    assert "c3" in killed
    lost = [r for r in records if r["event"] == "link_lost"]
    assert [r["vehicle"] for r in lost] == ["c3"]
    c3_catches = [t for t in summary["targets"] if t["caught_by"] == "c3"]
    assert all(t["time"] < lost[0]["t"] for t in c3_catches)
    assert any("link to c3 lost" in r for rp in summary["replans"] for r in rp["reasons"])
    assert {v["id"]: v["home_time"] is not None for v in summary["vehicles"] if not v["lost"]} == {"c1": True,
                                                                                                   "c2": True}
    # every catch is real: the copter (its own telemetry, every fix) came within reach of the target's
    # true position around the catch (swept linearly only over a short gap, as the loop does)
    for rec in (r for r in records if r["event"] == "catch"):
        assert truth.approach(rec["vehicle"], rec["target"], rec["t"]) <= 3.0 + 2.5, rec


def _observe_until_landed(tcp_url: str, sysid: int, home_en: tuple[float, float], deadline_s: float) -> dict:
    """An independent observer on the copter's other port (raw pymavlink): modes seen, and where it
    stood when it had landed and disarmed."""
    from pymavlink import mavutil
    conn = mavutil.mavlink_connection(tcp_url, source_system=250, source_component=191, autoreconnect=False)
    try:
        end = time.monotonic() + deadline_s
        modes, landed_at, asked = set(), None, 0.0
        pos = None
        while time.monotonic() < end and landed_at is None:
            if time.monotonic() - asked > 2.0:
                conn.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 4)
                for msg_id in (mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE):
                    conn.mav.command_long_send(sysid, 1, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 0, msg_id, 2e5,
                                               0, 0, 0, 0, 0)
                asked = time.monotonic()
            msg = conn.recv_match(blocking=True, timeout=0.5)
            if msg is None or msg.get_srcSystem() != sysid:
                continue
            kind = msg.get_type()
            if kind == "HEARTBEAT" and msg.autopilot == mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA:
                modes.add(msg.custom_mode)
                armed = bool(msg.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
                if not armed and pos is not None and 6 in modes:
                    landed_at = pos
            elif kind == "GLOBAL_POSITION_INT" and (msg.lat, msg.lon) != (0, 0):
                pos = HOME.to_local(msg.lat / 1e7, msg.lon / 1e7)[:2]
        return {"modes": modes, "landed_at": landed_at, "home": home_en}
    finally:
        conn.close()


def airborne(journal: Path, n: int) -> bool:
    """`n` copters above 8 m, by the run's own journal (read as it is written)."""
    if not journal.exists():
        return False
    alts: dict[str, float] = {}
    for line in journal.read_text().splitlines():
        rec = json.loads(line) if line.endswith("}") else {}
        if rec.get("event") == "vehicle":
            alts[rec["vehicle"]] = rec["alt"] or 0.0
    return len(alts) == n and all(a > 8.0 for a in alts.values())


def signal_when_airborne(proc: subprocess.Popen, journal: Path, sig: int | None, timeout_s: float) -> tuple[str, str]:
    """Send `sig` to the run once both copters are up (None: let it end by itself); its output."""
    try:
        if sig is not None:
            end = time.monotonic() + 240
            while not airborne(journal, 2):   # (the journal is the run's own record; read until both are up)
                assert proc.poll() is None and time.monotonic() < end, proc.stderr.read() if proc.poll() else "timeout"
                time.sleep(0.5)
            proc.send_signal(sig)
        return proc.communicate(timeout=timeout_s)
    finally:
        if proc.poll() is None:
            proc.kill()


def test_ctrl_c_puts_every_copter_in_rtl_and_they_land_at_home(tmp_path):
    doc = sitl_scenario(2, TARGETS[:4])
    scn_file = tmp_path / "s.yaml"
    scn_file.write_text(yaml.safe_dump(doc))
    tracks = tmp_path / "tracks.csv"
    rows = ["time,target,east,north"]
    for k in range(0, 600):
        t = k * 0.5
        rows += [f"{t},{d['id']},{d['position'][0] + d['velocity'][0] * t},{d['position'][1] + d['velocity'][1] * t}"
                 for d in TARGETS[:4]]
    tracks.write_text("\n".join(rows) + "\n")
    journal = tmp_path / "j.jsonl"
    with SitlFleet([spec_at(i + 1, *HOMES[i]) for i in range(2)], launcher=LAUNCHER, speedup=SPEEDUP) as sitl:
        cmd = [sys.executable, "-m", "mtsp_mav", "replay", str(tracks), "--scenario", str(scn_file),
               "--journal", str(journal), "--quiet", *[a for v in sitl.vehicles for a in ("--vehicle", f"{v.spec.sysid}={v.url}")]]
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
        out, err = signal_when_airborne(proc, journal, signal.SIGINT, timeout_s=120)
        assert proc.returncode == 130, err
        assert "Traceback" not in err
        seen = [_observe_until_landed(v.tcp_url, v.spec.sysid, HOMES[i], 180) for i, v in enumerate(sitl.vehicles)]
    for s in seen:
        assert 6 in s["modes"], s                                  # RTL (ArduCopter custom mode 6)
        assert s["landed_at"] is not None and math.dist(s["landed_at"], s["home"]) <= 3.0, s
