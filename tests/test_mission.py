"""Plan -> per-vehicle MAVLink missions: dialect layout, side table, altitudes, finishes, validation."""
import math
from dataclasses import replace

import pymap3d
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from mtsp_mav.core.mission import (InvalidMissionError, build_missions, fence_polygons, mavlink_fields,
                              validate_mission)
from mtsp_mav.core.plan import Plan, Route, Visit
from mtsp_mav.adapters.planning import solve
from mtsp_mav.core.planners import params_from_scenario
from mtsp_mav.core.problem import problem_from_scenario
from mtsp_mav.core.scenario import scenario_from_dict
from mtsp_mav.adapters.files import load_scenario

M = mavlink
WP, TAKEOFF, SPEED = M.MAV_CMD_NAV_WAYPOINT, M.MAV_CMD_NAV_TAKEOFF, M.MAV_CMD_DO_CHANGE_SPEED
RTL, LAND, LOITER = M.MAV_CMD_NAV_RETURN_TO_LAUNCH, M.MAV_CMD_NAV_LAND, M.MAV_CMD_NAV_LOITER_UNLIM
ORIGIN = {"lat": 47.397742, "lon": 8.545594, "alt": 488.0}


def scenario(autopilot="ardupilot", airborne=False, finish="rtl", step=0.0, max_items=500, origin=ORIGIN,
             run_out=0.0, **v):
    """(`run_out` 0: the layout without run-out waypoints, which have their own test.)"""
    doc = {
        "name": "t", "vehicles": [
            {"id": "a", "speed": 10.0, "altitude": 25.0, "autopilot": autopilot, "airborne": airborne, **v},
            {"id": "b", "speed": 12.0, "start": [5.0, 5.0], "altitude": 25.0}],
        "targets": [{"id": "T1", "position": [50.0, 0.0]}, {"id": "T2", "position": [50.0, 80.0]}],
        "mission": {"capture_radius": 3.0, "finish": finish, "altitude_step": step, "max_items": max_items,
                    "run_out": run_out},
    }
    if origin is not None:
        doc["origin"] = origin
    return scenario_from_dict(doc)


def hand_plan(start=(0.0, 0.0), home=(0.0, 0.0)):
    """a: start -> corner -> T1 -> T2 -> corner -> home; b: nothing."""
    visits = (Visit("T1", 6.0, (50.0, 0.0)), Visit("T2", 14.0, (50.0, 80.0)))
    path = ((*start, 0.0), (30.0, -10.0, 3.0), (50.0, 0.0, 6.0), (50.0, 80.0, 14.0), (20.0, 60.0, 18.0),
            (*home, 24.0))
    return Plan("t", "makespan", 24.0, 24.0, "optimal", "hand", 0.0,
                (Route("a", visits, 24.0, path), Route("b", (), 0.0, ((5.0, 5.0, 0.0),))))


def cmds(m):
    return [it.command for it in m.items]


def local(item, origin=ORIGIN):
    """Independent inverse: pymap3d directly, at the origin's altitude."""
    e, n, _ = pymap3d.geodetic2enu(item.x_lat_e7 / 1e7, item.y_lon_e7 / 1e7, origin["alt"],
                                   origin["lat"], origin["lon"], origin["alt"])
    return float(e), float(n)


def test_run_out_waypoints_continue_each_approach_past_its_intercept():
    m = build_missions(scenario(run_out=6.0), hand_plan())["a"]
    assert cmds(m) == [WP, TAKEOFF, SPEED, WP, WP, WP, WP, WP, WP, RTL]
    # corner (30,-10) -> T1 at (50,0): 6 m further along (20,10)/|(20,10)|; T1 -> T2 at (50,80): 6 m north
    d = math.hypot(20.0, 10.0)
    for seq, (e, n) in ((4, (50.0, 0.0)), (5, (50.0 + 6 * 20 / d, 6 * 10 / d)), (6, (50.0, 80.0)), (7, (50.0, 86.0))):
        assert math.dist(local(m.items[seq]), (e, n)) < 0.012, seq
    assert [(t.seq, t.target_id) for t in m.targets] == [(4, "T1"), (6, "T2")]   # run-outs are not intercepts
    assert m.finish_seq == 9 and m.next_seq_after({"T1"}) == 6 and m.next_seq_after({"T1", "T2"}) == 9


def test_run_out_is_left_out_where_it_would_enter_a_zone():
    doc = scenario(run_out=6.0).model_dump(by_alias=True, exclude_none=True)
    doc["obstacles"] = [{"id": "z", "polygon": [[48, 83], [53, 83], [53, 90], [48, 90]]}]   # just north of T2
    m = build_missions(scenario_from_dict(doc), hand_plan())["a"]
    assert [t.seq for t in m.targets] == [4, 6] and cmds(m)[7] == WP      # T1 keeps its run-out ...
    assert math.dist(local(m.items[7]), (20.0, 60.0)) < 0.012               # ... T2 goes straight on to the corner


def test_ardupilot_layout_home_then_takeoff_at_seq_1():
    m = build_missions(scenario(), hand_plan())["a"]
    assert m.autopilot == "ardupilot"
    assert cmds(m) == [WP, TAKEOFF, SPEED, WP, WP, WP, WP, RTL]
    assert [it.seq for it in m.items] == list(range(8))
    home = m.items[0]
    assert home.frame == M.MAV_FRAME_GLOBAL_INT and home.z_alt_m == 488.0
    assert (home.x_lat_e7, home.y_lon_e7) == (473977420, 85455940) == (m.home_lat_e7, m.home_lon_e7)
    assert m.items[1].z_alt_m == 25.0 and m.items[1].frame == M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
    speed = m.items[2]
    assert (speed.param1, speed.param2, speed.frame) == (1.0, 10.0, M.MAV_FRAME_MISSION)
    for it in m.items[3:7]:
        assert it.frame == M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT and it.param2 == 3.0 and it.z_alt_m == 25.0
        assert it.param4 == 0.0 and it.autocontinue == 1 and it.current == 0
    assert m.first_seq == 3
    # side table: items 4 and 5 are the intercepts; 3 and 6 are corners
    assert [(t.seq, t.target_id, t.time_s, t.east, t.north) for t in m.targets] == [
        (4, "T1", 6.0, 50.0, 0.0), (5, "T2", 14.0, 50.0, 80.0)]
    assert m.target_of(3) is None and m.seq_of("T2") == 5 and m.seq_of("nope") is None
    for seq, (e, n) in ((3, (30.0, -10.0)), (4, (50.0, 0.0)), (5, (50.0, 80.0)), (6, (20.0, 60.0))):
        got = local(m.items[seq])
        assert math.dist(got, (e, n)) < 0.012       # degE7 quantisation, about 1 cm


def test_px4_layout_has_no_home_item():
    m = build_missions(scenario("px4"), hand_plan())["a"]
    assert cmds(m) == [TAKEOFF, SPEED, WP, WP, WP, WP, RTL]
    assert [it.seq for it in m.items] == list(range(7))
    assert m.first_seq == 2 and [t.seq for t in m.targets] == [3, 4]
    assert all(math.isnan(it.param4) for it in m.items if it.command == WP)   # PX4: keep the heading mode
    assert (m.home_lat_e7, m.home_lon_e7, m.home_alt_amsl_m) == (473977420, 85455940, 488.0)


@pytest.mark.parametrize("autopilot, layout", [("ardupilot", [WP, SPEED, WP, WP, WP, WP, RTL]),
                                               ("px4", [SPEED, WP, WP, WP, WP, RTL])])
def test_airborne_replan_skips_takeoff_and_says_where_to_start(autopilot, layout):
    plan = hand_plan(start=(10.0, 10.0))
    m = build_missions(scenario(autopilot, airborne=True, home=[0.0, 0.0], start=[10.0, 10.0]), plan)["a"]
    assert cmds(m) == layout
    first = m.items[m.first_seq]
    assert first.command == WP and m.first_seq == layout.index(WP, 1 if autopilot == "ardupilot" else 0)
    assert all(it.command != SPEED for it in m.items[m.first_seq:])


@pytest.mark.parametrize("finish, tail", [("land", [WP, LAND]), ("loiter", [WP, LOITER]), ("rtl", [RTL])])
def test_finishes(finish, tail):
    m = build_missions(scenario(finish=finish), hand_plan())["a"]
    assert cmds(m)[-len(tail):] == tail
    if finish != "rtl":
        home_wp, last = m.items[-2], m.items[-1]
        assert (home_wp.x_lat_e7, home_wp.y_lon_e7) == (last.x_lat_e7, last.y_lon_e7) == (m.home_lat_e7, m.home_lon_e7)
        assert home_wp.z_alt_m == 25.0 and last.z_alt_m == (0.0 if finish == "land" else 25.0)


def test_rtl_with_a_home_apart_from_the_start_is_refused():
    with pytest.raises(InvalidMissionError, match="vehicle a: finish rtl"):
        build_missions(scenario(home=[40.0, 40.0]), hand_plan(home=(40.0, 40.0)))
    m = build_missions(scenario(home=[40.0, 40.0], finish="land"), hand_plan(home=(40.0, 40.0)))["a"]
    assert math.dist(local(m.items[-1]), (40.0, 40.0)) < 0.012


def test_altitude_step_separates_vehicles():
    s = load_scenario("configs/paper_two_uav.yaml")
    missions = build_missions(s, solve(problem_from_scenario(s), params_from_scenario(s)))
    alts = {vid: {it.z_alt_m for it in m.items if it.command in (WP, TAKEOFF) and it.seq > 0}
            for vid, m in missions.items()}
    assert alts == {"uav1": {30.0}, "uav2": {35.0}}


def test_vehicle_with_nothing_to_do_gets_no_mission():
    assert set(build_missions(scenario(), hand_plan())) == {"a"}


@pytest.mark.parametrize("name", ["paper_single_uav", "paper_two_uav"])
def test_paper_scenarios_waypoints_are_the_planned_intercepts(name):
    s = load_scenario(f"configs/{name}.yaml")
    plan = solve(problem_from_scenario(s), params_from_scenario(s))
    missions = build_missions(s, plan)
    origin = s.origin.model_dump()
    for route in plan.routes:
        if not route.visits:
            continue
        m = missions[route.vehicle]
        assert [t.target_id for t in m.targets] == [v.target for v in route.visits]
        for row, visit in zip(m.targets, route.visits):
            assert (row.time_s, (row.east, row.north)) == (visit.time_s, visit.position)
            item = m.items[row.seq]
            assert item.command == WP
            # the degE7 position converts back within 1 mm of the exact geodetic point, and within
            # degE7 quantisation (~1 cm) of the planned local intercept
            lat, lon, _ = pymap3d.enu2geodetic(*visit.position, 0.0, origin["lat"], origin["lon"], origin["alt"])
            assert (item.x_lat_e7, item.y_lon_e7) == (round(float(lat) * 1e7), round(float(lon) * 1e7))
            assert math.dist(local(item, origin), visit.position) < 0.012
        e, n, _ = pymap3d.geodetic2enu(*pymap3d.enu2geodetic(*route.visits[0].position, 0.0, origin["lat"],
                                                               origin["lon"], origin["alt"]),
                                       origin["lat"], origin["lon"], origin["alt"])
        assert math.dist((float(e), float(n)), route.visits[0].position) < 1e-3


def test_no_origin_is_a_clear_error():
    with pytest.raises(InvalidMissionError, match="scenario t: no origin"):
        build_missions(scenario(origin=None), hand_plan())


def test_max_items_names_the_vehicle():
    with pytest.raises(InvalidMissionError, match=r"vehicle a: mission has 8 items, more than mission.max_items 7"):
        build_missions(scenario(max_items=7), hand_plan())


def test_validation_names_vehicle_and_item():
    m = build_missions(scenario(), hand_plan())["a"]
    bad = lambda i, **kw: replace(m, items=tuple(replace(it, **kw) if it.seq == i else it for it in m.items))
    cases = [
        (bad(4, x_lat_e7=910000000), r"vehicle a, item 4 \(NAV_WAYPOINT\): latitude 91.0000000 out of range"),
        (bad(4, y_lon_e7=-1810000000), r"vehicle a, item 4 \(NAV_WAYPOINT\): longitude .* out of range"),
        (bad(5, z_alt_m=math.nan), r"vehicle a, item 5 \(NAV_WAYPOINT\): altitude is nan"),
        (bad(5, z_alt_m=0.0), r"vehicle a, item 5 \(NAV_WAYPOINT\): altitude 0 m above home must be positive"),
        (bad(1, z_alt_m=-5.0), r"vehicle a, item 1 \(NAV_TAKEOFF\): altitude -5 m"),
        (bad(2, param2=math.nan), r"vehicle a, item 2 \(DO_CHANGE_SPEED\): param2 is nan"),
        (bad(3, seq=7), r"vehicle a, item 3 .*: seq 7, expected 3"),
    ]
    for mission, pattern in cases:
        with pytest.raises(InvalidMissionError, match=pattern):
            validate_mission(mission, 500)
    validate_mission(bad(4, param4=math.nan), 500)     # NaN yaw is fine on a waypoint


# What ArduCopter SITL (../shared/sitl, raw pymavlink: upload, GUIDED, arm, MISSION_START) did with
# these missions after the home item: flew them (AUTO, climbed to 10 m, reached the waypoint), or
# refused AUTO with "Auto: Missing Takeoff Cmd" (AP_Mission::starts_with_takeoff_cmd: the first
# navigation command, DO commands and NAV_DELAY passed over, must be the takeoff).
ARDUCOPTER_STARTS = {
    (TAKEOFF, SPEED, WP): True,
    (SPEED, TAKEOFF, WP): True,
    (M.MAV_CMD_NAV_DELAY, SPEED, TAKEOFF, WP): True,
    (WP, TAKEOFF, WP): False,
}


@pytest.mark.parametrize("commands", list(ARDUCOPTER_STARTS))
def test_ardupilot_takeoff_rule_is_the_firmwares(commands):
    """The takeoff need not be item 1: DO commands before it were refused ('ArduPilot needs the takeoff
    at item 1', from Mission Planner and QGC files that ArduCopter flies)."""
    from mtsp_mav.core.mission import MissionItem
    m = build_missions(scenario(), hand_plan())["a"]
    home = m.items[0]
    rows = {TAKEOFF: (6, 0.0, 0, 0, 10.0), SPEED: (2, 1.0, 0, 0, 0.0), M.MAV_CMD_NAV_DELAY: (2, 1.0, 0, 0, 0.0),
            WP: (6, 0.0, home.x_lat_e7 + 2000, home.y_lon_e7, 10.0)}
    items = [home] + [MissionItem(i, rows[c][0], c, 0, 1, rows[c][1], 0.0, 0.0, 0.0, *rows[c][2:])
                      for i, c in enumerate(commands, start=1)]
    mission = replace(m, items=tuple(items), targets=(), first_seq=0)
    if ARDUCOPTER_STARTS[commands]:
        validate_mission(mission, 500)
    else:
        with pytest.raises(InvalidMissionError, match=r"item 2 \(NAV_TAKEOFF\): .* item 1 \(NAV_WAYPOINT\) is flown before"):
            validate_mission(mission, 500)


def test_non_finite_plan_position_is_refused_by_name():
    plan = hand_plan()
    a = plan.routes[0]
    path = list(a.path)
    path[1] = (math.nan, 0.0, 3.0)
    broken = replace(plan, routes=(replace(a, path=tuple(path)), plan.routes[1]))
    with pytest.raises(InvalidMissionError, match=r"vehicle a, item 3 \(corner\): position \(nan, 0.0\) is not finite"):
        build_missions(scenario(), broken)


def test_plan_for_another_scenario_or_unknown_vehicle_is_refused():
    with pytest.raises(InvalidMissionError, match="made for scenario 'x'"):
        build_missions(scenario(), replace(hand_plan(), scenario="x"))
    plan = hand_plan()
    with pytest.raises(InvalidMissionError, match="vehicle 'zz'"):
        build_missions(scenario(), replace(plan, routes=(replace(plan.routes[0], vehicle="zz"),)))


def test_mavlink_fields_build_a_pymavlink_message_that_packs():
    m = build_missions(scenario(), hand_plan())["a"]
    mav = M.MAVLink(None, srcSystem=255, srcComponent=190)
    for it in m.items:
        msg = M.MAVLink_mission_item_int_message(**mavlink_fields(it, target_system=1))
        decoded = mav.decode(bytearray(msg.pack(mav)))
        assert (decoded.seq, decoded.command, decoded.x, decoded.y, decoded.frame) == (
            it.seq, it.command, it.x_lat_e7, it.y_lon_e7, it.frame)
        assert decoded.z == pytest.approx(it.z_alt_m, rel=1e-6)


def test_fence_polygons_are_the_obstacles_in_wgs84():
    doc = scenario().model_dump(by_alias=True)
    doc["obstacles"] = [{"id": "o1", "polygon": [[10.0, 10.0], [20.0, 10.0], [20.0, 20.0]]}]
    (poly,) = fence_polygons(scenario_from_dict(doc))
    lat, lon, _ = pymap3d.enu2geodetic(20.0, 10.0, 0.0, ORIGIN["lat"], ORIGIN["lon"], ORIGIN["alt"])
    assert len(poly) == 3 and poly[1] == pytest.approx((float(lat), float(lon)), abs=1e-12)


def test_last_catch_at_home_and_airborne_vehicle_with_nothing_to_do():
    visits = (Visit("T1", 6.0, (50.0, 0.0)), Visit("T2", 14.0, (0.0, 0.0)))
    path = ((0.0, 0.0, 0.0), (50.0, 0.0, 6.0), (0.0, 0.0, 14.0))       # evaluate.py adds no extra home point here
    b_path = ((5.0, 5.0, 0.0), (0.0, 0.0, 0.7))
    plan = Plan("t", "makespan", 14.0, 14.0, "optimal", "hand", 0.0,
                (Route("a", visits, 14.0, path), Route("b", (), 0.7, b_path)))
    doc = scenario().model_dump(by_alias=True)
    doc["vehicles"][1].update(airborne=True, home=[0.0, 0.0])
    missions = build_missions(scenario_from_dict(doc), plan)
    a = missions["a"]
    assert cmds(a) == [WP, TAKEOFF, SPEED, WP, WP, RTL] and [t.seq for t in a.targets] == [3, 4]
    b = missions["b"]                                    # airborne, nothing to catch: it is brought home
    assert cmds(b) == [WP, SPEED, RTL] and b.targets == () and b.altitude_m == 25.0


def test_catch_missing_from_the_path_is_refused():
    plan = hand_plan()
    a = plan.routes[0]
    broken = replace(plan, routes=(replace(a, path=a.path[:2] + a.path[3:]), plan.routes[1]))
    with pytest.raises(InvalidMissionError, match="vehicle a: the route's path does not pass its catch of T1"):
        build_missions(scenario(), broken)
