"""PX4 in-flight replacement: the new mission laid out with its first item at the index PX4 keeps."""
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from mtsp_mav.core.inflight import kept_index_layout
from mtsp_mav.core.mission import build_missions
from test_mission import hand_plan, scenario

SPEED, WP = mavlink.MAV_CMD_DO_CHANGE_SPEED, mavlink.MAV_CMD_NAV_WAYPOINT


def airborne_mission(autopilot="px4", max_items=500):
    return build_missions(scenario(autopilot, airborne=True, max_items=max_items), hand_plan())["a"]


@pytest.mark.parametrize("current", [2, 3, 7, 40])
def test_the_first_waypoint_lands_at_the_kept_index_behind_repeated_speed_items(current):
    m = airborne_mission()
    got = kept_index_layout(m, m.first_seq, current, 500)
    pad = current - m.first_seq
    assert got.count == m.count + pad and [it.seq for it in got.items] == list(range(got.count))
    assert got.first_seq == current and got.finish_seq == m.finish_seq + pad
    fields = lambda it: (it.command, it.frame, it.param1, it.param2, it.x_lat_e7, it.y_lon_e7, it.z_alt_m)  # noqa: E731
    speed = next(it for it in m.items if it.command == SPEED)
    assert all(fields(it) == fields(speed) for it in got.items[:pad])     # padding: the mission's own speed item
    assert [fields(it) for it in got.items[pad:]] == [fields(it) for it in m.items]   # then the mission as it was
    for old, new in zip(m.targets, got.targets):                          # the side table follows its items
        assert new.target_id == old.target_id and new.seq == old.seq + pad
        assert fields(got.items[new.seq]) == fields(m.items[old.seq])


@pytest.mark.parametrize("current", [None, 0, 1])
def test_an_index_at_or_before_the_first_item_needs_no_padding(current):
    m = airborne_mission()
    assert m.first_seq == 1 and kept_index_layout(m, m.first_seq, current, 500) is m


def test_ardupilot_and_missions_that_would_overflow_are_left_as_they_are():
    ap = airborne_mission("ardupilot")
    assert kept_index_layout(ap, ap.first_seq, 9, 500) is ap            # ArduPilot flies on its old item
    m = airborne_mission(max_items=10)
    assert kept_index_layout(m, m.first_seq, 10 - m.count + m.first_seq, 10).count == 10
    assert kept_index_layout(m, m.first_seq, 11 - m.count + m.first_seq, 10) is m


def test_a_climbing_vehicle_pointed_at_its_takeoff_is_not_padded():
    m = build_missions(scenario("px4"), hand_plan())["a"]
    assert m.items[0].command == mavlink.MAV_CMD_NAV_TAKEOFF
    assert kept_index_layout(m, 0, 3, 500) is m                          # nothing to repeat in front of seq 0
