"""Geofence: the no-fly zones, grown by the margin, go up as a fence (mission_type FENCE) from
`upload` and from the supervisor, come back in the firmware's stored form, survive a mission
upload, and obstacle-free scenarios leave the vehicle's fence alone. Truth: hand geometry (a
rectangle grown by the margin is the rectangle widened by it on every side), pymap3d for WGS84,
and the mocks' own storage (an independent vehicle-side implementation)."""
import asyncio
import dataclasses
import json

import pymap3d
import pytest

from mtsp_mav.app.cli import main
from mtsp_mav.core.export import plan_fence
from mtsp_mav.core.geofence import FENCE, FencePolygon, fence_items, polygons_from_degrees
from mtsp_mav.adapters.journal import read_journal
from mtsp_mav.adapters.link.fence import download_fence, upload_fence
from mtsp_mav.adapters.link.mission_client import MissionError, download, same_items, upload
from mtsp_mav.adapters.link.station import GroundStation
from mtsp_mav.core.mission import fence_polygons
from mtsp_mav.core.scenario import scenario_from_dict
from mtsp_mav.app.supervisor import SupervisorError
from sitl_mocks.fleet import MockFleet

from link_helpers import sample_items
from test_supervisor import run as run_supervised

pytestmark = pytest.mark.udp   # real MAVLink over loopback UDP

ORIGIN = {"lat": 47.397742, "lon": 8.545594, "alt": 488.0}
ZONE = [[10.0, 60.0], [30.0, 60.0], [30.0, 80.0], [10.0, 80.0]]
MARGIN = 2.0


def scenario_doc(obstacles=True, targets=(("T1", [120, 80], [-1.0, 1.5]), ("T2", [-100, 120], [1.5, 0.5]))):
    return {
        "name": "fence-test", "origin": ORIGIN,
        "vehicles": [{"id": "a", "sysid": 1, "speed": 12.0, "autopilot": "ardupilot"},
                     {"id": "b", "sysid": 2, "speed": 12.0, "start": [5, 0], "autopilot": "px4"}],
        "targets": [{"id": t, "sysid": 101 + i, "position": p, "velocity": v} for i, (t, p, v) in enumerate(targets)],
        "obstacles": [{"id": "z1", "polygon": ZONE}] if obstacles else [],
        "planner": {"obstacle_margin": MARGIN},
        "mission": {"capture_radius": 3.0},
        "sim": {"seed": 3, "targets": {t[0]: {"rate_hz": 2, "noise_m": 0.3} for t in targets}},
    }


def expected_fence() -> set[tuple[int, int]]:
    """The zone widened by the margin on every side (a mitred buffer of a rectangle), in degE7."""
    corners = [(10 - MARGIN, 60 - MARGIN), (30 + MARGIN, 60 - MARGIN), (30 + MARGIN, 80 + MARGIN),
               (10 - MARGIN, 80 + MARGIN)]
    out = set()
    for e, n in corners:
        lat, lon, _ = pymap3d.enu2geodetic(e, n, 0.0, ORIGIN["lat"], ORIGIN["lon"], ORIGIN["alt"])
        out.add((round(float(lat) * 1e7), round(float(lon) * 1e7)))
    return out


def test_fence_is_the_zone_grown_by_the_margin():
    (poly,) = polygons_from_degrees(fence_polygons(scenario_from_dict(scenario_doc())))
    assert set(poly.vertices) == expected_fence() and len(poly.vertices) == 4 and not poly.inclusion
    items = fence_items([poly])
    assert [it["seq"] for it in items] == [0, 1, 2, 3]
    assert all(it["command"] == 5002 and it["param1"] == 4.0 and it["mission_type"] == FENCE for it in items)
    assert [(it["x"], it["y"]) for it in items] == list(poly.vertices)


def test_fence_verification_compares_the_stored_form():
    items = fence_items([FencePolygon(((470000000, 80000000), (470001000, 80000000), (470001000, 80001000)))])
    ardupilot_back = [dict(it, frame=0, z=0.0, autocontinue=0) for it in items]
    assert same_items(items, ardupilot_back, "ardupilot")
    moved = [dict(ardupilot_back[0], x=ardupilot_back[0]["x"] + 1)] + ardupilot_back[1:]
    assert not same_items(items, moved, "ardupilot")
    assert not same_items(items, [dict(it, param1=5.0) for it in ardupilot_back], "ardupilot")
    assert not same_items(items, [dict(it, frame=5) for it in ardupilot_back], "ardupilot")   # not what it stores


@pytest.fixture(scope="module")
def fleet():
    with MockFleet(scenario_from_dict(scenario_doc()), speedup=1.0, seed=1) as f:
        yield f


def gs_run(fleet, coro_fn):
    async def go():
        urls = [fleet.endpoints[v].url for v in ("a", "b")]
        async with GroundStation(urls) as gs:
            for v in ("a", "b"):
                await gs.wait_vehicle(fleet.endpoints[v].sysid, 10.0)
            return await coro_fn(gs)
    return asyncio.run(asyncio.wait_for(go(), 60))


@pytest.mark.parametrize("vid", ["a", "b"])
def test_fence_upload_to_the_mocks_is_stored_like_the_firmware_and_survives_a_mission_upload(fleet, vid):
    polygons = polygons_from_degrees(fence_polygons(scenario_from_dict(scenario_doc())))
    sysid = fleet.endpoints[vid].sysid

    async def go(gs):
        report = await upload_fence(gs, sysid, polygons, vehicle=vid)
        assert report.verified and (report.polygons, report.items) == (1, 4)
        await upload(gs, sysid, sample_items(8), vehicle=vid)                # a mission: type 0
        return await download_fence(gs, sysid, vehicle=vid), await download(gs, sysid, vehicle=vid)

    back, mission = gs_run(fleet, go)
    assert back == polygons and set(back[0].vertices) == expected_fence()
    assert len(mission) == 8                                            # the mission went to its own store
    stored = [dataclasses.asdict(i) for i in fleet.stored_items(vid, FENCE)]
    firmware_frame = 0 if vid == "a" else 5                             # ArduPilot: all zero but lat/lon/count
    assert [(s["command"], s["param1"], s["frame"], s["z"], s["autocontinue"]) for s in stored] == \
        [(5002, 4.0, firmware_frame, 0.0, 0)] * 4


def test_a_fence_cut_short_is_refused_by_ardupilot_and_the_old_one_kept(fleet):
    good = polygons_from_degrees(fence_polygons(scenario_from_dict(scenario_doc())))
    bad = fence_items(good)[:3]            # three vertices of a 4-vertex polygon

    async def go(gs):
        await upload_fence(gs, 1, good, vehicle="a")
        # ArduPilot answers the last item with ERROR ("Fence validation failed"); the client cannot tell
        # that from the ERROR it gives a resent final item, so it checks by download, which differs
        with pytest.raises(MissionError, match="differs"):
            await upload(gs, 1, bad, mission_type=FENCE, vehicle="a")
        return await download_fence(gs, 1, vehicle="a")

    assert gs_run(fleet, go) == good


def test_empty_fence_upload_is_refused_before_anything_is_sent(fleet):
    async def go(gs):
        with pytest.raises(MissionError, match="no fence polygons"):
            await upload_fence(gs, 1, (), vehicle="a")
    gs_run(fleet, go)


def test_export_writes_the_grown_fence_and_upload_sends_it(fleet, tmp_path, capsys):
    scn = tmp_path / "s.json"
    scn.write_text(json.dumps(scenario_doc()))
    assert main(["export", str(scn), "--format", "both", "--out", str(tmp_path)]) == 0
    plan = tmp_path / "fence-test-a.plan"
    (poly,) = plan_fence(plan.read_text())
    assert set(poly.vertices) == expected_fence()
    gs_run(fleet, lambda gs: upload(gs, 1, [], mission_type=FENCE, vehicle="a"))   # start from no fence
    assert fleet.stored_items("a", FENCE) == ()
    capsys.readouterr()
    assert main(["upload", str(plan), "--connect", fleet.endpoints["a"].url, "--sysid", "1"]) == 0
    assert "fence: 1 polygons (4 vertices), verified by download" in capsys.readouterr().out
    assert {(i.x, i.y) for i in fleet.stored_items("a", FENCE)} == expected_fence()
    # a .waypoints file (no fence) and an obstacle-free .plan leave the vehicle's fence alone
    assert main(["upload", str(tmp_path / "fence-test-a.waypoints"), "--connect", fleet.endpoints["a"].url,
                 "--sysid", "1"]) == 0
    doc = json.loads(plan.read_text())
    doc["geoFence"]["polygons"] = []
    bare = tmp_path / "bare.plan"
    bare.write_text(json.dumps(doc))
    assert main(["upload", str(bare), "--connect", fleet.endpoints["a"].url, "--sysid", "1"]) == 0
    assert "fence:" not in capsys.readouterr().out
    assert {(i.x, i.y) for i in fleet.stored_items("a", FENCE)} == expected_fence()


def run_loop(doc, tmp_path, prepare=None):
    """test_supervisor's run on a scenario document: (summary, records, fleet)."""
    summary, records, _, fleet = run_supervised(scenario_from_dict(doc), tmp_path, prepare=prepare)
    return summary, records, fleet


def test_supervisor_fences_every_vehicle_once_before_the_first_start(tmp_path):
    summary, records, fleet = run_loop(scenario_doc(), tmp_path)
    fences = [r for r in records if r["event"] == "fence"]
    assert sorted(r["vehicle"] for r in fences) == ["a", "b"] and all(r["ok"] for r in fences)
    first_start = min(i for i, r in enumerate(records) if r["event"] == "command" and r["command"] == "mission start")
    assert all(records.index(r) < first_start for r in fences)
    for vid in ("a", "b"):
        assert {(i.x, i.y) for i in fleet.stored_items(vid, FENCE)} == expected_fence()
    assert all(t["caught_by"] is not None for t in summary["targets"])


def test_supervisor_without_zones_sends_no_fence(tmp_path):
    summary, records, fleet = run_loop(scenario_doc(obstacles=False, targets=(("T1", [60, 40], [-1.0, 1.0]),)),
                                       tmp_path)
    assert not [r for r in records if r["event"] == "fence"]
    assert fleet.stored_items("a", FENCE) == () and fleet.stored_items("b", FENCE) == ()


def test_supervisor_stops_when_a_vehicle_refuses_the_fence(tmp_path):
    with pytest.raises(SupervisorError, match=r"geofence not in place: vehicle b: .*MAV_MISSION_DENIED"):
        run_loop(scenario_doc(), tmp_path, prepare=lambda f: f.reject_next_upload("b", 14))
    records = read_journal(tmp_path / "run.jsonl")
    assert not [r for r in records if r["event"] == "command"]        # nothing was started
    assert [r["ok"] for r in records if r["event"] == "fence" and r["vehicle"] == "b"] == [False]


def test_upload_refuses_a_bad_fence_in_one_line_before_connecting(tmp_path, capsys):
    scn = tmp_path / "s.json"
    scn.write_text(json.dumps(scenario_doc()))
    assert main(["export", str(scn), "--format", "plan", "--out", str(tmp_path)]) == 0
    doc = json.loads((tmp_path / "fence-test-a.plan").read_text())
    doc["geoFence"]["polygons"][0]["polygon"] = doc["geoFence"]["polygons"][0]["polygon"][:2]
    bad = tmp_path / "bad.plan"
    bad.write_text(json.dumps(doc))
    capsys.readouterr()
    # nothing listens on this port: the file is refused before any connection is tried
    assert main(["upload", str(bad), "--connect", "udpout:127.0.0.1:9", "--sysid", "1", "--timeout", "30"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "geoFence.polygons[0].polygon: 2 vertices" in err and "Traceback" not in err
