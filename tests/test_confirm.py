"""Catch confirmation (core/confirm.py), checked against hand geometry: a vehicle flying along the
east axis at 10 m/s passes a still target at a known least distance, so whether it is a catch, on
what evidence and by whom, is known without the project's code."""
import math

import numpy as np
import pytest

from mtsp_mav.core import catch, confirm
from mtsp_mav.core.confirm import Catch, Evidence, Flown
from mtsp_mav.core.replan import TargetNow
from mtsp_mav.core.target_report import TargetReport


def _still(tid: str, east: float, north: float) -> TargetNow:
    return TargetNow(tid, 0.0, east, north, 0.0, 0.0)


def _rule(radius_m: float, probability: float = 0.8) -> catch.CatchRule:
    return catch.CatchRule(radius_m, probability)


def _evidence(targets, sigma=0.0, sightings=None, radius=2.0) -> Evidence:
    return Evidence({t.id: t for t in targets}, {t.id: sigma for t in targets}, sightings or {}, _rule(radius))


def _east(t0: float, t1: float, hz: float = 5.0):
    """Fixes (t, 10 t, 0): along the east axis at 10 m/s."""
    return [(t, 10.0 * t, 0.0) for t in (t0 + k / hz for k in range(int(round((t1 - t0) * hz)) + 1))]


def test_a_straight_sweep_catches_exactly_the_targets_within_the_radius():
    # the chord (0, 0) -> (2, 0) passes (1, 1.5) at 1.5 m and (1, 2.5) at 2.5 m; straight: no sweep allowance
    ev = _evidence([_still("near", 1.0, 1.5), _still("far", 1.0, 2.5)])
    got = confirm.swept_catches("a", (0.0, 0.0, 0.0), (0.2, 2.0, 0.0), 10.0, ev, caught=set())
    assert got == [Catch("near", "a", pytest.approx(1.5), 0.2, 1.0)]   # (exact evidence: certain)
    assert confirm.swept_catches("a", (0.0, 0.0, 0.0), (0.2, 2.0, 0.0), 10.0, ev, caught={"near"}) == []
    # a target never heard (prior only) is not caught however close its guess
    never = Evidence(ev.targets, {"near": None, "far": None}, {}, _rule(2.0))
    assert confirm.swept_catches("a", (0.0, 0.0, 0.0), (0.2, 2.0, 0.0), 10.0, never, caught=set()) == []


def test_a_catch_says_how_likely_the_pass_was_within_the_radius():
    """With 0.5 m of per-axis sigma on the estimate, a pass 1.5 m from it is within 2 m with the
    probability of the Rice distribution (scipy's, not the project's integration)."""
    rice = pytest.importorskip("scipy.stats").rice
    ev = _evidence([_still("near", 1.0, 1.5)], sigma=0.5)
    [got] = confirm.swept_catches("a", (0.0, 0.0, 0.0), (0.2, 2.0, 0.0), 10.0, ev, caught=set())
    assert got.probability == pytest.approx(rice.cdf(2.0 / 0.5, 1.5 / 0.5), abs=1e-6)
    assert got.probability >= 0.8
    # one report 1.5 m from the path with 0.4 m of noise confirms with its own probability
    a = Flown("a", 10.0, ((10.0, 0.0, 0.0), (10.2, 2.0, 0.0), (10.4, 4.0, 0.0)))
    [c] = confirm.by_reports(_reports([10.3], 3.0, 1.5, source="s"), [a], sightings={"T": [(10.3, 3.0, 1.5)]},
                             caught_by={}, settled=set(), velocity={"T": (0.0, 0.0)}, noise_m={"s": 0.4}, rule=_rule(2.0))
    assert c.probability == pytest.approx(rice.cdf(2.0 / 0.4, 1.5 / 0.4), abs=1e-6)


def test_a_target_with_enough_reports_for_a_fit_is_not_caught_on_prediction():
    rows = [(0.2 - 0.5 * k, 1.0, 1.5) for k in range(catch.MIN_FIT_REPORTS)]   # 0.2, -0.3, ... within the window
    assert confirm.reports_judge(rows, 0.2)
    assert not confirm.reports_judge(rows[:-1], 0.2)                           # one short
    assert not confirm.reports_judge(rows, 0.2 + catch.FIT_WINDOW_S + 0.1)     # the last one out of the window
    ev = _evidence([_still("near", 1.0, 1.5)], sightings={"near": rows})
    assert confirm.swept_catches("a", (0.0, 0.0, 0.0), (0.2, 2.0, 0.0), 10.0, ev, caught=set()) == []


def test_fixes_are_swept_in_order_and_a_target_is_caught_once():
    ev = _evidence([_still("T", 50.0, 1.0)])
    fixes = _east(4.0, 6.0)
    last, got = confirm.sweep("a", None, fixes, started=True, step_s=0.2, speed_mps=10.0, evidence=ev, caught=set())
    assert last == fixes[-1]
    # the fix (5.0, 50, 0) is 1 m from the target: the sweep ending there catches it, the next does not again
    assert got == [Catch("T", "a", pytest.approx(1.0), pytest.approx(5.0), 1.0)]
    # a vehicle not started sweeps (its last fix moves on) but catches nothing
    assert confirm.sweep("a", None, fixes, started=False, step_s=0.2, speed_mps=10.0, evidence=ev,
                         caught=set()) == (fixes[-1], [])
    assert confirm.sweep("a", fixes[0], [], started=True, step_s=0.2, speed_mps=10.0, evidence=ev,
                         caught=set()) == (fixes[0], [])


def test_no_line_is_drawn_across_a_gap_in_the_fixes():
    """(4.0, 40, 0) then (6.0, 60, 0): the chord crosses the target at (50, 0), but over 2 s the vehicle may
    have flown anywhere; the sweep starts at the new fix a step earlier, 10 m from the target."""
    assert confirm.sweep_start((4.0, 40.0, 0.0), (6.0, 60.0, 0.0), 0.2) == (pytest.approx(5.8), 60.0, 0.0)
    assert confirm.sweep_start((5.0, 50.0, 0.0), (6.0, 60.0, 0.0), 0.2) == (5.0, 50.0, 0.0)   # 1 s: still a sweep
    assert confirm.sweep_start(None, (6.0, 60.0, 0.0), 0.2) == (pytest.approx(5.8), 60.0, 0.0)
    ev = _evidence([_still("T", 50.0, 0.0)])
    _, got = confirm.sweep("a", (4.0, 40.0, 0.0), [(6.0, 60.0, 0.0)], started=True, step_s=0.2, speed_mps=10.0,
                           evidence=ev, caught=set())
    assert got == []


def test_new_fixes_are_those_after_the_last_swept_or_only_the_latest():
    track = [(1.0, 0.0, 0.0), (2.0, 1.0, 0.0), (3.0, 2.0, 0.0)]
    assert confirm.new_fixes(track, 2.0) == track[2:]
    assert confirm.new_fixes(track, 3.0) == []
    assert confirm.new_fixes(track, None) == track[2:]
    assert confirm.new_fixes([], None) == []


def test_fit_windows_cover_a_held_tick_every_half_window():
    # FIT_WINDOW_S / 2 = 2 s: windows begin at 0, 2.0 and 4.1 and end at the last report before the next begins
    assert catch.FIT_WINDOW_S == 4.0
    assert confirm.fit_ends([2.5, 0.0, 1.0, 0.5, 4.1, 2.0]) == [1.0, 2.5, 4.1]
    assert confirm.fit_ends([]) == []


def _reports(times, east, north, source="test"):
    return [TargetReport("T", 101, t, east, north, 0.0, 0.0, source) for t in times]


def test_reports_fitted_along_a_path_confirm_the_pass_and_name_its_vehicle():
    # a still target at (3, 1) reported exactly from 9.0 to 12.5 s; "a" flies along north = 0 from t = 10
    # (1 m from it at x = 3), "b" along north = 50 (49 m)
    times = [9.0 + k / 2 for k in range(8)]
    sightings = {"T": [(t, 3.0, 1.0) for t in times]}
    a = Flown("a", 10.0, ((10.0, 0.0, 0.0), (10.2, 2.0, 0.0), (10.4, 4.0, 0.0), (10.6, 6.0, 0.0)))
    b = Flown("b", 10.0, tuple((t, e, 50.0) for t, e, _ in a.fixes))
    fresh = _reports(times[-2:], 3.0, 1.0)
    kw = dict(sightings=sightings, caught_by={}, settled=set(), velocity={}, noise_m={"test": 3.0}, rule=_rule(2.0))
    got = confirm.by_reports(fresh, [b, a], **kw)
    assert len(got) == 1 and got[0].target == "T" and got[0].vehicle == "a"
    assert got[0].distance_m == pytest.approx(1.0) and got[0].t_s in (10.2, 10.4)
    # a catch made on prediction by b can be confirmed by b only; a target settled is passed over
    assert confirm.by_reports(fresh, [b, a], **{**kw, "caught_by": {"T": "b"}}) == []
    assert confirm.by_reports(fresh, [b, a], **{**kw, "settled": {"T"}}) == []
    # a radius under the pass's 1 m: no confirmation (the single reports, 3 m noise, cannot either)
    assert confirm.by_reports(fresh, [b, a], **{**kw, "rule": _rule(0.9)}) == []


def test_one_report_near_the_path_confirms_when_too_few_for_a_fit():
    # a report at (3, 1.5) at 10.3 s: the path (10, 0, 0) -> (10.4, 4, 0) passes 1.5 m from it (at x = 2 and 4)
    a = Flown("a", 10.0, ((10.0, 0.0, 0.0), (10.2, 2.0, 0.0), (10.4, 4.0, 0.0)))
    fresh = _reports([10.3], 3.0, 1.5, source="exact")
    kw = dict(sightings={"T": [(10.3, 3.0, 1.5)]}, caught_by={}, settled=set(), velocity={"T": (0.0, 0.0)},
              noise_m={"exact": 0.0})
    assert confirm.by_reports(fresh, [a], rule=_rule(2.0), **kw) == [Catch("T", "a", pytest.approx(1.5), 10.2, 1.0)]
    assert confirm.by_reports(fresh, [a], rule=_rule(1.4), **kw) == []
    # moving north at 1 m/s the report is carried along: the same time matters, not only the same place
    # (over 10.2..10.4 the offset is (1 - 2s, 1.4 + 0.2s), least at s = 3.44 / 8.08)
    moved = confirm.by_reports(fresh, [a], rule=_rule(2.0), **{**kw, "velocity": {"T": (0.0, 1.0)}})
    s = 3.44 / 8.08
    assert [c.distance_m for c in moved] == [pytest.approx(math.hypot(1 - 2 * s, 1.4 + 0.2 * s))]
    # a vehicle with no fixes swept confirms nothing
    assert confirm.by_reports(fresh, [Flown("a", 10.0, ())], rule=_rule(2.0), **kw) == []


def test_an_intercept_point_reached_without_a_catch_is_a_miss_after_the_grace():
    assert confirm.MISS_GRACE_S == 1.0
    kw = dict(caught=set(), targets={"T1", "T2"}, pursuing=None)
    r = confirm.misses({}, ["T1", "X"], 5.0, **kw)          # (X: no longer a target: not waited for)
    assert dict(r.waiting) == {"T1": 5.0} and r.missed == ()
    assert confirm.misses(r.waiting, [], 5.9, **kw).missed == ()
    r = confirm.misses({"T1": 5.0, "T2": 5.5}, [], 6.0, **kw)
    assert r.missed == ("T1",) and dict(r.waiting) == {"T2": 5.5}
    # caught meanwhile, or now pursued (pursuit follows the target itself): no miss, not waited for
    r = confirm.misses({"T1": 5.0, "T2": 5.0}, [], 9.0, **{**kw, "caught": {"T1"}, "pursuing": "T2"})
    assert r.missed == () and dict(r.waiting) == {}


def test_home_is_nothing_left_to_catch_and_within_the_home_radius():
    assert confirm.HOME_RADIUS_M == 3.0
    assert confirm.home(True, False, (2.9, 0.0), (0.0, 0.0))
    assert not confirm.home(True, False, (3.0, 0.1), (0.0, 0.0))    # 3.002 m
    assert not confirm.home(True, True, (0.0, 0.0), (0.0, 0.0))     # targets left on its route
    assert not confirm.home(False, False, (0.0, 0.0), (0.0, 0.0))   # never started: on its pad, not home


def test_a_pass_releases_its_pursuit_before_reports_after_it_confirm_it():
    # a still target at (3, 1) reported exactly from 9.0 to 10.5 s; "a" pursues it along north = 0 from
    # t = 10 and passes 1 m from it (x = 3, t = 10.3); capture radius 1.2 m
    sightings = {"T": [(9.0 + k / 2, 3.0, 1.0) for k in range(4)]}
    a = Flown("a", 10.0, ((10.0, 0.0, 0.0), (10.2, 2.0, 0.0), (10.4, 4.0, 0.0), (10.6, 6.0, 0.0)))
    fresh = _reports([10.5], 3.0, 1.0)
    got = confirm.pursuit_passes(fresh, [a], {"a": "T"}, sightings=sightings, rule=_rule(1.2))
    assert got == [Catch("T", "a", pytest.approx(1.0), pytest.approx(10.2), 1.0)]
    # the catch itself waits for JUDGE_AFTER_S of reports after the pass: with reports to 10.5 s only
    # the fix pair 10.0-10.2 is judged (1.41 m from the target at its end), so no catch yet
    kw = dict(caught_by={"T": "a"}, settled=set(), velocity={}, noise_m={"test": 3.0}, rule=_rule(1.2))
    assert catch.JUDGE_AFTER_S == 0.5
    assert confirm.by_reports(fresh, [a], sightings=sightings, **kw) == []
    later = {"T": sightings["T"] + [(11.0, 3.0, 1.0)]}
    assert [c.distance_m for c in confirm.by_reports(_reports([11.0], 3.0, 1.0), [a], sightings=later, **kw)] \
        == [pytest.approx(1.0)]
    # a vehicle pursuing another target, or none, is not released by T's reports; nor by a pass 1 m off
    # with a 0.9 m radius
    assert confirm.pursuit_passes(fresh, [a], {"a": "U"}, sightings=sightings, rule=_rule(1.2)) == []
    assert confirm.pursuit_passes(fresh, [a], {}, sightings=sightings, rule=_rule(1.2)) == []
    assert confirm.pursuit_passes(fresh, [a], {"a": "T"}, sightings=sightings, rule=_rule(0.9)) == []


def test_a_pass_not_confirmed_in_time_is_a_miss():
    assert confirm.PASS_CONFIRM_S == 2.0
    passed = {"T1": ("a", 5.0), "T2": ("b", 6.0)}
    assert confirm.unconfirmed(passed, 6.9) == []
    assert confirm.unconfirmed(passed, 7.0) == ["T1"]
    assert confirm.unconfirmed(passed, 8.5) == ["T1", "T2"]


def test_a_target_whose_reports_scatter_too_much_for_any_catch_is_named_unprovable():
    """A still target reported 9 times over 4 s with a known scatter: the best any pass can be
    confirmed with is a pass through the fitted line at its mean time, sigma = the scatter's 90 %
    upper bound (scipy's chi-square, not the project's approximation) over sqrt(9), within 2 m
    with the Rayleigh CDF."""
    chi2 = pytest.importorskip("scipy.stats").chi2
    offsets = [(1.0, -1.0), (-1.0, 1.0), (1.0, 1.0), (-1.0, -1.0), (0.0, 0.0), (1.0, -1.0), (-1.0, 1.0),
               (1.0, 1.0), (-1.0, -1.0)]
    times = [10.0 + k / 2 for k in range(9)]

    def best(scale):
        rows = [(t, 3.0 + scale * de, 1.0 + scale * dn) for t, (de, dn) in zip(times, offsets)]
        t = np.array(times)
        res = np.concatenate([np.array([r[i] for r in rows]) - np.polyval(np.polyfit(t, [r[i] for r in rows], 1), t)
                              for i in (1, 2)])
        dof = 2 * 9 - 4
        sigma = math.sqrt((res ** 2).sum() / dof) * math.sqrt(dof / chi2.ppf(0.1, dof)) / 3.0
        return rows, 1.0 - math.exp(-4.0 / (2.0 * sigma * sigma))
    rule = _rule(2.0, 0.95)
    for scale in (1.0, 3.0):
        rows, p = best(scale)
        [(tid, weak)] = confirm.unprovable({"T": rows}, ["T"], rule).items()
        if p >= 0.95 + 0.01:
            assert weak is None, (scale, p)
        else:
            assert p < 0.95 - 0.01 and weak.best_probability == pytest.approx(p, abs=0.01), (scale, p, weak)
            assert "no pass within 2 m could be confirmed on them at P 0.95" in weak.why()
    assert best(1.0)[1] > 0.96 and best(3.0)[1] < 0.9   # (both cases are decided: one each way)
    # reports spanning under three quarters of the window (2.5 s of 4) are not judged at all
    assert confirm.unprovable({"T": best(3.0)[0][:6]}, ["T"], rule) == {}
    assert confirm.unprovable({}, ["T"], rule) == {}


def test_a_sparse_feed_is_fitted_over_its_last_reports_and_a_gap_in_a_fast_one_is_not_bridged():
    # 0.5 Hz: never more than 2 reports in 4 s, so the fit takes the last 4 (6 s); a catch is provable
    slow = [(10.0 + 2 * k, 3.0, 1.0) for k in range(6)]
    assert catch.fit_window(slow, 20.0) == slow[-4:]
    assert catch.fit_window(slow, 20.9) == slow[-4:]
    # ... but not once they reach back more than 12 s (a feed that stopped)
    assert catch.fit_window(slow, 14.0 + 12.1) == []
    # 2 Hz with a 5 s dropout: the 4 s after it hold 2 reports; the median interval (0.5 s) says the
    # feed is fast, so no line is drawn across the gap
    fast = [(10.0 + k / 2, 3.0, 1.0) for k in range(8)] + [(18.5, 3.0, 1.0), (19.0, 3.0, 1.0)]
    assert catch.fit_window(fast, 19.0) == fast[-2:]
    assert catch.fit_window(fast, 13.5) == fast[:8]        # (a full window: as it always was)
    assert confirm.reports_judge(slow, 20.0) and not confirm.reports_judge(fast, 19.0)
    # an exact sparse feed confirms a pass 1 m from a still target at (3, 1), as a fast one would
    a = Flown("a", 10.0, tuple((19.0 + k / 5, 10.0 * k / 5 - 7.0, 0.0) for k in range(11)))   # x = 3 at t = 20
    [c] = confirm.by_reports(_reports([22.0], 3.0, 1.0), [a], sightings={"T": slow + [(22.0, 3.0, 1.0)]},
                             caught_by={}, settled=set(), velocity={}, noise_m={"test": 3.0}, rule=_rule(2.0))
    assert c.vehicle == "a" and c.distance_m == pytest.approx(1.0) and c.t_s == pytest.approx(20.0)
