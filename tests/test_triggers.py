"""Re-plan triggers (core/triggers.py), checked against hand arithmetic: one vehicle at 10 m/s planned to
catch T at (100, 0) at t = 10 s, flying the straight line from (0, 0); where it is, where T is and
what time it is decide which reasons come, by how much."""
import pytest

from mtsp_mav.core.plan import Plan, Route, Visit
from mtsp_mav.core.replan import TargetNow
from mtsp_mav.core.triggers import (LATE_S, OVERDUE_S, Flight, Reason, aimed, flew_past, late, replan_reasons,
                                    silent_targets)

ROUTE = Route("a", (Visit("T", 10.0, (100.0, 0.0)),), 20.0, ((0.0, 0.0, 0.0), (100.0, 0.0, 10.0)))
PLAN = Plan("s", "makespan", 20.0, 0.0, "feasible", "kept", 0.0, (ROUTE,))


def _flight(**kw) -> Flight:
    base = dict(id="a", speed_mps=10.0, started=True, position=(0.0, 0.0), rel_alt_m=30.0, mission_alt_m=30.0,
                route=ROUTE, aimed=(("T", 100.0, 0.0),))
    return Flight(**{**base, **kw})


def test_a_vehicle_late_by_a_known_amount_gives_the_late_reason():
    assert LATE_S == 0.5
    # at t = 2 s still at (0, 0): 100 m to go at 10 m/s, there at 12 s, 2 s late; T moving east at 3 m/s,
    # at (100, 0) at 10 s, is at (106, 0) at 12 s: 6 m from the intercept point
    moving = {"T": TargetNow("T", 0.0, 70.0, 0.0, 3.0, 0.0)}
    assert late(_flight(), 2.0, moving, set(), 5.0) == Reason("a would reach T's intercept +2.0 s off plan (6.0 m)")
    assert late(_flight(), 2.0, moving, set(), 6.5) is None          # within the threshold
    # a still target waits at the point: late, but no miss
    assert late(_flight(), 2.0, {"T": TargetNow("T", 0.0, 100.0, 0.0, 0.0, 0.0)}, set(), 5.0) is None
    # on time at (20, 0): T is 0 m off at 10 s, and were it elsewhere that is drift, not lateness
    assert late(_flight(position=(20.0, 0.0)), 2.0, moving, set(), 5.0) is None
    assert late(_flight(position=(20.0, 0.0)), 2.0, {"T": TargetNow("T", 0.0, 50.0, 0.0, 3.0, 0.0)}, set(), 5.0) is None
    # not judged: still climbing (20 m of 30), pursuing, not started, lost, no fix, T caught or not a target
    for kw in ({"rel_alt_m": 20.0}, {"pursuing": "T"}, {"started": False}, {"lost": True}, {"position": None}):
        assert late(_flight(**kw), 2.0, moving, set(), 5.0) is None, kw
    assert late(_flight(), 2.0, moving, {"T"}, 5.0) is None
    assert late(_flight(), 2.0, {}, set(), 5.0) is None


def test_no_plan_yet_is_a_forced_reason():
    assert replan_reasons(1.0, None, {}, [_flight(route=None)], caught=set(), drift_threshold_m=5.0) == \
        [Reason("no plan yet", forced=True)]


def test_an_intercept_drifted_from_the_uploaded_point_unless_pursued():
    # T predicted at (100, 8) at 10 s: 8 m from the point the vehicle flies at; on time at (20, 0), so not late
    drifting = {"T": TargetNow("T", 0.0, 100.0, 8.0, 0.0, 0.0)}
    kw = dict(caught=set(), drift_threshold_m=5.0)
    assert replan_reasons(2.0, PLAN, drifting, [_flight(position=(20.0, 0.0))], **kw) == \
        [Reason("intercept of T drifted 8.0 m")]
    assert replan_reasons(2.0, PLAN, drifting, [_flight(position=(20.0, 0.0), pursuing="T")], **kw) == []
    # measured from the uploaded point, not the plan's: uploaded at (100, 6), T is 2 m from it
    assert replan_reasons(2.0, PLAN, drifting, [_flight(position=(20.0, 0.0), aimed=(("T", 100.0, 6.0),))], **kw) == []
    # a lost vehicle's uploaded point no longer counts: the plan's does
    assert replan_reasons(2.0, PLAN, drifting, [_flight(position=(20.0, 0.0), aimed=(("T", 100.0, 6.0),),
                                                       lost=True)], **kw) == [Reason("intercept of T drifted 8.0 m")]


def test_a_catch_overdue_by_more_than_the_limit_calls_for_a_plan():
    assert OVERDUE_S == 2.0
    here = {"T": TargetNow("T", 0.0, 100.0, 0.0, 0.0, 0.0)}
    at_point = _flight(position=(100.0, 0.0))   # (past its only visit: not late)
    kw = dict(caught=set(), drift_threshold_m=5.0)
    assert replan_reasons(12.0, PLAN, here, [at_point], **kw) == []          # 2 s: not more than the limit
    assert replan_reasons(12.5, PLAN, here, [at_point], **kw) == [Reason("T not caught at its planned 10.0 s")]
    for lame in ({"lost": True}, {"unusable": True}, {"pursuing": "T"}):
        assert replan_reasons(12.5, PLAN, here, [_flight(position=(100.0, 0.0), **lame)], **kw) == [], lame


def test_not_flying_at_its_next_target_and_a_failed_upload():
    kw = dict(caught=set(), drift_threshold_m=5.0)
    off = _flight(route=None, flew_past=True, mode="RTL", item=4)
    assert replan_reasons(2.0, None, {}, [off], **kw)[1:] == \
        [Reason("a is not flying at its next target (mode RTL, item 4)")]
    assert replan_reasons(2.0, None, {}, [_flight(route=None, flew_past=True, confirming=True)], **kw)[1:] == []
    assert replan_reasons(2.0, None, {}, [_flight(route=None, upload_failed=True)], **kw)[1:] == \
        [Reason("retry failed upload", forced=True)]
    assert replan_reasons(2.0, None, {}, [_flight(route=None, upload_failed=True, lost=True)], **kw)[1:] == []


def test_flew_past_its_next_intercept_item_or_returning():
    assert not flew_past(3, "AUTO", 4)          # its run-out after the intercept: the catch may still come
    assert flew_past(3, "AUTO", 5)
    assert flew_past(3, "RTL", 1) and flew_past(3, "LAND", None)
    assert not flew_past(3, "AUTO", None)
    assert not flew_past(None, "RTL", 9)        # nothing left on its mission


def test_aimed_points_are_the_uploaded_ones_of_vehicles_still_heard():
    fl = [_flight(aimed=(("T", 1.0, 2.0), ("U", 3.0, 4.0))), _flight(id="b", aimed=(("V", 5.0, 6.0),), lost=True)]
    assert aimed(fl) == {"T": (1.0, 2.0), "U": (3.0, 4.0)}


def test_targets_silent_longer_than_the_timeout():
    # at 20 s with a 6 s timeout: A last heard at 10 (10 s), B at 15 (5 s), C never (since 5: 15 s), D at 14 (6 s)
    heard = {"A": 10.0, "B": 15.0, "D": 14.0}
    assert silent_targets(20.0, ["A", "B", "C", "D"], heard, 5.0, set(), 6.0) == \
        [("A", pytest.approx(10.0)), ("C", pytest.approx(15.0))]
    assert silent_targets(20.0, ["A", "B", "C", "D"], heard, 5.0, {"A"}, 6.0) == [("C", pytest.approx(15.0))]
