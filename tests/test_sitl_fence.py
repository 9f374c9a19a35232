"""The firmware is the judge of the geofence: real ArduCopter SITL (instances 60-64) and PX4 SITL
(instances 50-54) take the scenario's zone, grown by the margin, as a fence (mission_type FENCE),
give it back in the stored form `geofence.stored_fence_item` describes, keep it through a mission
upload, and hold the fence parameters the README describes. The expected vertices are computed
by hand (a rectangle grown by the margin is the rectangle widened by it on every side), not by
the code under test. Skipped, saying why, without the simulators."""
from __future__ import annotations

import math
import struct

import pymap3d
import pytest

from mtsp_mav.core.geofence import FENCE, polygons_from_degrees
from mtsp_mav.adapters.link import mission_client as mc
from mtsp_mav.adapters.link.fence import download_fence, upload_fence
from mtsp_mav.adapters.link.params import get_param
from mtsp_mav.adapters.link.station import GroundStation
from mtsp_mav.core.mission import fence_polygons
from mtsp_mav.core.scenario import scenario_from_dict
from mtsp_mav.adapters.sitl import Px4Fleet, SitlFleet, SitlSpec, find_launcher, find_px4_launcher, px4_install_problem

from test_sitl_ardupilot import item, run_async

AP_LAUNCHER = find_launcher()
PX4_LAUNCHER = find_px4_launcher()
PX4_WHY = ("no PX4 SITL: set MTSP_PX4_SITL or put ../shared/sitl/px4-sitl beside the project"
           if PX4_LAUNCHER is None else px4_install_problem(PX4_LAUNCHER))
pytestmark = pytest.mark.sitl
ORIGIN = {"lat": 47.397742, "lon": 8.545594, "alt": 488.0}
ZONE = [(40.0, 30.0), (70.0, 30.0), (70.0, 50.0), (40.0, 50.0)]
MARGIN = 3.0


def zone_scenario():
    return scenario_from_dict({
        "name": "sitl-fence", "origin": ORIGIN,
        "vehicles": [{"id": "v", "sysid": 1, "speed": 10.0}],
        "targets": [{"id": "T", "position": [100.0, 0.0]}],
        "obstacles": [{"id": "z", "polygon": [list(p) for p in ZONE]}],
        "planner": {"obstacle_margin": MARGIN},
    })


def by_hand() -> set[tuple[int, int]]:
    (e0, n0), (e1, n1) = ZONE[0], ZONE[2]
    out = set()
    for e, n in ((e0 - MARGIN, n0 - MARGIN), (e1 + MARGIN, n0 - MARGIN), (e1 + MARGIN, n1 + MARGIN),
                 (e0 - MARGIN, n1 + MARGIN)):
        lat, lon, _ = pymap3d.enu2geodetic(e, n, 0.0, ORIGIN["lat"], ORIGIN["lon"], ORIGIN["alt"])
        out.add((round(float(lat) * 1e7), round(float(lon) * 1e7)))
    return out


def spec() -> SitlSpec:
    return SitlSpec(1, ORIGIN["lat"], ORIGIN["lon"], ORIGIN["alt"])


LAT, LON = round(ORIGIN["lat"] * 1e7), round(ORIGIN["lon"] * 1e7)


def mission(with_home: bool) -> list[dict]:
    body = [item(22, 6, (0, 0, 0, math.nan), LAT, LON, 20.0), item(16, 6, (0, 0, 0, math.nan), LAT + 900, LON, 20.0),
            item(20, 2, (0, 0, 0, 0))]
    items = [item(16, 5, (0, 0, 0, 0), LAT, LON, ORIGIN["alt"])] + body if with_home else body
    return [{**it, "seq": i} for i, it in enumerate(items)]


async def exercise(url: str, dialect: str, params: tuple[str, ...]) -> dict:
    """Upload the fence, download it raw and as polygons, upload a mission, download the fence again."""
    polygons = polygons_from_degrees(fence_polygons(zone_scenario()))
    async with GroundStation([url]) as gs:
        await gs.wait_vehicle(1, 90)
        assert gs.vehicles[1].dialect == dialect
        report = await upload_fence(gs, 1, polygons, vehicle=dialect)
        raw = await mc.download(gs, 1, mission_type=FENCE)
        sent = await mc.upload(gs, 1, mission(dialect == "ardupilot"))
        # (PX4 may answer a download right after the upload with the mission it replaced: asked again)
        got_mission, _, _ = await mc.download_settled(gs, 1, mission(dialect == "ardupilot"),
                                                      expect_opaque=sent.opaque_id)
        after = await download_fence(gs, 1)
        values = {p: await get_param(gs, 1, p) for p in params}
    return dict(report=report, raw=raw, mission=got_mission, sent=sent, after=after, polygons=polygons,
                params=values)


def check(out: dict, frame: int) -> None:
    raw = out["raw"]
    assert out["report"].verified and len(raw) == 4
    assert {(r["x"], r["y"]) for r in raw} == by_hand()
    # the firmware's stored form, field by field
    for r in raw:
        assert (r["command"], r["param1"], r["param2"], r["param3"], r["param4"]) == (5002, 4.0, 0.0, 0.0, 0.0)
        assert (r["frame"], r["z"], r["autocontinue"], r["mission_type"]) == (frame, 0.0, 0, FENCE)
    assert out["after"] == out["polygons"]                      # a mission upload leaves the fence alone
    assert len(out["mission"]) == out["sent"].count


@pytest.mark.skipif(AP_LAUNCHER is None, reason="no ArduCopter SITL: set MTSP_ARDUPILOT_SITL or put "
                                                "../shared/sitl/ardupilot-sitl beside the project")
def test_arducopter_stores_the_grown_zone_as_its_fence():
    with SitlFleet([spec()], launcher=AP_LAUNCHER, speedup=5.0, instances=range(60, 65)) as fleet:
        out = run_async(exercise(fleet.vehicles[0].url, "ardupilot",
                                 ("FENCE_ENABLE", "FENCE_TYPE", "FENCE_ACTION", "FENCE_MARGIN")), 240)
    check(out, frame=0)
    # defaults the README states: fence off, types max alt + circle + polygons, RTL or land on breach
    assert out["params"] == {"FENCE_ENABLE": 0.0, "FENCE_TYPE": 7.0, "FENCE_ACTION": 1.0, "FENCE_MARGIN": 2.0}


@pytest.mark.skipif(PX4_WHY is not None, reason=PX4_WHY or "")
def test_px4_stores_the_grown_zone_as_its_fence():
    with Px4Fleet([spec()], launcher=PX4_LAUNCHER, instances=range(50, 55)) as fleet:
        out = run_async(exercise(fleet.vehicles[0].url, "px4", ("GF_ACTION",)), 120)
    check(out, frame=5)
    # PX4 sends an INT32 parameter bytewise in PARAM_VALUE's float: 2 is Hold mode on a breach
    assert struct.unpack("<i", struct.pack("<f", out["params"]["GF_ACTION"]))[0] == 2


@pytest.mark.skipif(AP_LAUNCHER is None, reason="no ArduCopter SITL: set MTSP_ARDUPILOT_SITL or put "
                                                "../shared/sitl/ardupilot-sitl beside the project")
def test_the_supervisor_fences_a_real_copter_before_starting_it(tmp_path):
    import json

    from mtsp_mav.core.target_report import TargetReport
    from mtsp_mav.app.runner import RunOptions, run_live

    doc = zone_scenario().model_dump(by_alias=True, exclude_none=True)
    doc["targets"] = [{"id": "T", "position": [30.0, -20.0]}]
    doc["vehicles"][0]["altitude"] = 10
    doc["supervisor"] = {"max_duration": 3.0, "target_timeout": 60.0}
    scn = scenario_from_dict(doc)
    reports = [TargetReport("T", 0, float(t), 30.0, -20.0, 0.0, 0.0, "csv") for t in range(0, 120)]
    with SitlFleet([spec()], launcher=AP_LAUNCHER, speedup=5.0, instances=range(60, 65)) as fleet:
        url = fleet.vehicles[0].url
        opts = RunOptions("replay", tmp_path / "j.jsonl", vehicle_urls={1: url}, recorded=reports, quiet=True)
        run_async(run_live(scn, opts), 300)

        async def fence_now():
            async with GroundStation([url]) as gs:
                await gs.wait_vehicle(1, 30)
                return await download_fence(gs, 1)
        (poly,) = run_async(fence_now(), 60)
    records = [json.loads(line) for line in (tmp_path / "j.jsonl").read_text().splitlines()]
    kinds = [r["event"] for r in records]
    fence = [r for r in records if r["event"] == "fence"]
    assert [(r["vehicle"], r["ok"], r["vertices"]) for r in fence] == [("v", True, 4)]
    starts = [i for i, r in enumerate(records) if r["event"] == "command" and r["command"] == "mission start"]
    assert starts and kinds.index("fence") < starts[0]
    assert set(poly.vertices) == by_hand() and not poly.inclusion
