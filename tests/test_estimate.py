"""The constant-velocity Kalman filter against independent truth.

Truth is simulated here by fine-step integration of random acceleration (not with the
filter's own discrete model), sampled at irregular times with gaps; consistency is checked
with the normalised estimation error squared against chi-square bounds, and the noise-only
case against a batch least-squares line fit.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest

from mtsp_mav.core.scenario import scenario_from_dict
from mtsp_mav.core.estimate import EstimatorConfig, NoiseModel, TrackEstimator, priors_from_scenario
from mtsp_mav.core.estimate import predict, prior

DT_FINE = 0.01


@dataclass(frozen=True)
class Rep:
    target: str
    t_s: float
    east_m: float
    north_m: float
    vel_east_mps: float | None = None
    vel_north_mps: float | None = None
    source: str = "test"


def chi2_bounds(k: int, z: float = 3.2905) -> tuple[float, float]:
    """Two-sided 99.9 % chi-square quantiles (Wilson-Hilferty; accurate for large k)."""
    c = 2.0 / (9.0 * k)
    return k * (1 - c - z * math.sqrt(c)) ** 3, k * (1 - c + z * math.sqrt(c)) ** 3


def truth(rng: np.random.Generator, runs: int, t_end: float, q: float, v0_sigma: float = 3.0):
    """True (runs, steps, 4) states on a fine grid: piecewise-constant random acceleration."""
    steps = int(round(t_end / DT_FINE)) + 1
    a = rng.normal(0.0, math.sqrt(q / DT_FINE), (runs, steps - 1, 2)) if q > 0 else np.zeros((runs, steps - 1, 2))
    v0 = rng.normal(0.0, v0_sigma, (runs, 1, 2))
    p0 = rng.uniform(-100, 100, (runs, 1, 2))
    v = np.concatenate([v0, v0 + np.cumsum(a * DT_FINE, axis=1)], axis=1)
    dp = v[:, :-1] * DT_FINE + 0.5 * a * DT_FINE ** 2
    p = np.concatenate([p0, p0 + np.cumsum(dp, axis=1)], axis=1)
    return np.concatenate([p, v], axis=2)


def sample_times(rng: np.random.Generator, t_end: float, mean_dt: float, gap: tuple[float, float]) -> np.ndarray:
    """Irregular report times (exponential spacing) on the fine grid, none inside `gap`."""
    ts, t = [], 0.0
    while t < t_end:
        if not gap[0] < t < gap[1]:
            ts.append(t)
        t += rng.exponential(mean_dt) + DT_FINE
    idx = np.unique(np.round(np.array(ts) / DT_FINE).astype(int))
    return idx


def run_filter(states: np.ndarray, idx: np.ndarray, rng: np.random.Generator, sigma: float,
               config: EstimatorConfig, with_vel: float | None = None) -> TrackEstimator:
    est = TrackEstimator(config)
    for i in idx:
        e, n, ve, vn = states[i]
        z = rng.normal(0.0, sigma, 2)
        vel = rng.normal(0.0, with_vel, 2) + (ve, vn) if with_vel is not None else (None, None)
        est.update(Rep("t", i * DT_FINE, e + z[0], n + z[1], vel[0], vel[1]))
    return est


def test_nees_is_chi_square_consistent_with_irregular_rates_and_gaps():
    rng = np.random.default_rng(1)
    q, sigma, runs, t_end = 0.3, 2.0, 150, 40.0
    cfg = EstimatorConfig(accel_psd=q, pos_sigma_m=sigma, initial_vel_sigma_mps=30.0)
    X = truth(rng, runs, t_end, q)
    nees_end, nees_gap, scalar_end = [], [], []
    for r in range(runs):
        idx = sample_times(rng, t_end - 1.0, 0.6, gap=(20.0, 28.0))
        est = run_filter(X[r], idx, rng, sigma, cfg)
        # after the last report: prediction to t_end
        s = predict(est.state("t"), t_end, q)
        err = s.mean - X[r, -1]
        nees_end.append(float(err @ np.linalg.solve(s.cov, err)))
        pe = est.estimate("t", t_end)
        scalar_end.append(((pe.east_m - X[r, -1, 0]) ** 2 + (pe.north_m - X[r, -1, 1]) ** 2) / pe.pos_sigma_m ** 2)
        # inside the gap, predicted from the reports before it
        before = idx[idx * DT_FINE < 20.0]
        est_gap = run_filter(X[r], before, np.random.default_rng(r), sigma, cfg)
        g = predict(est_gap.state("t"), 27.0, q)
        err = g.mean - X[r, int(round(27.0 / DT_FINE))]
        nees_gap.append(float(err @ np.linalg.solve(g.cov, err)))
    lo4, hi4 = chi2_bounds(4 * runs)
    lo2, hi2 = chi2_bounds(2 * runs)
    assert lo4 < sum(nees_end) < hi4, sum(nees_end) / runs
    assert lo4 < sum(nees_gap) < hi4, sum(nees_gap) / runs
    assert lo2 < sum(scalar_end) < hi2, sum(scalar_end) / runs   # pos_sigma_m is the per-axis 1-sigma


def test_velocity_error_shrinks_on_constant_velocity_tracks():
    rng = np.random.default_rng(2)
    sigma, runs, t_end = 3.0, 60, 60.0
    cfg = EstimatorConfig(accel_psd=0.01, pos_sigma_m=sigma)
    X = truth(rng, runs, t_end, 0.0)
    errs = {5.0: [], 20.0: [], 60.0: []}
    for r in range(runs):
        idx = sample_times(rng, t_end, 0.5, gap=(30.0, 40.0))
        for t_stop in errs:
            est = run_filter(X[r], idx[idx * DT_FINE <= t_stop], np.random.default_rng(1000 + r), sigma, cfg)
            e = est.estimate("t")
            k = int(round(e.t_s / DT_FINE))
            errs[t_stop].append(math.hypot(e.vel_east_mps - X[r, k, 2], e.vel_north_mps - X[r, k, 3]))
    rms = {t: math.sqrt(np.mean(np.square(v))) for t, v in errs.items()}
    assert rms[5.0] > rms[20.0] > rms[60.0]
    assert rms[60.0] < 0.3 and rms[5.0] / rms[60.0] > 3, rms


def test_velocity_measurements_are_used():
    rng = np.random.default_rng(3)
    X = truth(rng, 1, 10.0, 0.0)[0]
    idx = sample_times(rng, 10.0, 0.5, gap=(0, 0))
    cfg = EstimatorConfig(pos_sigma_m=3.0, vel_sigma_mps=0.2)
    without = run_filter(X, idx, np.random.default_rng(9), 3.0, cfg)
    with_v = run_filter(X, idx, np.random.default_rng(9), 3.0, cfg, with_vel=0.2)
    e = with_v.estimate("t")
    k = int(round(e.t_s / DT_FINE))
    pv = with_v.state("t").cov[2:, 2:]
    err = np.array([e.vel_east_mps - X[k, 2], e.vel_north_mps - X[k, 3]])
    assert float(err @ np.linalg.solve(pv, err)) < 13.8                    # chi-square(2) 99.9 %
    assert with_v.state("t").cov[2, 2] < 0.2 * without.state("t").cov[2, 2]


def _errors(turn: bool, seed: int, sigma: float = 2.0) -> np.ndarray:
    """(t, position error, velocity error) of a 4 m/s target at 2 Hz, turning 90 degrees at t = 30 or not."""
    rng = np.random.default_rng(seed)
    est = TrackEstimator(EstimatorConfig(pos_sigma_m=sigma))
    rows = []
    for k in range(121):
        t = k * 0.5
        turned = turn and t > 30
        e, n = (120.0, 4.0 * (t - 30)) if turned else (4.0 * t, 0.0)
        ve, vn = (0.0, 4.0) if turned else (4.0, 0.0)
        z = rng.normal(0, sigma, 2)
        out = est.update(Rep("t", t, e + z[0], n + z[1]))
        rows.append((t, math.hypot(out.east_m - e, out.north_m - n), math.hypot(out.vel_east_mps - ve,
                                                                                 out.vel_north_mps - vn)))
    return np.array(rows)


def test_turning_target_is_reacquired_within_seconds():
    turned = np.stack([_errors(True, s) for s in range(20)])
    straight = np.stack([_errors(False, s) for s in range(20)])      # same noise, no turn
    t = turned[0, :, 0]
    just_after, settled = (t > 30) & (t <= 32), t >= 35
    rms = lambda a, m, c: math.sqrt(np.mean(a[:, m, c] ** 2))  # noqa: E731
    assert rms(turned, just_after, 2) > 3 * rms(straight, just_after, 2)       # the turn is felt...
    assert rms(turned, settled, 1) < 1.25 * rms(straight, settled, 1)          # ...and gone 5 s later
    assert rms(turned, settled, 2) < 1.25 * rms(straight, settled, 2)
    assert rms(turned, settled, 1) < 2.0 and rms(turned, settled, 2) < 1.0


def test_noise_only_agrees_with_batch_least_squares():
    rng = np.random.default_rng(5)
    sigma = 1.5
    cfg = EstimatorConfig(accel_psd=0.0, pos_sigma_m=sigma, initial_vel_sigma_mps=1e5)
    t = np.sort(rng.uniform(0, 30, 80))
    t = t[(t < 10) | (t > 17)]                      # a gap
    e_true, n_true = 10 + 2.5 * t, -40 + 1.2 * t
    ze, zn = e_true + rng.normal(0, sigma, t.size), n_true + rng.normal(0, sigma, t.size)
    est = TrackEstimator(cfg)
    for ti, a, b in zip(t, ze, zn):
        est.update(Rep("x", float(ti), float(a), float(b)))
    out = est.estimate("x")
    A = np.column_stack([np.ones_like(t), t - t[-1]])   # intercept at the last report time
    (e0, ve), *_ = np.linalg.lstsq(A, ze, rcond=None)
    (n0, vn), *_ = np.linalg.lstsq(A, zn, rcond=None)
    assert out.east_m == pytest.approx(e0, abs=1e-6) and out.north_m == pytest.approx(n0, abs=1e-6)
    assert out.vel_east_mps == pytest.approx(ve, abs=1e-6) and out.vel_north_mps == pytest.approx(vn, abs=1e-6)
    cov_ls = sigma ** 2 * np.linalg.inv(A.T @ A)
    assert out.pos_sigma_m == pytest.approx(math.sqrt(cov_ls[0, 0]), rel=1e-6)
    assert est.state("x").cov[2, 2] == pytest.approx(cov_ls[1, 1], rel=1e-6)
    assert out.at(t[-1] + 10) == pytest.approx((e0 + 10 * ve, n0 + 10 * vn))


def test_out_of_order_reports_are_ignored_and_equal_times_fused():
    est = TrackEstimator(EstimatorConfig(pos_sigma_m=1.0))
    est.update(Rep("a", 0.0, 0.0, 0.0))
    first = est.update(Rep("a", 2.0, 2.0, 0.0))
    assert est.update(Rep("a", 1.0, 50.0, 50.0)) == first and est.ignored == 1
    assert est.last_report_time("a") == 2.0
    again = est.update(Rep("a", 2.0, 2.0, 0.0))
    assert again.n_reports == 3 and again.pos_sigma_m < first.pos_sigma_m
    assert est.targets() == ("a",) and est.estimate("b", 1.0) is None and est.last_report_time("b") is None
    back = est.estimate("a", 0.0)                    # before the state: mean extrapolated back, sigma kept
    assert back.pos_sigma_m == again.pos_sigma_m and back.east_m == pytest.approx(again.at(0.0)[0])
    ahead = est.estimate("a", 10.0)
    assert ahead.pos_sigma_m > again.pos_sigma_m and ahead.n_reports == 3
    est.drop("a")
    assert est.targets() == () and est.estimate("a") is None
    with pytest.raises(ValueError, match="non-finite"):
        est.update(Rep("a", 3.0, math.nan, 0.0))


def test_prior_from_scenario_and_per_source_noise():
    sc = scenario_from_dict({"vehicles": [{"id": "v", "speed": 10.0}],
                             "targets": [{"id": "t1", "position": [100.0, 0.0], "velocity": [-2.0, 1.0]}]})
    priors = priors_from_scenario(sc, pos_sigma_m=20.0, vel_sigma_mps=1.0, t_s=5.0)
    assert priors["t1"].x == pytest.approx((90.0, 5.0, -2.0, 1.0))
    cfg = EstimatorConfig(source_noise={"good": NoiseModel(0.1, 0.1)})
    est = TrackEstimator(cfg, priors)
    assert est.estimate("t1").n_reports == 0 and est.last_report_time("t1") is None
    assert est.estimate("t1", 5.0).east_m == pytest.approx(90.0)
    out = est.update(Rep("t1", 5.0, 80.0, 5.0, source="good"))
    assert out.east_m == pytest.approx(80.0, abs=0.01) and out.pos_sigma_m < 0.11
    own = TrackEstimator(cfg, {"t1": prior(5.0, (90.0, 5.0), (-2.0, 1.0), 20.0, 1.0)})
    assert own.update(Rep("t1", 5.0, 80.0, 5.0), noise=NoiseModel(20.0, 1.0)).east_m == pytest.approx(85.0)
