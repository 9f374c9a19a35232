"""Replacing a PX4 mission in flight without a detour: the new mission laid out at the index PX4 keeps.

PX4 SITL, measured (`tests/test_sitl_px4.py`, README "PX4 SITL"): a mission uploaded in flight keeps
the vehicle's current index and PX4 flies the new mission's item at that index at once, before the
ground station can set the current item. A waypoint there turns the copter towards it; a
NAV_RETURN_TO_LAUNCH there switches PX4 to RTL mode and the copter brakes to a stop (about 4 s
lost before it is back at speed on the mission); a mission shorter than the index restarts at 0.
Setting the current item to the index PX4 already flies changes nothing (no braking).

So the least disruptive upload puts the item the loop wants flown at the index PX4 will keep: the
mission's own DO_CHANGE_SPEED item is repeated in front of it as padding (a non-navigation item PX4
never flies, since it is before the current index), and the set-current that follows, still sent and
confirmed, names the index PX4 is already on. Pure: no I/O.
"""
from __future__ import annotations

from dataclasses import replace

from .mission import MAV_CMD_DO_CHANGE_SPEED, Mission, InvalidMissionError, validate_mission


def kept_index_layout(mission: Mission, wanted_seq: int, current_seq: int | None, max_items: int) -> Mission:
    """`mission` shifted so that its item `wanted_seq` sits at `current_seq`, the index a flying PX4
    keeps through the upload; unchanged for ArduPilot (it keeps flying its old item until the current
    item is set), when the index is unknown or already at or before `wanted_seq` (PX4 then flies on
    into it through the items in front), without a speed item to repeat, or past `max_items`."""
    pad = 0 if current_seq is None else current_seq - wanted_seq
    speed = next((it for it in mission.items[:wanted_seq] if it.command == MAV_CMD_DO_CHANGE_SPEED), None)
    if mission.autopilot != "px4" or pad <= 0 or speed is None or mission.count + pad > max_items:
        return mission
    items = tuple(replace(it, seq=i) for i, it in enumerate([speed] * pad + list(mission.items)))
    shifted = replace(mission, items=items, targets=tuple(replace(t, seq=t.seq + pad) for t in mission.targets),
                      first_seq=mission.first_seq + pad,
                      finish_seq=mission.finish_seq + pad if mission.finish_seq >= 0 else mission.finish_seq)
    try:
        validate_mission(shifted, max_items)
    except InvalidMissionError:
        return mission
    return shifted
