"""QGC .plan and WPL 110 files: exact degE7 round trips, pymavlink's own loader, QGC's format rules."""
import json
import math
import random
from dataclasses import replace

import pytest
from pymavlink import mavwp
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from mtsp_mav.core.export import MissionFileError, plan_dict, plan_fence, plan_dumps, plan_loads, render_files, wpl_dumps, wpl_loads
from mtsp_mav.adapters.files import write_atomic
from mtsp_mav.core.mission import Mission, MissionItem, build_missions

from test_mission import hand_plan, scenario

M = mavlink


def same_item_list(a, b) -> bool:
    """Item for item the same (NaN params compare equal: `MissionItem.same_as`)."""
    return len(a) == len(b) and all(x.same_as(y) for x, y in zip(a, b))


def missions(autopilot, finish="rtl"):
    return build_missions(scenario(autopilot, finish=finish), hand_plan())["a"]


def random_mission(rng, autopilot):
    """A mission whose positions are random degE7 values all over the globe (edges included)."""
    m = missions(autopilot, "land")
    items = []
    for it in m.items:
        if it.x_lat_e7 or it.y_lon_e7:
            p2 = 0.0 if it.seq == 0 and autopilot == "ardupilot" else rng.uniform(0.0, 10.0)   # home: canonical
            it = replace(it, x_lat_e7=rng.choice([rng.randint(-900000000, 900000000), 900000000, -900000000, -1, 1]),
                         y_lon_e7=rng.choice([rng.randint(-1800000000, 1800000000), 1800000000, -1800000000, -7]),
                         z_alt_m=rng.uniform(0.1, 500.0), param2=p2)
        items.append(it)
    return replace(m, items=tuple(items), home_lat_e7=items[0].x_lat_e7 if autopilot == "ardupilot" else 123456789,
                   home_lon_e7=items[0].y_lon_e7 if autopilot == "ardupilot" else -987654321,
                   home_alt_amsl_m=items[0].z_alt_m if autopilot == "ardupilot" else 12.5)


@pytest.mark.parametrize("autopilot", ["ardupilot", "px4"])
def test_plan_round_trip_is_exact(autopilot):
    rng = random.Random(7)
    for _ in range(50):
        m = random_mission(rng, autopilot)
        back = plan_loads(plan_dumps(m))
        assert back.autopilot == autopilot and same_item_list(back.items, m.items)
        assert (back.home_lat_e7, back.home_lon_e7, back.home_alt_amsl_m) == (
            m.home_lat_e7, m.home_lon_e7, m.home_alt_amsl_m)


@pytest.mark.parametrize("autopilot", ["ardupilot", "px4"])
def test_wpl_round_trip_is_exact(autopilot):
    rng = random.Random(11)
    for _ in range(50):
        m = random_mission(rng, autopilot)
        back = wpl_loads(wpl_dumps(m), autopilot)
        assert same_item_list(back.items, m.items)
        assert (back.home_lat_e7, back.home_lon_e7, back.home_alt_amsl_m) == (
            m.home_lat_e7, m.home_lon_e7, m.home_alt_amsl_m)


def test_plan_document_follows_qgc_format():
    m = missions("ardupilot")
    doc = json.loads(plan_dumps(m, fence=[((47.0, 8.0), (47.1, 8.0), (47.1, 8.1))]))
    assert set(doc) >= {"fileType", "version", "groundStation", "mission", "geoFence", "rallyPoints"}
    assert (doc["fileType"], doc["version"]) == ("Plan", 1)
    mis = doc["mission"]
    assert (mis["version"], mis["firmwareType"], mis["vehicleType"]) == (2, 3, 2)
    assert mis["cruiseSpeed"] == mis["hoverSpeed"] == 10.0
    assert mis["plannedHomePosition"] == [47.397742, 8.545594, 488.0]
    # ArduPilot's seq 0 home lives in plannedHomePosition, the items start at the takeoff
    assert [i["command"] for i in mis["items"]] == [it.command for it in m.items[1:]]
    assert [i["doJumpId"] for i in mis["items"]] == list(range(1, len(m.items)))
    for entry, it in zip(mis["items"], m.items[1:]):
        assert entry["type"] == "SimpleItem" and len(entry["params"]) == 7 and entry["autoContinue"] is True
        assert entry["frame"] == {M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT: M.MAV_FRAME_GLOBAL_RELATIVE_ALT,
                                  M.MAV_FRAME_MISSION: M.MAV_FRAME_MISSION}[it.frame]
        assert round(entry["params"][4] * 1e7) == it.x_lat_e7 and round(entry["params"][5] * 1e7) == it.y_lon_e7
    assert doc["geoFence"]["polygons"] == [{"version": 1, "inclusion": False,
                                           "polygon": [[47.0, 8.0], [47.1, 8.0], [47.1, 8.1]]}]
    assert doc["geoFence"]["version"] == 2 and doc["rallyPoints"] == {"version": 2, "points": []}
    (poly,) = plan_fence(plan_dumps(m, fence=[((47.0, 8.0), (47.1, 8.0), (47.1, 8.1))]))
    assert poly.vertices == ((470000000, 80000000), (471000000, 80000000), (471000000, 81000000))
    assert not poly.inclusion


def test_plan_nan_is_written_as_null_and_json_stays_valid():
    m = missions("px4")
    text = plan_dumps(m)
    assert "NaN" not in text
    doc = json.loads(text, parse_constant=lambda c: pytest.fail(f"non-JSON constant {c}"))
    assert doc["mission"]["firmwareType"] == 12
    assert len(doc["mission"]["items"]) == len(m.items)            # PX4: no home item
    wp = next(i for i in doc["mission"]["items"] if i["command"] == M.MAV_CMD_NAV_WAYPOINT)
    assert wp["params"][3] is None
    assert all(math.isnan(it.param4) for it in plan_loads(text).items if it.command == M.MAV_CMD_NAV_WAYPOINT)


def test_wpl_text_format():
    m = missions("ardupilot")
    lines = wpl_dumps(m).splitlines()
    assert lines[0] == "QGC WPL 110" and len(lines) == 1 + len(m.items)
    for i, line in enumerate(lines[1:]):
        fields = line.split("\t")
        assert len(fields) == 12 and fields[0] == str(i)
        assert len(fields[8].split(".")[1]) >= 8 and len(fields[9].split(".")[1]) >= 8
    assert lines[1].split("\t")[8:11] == ["47.39774200", "8.54559400", "488.0"]


@pytest.mark.parametrize("autopilot", ["ardupilot", "px4"])
def test_pymavlink_loader_reads_our_wpl(tmp_path, autopilot):
    m = missions(autopilot, "land")
    path = tmp_path / "m.waypoints"
    path.write_text(wpl_dumps(m))
    loader = mavwp.MAVWPLoader()
    n = loader.load(str(path))
    rows = [loader.wp(i) for i in range(n)]
    items = list(m.items) if autopilot == "ardupilot" else m.items
    offset = 0 if autopilot == "ardupilot" else 1       # PX4 files carry a home row in front (QGC's convention)
    assert n == len(items) + offset
    home = rows[0]
    assert (round(home.x * 1e7), round(home.y * 1e7), home.z) == (m.home_lat_e7, m.home_lon_e7, m.home_alt_amsl_m)
    for it, w in zip(items, rows[offset:]):
        assert w.command == it.command and w.seq == it.seq + offset
        assert (round(w.x * 1e7), round(w.y * 1e7)) == (it.x_lat_e7, it.y_lon_e7)
        assert w.z == it.z_alt_m and w.param2 == it.param2 and w.autocontinue == it.autocontinue
        assert w.frame == {M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT: M.MAV_FRAME_GLOBAL_RELATIVE_ALT,
                           M.MAV_FRAME_GLOBAL_INT: M.MAV_FRAME_GLOBAL, M.MAV_FRAME_MISSION: M.MAV_FRAME_MISSION}[it.frame]


def test_pymavlink_written_wpl_reads_back(tmp_path):
    """A file saved by pymavlink itself (6 decimals) is read by ours to the same commands."""
    loader = mavwp.MAVWPLoader()
    loader.add(M.MAVLink_mission_item_message(1, 1, 0, 0, 16, 0, 1, 0, 0, 0, 0, 47.397742, 8.545594, 488.0))
    loader.add(M.MAVLink_mission_item_message(1, 1, 1, 3, 22, 0, 1, 0, 0, 0, 0, 0, 0, 30.0))
    p = tmp_path / "x.waypoints"
    loader.save(str(p))
    back = wpl_loads(p.read_text())
    assert [it.command for it in back.items] == [16, 22]
    assert back.items[1].frame == M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT and back.home_lat_e7 == 473977420


def test_bad_files_are_refused_in_one_line():
    m = missions("ardupilot")
    cases = [
        ("{", "not valid JSON"),
        (json.dumps({"fileType": "Mission"}), "not a QGroundControl plan"),
        (json.dumps({**plan_dict(m), "mission": {**plan_dict(m)["mission"], "firmwareType": 0}}), "firmwareType"),
        (plan_dumps(m).replace('"type": "SimpleItem"', '"type": "ComplexItem"', 1), "only SimpleItem"),
    ]
    for text, pattern in cases:
        with pytest.raises(MissionFileError, match=pattern) as info:
            plan_loads(text)
        assert "\n" not in str(info.value)
    with pytest.raises(MissionFileError, match="line 1"):
        wpl_loads("QGC WPL 120\n")
    with pytest.raises(MissionFileError, match="line 3: 11 fields"):
        wpl_loads("QGC WPL 110\n" + wpl_dumps(m).splitlines()[1] + "\n1\t0\t3\t16\t0\t0\t0\t0\t1\t1\t1\n")


def test_render_and_atomic_write(tmp_path):
    files = render_files("paper", {"a": missions("ardupilot")}, ("plan", "wpl"))
    assert set(files) == {"paper-a.plan", "paper-a.waypoints"}
    p = write_atomic(tmp_path / "paper-a.plan", files["paper-a.plan"])
    assert p.read_text() == files["paper-a.plan"] and [x.name for x in tmp_path.iterdir()] == ["paper-a.plan"]
    with pytest.raises(ValueError, match="not a plain file name"):
        render_files("x", {"../evil": missions("ardupilot")}, ("plan",))


@pytest.mark.parametrize("umask", [0o022, 0o077, 0o002])
def test_atomic_write_gives_the_mode_open_gives_new_files(tmp_path, umask):
    """A written mission file has the permissions the OS gives any new file under the umask (the truth:
    a file made with open() beside it), not the temporary file's 0o600, which a ground station running
    as another user could not read; an overwritten file gets them too."""
    import os
    import stat
    old = os.umask(umask)
    try:
        (tmp_path / "plain.txt").write_text("x")
        want = stat.S_IMODE((tmp_path / "plain.txt").stat().st_mode)
        fresh = write_atomic(tmp_path / "fresh.plan", "{}\n")
        (tmp_path / "old.waypoints").write_text("old\n")
        again = write_atomic(tmp_path / "old.waypoints", "QGC WPL 110\n")
    finally:
        os.umask(old)
    assert want == 0o666 & ~umask
    assert stat.S_IMODE(fresh.stat().st_mode) == want and stat.S_IMODE(again.stat().st_mode) == want
    assert again.read_text() == "QGC WPL 110\n" and not list(tmp_path.glob(".*.tmp"))


def test_plan_refuses_a_home_item_it_cannot_carry():
    m = missions("ardupilot")
    odd = replace(m, items=(replace(m.items[0], param1=3.0), *m.items[1:]))
    with pytest.raises(MissionFileError, match="vehicle a, item 0"):
        plan_dumps(odd)


def test_item_fields_and_type():
    it = missions("ardupilot").items[3]
    assert isinstance(it, MissionItem) and isinstance(it.x_lat_e7, int) and it.mission_type == 0


@pytest.mark.parametrize("file_frame, mode", [(M.MAV_FRAME_GLOBAL_RELATIVE_ALT, 1), (M.MAV_FRAME_GLOBAL, 2),
                                              (M.MAV_FRAME_GLOBAL_TERRAIN_ALT, 4)])
def test_plan_altitude_mode_is_qgcs_for_the_frame(file_frame, mode):
    # QGroundControlQmlGlobal::AltMode: 0 Mixed, 1 Relative, 2 Absolute, 3 CalcAboveTerrain, 4 TerrainFrame
    m = missions("px4")
    item_frame = {3: M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, 0: M.MAV_FRAME_GLOBAL_INT, 10: M.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT}
    wp = next(i for i, it in enumerate(m.items) if it.command == M.MAV_CMD_NAV_WAYPOINT)
    items = list(m.items)
    items[wp] = replace(items[wp], frame=item_frame[file_frame])
    m = replace(m, items=tuple(items))
    doc = json.loads(plan_dumps(m))
    entry = doc["mission"]["items"][wp]
    assert (entry["frame"], entry["AltitudeMode"]) == (file_frame, mode)
    assert plan_loads(json.dumps(doc)).items[wp].frame == item_frame[file_frame]


def test_plan_reader_refuses_an_altitude_mode_that_contradicts_the_frame():
    doc = json.loads(plan_dumps(missions("px4")))
    entry = next(e for e in doc["mission"]["items"] if e["command"] == M.MAV_CMD_NAV_WAYPOINT)
    entry["frame"], entry["AltitudeMode"] = M.MAV_FRAME_GLOBAL_TERRAIN_ALT, 3      # what export used to write
    with pytest.raises(MissionFileError, match=r"AltitudeMode: 3 does not match frame 10"):
        plan_loads(json.dumps(doc))
    entry["frame"] = M.MAV_FRAME_GLOBAL           # QGC's "calculated above terrain": absolute frame, AMSL altitude
    assert plan_loads(json.dumps(doc)).items[0].seq == 0


@pytest.mark.parametrize("fence, message", [
    ({"circles": [{"circle": {"center": [47, 8], "radius": 5}}], "polygons": []}, r"geoFence.circles: circular"),
    ({"polygons": [{"inclusion": False, "polygon": [[47, 8], [47.1, 8]]}]}, r"polygons\[0\].polygon: 2 vertices"),
    ({"polygons": [{"inclusion": False, "polygon": [[47, 8], [47.1, 8], [91, 8]]}]}, r"polygon\[2\]: expected"),
    ({"polygons": [{"inclusion": False, "polygon": [[47, 8], [47.1, 8], [47, "x"]]}]}, r"polygon\[2\]: expected"),
    ({"polygons": [{"inclusion": "no", "polygon": [[47, 8], [47.1, 8], [47, 8.1]]}]}, r"inclusion: expected"),
    ({"polygons": [{"inclusion": False, "polygon": [[47 + i * 1e-4, 8 + (i % 2) * 1e-4] for i in range(256)]}]},
     r"256 vertices, more than the 255"),
    ({"polygons": {"a": 1}}, r"geoFence.polygons: expected a list"),
])
def test_plan_fence_reader_names_the_bad_field(fence, message):
    doc = json.loads(plan_dumps(missions("ardupilot")))
    doc["geoFence"] = {"version": 2, "circles": [], **fence}
    with pytest.raises(MissionFileError, match=message):
        plan_fence(json.dumps(doc), "f.plan")


# A PX4 plan as QGroundControl writes it: items numbered by doJumpId from 1 (home at 0), and a
# DO_JUMP whose param1 is the doJumpId of its target (QGC resolves it so on load, and sends
# param1 - 1 to a vehicle without a home item: PlanManager::writeMissionItems).
QGC_PX4_JUMP_PLAN = {
    "fileType": "Plan", "version": 1, "groundStation": "QGroundControl",
    "geoFence": {"circles": [], "polygons": [], "version": 2},
    "rallyPoints": {"points": [], "version": 2},
    "mission": {"version": 2, "firmwareType": 12, "vehicleType": 2, "cruiseSpeed": 15, "hoverSpeed": 5,
                "globalPlanAltitudeMode": 1, "plannedHomePosition": [47.3977419, 8.5455938, 488], "items": [
        {"type": "SimpleItem", "command": 22, "frame": 3, "doJumpId": 1, "autoContinue": True,
         "AMSLAltAboveTerrain": None, "Altitude": 30, "AltitudeMode": 1,
         "params": [0, 0, 0, None, 47.3977419, 8.5455938, 30]},
        {"type": "SimpleItem", "command": 16, "frame": 3, "doJumpId": 2, "autoContinue": True,
         "AMSLAltAboveTerrain": None, "Altitude": 30, "AltitudeMode": 1,
         "params": [0, 0, 0, None, 47.3985, 8.5462, 30]},
        {"type": "SimpleItem", "command": 16, "frame": 3, "doJumpId": 3, "autoContinue": True,
         "AMSLAltAboveTerrain": None, "Altitude": 30, "AltitudeMode": 1,
         "params": [0, 0, 0, None, 47.399, 8.547, 30]},
        {"type": "SimpleItem", "command": 177, "frame": 2, "doJumpId": 4, "autoContinue": True,
         "params": [2, 3, 0, 0, 0, 0, 0]},
        {"type": "SimpleItem", "command": 20, "frame": 2, "doJumpId": 5, "autoContinue": True,
         "params": [0, 0, 0, 0, 0, 0, 0]}]},
}


def _jump_target(items, jump):
    """The item a DO_JUMP (param1 = a seq of `items`) goes to."""
    (target,) = [it for it in items if it.seq == int(jump.param1)]
    return target


def test_px4_plan_do_jump_goes_where_qgc_sends_it():
    doc = QGC_PX4_JUMP_PLAN
    entries = doc["mission"]["items"]
    (jump_entry,) = [e for e in entries if e["command"] == M.MAV_CMD_DO_JUMP]
    (want,) = [e for e in entries if e["doJumpId"] == jump_entry["params"][0]]   # QGC's meaning of param1
    mf = plan_loads(json.dumps(doc))
    (jump,) = [it for it in mf.items if it.command == M.MAV_CMD_DO_JUMP]
    target = _jump_target(mf.items, jump)
    assert (target.x_lat_e7, target.y_lon_e7) == (round(want["params"][4] * 1e7), round(want["params"][5] * 1e7))
    assert jump.param1 == 1.0                 # PX4's seq of the first waypoint: what QGC sends
    # and written back, the file says what QGC wrote
    m = Mission("v", None, "px4", mf.items, (), 0, mf.home_lat_e7, mf.home_lon_e7, mf.home_alt_amsl_m, 0.0, 15.0)
    again = json.loads(plan_dumps(m))["mission"]["items"]
    assert [e["params"][0] for e in again if e["command"] == M.MAV_CMD_DO_JUMP] == [2]
    assert [e["doJumpId"] for e in again] == [e["doJumpId"] for e in entries]


def test_px4_waypoints_do_jump_counts_the_home_row_as_pymavlink_reads_it(tmp_path):
    """In a WPL 110 file row 0 is the home whatever the autopilot (QGC keeps a DO_JUMP's param1 as the
    row when it reads one): pymavlink's loader finds the same target row in the file we write."""
    mf = plan_loads(json.dumps(QGC_PX4_JUMP_PLAN))
    m = Mission("v", None, "px4", mf.items, (), 0, mf.home_lat_e7, mf.home_lon_e7, mf.home_alt_amsl_m, 0.0, 15.0)
    (jump,) = [it for it in mf.items if it.command == M.MAV_CMD_DO_JUMP]
    target = _jump_target(mf.items, jump)
    path = tmp_path / "px.waypoints"
    path.write_text(wpl_dumps(m))
    loader = mavwp.MAVWPLoader()
    loader.load(str(path))
    rows = [loader.wp(i) for i in range(loader.count())]
    (w_jump,) = [w for w in rows if w.command == M.MAV_CMD_DO_JUMP]
    w_target = rows[int(w_jump.param1)]
    assert (round(w_target.x * 1e7), round(w_target.y * 1e7)) == (target.x_lat_e7, target.y_lon_e7)
    back = wpl_loads(path.read_text(), "px4")
    assert same_item_list(back.items, mf.items)
