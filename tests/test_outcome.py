"""End-of-run judgement (core/outcome.py): why a target was not caught, how each vehicle ended, the
realised makespan; each case built by hand, its phrase or number known in advance."""
import pytest

from mtsp_mav.core.outcome import (RunEnd, VehicleEnd, end_state, expected_false, makespan_realised, planned_for,
                                   target_rows, vehicle_rows, why_not_caught)
from mtsp_mav.core.plan import Plan, Route, Visit

PLAN = Plan("s", "makespan", 50.0, 0.0, "feasible", "kept", 0.0,
            (Route("a", (Visit("T1", 10.0, (1.0, 0.0)),), 20.0, ()),
             Route("b", (Visit("T2", 12.0, (2.0, 0.0)),), 30.0, ())))


def _end(vehicles=(VehicleEnd("a", True), VehicleEnd("b", True)), **kw) -> RunEnd:
    base = dict(t_s=119.6, targets=("T1", "T2", "T3"), caught={}, evidence={}, probability={}, dropped={},
                flagged={}, suspended=set(), heard=set(), plan=PLAN, vehicles=tuple(vehicles))
    return RunEnd(**{**base, **kw})


def test_the_plan_names_who_a_target_was_planned_for():
    assert planned_for(PLAN, "T2") == "b"
    assert planned_for(PLAN, "T3") is None and planned_for(None, "T1") is None


def test_why_a_target_was_not_caught():
    assert why_not_caught(_end(dropped={"T1": 5.0}, flagged={"T1": 5.0}), "T1") == "dropped: every report rejected"
    assert why_not_caught(_end(dropped={"T1": 5.0}, heard={"T1"}), "T1") == "dropped: silent"
    assert why_not_caught(_end(dropped={"T1": 5.0}), "T1") == "dropped: never heard"
    assert why_not_caught(_end(flagged={"T1": 5.0}, suspended={"T1"}, heard={"T1"}), "T1") == "flagged: silent"
    assert why_not_caught(_end(vehicles=[VehicleEnd("a", True, unusable="3 failures"), VehicleEnd("b", True)]),
                          "T1") == "its vehicle a cannot be used: 3 failures"
    assert why_not_caught(_end(vehicles=[VehicleEnd("a", True, lost=True), VehicleEnd("b", True)]),
                          "T1") == "link to its vehicle a lost"
    # T3 is in no route: with every vehicle lost there is none left to send, else the run merely stopped
    assert why_not_caught(_end(vehicles=[VehicleEnd("a", True, lost=True), VehicleEnd("b", True, lost=True)]),
                          "T3") == "no usable vehicle left"
    assert why_not_caught(_end(), "T3") == "not caught when the run stopped at 120 s"
    assert why_not_caught(_end(), "T2") == "not caught when the run stopped at 120 s (planned for b)"
    # reports that could not confirm a catch say so, unless its vehicle is gone (the nearer cause)
    weak = {"T2": "its latest reports scatter 3.5 m per axis: ..."}
    assert why_not_caught(_end(unprovable=weak), "T2") == weak["T2"]
    assert why_not_caught(_end(unprovable=weak, vehicles=[VehicleEnd("a", True), VehicleEnd("b", True, lost=True)]),
                          "T2") == "link to its vehicle b lost"


def test_how_a_vehicle_ended():
    assert end_state(VehicleEnd("a", True, home_time=80.0, returned="returning")) == "home"
    assert end_state(VehicleEnd("a", True, returned="rtl_unconfirmed")) == "rtl_unconfirmed"
    assert end_state(VehicleEnd("a", True)) == "flying"
    assert end_state(VehicleEnd("a", False)) == "not flown"


def test_the_summary_rows_and_the_realised_makespan():
    end = _end(caught={"T1": ("a", 10.5)}, evidence={"T1": "report"}, probability={"T1": 0.93}, dropped={"T3": 40.0},
               heard={"T1", "T3"},
               vehicles=[VehicleEnd("a", True, home_time=80.0),
                         VehicleEnd("b", True, unusable="refused", home_time=91.0)])
    assert target_rows(end) == [
        {"id": "T1", "caught_by": "a", "time": 10.5, "evidence": "report", "probability": 0.93},
        {"id": "T2", "caught_by": None, "time": None, "why": "its vehicle b cannot be used: refused"},
        {"id": "T3", "caught_by": None, "time": None, "why": "dropped: silent", "dropped_at": 40.0}]
    assert vehicle_rows(end) == [
        {"id": "a", "home_time": 80.0, "lost": False, "flown": True, "state": "home"},
        {"id": "b", "home_time": 91.0, "lost": False, "flown": True, "state": "home", "unusable": "refused"}]
    assert makespan_realised(end) == 91.0
    assert makespan_realised(_end()) is None


def test_the_false_catches_a_run_expects_are_the_sum_of_its_catches_doubts():
    # three catches claimed at 0.9, 0.8 and 1.0: one in ten, one in five and never false
    assert expected_false([0.9, 0.8, 1.0]) == pytest.approx(0.3)
    assert expected_false([]) == 0.0
