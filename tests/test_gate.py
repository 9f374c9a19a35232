"""The plausibility gate: impossible or implausible reports are rejected with a reason, a real
sharp turn is still followed, a target with nothing but rejected reports is untrusted."""
from __future__ import annotations

import math

import numpy as np
import pytest

from mtsp_mav.core.target_report import TargetReport
from mtsp_mav.core.scenario import scenario_from_dict
from mtsp_mav.core.gate import CHI2_2DOF_P1E4, GateConfig, GatedEstimator, gate_for

GATE = GateConfig(speed_bound_mps=10.0, max_range_m=20_000.0)


def _report(t, e, n, ve=None, vn=None, target="T"):
    return TargetReport(target, 50, float(t), float(e), float(n), ve, vn, "csv")


def _straight(speed=5.0, rate_hz=2.0, t_end=20.0, sigma=1.0, seed=0):
    """Truth: east at `speed` from the origin; reports with seeded Gaussian noise of `sigma` m."""
    rng = np.random.default_rng(seed)
    return [_report(k / rate_hz, speed * k / rate_hz + rng.normal(0, sigma), rng.normal(0, sigma))
            for k in range(int(t_end * rate_hz) + 1)]


def test_chi2_threshold_is_the_2dof_quantile():
    # P(chi2_2 > x) = exp(-x / 2): brute-force the survival by sampling to check the closed form
    rng = np.random.default_rng(1)
    x = (rng.normal(size=(400_000, 2)) ** 2).sum(axis=1)
    assert abs((x > CHI2_2DOF_P1E4).mean() - 1e-4) < 5e-5


def test_impossible_jump_is_rejected_and_does_not_move_the_estimate():
    est = GatedEstimator(GATE)
    reports = _straight()
    glitch = _report(10.25, 50.0 + 300.0, 0.0)          # 300 m off in 0.25 s: impossible at 10 m/s
    for r in reports[:21]:
        assert est.offer(r).accepted
    verdict = est.offer(glitch)
    assert not verdict.accepted and "jumped" in verdict.reason
    for r in reports[21:]:
        assert est.offer(r).accepted
    final = est.estimate("T", 20.0)
    assert math.dist((final.east_m, final.north_m), (100.0, 0.0)) < 2.0
    assert est.rejected == {"T": 1} and est.accepted == {"T": len(reports)}


def test_possible_but_implausible_report_fails_the_innovation_test():
    est = GatedEstimator(GATE)
    for r in _straight(t_end=20.0):
        est.offer(r)
    # 5 s later, 45 m north of the line: 50 m + slack were reachable at 10 m/s, but the track says no
    odd = _report(25.0, 125.0, 45.0)
    verdict = est.offer(odd)
    assert not verdict.accepted and verdict.suspect and "chi-square" in verdict.reason
    assert est.estimate("T", 25.0).north_m == pytest.approx(0.0, abs=2.0)


def _turning(with_velocity: bool, turn_at=10.0, t_end=40.0, speed=6.0, sigma=0.5, seed=2):
    """East at `speed`, then at `turn_at` a U-turn (west at the same speed); 2 Hz reports."""
    rng = np.random.default_rng(seed)
    out, truth = [], {}
    for k in range(int(t_end * 2) + 1):
        t = k / 2.0
        e = speed * t if t <= turn_at else speed * turn_at - speed * (t - turn_at)
        ve = speed if t <= turn_at else -speed
        truth[t] = (e, 0.0)
        vel = (ve + rng.normal(0, 0.2), rng.normal(0, 0.2)) if with_velocity else (None, None)
        out.append(_report(t, e + rng.normal(0, sigma), rng.normal(0, sigma), *vel))
    return out, truth


@pytest.mark.parametrize("with_velocity", [False, True])
def test_a_real_u_turn_is_still_followed(with_velocity):
    est = GatedEstimator(GATE)
    reports, truth = _turning(with_velocity)
    verdicts = [est.offer(r) for r in reports]
    # after the turn the filter follows: every report from 10 s after the turn on is believed
    assert all(v.accepted for r, v in zip(reports, verdicts) if r.t_s >= 20.0)
    final = est.estimate("T", 40.0)
    assert math.dist((final.east_m, final.north_m), truth[40.0]) < 2.0
    assert final.vel_east_mps == pytest.approx(-6.0, abs=0.5)


def test_reports_out_of_range_or_too_fast_are_rejected_and_the_target_untrusted():
    est = GatedEstimator(GATE)
    far = [_report(t, 300_000.0 + t, 0.0) for t in range(GATE.untrusted_after)]
    for i, r in enumerate(far):
        assert not est.untrusted("T")
        verdict = est.offer(r)
        assert not verdict.accepted and "km from the origin" in verdict.reason and not verdict.suspect
    assert est.untrusted("T") and est.estimate("T") is None
    fast = est.offer(_report(0.0, 10.0, 10.0, 40.0, 0.0, target="F"))
    assert not fast.accepted and "speed 40.0 m/s" in fast.reason
    assert est.offer(_report(1.0, 10.0, 10.0, 4.0, 0.0, target="F")).accepted
    assert not est.untrusted("F")


def test_alternating_glitches_never_reacquire():
    est = GatedEstimator(GATE)
    reports = _straight(t_end=20.0)
    for k, r in enumerate(reports):
        assert est.offer(r).accepted
        if k % 2:
            bad = _report(r.t_s, r.east_m, 400.0 + 50.0 * k)   # scattered, mutually inconsistent
            assert not est.offer(bad).accepted
    assert est.estimate("T", 20.0).north_m == pytest.approx(0.0, abs=2.0)


def test_gate_of_a_scenario_uses_its_fastest_vehicle():
    scn = scenario_from_dict({"vehicles": [{"id": "a", "speed": 8.0}, {"id": "b", "speed": 14.0, "start": [300, 400]}],
                              "targets": [{"id": "T", "position": [30.0, 40.0], "velocity": [1.0, 0.0]}]})
    g = gate_for(scn, horizon_s=100.0)
    assert g.speed_bound_mps == 14.0 and g.max_range_m == pytest.approx(500.0 + 1400.0)
    assert g.anchors == {"T": (0.0, 30.0, 40.0)}   # where the scenario declares it at t = 0


def test_a_turn_too_sharp_for_a_tight_filter_is_reacquired_from_consistent_reports():
    # precise reports (0.3 m noise, filter told 0.5 m): a 9 m/s U-turn leaves the prediction 9 m
    # behind in half a second, far outside the innovation gate, yet possible at the speed bound
    from mtsp_mav.core.estimate import EstimatorConfig
    est = GatedEstimator(GATE, EstimatorConfig(pos_sigma_m=0.5))
    reports, truth = _turning(False, speed=9.0, sigma=0.3)
    verdicts = {r.t_s: est.offer(r) for r in reports}
    refused = [t for t, v in verdicts.items() if not v.accepted]
    assert refused and all(10.0 < t < 10.0 + 0.5 * GATE.reacquire_after for t in refused)
    assert "chi-square" in verdicts[refused[0]].reason
    assert sum(v.reacquired for v in verdicts.values()) == 1
    final = est.estimate("T", 40.0)
    assert math.dist((final.east_m, final.north_m), truth[40.0]) < 1.0 and final.vel_east_mps < -8.0


# -- a target's first report against where the scenario declared it --------------------------------

SIGMA = 3.0   # EstimatorConfig's default position noise: what a "csv" report is taken to carry


def _anchored(**anchors):
    """GATE with targets declared at (t_s, east, north)."""
    return GateConfig(GATE.speed_bound_mps, GATE.max_range_m, anchors=anchors)


def test_a_first_report_far_from_the_declared_start_is_refused_and_the_truth_then_followed():
    # declared (and truly) at the origin at t = 0, going east at 5 m/s (`_straight`); the first report,
    # at 0.5 s, comes from 1 km north of where the target is: inside the 20 km range, so only the
    # declaration can tell. Reach at 0.5 s: 10 m/s * 0.5 s + 2 * 3 * 3 m = 23 m
    est = GatedEstimator(_anchored(T=(0.0, 0.0, 0.0)))
    reports = _straight(sigma=1.0, seed=4)
    glitch = _report(0.5, 2.5, 1000.0)
    verdict = est.offer(glitch)
    assert not verdict.accepted and verdict.suspect
    assert verdict.reason == ("first report 1000.0 m from where the scenario declared T (at 0 s), "
                              "more than 23.0 m possible in 0.50 s at 10 m/s")
    assert est.estimate("T") is None
    # nothing was accepted: the next report is judged against the declaration again, and it is true
    for r in reports[2:]:
        assert est.offer(r).accepted, r
    final = est.estimate("T", 20.0)
    assert math.dist((final.east_m, final.north_m), (100.0, 0.0)) < 2.0   # truth: 5 m/s * 20 s east
    assert est.rejected == {"T": 1} and est.accepted == {"T": len(reports) - 2}
    # the refused glitch left no suspect behind: two more reports in line with it (1 km north, going
    # east at 5 m/s) would have made three with it, but are only two and never restart the track
    for t in (21.0, 22.0):
        assert not est.offer(_report(t, 5.0 * t, 1000.0)).accepted
    assert est.estimate("T", 22.0).north_m == pytest.approx(0.0, abs=2.0)
    # a target the scenario does not declare keeps the old rule: its first report is checked absolutely
    assert est.offer(_report(0.5, 2.5, 1000.0, target="U")).accepted


@pytest.mark.parametrize("sigma", [SIGMA, 1.0])
@pytest.mark.parametrize("t", [4.0, -4.0])
def test_the_reach_from_the_declared_start(t, sigma):
    from mtsp_mav.core.estimate import EstimatorConfig
    config = EstimatorConfig(pos_sigma_m=sigma)
    reach = 10.0 * abs(t) + 2 * 3 * sigma   # the speed bound over the time from the declaration, plus noise
    # (a report from before the declared time, t < 0, is as far from it in time as one after)
    inside = GatedEstimator(_anchored(T=(0.0, 50.0, -20.0)), config)
    assert inside.offer(_report(t, 50.0 + 0.6 * (reach - 0.1), -20.0 + 0.8 * (reach - 0.1))).accepted
    outside = GatedEstimator(_anchored(T=(0.0, 50.0, -20.0)), config)
    verdict = outside.offer(_report(t, 50.0 + 0.6 * (reach + 0.1), -20.0 + 0.8 * (reach + 0.1)))
    assert not verdict.accepted and verdict.suspect
    assert f"{reach + 0.1:.1f} m from where the scenario declared T" in verdict.reason
    assert f"more than {reach:.1f} m possible in {abs(t):.2f} s" in verdict.reason


def test_a_stale_declaration_costs_only_the_reports_of_a_reacquisition():
    # declared at the origin, but really 200 m east of it from the start, going north at 2 m/s; 2 Hz
    # reports with 1 m noise. Reach: 18 m at 0 s, 28 m at 1 s, ...: the first reports are all refused,
    # but each is consistent with the one before, so the `reacquire_after`-th restarts the track
    est = GatedEstimator(_anchored(T=(0.0, 0.0, 0.0)))
    rng = np.random.default_rng(5)
    reports = [_report(k / 2, 200.0 + rng.normal(0, 1.0), 2.0 * k / 2 + rng.normal(0, 1.0)) for k in range(41)]
    verdicts = [est.offer(r) for r in reports]
    n = GATE.reacquire_after
    assert all(not v.accepted and "declared T" in v.reason for v in verdicts[:n - 1])
    assert verdicts[n - 1].accepted and verdicts[n - 1].reacquired and "declared T" in verdicts[n - 1].reason
    assert all(v.accepted and not v.reacquired for v in verdicts[n:])
    final = est.estimate("T", 20.0)
    assert math.dist((final.east_m, final.north_m), (200.0, 40.0)) < 2.0   # truth: 2 m/s * 20 s north
    assert final.vel_north_mps == pytest.approx(2.0, abs=0.5)
    assert est.rejected == {"T": n - 1} and not est.untrusted("T")


def test_a_target_whose_reports_are_all_beyond_reach_of_its_declaration_is_untrusted():
    # declared at the origin; 1 km away every time, each 2 km from the last: refused, never consistent
    est = GatedEstimator(_anchored(T=(0.0, 0.0, 0.0)))
    for k in range(GATE.untrusted_after):
        assert not est.untrusted("T")
        verdict = est.offer(_report(float(k), 0.0, 1000.0 * (-1) ** k))
        assert not verdict.accepted and "declared T" in verdict.reason
    assert est.untrusted("T") and est.estimate("T") is None
