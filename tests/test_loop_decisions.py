"""The closed loop's pure decisions (issue 13 and issue 17's supervisor items), checked against hand
geometry and hand arithmetic: catch test and evidence, flight phase, (re)starts, uploads after a
miss, hysteresis, drift against the confirmed mission, planning from where a vehicle really is."""
import math

import numpy as np
import pytest

from mtsp_mav.core import catch
from mtsp_mav.core.plan import Plan, Route, Visit
from mtsp_mav.core.replan import (ON_GROUND_M, TargetNow, VehicleNow, adoption_margin_s, at_mission_altitude,
                                  choose_plan, drifted, flight_phase, keeps_pursuit, landed_with_work, link_silent,
                                  needs_start, needs_upload, present_scenario)
from mtsp_mav.core.scenario import MissionConfig, scenario_from_dict


RULE = catch.CatchRule(2.0, MissionConfig().confirm_probability)   # the default catch rule with a 2 m radius


def test_sweep_allowance_is_zero_on_a_straight_leg_and_the_corner_distance_through_a_turn():
    assert catch.sweep_allowance((0, 0), (2, 0), 0.2, 10.0) == pytest.approx(0.0)
    # 0.2 s at 10 m/s = 2 m of path between fixes (0, 0) and (1, 1): the path via the corner (1, 0)
    # is exactly 2 m long, and the corner lies sqrt(2)/2 from the chord
    assert catch.sweep_allowance((0, 0), (1, 1), 0.2, 10.0) == pytest.approx(math.sqrt(2) / 2)
    # the most a 2 m path can stray from a zero-length chord is half of it
    assert catch.sweep_allowance((0, 0), (0, 0), 0.2, 10.0) == pytest.approx(1.0)


def test_a_catch_needs_a_confirmed_estimate():
    near = catch.Pass(distance_m=0.5, sweep_m=0.0, sigma_m=math.inf)   # never heard: prior only
    assert not catch.caught(near, RULE)
    assert not catch.caught(catch.Pass(0.5, 0.0, 2.5), RULE)           # silent long enough to be vaguer than 2 m
    assert catch.caught(catch.Pass(0.5, 0.0, 0.4), RULE)
    # issue 17: passes 79 m and 104 m from the vehicle are never catches
    assert not catch.caught(catch.Pass(79.0, 1.0, 1.9), RULE)


def test_within_probability_is_the_rice_cdf():
    # closed form with the offset at zero: the Rayleigh CDF
    for sigma in (0.3, 1.0, 2.5):
        assert catch.within_probability(0.0, sigma, 2.0) == pytest.approx(1 - math.exp(-4.0 / (2 * sigma ** 2)), abs=1e-6)
    # anywhere else against Monte Carlo (200 000 draws: standard error under 0.0012)
    rng = np.random.default_rng(7)
    for d, sigma in ((1.5, 1.0), (3.0, 1.0), (2.0, 0.05), (0.7, 2.0), (40.0, 3.0)):
        e = rng.normal(0.0, sigma, (200_000, 2))
        mc = float(np.mean(np.hypot(d + e[:, 0], e[:, 1]) <= 2.0))
        assert catch.within_probability(d, sigma, 2.0) == pytest.approx(mc, abs=0.006), (d, sigma)
    assert catch.within_probability(2.0 - 1e-6, 0.0, 2.0) == 1.0 and catch.within_probability(2.0 + 1e-6, 0.0, 2.0) == 0.0
    # a sigma far below the radius (reports exact to the centimetre) is resolved, not lost between grid points
    assert catch.within_probability(0.0, 0.001, 2.0) == pytest.approx(1.0, abs=1e-6)
    assert catch.within_probability(0.52, 0.001, 2.0) == pytest.approx(1.0, abs=1e-6)
    assert catch.within_probability(2.0, 0.001, 2.0) == pytest.approx(0.5, abs=0.01)
    assert catch.within_probability(2.02, 0.001, 2.0) == pytest.approx(0.0, abs=1e-6)


def test_a_pass_is_a_catch_when_it_came_within_the_radius_with_the_confirming_probability():
    assert RULE.probability == 0.8
    # certain evidence: exactly distance - sweep <= radius
    assert catch.caught(catch.Pass(2.7, 0.7, 0.0), RULE) and not catch.caught(catch.Pass(2.75, 0.7, 0.0), RULE)
    # uncertain evidence: Monte Carlo decides (cases well away from the threshold)
    rng = np.random.default_rng(11)
    for d, sweep, sigma in ((1.2, 0.0, 1.0), (2.1, 0.0, 0.5), (1.0, 0.5, 0.6), (0.0, 0.0, 1.9), (1.6, 0.3, 0.2),
                            (0.9, 0.0, 0.5), (0.0, 0.0, 1.0)):
        e = rng.normal(0.0, sigma, (100_000, 2))
        mc = float(np.mean(np.hypot(d - sweep + e[:, 0], e[:, 1]) <= 2.0))
        for rule in (RULE, catch.CatchRule(2.0, 0.95)):   # (mission.confirm_probability: 0.95)
            assert abs(mc - rule.probability) > 0.01, (d, sigma, mc)
            assert catch.caught(catch.Pass(d, sweep, sigma), rule) == (mc > rule.probability), (d, sweep, sigma, mc)
    # a pass right through an estimate 1 m vague per axis is within 2 m with 0.86 (Rayleigh): a catch at the
    # default 0.8, not when the operator asks for 0.95
    assert catch.caught(catch.Pass(0.0, 0.0, 1.0), RULE) and not catch.caught(catch.Pass(0.0, 0.0, 1.0), catch.CatchRule(2.0, 0.95))
    # issue 13 truth scoring: a pass 3.1 m from the estimate through a turn (sweep 0.7 m, sigma 0.3 m) was
    # a catch under the old allowance (2 + 0.7 + 2 x 0.3 = 3.3 m); it more likely came 2.4 m close: not one
    assert not catch.caught(catch.Pass(3.1, 0.7, 0.3), RULE)


def test_a_report_confirms_a_pass_near_the_flown_path():
    fixes = [(10.0, 0.0, 0.0), (10.2, 2.0, 0.0), (10.4, 4.0, 0.0)]
    # a stationary target reported at (3, 1.5) at t = 10.3: the path passes 1.5 m from it (straight
    # legs: no sweep); what the report is off by is the caller's sigma
    d, at = catch.report_near_path(fixes, 10.3, (3.0, 1.5), (0.0, 0.0), 10.0)
    assert d == pytest.approx(1.5) and at == 10.2   # (x = 2 and x = 4 are equally near: the earlier fix)
    # moving north at 1 m/s: over 10.2..10.4 the offset target - vehicle is (1 - 2s, 1.4 + 0.2s), least
    # at s = 3.44 / 8.08 (derivative zero); the same time matters, not just the same place
    d, at = catch.report_near_path(fixes, 10.3, (3.0, 1.5), (0.0, 1.0), 10.0)
    s = 3.44 / 8.08
    assert d == pytest.approx(math.hypot(1 - 2 * s, 1.4 + 0.2 * s))
    assert catch.report_near_path(fixes, 13.0, (3.0, 1.5), (0.0, 0.0), 10.0) is None   # too late


def test_a_line_fitted_to_the_reports_measures_their_scatter():
    # exact reports of a target moving (1, -0.5) m/s from (10, 20) at t = 3: the line itself, no scatter
    rows = [(3.0 + k / 2, 10.0 + k / 2, 20.0 - k / 4) for k in range(8)]
    fit = catch.fit_reports(rows)
    assert fit.at(3.0) == pytest.approx((10.0, 20.0)) and fit.at(7.0) == pytest.approx((14.0, 18.0))
    assert fit.resid_sigma_m == pytest.approx(0.0, abs=1e-9) and fit.sigma_at(5.0) == pytest.approx(0.0, abs=1e-9)
    assert catch.fit_reports(rows[:3]) is None                  # too few to measure a scatter
    assert catch.fit_reports([(1.0, 0.0, 0.0)] * 5) is None      # all at one time
    # noisy reports (1 m per axis): the residuals say about 1 m whatever noise was configured, and the
    # fitted position's sigma is the least-squares one, sigma * sqrt(1/n + (t - mean)^2 / Sxx)
    rng = np.random.default_rng(3)
    t = np.arange(400) / 2.0
    fit = catch.fit_reports(list(zip(t, 5.0 + 2.0 * t + rng.normal(0, 1, t.size), rng.normal(0, 1, t.size))))
    assert fit.resid_sigma_m == pytest.approx(1.0, rel=0.06)
    sxx = float(((t - t.mean()) ** 2).sum())
    assert fit.sigma_at(0.0) == pytest.approx(fit.resid_sigma_m * math.sqrt(1 / 400 + t.mean() ** 2 / sxx))


def test_a_fit_judges_with_the_upper_bound_of_the_scatter_it_measured():
    """chi2_quantile against scipy's chi-square; the bound against simulation: fits of 9 reports
    with 1 m of noise put sigma_bound_at at or above the fit's true sigma 90 % of the time
    (binomial sd 0.5 % over 4000 fits), where sigma_at is below it more than half the time."""
    from scipy.stats import chi2
    for dof in (4, 5, 14, 30, 200):
        for p in (0.1, 0.5, 0.9):
            assert catch.chi2_quantile(dof, p) == pytest.approx(chi2.ppf(p, dof), rel=0.01)
    rng = np.random.default_rng(17)
    t = 32.0 + np.arange(9) / 2.0
    covered = below = 0
    trials = 4000
    for _ in range(trials):
        fit = catch.fit_reports(list(zip(t, 3.0 * t + rng.normal(0, 1, 9), -t + rng.normal(0, 1, 9))))
        true = math.sqrt(1 / 9 + (35.5 - fit.t_mean_s) ** 2 / fit.sxx_s2)     # the fit's sigma at 35.5 s, noise 1 m
        covered += fit.sigma_bound_at(35.5) >= true
        below += fit.sigma_at(35.5) < true
    assert 0.88 < covered / trials < 0.92, covered / trials
    assert 0.5 < below / trials < 0.7, below / trials
    assert fit.sigma_bound_at(35.5) == pytest.approx(fit.sigma_at(35.5) * math.sqrt(14 / chi2.ppf(0.1, 14)), rel=0.002)


def test_a_fitted_target_confirms_the_pass_through_it():
    # a still target at (3, 1), reported exactly: the path along north = 0 passes 1 m from it
    fit = catch.fit_reports([(9.0 + k / 2, 3.0, 1.0) for k in range(8)])   # (reports to 12.5 s)
    fixes = [(10.0, 0.0, 0.0), (10.2, 2.0, 0.0), (10.4, 4.0, 0.0), (10.6, 6.0, 0.0)]
    near = catch.fit_near_path(fixes, fit, 10.0, 2.0)
    assert near.distance_m == pytest.approx(1.0) and near.probability == 1.0 and near.t_s in (10.2, 10.4)
    assert catch.fit_near_path(fixes, fit, 10.0, 0.9).probability == 0.0
    # a pass with less than JUDGE_AFTER_S of reports after it is not judged by the fit (yet)
    late = [(t + 2.5, e, n) for t, e, n in fixes]
    assert catch.fit_near_path(late, fit, 10.0, 2.0) is None


def test_flight_phase_plans_a_descending_vehicle_from_the_air():
    # issue 13: in RTL at 12 m after having been up: airborne, no takeoff
    p = flight_phase(True, True, 12.0, 30.0, True, 3.0)
    assert p.airborne and p.climb_s == 0.0
    # still in its first climb at 12 m of 30: keeps its takeoff, 6 s to go
    p = flight_phase(True, True, 12.0, 30.0, False, 3.0)
    assert not p.airborne and p.climb_s == pytest.approx(6.0)
    # landed and disarmed after having been up: climbs the whole way again
    p = flight_phase(True, False, 0.0, 30.0, True, 3.0)
    assert not p.airborne and p.climb_s == pytest.approx(10.0)
    p = flight_phase(False, False, 0.0, 30.0, False, 3.0)
    assert not p.airborne and p.climb_s == pytest.approx(10.0)


def test_one_altitude_test_for_up_pursuit_and_late_and_one_for_a_silent_link():
    # 90 % of a 30 m mission altitude is 27 m: below it a vehicle is still climbing
    assert not at_mission_altitude(26.9, 30.0) and at_mission_altitude(27.0, 30.0)
    assert not at_mission_altitude(None, 30.0)             # no altitude heard yet: on the ground
    # a 5 s timeout: silent after more than 5 s of mission time without a heartbeat, back within it
    assert not link_silent(105.0, 100.0, 5.0) and link_silent(105.01, 100.0, 5.0)


def test_which_vehicles_need_a_start_or_a_restart():
    kw = dict(has_mission=True, usable=True, armed=True, on_ground=False, has_work=True)
    assert needs_start(started=False, **kw)
    assert not needs_start(started=True, **kw)                                     # flying its mission
    assert needs_start(started=True, **{**kw, "armed": False, "on_ground": True})  # landed and disarmed
    assert not needs_start(started=True, **{**kw, "armed": False, "on_ground": True, "has_work": False})
    assert not needs_start(started=False, **{**kw, "usable": False})
    assert not needs_start(started=False, **{**kw, "has_mission": False})
    assert landed_with_work(True, True, ON_GROUND_M / 2, True, True)
    assert not landed_with_work(True, True, ON_GROUND_M / 2, False, True)   # on its pad before the climb
    assert landed_with_work(True, False, 20.0, False, True)                 # disarmed
    assert not landed_with_work(True, True, 20.0, True, True)


def _route(points):
    visits = tuple(Visit(t, float(time), (float(e), float(n))) for t, time, e, n in points)
    return Route("a", visits, 100.0, ((0.0, 0.0, 0.0),) + tuple((float(e), float(n), float(time))
                                                                for _, time, e, n in points))


def test_a_replan_after_a_miss_uploads_even_if_the_intercept_barely_moved():
    new = _route([("T1", 20.0, 50.0, 0.3)])
    flying = [("T1", 50.0, 0.0)]
    assert not needs_upload(flying, new, 1.0)
    assert needs_upload(flying, new, 1.0, missed=True)
    assert needs_upload(flying, new, 1.0, failed=True)
    assert needs_upload(flying, _route([("T1", 20.0, 51.5, 0.0)]), 1.0)


def test_a_pursuit_goes_on_while_the_new_mission_starts_with_its_target():
    new = _route([("T1", 20.0, 50.0, 0.0), ("T2", 30.0, 80.0, 10.0)])
    assert keeps_pursuit("T1", new, caught=set())
    assert not keeps_pursuit("T2", new, caught=set())       # T1 comes first now: the mission takes over
    assert keeps_pursuit("T2", new, caught={"T1"})          # (T1 caught since the plan was made)
    assert not keeps_pursuit(None, new, caught=set())       # not pursuing: the mission is flown
    assert not keeps_pursuit("T1", _route([]), caught=set())   # nothing left: home


def test_hysteresis_margin_is_what_the_estimate_uncertainty_explains():
    # sigma 1.5 m per axis, 2 sigmas, closing speed 10 - 4 = 6 m/s: 2 x sqrt(2) x 1.5 / 6 = 0.707 s
    m = adoption_margin_s(50.0, 1.5, 10.0, 4.0, floor_s=0.1, fraction=0.0, sigmas=2.0)
    assert m == pytest.approx(2 * math.sqrt(2) * 1.5 / 6)
    assert adoption_margin_s(50.0, 0.0, 10.0, 4.0, floor_s=1.0, fraction=0.01, sigmas=2.0) == pytest.approx(1.0)
    assert adoption_margin_s(500.0, 0.0, 10.0, 4.0, floor_s=1.0, fraction=0.01, sigmas=2.0) == pytest.approx(5.0)
    assert choose_plan(60.0, 59.5, 0.707) == "current"     # swapping routes on noise
    assert choose_plan(60.0, 59.2, 0.707) == "candidate"
    assert choose_plan(None, 70.0, 0.707) == "candidate"   # the flying plan no longer covers the targets
    assert choose_plan(60.0, None, 0.707) == "current"
    assert choose_plan(None, None, 0.707) is None


def test_drift_is_measured_from_the_point_the_vehicle_really_flies_at():
    plan = Plan("s", "makespan", 100.0, 0.0, "feasible", "kept", 0.0, (_route([("T1", 20.0, 50.0, 0.0)]),))
    est = {"T1": TargetNow("T1", 0.0, 50.0, 2.9, 0.0, 0.0)}
    assert drifted(plan, est, 5.0, 0.0) == []
    # the plan's point moved with the estimate (kept without upload), the uploaded one did not: 7.9 m
    plan2 = Plan("s", "makespan", 100.0, 0.0, "feasible", "kept", 0.0, (_route([("T1", 20.0, 50.0, 2.9)]),))
    moved = drifted(plan2, {"T1": TargetNow("T1", 0.0, 50.0, 7.9, 0.0, 0.0)}, 5.0, 0.0, {"T1": (50.0, 0.0)})
    assert moved == [("T1", pytest.approx(7.9))]


def test_a_vehicle_a_few_metres_off_its_start_is_planned_from_where_it_is():
    scn = scenario_from_dict({"name": "s", "vehicles": [{"id": "a", "speed": 10, "start": [0, 0]}],
                              "targets": [{"id": "T", "position": [50, 0]}]})
    now = present_scenario(scn, 1.0, [VehicleNow("a", 3.0, 0.0, False, 10.0, home=(3.0, 0.0))],
                           [TargetNow("T", 1.0, 50.0, 0.0, 0.0, 0.0)])
    v = now.vehicle("a")
    assert tuple(v.start) == (3.0, 0.0) and tuple(v.home_point) == (3.0, 0.0)
