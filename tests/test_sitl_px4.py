"""The firmware is the judge, PX4 dialect: the same link code against real PX4 SITL (SIH quadrotor).

Needs `../shared/sitl/px4-sitl` (or $MTSP_PX4_SITL) with its `px4/bin/px4-*` helper links intact;
skipped, saying which, otherwise. PX4 instances 40-59, locked like the ArduCopter ones. PX4 runs
in real time, so flights are short; every wait is on an event with a generous deadline.
"""
from __future__ import annotations

import math
import subprocess
import sys
import time

import pytest
import yaml

from mtsp_mav.core.export import wpl_loads
from mtsp_mav.core.geodesy import Origin
from mtsp_mav.adapters.link import commands, mission_client as mc
from mtsp_mav.adapters.link.connection import mavlink
from mtsp_mav.adapters.link.start import StartError, arm_when_able, start_mission
from mtsp_mav.adapters.link.station import GroundStation
from mtsp_mav.adapters.link.telemetry import StreamKeeper
from mtsp_mav.core.mission import mavlink_fields
from mtsp_mav.adapters.sitl import Px4Fleet, SitlSpec, find_px4_launcher, px4_install_problem
from flight_truth import FlightTruth
from link_helpers import free_udp_port
from test_sitl_ardupilot import item, run_async   # the ArduCopter tier's helpers (not its tests)

LAUNCHER = find_px4_launcher()
_WHY = ("no PX4 SITL: set MTSP_PX4_SITL or put ../shared/sitl/px4-sitl beside the project" if LAUNCHER is None
        else px4_install_problem(LAUNCHER))
pytestmark = [pytest.mark.sitl, pytest.mark.skipif(_WHY is not None, reason=_WHY or "")]
HOME = Origin(47.397742, 8.545594, 488.0)
INSTANCES = range(40, 50)   # this tier's PX4 instance numbers (other users of the machine take the rest)


def spec_at(sysid: int, east: float = 0.0, north: float = 0.0) -> SitlSpec:
    lat, lon, _ = HOME.to_geodetic(east, north, 0.0)
    return SitlSpec(sysid, lat, lon, HOME.alt)


LAT, LON = round(HOME.lat * 1e7), round(HOME.lon * 1e7)
ODD_MISSION = [{**it, "seq": i} for i, it in enumerate([
    item(22, 6, (3.5, 1.5, 2.5, math.nan), LAT, LON, 30.0),              # takeoff: params 1-3 dropped
    item(178, 2, (1, 10, -1, 0)),                                        # change speed: as sent
    item(16, 6, (2.7, 2.0, 1.5, 45.0), LAT + 100, LON + 100, 30.0),      # waypoint: pass radius dropped
    item(16, 3, (300, 2.0, 1.5, math.nan), LAT + 200, LON + 100, 31.237),   # float frame: back as INT
    item(16, 5, (0, 0, 0, 0), LAT + 300, LON + 100, 520.0),              # absolute altitude
    item(17, 6, (3, 2, 5, 0), LAT + 400, LON + 100, 30.0),               # loiter: params 1-2 dropped
    item(19, 6, (2.5, 3, -5, 1), LAT + 400, LON + 200, 30.0),            # loiter time: heading flag 0/1
    item(21, 6, (3, 2, 1, math.nan), LAT, LON, 0.0),                     # land: params 1 and 3 dropped
    item(20, 2, (1, 2, 3, 4), 5, 6, 7.0),                                # RTL in MAV_FRAME_MISSION: as sent
])]


def test_download_matches_px4_stored_form_and_real_differences_still_fail():
    with Px4Fleet([spec_at(1)], launcher=LAUNCHER, instances=INSTANCES) as fleet:
        async def go():
            async with GroundStation([fleet.vehicles[0].url]) as gs:
                await gs.wait_vehicle(1, 60)
                assert gs.vehicles[1].dialect == "px4"
                report = await mc.upload(gs, 1, ODD_MISSION)
                # (PX4 may answer a download right after the upload with the mission it replaced)
                got, _, _ = await mc.download_settled(gs, 1, ODD_MISSION, expect_opaque=report.opaque_id)
                since = time.monotonic()
                with pytest.raises(mc.MissionError, match="UNSUPPORTED"):   # RTL in a global frame
                    await mc.upload(gs, 1, [{**item(20, 6, (0, 0, 0, 0)), "seq": 0}])
                await gs.wait_for(lambda: any("Invalid item" in t for t in gs.statustext_since(1, since)), 10)
                return report, got, gs.statustext_since(1, since)
        report, got, said = run_async(go(), 110)
    assert report.count == len(ODD_MISSION) and len(got) == len(ODD_MISSION)
    assert mc.same_items(ODD_MISSION, got, "px4")
    assert not mc.same_items(ODD_MISSION, got, "generic")        # PX4 did rewrite: the rules are needed
    assert got[2]["param3"] == 0.0 and got[3]["frame"] == 6 and got[6]["param2"] == 1.0 and got[8]["z"] == 7.0
    assert any("Invalid item" in t for t in said), said
    for seq, field, delta in [(2, "x", 1), (3, "z", 0.05), (2, "param1", 1.0), (2, "param2", 0.5),
                              (5, "param3", 1.0), (7, "param2", 1.0), (8, "param1", 1.0), (1, "param2", 0.5),
                              (0, "z", 1.0), (8, "command", 1)]:
        changed = [dict(it) for it in ODD_MISSION]
        changed[seq][field] = changed[seq][field] + delta
        assert not mc.same_items(changed, got, "px4"), (seq, field)


def test_telemetry_streams_unasked_or_asked_and_the_modes_decode():
    with Px4Fleet([spec_at(1)], launcher=LAUNCHER, instances=INSTANCES) as fleet:
        async def go():
            async with GroundStation([fleet.vehicles[0].url], origin=HOME) as gs:
                await gs.wait_vehicle(1, 60)
                async with StreamKeeper(gs) as keeper:
                    ok = await gs.wait_for(lambda: keeper.streaming(1) and gs.vehicles[1].landed_state is not None
                                           and gs.vehicles[1].home_e7 is not None, 60)
                v = gs.vehicles[1]
                seen = {}
                for mode in ("RTL", "LOITER", "AUTO"):       # accepted on the ground, disarmed
                    await commands.set_mode(gs, 1, mode)
                    await gs.wait_for(lambda: commands.mode_name(v) == mode, 10)
                    seen[mode] = (commands.mode_name(v), v.custom_mode)
                return ok, keeper.method.get(1), seen, v.autopilot
        ok, method, seen, autopilot = run_async(go(), 110)
    assert ok and method == "SET_MESSAGE_INTERVAL" and autopilot == mavlink.MAV_AUTOPILOT_PX4
    # px4_custom_mode.h: main mode in bits 16-23, AUTO sub mode in bits 24-31
    assert seen == {"RTL": ("RTL", (4 << 16) | (5 << 24)), "LOITER": ("LOITER", (4 << 16) | (3 << 24)),
                    "AUTO": ("AUTO", (4 << 16) | (4 << 24))}


def test_an_early_arm_is_refused_in_one_line_then_the_start_sequence_flies():
    """Arming at once is refused (heading estimate not stable for ~4.5 s) with both of PX4's texts,
    the first of which comes in two chunks; then GUIDED, arm, MISSION_START takes off and flies."""
    north = 25.0
    lat, lon, _ = HOME.to_geodetic(0.0, north, 0.0)
    mission = [{**it, "seq": i} for i, it in enumerate([
        item(22, 6, (0, 0, 0, math.nan), LAT, LON, 8.0), item(16, 6, (0, 2, 0, math.nan), round(lat * 1e7),
                                                                round(lon * 1e7), 8.0), item(21, 6, (0, 0, 0, math.nan), round(lat * 1e7), round(lon * 1e7), 0.0)])]
    with Px4Fleet([spec_at(1)], launcher=LAUNCHER, instances=INSTANCES) as fleet:
        async def go():
            async with GroundStation([fleet.vehicles[0].url], origin=HOME) as gs:
                await gs.wait_vehicle(1, 60)
                try:
                    await arm_when_able(gs, 1, vehicle="p1", timeout_s=1.0)
                    early = None
                except StartError as exc:
                    early = str(exc)
                await mc.upload(gs, 1, mission)
                await start_mission(gs, 1, vehicle="p1", ready_timeout_s=60)
                v = gs.vehicles[1]
                reached = await gs.wait_for(lambda: v.north_m is not None and v.north_m > north - 3.0
                                            and (v.relative_alt_m or 0) > 5.0, 60)
                return early, reached
        early, reached = run_async(go(), 110)
    if early is None:
        pytest.skip("PX4 was armable before the first attempt (machine slower than the estimator)")
    assert "Arming denied: Resolve system health failures first" in early, early   # reassembled
    assert "Preflight Fail" in early and "\n" not in early, early
    assert reached


def test_exported_plan_and_waypoints_upload_verified_as_px4_stores_them(tmp_path):
    exe = [sys.executable, "-m", "mtsp_mav"]
    doc = {"name": "px4", "objective": "makespan", "origin": {"lat": HOME.lat, "lon": HOME.lon, "alt": HOME.alt},
           "vehicles": [{"id": "p1", "sysid": 1, "speed": 8.0, "start": [0, 0], "altitude": 15, "autopilot": "px4"}],
           "targets": [{"id": "A", "position": [40, 30], "velocity": [0.5, 0]},
                       {"id": "B", "position": [-30, 40], "velocity": [0, -0.5]}],
           "mission": {"capture_radius": 3.0}}
    scn = tmp_path / "s.yaml"
    scn.write_text(yaml.safe_dump(doc))
    out = tmp_path / "missions"
    subprocess.run([*exe, "export", str(scn), "--format", "both", "--out", str(out)], check=True,
                   capture_output=True, timeout=120)
    files = sorted(out.iterdir())
    assert {f.suffix for f in files} == {".plan", ".waypoints"}
    # PX4 answers only the first ground-station address it hears (a second process, on another UDP
    # port, gets no heartbeat): one vehicle per file, and the upload's own verify-by-download is the check
    with Px4Fleet([spec_at(i + 1) for i in range(len(files))], launcher=LAUNCHER, instances=INSTANCES) as fleet:
        for f, v in zip(files, fleet.vehicles):
            up = subprocess.run([*exe, "upload", str(f), "--connect", v.url, "--sysid", str(v.spec.sysid),
                                 "--timeout", "30"], capture_output=True, text=True, timeout=60)
            assert up.returncode == 0, up.stderr               # verified by download, as PX4 stores it
            assert "verified" in up.stdout and "(px4)" in up.stdout, up.stdout
        late = subprocess.run([*exe, "download", "--connect", fleet.vehicles[0].url, "--sysid", "1", "--out",
                               str(tmp_path / "late.waypoints"), "--timeout", "8"], capture_output=True, text=True,
                              timeout=60)
    assert late.returncode == 2 and "no heartbeat" in late.stderr   # the measured PX4 behaviour above
    sent = wpl_loads((out / f"{files[0].stem}.waypoints").read_text(), "px4").items
    assert sent[0].command == mavlink.MAV_CMD_NAV_TAKEOFF                  # PX4 convention: no home item



def waypoint(east: float, north: float, alt: float = 10.0) -> dict:
    lat, lon, _ = HOME.to_geodetic(east, north, 0.0)
    return item(16, 6, (0, 2, 0, math.nan), round(lat * 1e7), round(lon * 1e7), alt)


def _replacement_mission(north: float):
    """The product's re-plan mission for an airborne PX4 copter with one target straight ahead, north."""
    from mtsp_mav.core.mission import build_missions
    from mtsp_mav.adapters.planning import solve
    from mtsp_mav.core.planners import params_from_scenario
    from mtsp_mav.core.problem import problem_from_scenario
    from mtsp_mav.core.scenario import scenario_from_dict

    scn = scenario_from_dict({
        "name": "replace", "origin": {"lat": HOME.lat, "lon": HOME.lon, "alt": HOME.alt},
        "vehicles": [{"id": "p1", "sysid": 1, "speed": 5.0, "start": [0, north], "home": [0, 0], "altitude": 10,
                      "autopilot": "px4", "airborne": True}],
        "targets": [{"id": "A", "position": [0, 160]}], "mission": {"capture_radius": 3.0, "run_out": 0.0}})
    problem = problem_from_scenario(scn)
    return build_missions(scn, solve(problem, params_from_scenario(scn)))["p1"]


async def _watch(gs, v, seconds: float) -> tuple[float, set[str], set[int]]:
    """Over `seconds` of the vehicle's telemetry: least ground speed, modes and mission indices seen."""
    speeds, modes, seqs = [], set(), set()
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        await gs.wait_for(lambda: False, 0.2)
        speeds.append(math.hypot(v.vel_east_mps, v.vel_north_mps))
        modes.add(commands.mode_name(v))
        seqs.add(v.mission_seq)
    return min(speeds), modes, seqs


def test_a_mission_replaced_in_flight_keeps_the_index_so_the_re_plan_lays_it_out_there():
    """Cruising north to item 2, PX4 flies whatever the new mission holds at index 2 the moment it
    is uploaded. The product's layout (`inflight.kept_index_layout`) puts the first waypoint there:
    no braking, no mode change, and the set-current to that index (confirmed through
    MISSION_CURRENT) changes nothing. The same mission unpadded has its RTL at index 2: PX4 switches
    to RTL and brakes (what the layout avoids); set back to AUTO at the waypoint it flies on."""
    from mtsp_mav.core.inflight import kept_index_layout

    first = [{**it, "seq": i} for i, it in enumerate([item(22, 6, (0, 0, 0, math.nan), LAT, LON, 10.0),
                                                      item(178, 2, (1, 5, -1, 0)), waypoint(0, 200),
                                                      item(20, 2, (0, 0, 0, 0))])]
    with Px4Fleet([spec_at(1)], launcher=LAUNCHER, instances=INSTANCES) as fleet:
        async def go():
            async with GroundStation([fleet.vehicles[0].url], origin=HOME) as gs:
                await gs.wait_vehicle(1, 60)
                v = gs.vehicles[1]
                await mc.upload(gs, 1, first)
                await start_mission(gs, 1, vehicle="p1", ready_timeout_s=60)
                assert await gs.wait_for(lambda: v.mission_seq == 2 and (v.north_m or 0) > 12, 60)
                cruise, _, _ = await _watch(gs, v, 1.0)
                plain = _replacement_mission(v.north_m)
                laid = kept_index_layout(plain, plain.first_seq, v.mission_seq, 500)
                report = await mc.upload(gs, 1, [mavlink_fields(it, 1) for it in laid.items])
                after_upload = await _watch(gs, v, 2.0)
                await mc.set_current(gs, 1, laid.first_seq)           # confirmed through MISSION_CURRENT
                after_set = await _watch(gs, v, 2.0)
                await mc.upload(gs, 1, [mavlink_fields(it, 1) for it in plain.items])
                rtl = await gs.wait_for(lambda: commands.mode_name(v) == "RTL", 5)
                braked = await gs.wait_for(lambda: math.hypot(v.vel_east_mps, v.vel_north_mps) < 0.5 * cruise, 8)
                await mc.set_current(gs, 1, plain.first_seq)   # the product's order (supervisor._point_at); AUTO
                await commands.set_mode(gs, 1, "AUTO")         # first would find the mission over: LOITER
                resumed = await gs.wait_for(lambda: commands.mode_name(v) == "AUTO"
                                            and math.hypot(v.vel_east_mps, v.vel_north_mps) > 0.75 * cruise, 20)
                resumed = resumed or (commands.mode_name(v), v.mission_seq, v.vel_east_mps, v.vel_north_mps,
                                      v.north_m, v.relative_alt_m)
                return cruise, laid, plain, report, after_upload, after_set, rtl, braked, resumed
        cruise, laid, plain, report, after_upload, after_set, rtl, braked, resumed = run_async(go(), 130)
    assert cruise > 3.0 and laid.first_seq == 2 and plain.first_seq == 1 and report.count == plain.count + 1
    for least, modes, seqs in (after_upload, after_set):
        assert least > 0.75 * cruise and modes == {"AUTO"} and seqs == {2}, (cruise, least, modes, seqs)
    assert plain.items[2].command == mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH and rtl and braked and resumed is True, resumed
    print(f"PX4 in-flight replace: cruise {cruise:.2f} m/s; laid out: least {after_upload[0]:.2f} m/s after "
          f"the upload, {after_set[0]:.2f} m/s after the set-current; unpadded: RTL and braking")


# -- the closed loop ---------------------------------------------------------------------------

TARGETS = [{"id": "A", "sysid": 101, "position": [40, 30], "velocity": [0.6, 0.0]},
           {"id": "B", "sysid": 102, "position": [-35, 35], "velocity": [0.0, -0.4]},
           {"id": "C", "sysid": 103, "position": [30, -35], "velocity": [-0.4, 0.4]}]
HOMES = [(0.0, 0.0), (15.0, 0.0)]


def test_two_px4_copters_catch_every_target_one_turning(tmp_path):
    """Two real PX4 copters and live target reports from mock targets (target A turns mid-run):
    every target caught by a copter really within reach of it (close in, flown on DO_REPOSITION),
    both copters home."""
    import json

    from mtsp_mav.app.runner import RunOptions, run_live, targets_follow
    from mtsp_mav.core.scenario import scenario_from_dict
    from sitl_mocks.fleet import MockFleet   # the target emitters (the test's, not the product's)

    doc = {"name": "px4", "objective": "makespan", "origin": {"lat": HOME.lat, "lon": HOME.lon, "alt": HOME.alt},
           "vehicles": [{"id": f"p{i + 1}", "sysid": i + 1, "speed": 8.0, "start": list(HOMES[i]), "altitude": 10,
                         "autopilot": "px4"} for i in range(2)],
           "targets": TARGETS, "mission": {"capture_radius": 3.0, "altitude_step": 4.0},
           "supervisor": {"drift_threshold": 8.0, "target_timeout": 30.0, "link_timeout": 5.0},
           "sim": {"seed": 1, "targets": {t["id"]: {"rate_hz": 2, "noise_m": 0.3} for t in TARGETS}}}
    doc["sim"]["targets"]["A"] = {"rate_hz": 2, "noise_m": 0.3,
                                  "legs": [{"t": 0, "velocity": [0.6, 0.0]}, {"t": 20, "velocity": [0.0, -1.0]}]}
    scn = scenario_from_dict(doc)
    emit = scenario_from_dict({**doc, "vehicles": [{"id": "idle", "sysid": 250, "speed": 8.0, "start": [0, 0]}]})
    gcs_port = free_udp_port()   # (not a pid-derived one: two suites side by side collided)
    with Px4Fleet([spec_at(i + 1, *HOMES[i]) for i in range(2)], launcher=LAUNCHER, instances=INSTANCES) as px4, \
            MockFleet(emit, stepped=True, gcs=("127.0.0.1", gcs_port), physics_dt=1.0) as targets:

        # the targets are stepped onto mission time (PX4's own clock, which lags the wall under load)
        truth = FlightTruth(targets.target_position)
        opts = RunOptions("run", tmp_path / "j.jsonl", vehicle_urls={v.spec.sysid: v.url for v in px4.vehicles},
                          target_urls=(f"udpin:127.0.0.1:{gcs_port}",), quiet=True,
                          on_tick=targets_follow(targets, truth.record))
        summary = run_async(run_live(scn, opts), 150)
    records = [json.loads(line) for line in (tmp_path / "j.jsonl").read_text().splitlines()]
    assert all(t["caught_by"] for t in summary["targets"]), summary["targets"]
    assert all(v["home_time"] is not None and not v["lost"] for v in summary["vehicles"]), summary["vehicles"]
    for rec in (r for r in records if r["event"] == "catch"):
        assert truth.approach(rec["vehicle"], rec["target"], rec["t"]) <= 3.0 + 2.5, rec
    # a copter reaches a target only through close-in pursuit range (25 m): PX4's way (DO_REPOSITION) was flown
    assert any(r["event"] == "pursuit" and r["begin"] for r in records)
    (tmp_path / "summary.json").write_text(json.dumps(summary))
    print(json.dumps({k: summary.get(k) for k in ("makespan_planned", "makespan_realised")}))
