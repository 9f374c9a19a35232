"""Pure catch test: did a vehicle pass within the capture radius of a target, and on what evidence?

The loop sees the vehicle only at its position fixes (every `supervisor.step` of mission time)
and the target only through its estimate (a Kalman filter on noisy reports). Both blur a real
pass, so the test allows for exactly what they can hide and no more:

- *Sweep*: between two fixes `c` metres apart a vehicle flying at `s` m/s for `dt` s covered at
  most `L = s dt`; any path of length L between the fixes stays within
  `sqrt((L/2)^2 - (c/2)^2)` of the chord (the ellipse with the fixes as foci). On a straight leg
  L = c and the allowance is 0; through a turn at a waypoint's acceptance radius it is what the
  chord cut off (at 10 m/s and 5 Hz at most 1 m).
- *Position uncertainty*: the target is where its evidence (a line fitted to its reports, the
  filter's estimate, or one report) says, up to a Gaussian error of the evidence's per-axis
  sigma. A pass measured `d` metres from the evidence (the sweep taken off) is a catch when the
  vehicle came within the capture radius with probability P(|offset + error| <= radius) at
  least the rule's probability (`CatchRule`: `mission.confirm_probability`, 0.8 by default;
  the Rice distribution's CDF, `within_probability`). With no uncertainty that is
  `d <= radius`; a vague estimate cannot make a distant pass a catch, and a pass right through a
  vague estimate is not one either. (The rule before issue 13's truth scoring, `d <= radius + sweep + 2 sigma`, accepted
  any pass the evidence did not rule out: scored against the mocks' true positions, most of its
  catches with the default 2 m radius were 2.4-4.7 m passes, and each ended the close-in pursuit
  that would have closed them.)

Evidence (issue 17, false catches): a catch needs a *confirmed* estimate, one made from reports
whose sigma is at most the capture radius; a target never heard, or silent so long that its
sigma has grown past that, cannot be caught by prediction however close its guess is. A
report near the vehicle's flown path upgrades a predicted catch to one confirmed by a report:
the target's recent reports fitted with a straight line (`fit_reports`), whose residuals measure
how noisy the reports really are (a configured noise is a guess: the default 3 m per axis would
make a 2 m catch unprovable), or, with too few reports for a fit, one report carried along the
estimated velocity with its configured noise. A scatter measured on eight or nine reports is
itself uncertain (14 degrees of freedom: a third of such fits read the noise 10 % low or more),
so a fit judges with the scatter's upper SIGMA_CONFIDENCE (90 %) bound, `LocalFit.sigma_bound_at`
(closed-loop stress, 2026-12-17: false catches 7 -> 4 in 1132 claims, the ratio unchanged).
No clocks, no sockets: every time and position is an argument.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from statistics import NormalDist
from typing import Sequence

import numpy as np

from .replan import closest_approach

ESTIMATE_SIGMAS = 2.0     # the re-plan hysteresis: a gain the estimate's sigma cannot explain (replan.adoption_margin_s)
REPORT_WINDOW_S = 1.0     # a report within this long of a pass may confirm it
MAX_SWEEP_S = 1.0         # mission seconds between two fixes over which a pass may be interpolated

FIT_WINDOW_S = 4.0        # a target's reports over this long are fitted with a straight line
MIN_FIT_REPORTS = 4       # fewer than this (2 degrees of freedom per axis) measure no scatter
MAX_FIT_SPAN_S = 12.0     # a sparse feed's fit reaches back at most this far for its MIN_FIT_REPORTS
JUDGE_AFTER_S = 0.5       # a fit judges a pass only with this long of reports after it (a turn shows in them)
SIGMA_CONFIDENCE = 0.9    # a fit judges with this upper confidence bound of the scatter it measured

Fix = tuple[float, float, float]   # (t, east, north) of a vehicle
Sighting = tuple[float, float, float]   # (t, east, north) of a target's report


@dataclass(frozen=True)
class CatchRule:
    """What a catch is: the vehicle came within `radius_m` of the target with at least `probability`
    on the evidence (`mission.capture_radius` and `mission.confirm_probability`). A higher
    probability credits fewer passes that were really just outside the radius, and makes the
    pursuit close in further before it lets a target go."""

    radius_m: float
    probability: float


@dataclass(frozen=True)
class Pass:
    """A vehicle's closest approach to a target's estimate over one sweep, and what it may be off by."""

    distance_m: float
    sweep_m: float      # what the chord between the fixes may hide
    sigma_m: float      # the estimate's per-axis sigma at the time


def sweep_allowance(p0: Sequence[float], p1: Sequence[float], dt_s: float, speed_mps: float) -> float:
    """How far the flown path between two fixes may stray from the straight line joining them."""
    half_path, half_chord = speed_mps * max(0.0, dt_s) / 2.0, math.dist(p0[:2], p1[:2]) / 2.0
    return math.sqrt(max(0.0, half_path * half_path - half_chord * half_chord))


def confirmed_estimate(sigma_m: float | None, capture_radius_m: float) -> bool:
    """An estimate that can confirm a catch: made from reports and no vaguer than the capture radius."""
    return sigma_m is not None and math.isfinite(sigma_m) and sigma_m <= capture_radius_m


def _i0e(x: np.ndarray) -> np.ndarray:
    """exp(-x) I0(x) for x >= 0 (numpy has I0 but not its scaled form): direct below 50, above it
    the asymptotic series to three terms (relative error under 1e-6)."""
    small = x <= 50.0
    out = np.empty_like(x)
    out[small] = np.i0(x[small]) * np.exp(-x[small])
    big = x[~small]
    out[~small] = (1.0 + 1.0 / (8.0 * big) + 9.0 / (128.0 * big * big)) / np.sqrt(2.0 * math.pi * big)
    return out


def within_probability(distance_m: float, sigma_m: float, radius_m: float, steps: int = 256) -> float:
    """P(|m + e| <= radius) for an offset m of length `distance_m` and e ~ N(0, sigma^2 I) in the
    plane: the Rice CDF, integrated with Simpson's rule on the scaled Bessel function (stable for
    any ratio of distance to sigma) over where its density is (within 10 sigma of the distance,
    so that a sigma far below the radius is resolved too)."""
    if sigma_m <= 1e-9 * max(radius_m, 1.0):
        return 1.0 if distance_m <= radius_m else 0.0
    if not math.isfinite(sigma_m):
        return 0.0
    lo, hi = max(0.0, distance_m - 10.0 * sigma_m), min(radius_m, distance_m + 10.0 * sigma_m)
    if hi <= lo:
        return 0.0
    r = np.linspace(lo, hi, steps + 1)
    s2 = sigma_m * sigma_m
    density = (r / s2) * np.exp(-((r - distance_m) ** 2) / (2.0 * s2)) * _i0e(r * distance_m / s2)
    w = np.ones(steps + 1)
    w[1:-1:2], w[2:-1:2] = 4.0, 2.0
    return float(min(1.0, max(0.0, ((hi - lo) / steps / 3.0) * float(w @ density))))


def pass_probability(p: Pass, capture_radius_m: float) -> float:
    """How likely it is that the vehicle came within the capture radius on this pass (the sweep taken off)."""
    return within_probability(max(0.0, p.distance_m - p.sweep_m), p.sigma_m, capture_radius_m)


def within(p: Pass, rule: CatchRule) -> bool:
    """Whether the vehicle came within the capture radius on this pass with at least the rule's probability."""
    return pass_probability(p, rule.radius_m) >= rule.probability


def caught(p: Pass, rule: CatchRule) -> bool:
    """The catch test: a confirmed estimate, passed within the capture radius and the uncertainty."""
    return confirmed_estimate(p.sigma_m, rule.radius_m) and within(p, rule)


def report_near_path(fixes: Sequence[Fix], report_t: float, report_en: Sequence[float],
                     vel_en: Sequence[float], speed_mps: float) -> tuple[float, float] | None:
    """The least distance (the sweep subtracted) between a report, carried along the estimated
    velocity, and the vehicle's path over the fixes within REPORT_WINDOW_S of the report, with the
    time of the nearer fix of that sweep; None when no such fix pair exists (fixes further apart
    than MAX_SWEEP_S are not a sweep). It confirms a catch when `within` holds for it with the
    report's own noise as sigma."""
    best: tuple[float, float] | None = None

    def carried(t: float) -> tuple[float, float]:
        return report_en[0] + vel_en[0] * (t - report_t), report_en[1] + vel_en[1] * (t - report_t)
    for (t0, e0, n0), (t1, e1, n1) in zip(fixes, fixes[1:]):
        if t1 < report_t - REPORT_WINDOW_S or t0 > report_t + REPORT_WINDOW_S or not 0 < t1 - t0 <= MAX_SWEEP_S:
            continue   # (over a longer gap the vehicle may have flown anywhere near the report)
        q0, q1 = carried(t0), carried(t1)
        d = closest_approach((e0, n0), (e1, n1), q0, q1)
        d -= sweep_allowance((e0, n0), (e1, n1), t1 - t0, speed_mps)
        at = t0 if math.dist((e0, n0), q0) <= math.dist((e1, n1), q1) else t1
        if best is None or d < best[0]:
            best = (d, at)
    return best


@dataclass(frozen=True)
class LocalFit:
    """A target's straight-line motion fitted to its recent reports, with the scatter they showed."""

    t_mean_s: float
    east_m: float
    north_m: float
    vel_east_mps: float
    vel_north_mps: float
    resid_sigma_m: float   # per axis, from the residuals
    n: int
    sxx_s2: float          # sum of (t - t_mean)^2
    t_first_s: float
    t_last_s: float

    def at(self, t_s: float) -> tuple[float, float]:
        dt = t_s - self.t_mean_s
        return self.east_m + self.vel_east_mps * dt, self.north_m + self.vel_north_mps * dt

    def sigma_at(self, t_s: float) -> float:
        """Per-axis sigma of the fitted position at t_s (least squares: grows away from the mean time)."""
        return self.resid_sigma_m * math.sqrt(1.0 / self.n + (t_s - self.t_mean_s) ** 2 / self.sxx_s2)

    def sigma_bound_at(self, t_s: float) -> float:
        """`sigma_at` with the scatter at its upper SIGMA_CONFIDENCE bound: the residuals' sum of squares
        over sigma^2 is chi-square with 2n - 4 degrees of freedom, so sigma is below
        resid * sqrt(dof / chi2_quantile(dof, 1 - SIGMA_CONFIDENCE)) with that confidence."""
        dof = 2 * self.n - 4
        return self.sigma_at(t_s) * math.sqrt(dof / chi2_quantile(dof, 1.0 - SIGMA_CONFIDENCE))


def chi2_quantile(dof: int, p: float) -> float:
    """The p-quantile of the chi-square distribution with `dof` degrees of freedom, by Wilson and
    Hilferty's cube-root normal approximation: within 1 % of the exact one for p from 0.1 to 0.99
    and 4 or more degrees of freedom (a fit has at least 4), not in the far lower tail."""
    c = 2.0 / (9.0 * dof)
    return dof * (1.0 - c + NormalDist().inv_cdf(p) * math.sqrt(c)) ** 3


def fit_window(sightings: Sequence[Sighting], end_s: float) -> list[Sighting]:
    """The reports a fit ending at `end_s` is made of: those of the last FIT_WINDOW_S; or, from a
    sparse feed (its reports typically further apart than FIT_WINDOW_S / MIN_FIT_REPORTS, so that
    no 4 s ever holds enough of them), its last MIN_FIT_REPORTS, if they reach back no more than
    MAX_FIT_SPAN_S. A feed with one gap is not sparse: the median interval decides, so a line is
    never drawn across a dropout of a fast feed, where a turn could hide."""
    recent = [x for x in sightings if end_s - FIT_WINDOW_S <= x[0] <= end_s]
    if len(recent) >= MIN_FIT_REPORTS:   # (the usual case, on every sweep: no sorting)
        return recent
    last = sorted(x for x in sightings if x[0] <= end_s)[-MIN_FIT_REPORTS:]
    if len(last) < MIN_FIT_REPORTS or end_s - last[0][0] > MAX_FIT_SPAN_S:
        return recent
    gaps = sorted(b[0] - a[0] for a, b in zip(last, last[1:]))
    return last if gaps[len(gaps) // 2] > FIT_WINDOW_S / MIN_FIT_REPORTS else recent


def fit_reports(sightings: Sequence[Sighting]) -> LocalFit | None:
    """Least-squares straight line through the sightings, per axis, with the residual scatter pooled
    over both axes; None with fewer than MIN_FIT_REPORTS or all at one time."""
    if len(sightings) < MIN_FIT_REPORTS:
        return None
    a = np.asarray(sightings, dtype=float)
    t = a[:, 0]
    tm = float(t.mean())
    sxx = float(((t - tm) ** 2).sum())
    if sxx <= 1e-9:
        return None
    em, nm = float(a[:, 1].mean()), float(a[:, 2].mean())
    ve = float(((t - tm) * (a[:, 1] - em)).sum() / sxx)
    vn = float(((t - tm) * (a[:, 2] - nm)).sum() / sxx)
    res = np.concatenate([a[:, 1] - (em + ve * (t - tm)), a[:, 2] - (nm + vn * (t - tm))])
    resid = math.sqrt(float((res ** 2).sum()) / (2 * (len(a) - 2)))
    return LocalFit(tm, em, nm, ve, vn, resid, len(a), sxx, float(t.min()), float(t.max()))


def best_probability(fit: LocalFit, radius_m: float) -> float:
    """The most any pass can be confirmed with on this fit: one right through the fitted line where
    the line is best known (its mean time, where the sigma is the scatter's bound over sqrt(n)).
    Below the catch rule's probability no pass can be a catch on reports that scatter so much."""
    return within_probability(0.0, fit.sigma_bound_at(fit.t_mean_s), radius_m)


@dataclass(frozen=True)
class FitPass:
    """A vehicle's closest approach to a fitted target over one sweep (the sweep subtracted), and
    how likely it is that the vehicle came within the capture radius there."""

    distance_m: float
    sigma_m: float
    t_s: float
    probability: float


def fit_near_path(fixes: Sequence[Fix], fit: LocalFit, speed_mps: float, capture_radius_m: float,
                  judge_after_s: float = JUDGE_AFTER_S) -> FitPass | None:
    """The vehicle's likeliest catch of the fitted target over the fix pairs the fit covers (from its
    first report to `judge_after_s` before its last: a line fitted up to a pass would carry the old
    motion through a turn made there); None when no fix pair is in that span. It is a catch when its
    probability is at least the rule's (`CatchRule`)."""
    best: FitPass | None = None
    for (t0, e0, n0), (t1, e1, n1) in zip(fixes, fixes[1:]):
        if t1 < fit.t_first_s or t0 > fit.t_last_s - judge_after_s or not 0 < t1 - t0 <= MAX_SWEEP_S:
            continue
        q0, q1 = fit.at(t0), fit.at(t1)
        d = closest_approach((e0, n0), (e1, n1), q0, q1) - sweep_allowance((e0, n0), (e1, n1), t1 - t0, speed_mps)
        at = t0 if math.dist((e0, n0), q0) <= math.dist((e1, n1), q1) else t1
        sigma = fit.sigma_bound_at(at)
        cand = FitPass(max(0.0, d), sigma, at, within_probability(max(0.0, d), sigma, capture_radius_m))
        if best is None or (cand.probability, -cand.distance_m) > (best.probability, -best.distance_m):
            best = cand
    return best
