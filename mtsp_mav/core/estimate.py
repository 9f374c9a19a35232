"""Target state estimation: a constant-velocity Kalman filter per target, in local metres.

State x = (east, north, v_east, v_north) with covariance P. Between reports the target is
modelled as moving at constant velocity disturbed by white acceleration of spectral
density q (m^2/s^3), so over dt each axis gains process noise

    Q = q * [[dt^3/3, dt^2/2],
             [dt^2/2, dt    ]].

This copes with irregular rates and gaps: the uncertainty simply grows with dt. A report
measures position (noise `pos_sigma_m` per axis) and, when it has one, velocity (noise
`vel_sigma_mps`); the noise comes from the config, per report source, or per call.

Manoeuvres (turns, stops) are what q is for: the larger q, the faster the filter follows a
turn and the noisier its velocity on straight legs. The default (0.5 m^2/s^3) re-locks onto
a 4 m/s target after a 90 degree turn within about five seconds at 2 Hz.

Everything here is pure: `TrackState` is frozen and `predict` / `correct` / `step` return
new states. `TrackEstimator` is a thin mutable map from target id to its latest state.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any, Mapping

import numpy as np

from .target_report import TargetReport

Vec = tuple[float, float]

Report = TargetReport   # what the filter reads: a target's report, however it arrived


@dataclass(frozen=True)
class NoiseModel:
    """Measurement noise of one kind of report: 1-sigma per axis."""

    pos_sigma_m: float
    vel_sigma_mps: float


@dataclass(frozen=True)
class EstimatorConfig:
    """Filter tuning. `source_noise` overrides the default noise for a report source
    (e.g. "ADSB_VEHICLE", "csv")."""

    accel_psd: float = 0.5                 # q, m^2/s^3: how hard targets may manoeuvre unannounced
    pos_sigma_m: float = 3.0               # default position noise of a report
    vel_sigma_mps: float = 0.5             # default velocity noise of a report that carries velocity
    initial_vel_sigma_mps: float = 10.0    # velocity uncertainty when a track starts without one
    source_noise: Mapping[str, NoiseModel] = field(default_factory=dict)

    def noise(self, source: str) -> NoiseModel:
        return self.source_noise.get(source, NoiseModel(self.pos_sigma_m, self.vel_sigma_mps))


@dataclass(frozen=True)
class TrackState:
    """One target's filter state at time t_s: mean x (4) and covariance P (4x4, row-major)."""

    t_s: float
    x: tuple[float, float, float, float]
    P: tuple[float, ...]
    n_reports: int = 0

    @property
    def mean(self) -> np.ndarray:
        return np.array(self.x, dtype=float)

    @property
    def cov(self) -> np.ndarray:
        return np.array(self.P, dtype=float).reshape(4, 4)


def _state(t_s: float, x: np.ndarray, P: np.ndarray, n: int) -> TrackState:
    P = 0.5 * (P + P.T)    # keep symmetric against round-off
    return TrackState(float(t_s), tuple(float(v) for v in x), tuple(float(v) for v in P.ravel()), n)


@dataclass(frozen=True)
class Estimate:
    """A target's estimated position and velocity at t_s; pos_sigma_m is the per-axis RMS 1-sigma."""

    target: str
    t_s: float
    east_m: float
    north_m: float
    vel_east_mps: float
    vel_north_mps: float
    pos_sigma_m: float
    n_reports: int

    def at(self, t_s: float) -> Vec:
        """Predicted position at t_s (constant velocity)."""
        dt = t_s - self.t_s
        return (self.east_m + self.vel_east_mps * dt, self.north_m + self.vel_north_mps * dt)

    @property
    def velocity(self) -> Vec:
        return (self.vel_east_mps, self.vel_north_mps)


# -- the functional core ---------------------------------------------------------------------

def transition(dt: float) -> np.ndarray:
    F = np.eye(4)
    F[0, 2] = F[1, 3] = dt
    return F


def process_noise(dt: float, q: float) -> np.ndarray:
    """Discrete white-acceleration process noise over dt (both axes, independent)."""
    Q = np.zeros((4, 4))
    a, b, c = q * dt ** 3 / 3.0, q * dt ** 2 / 2.0, q * dt
    for p, v in ((0, 2), (1, 3)):
        Q[p, p], Q[p, v], Q[v, p], Q[v, v] = a, b, b, c
    return Q


def prior(t_s: float, position: Vec, velocity: Vec, pos_sigma_m: float, vel_sigma_mps: float) -> TrackState:
    """A state from outside knowledge (e.g. the scenario's position and velocity at t_s)."""
    P = np.diag([pos_sigma_m ** 2] * 2 + [vel_sigma_mps ** 2] * 2)
    return _state(t_s, np.array([*position, *velocity], dtype=float), P, 0)


def initial(report: Report, config: EstimatorConfig, noise: NoiseModel | None = None) -> TrackState:
    """A state from a first report: its position, its velocity or zero with a wide sigma."""
    noise = noise or config.noise(report.source)
    vel = _velocity(report)
    v_sigma = noise.vel_sigma_mps if vel is not None else config.initial_vel_sigma_mps
    s = prior(report.t_s, (report.east_m, report.north_m), vel or (0.0, 0.0), noise.pos_sigma_m, v_sigma)
    return replace(s, n_reports=1)


def predict(state: TrackState, t_s: float, q: float) -> TrackState:
    """The state propagated to t_s >= state.t_s."""
    dt = t_s - state.t_s
    if dt < 0:
        raise ValueError(f"predict: t_s {t_s:g} is before the state's {state.t_s:g}")
    if dt == 0:
        return state
    F = transition(dt)
    return _state(t_s, F @ state.mean, F @ state.cov @ F.T + process_noise(dt, q), state.n_reports)


def correct(state: TrackState, z: np.ndarray, H: np.ndarray, R: np.ndarray) -> TrackState:
    """Fuse measurement z = H x + N(0, R)."""
    x, P = state.mean, state.cov
    y = z - H @ x
    S = H @ P @ H.T + R
    K = np.linalg.solve(S, H @ P).T          # P H^T S^-1 (S symmetric)
    I_KH = np.eye(4) - K @ H
    P_new = I_KH @ P @ I_KH.T + K @ R @ K.T  # Joseph form: stays positive definite
    return _state(state.t_s, x + K @ y, P_new, state.n_reports + 1)


def measurement(report: Report, noise: NoiseModel) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(z, H, R) of a report: position, plus velocity when the report carries it."""
    vel = _velocity(report)
    if vel is None:
        return (np.array([report.east_m, report.north_m]), np.eye(4)[:2],
                np.eye(2) * noise.pos_sigma_m ** 2)
    return (np.array([report.east_m, report.north_m, *vel]), np.eye(4),
            np.diag([noise.pos_sigma_m ** 2] * 2 + [noise.vel_sigma_mps ** 2] * 2))


def step(state: TrackState | None, report: Report, config: EstimatorConfig,
         noise: NoiseModel | None = None) -> TrackState:
    """The state after one report (a new track if state is None). Older reports are an error
    here; `TrackEstimator` decides what to do with them."""
    _check(report)
    noise = noise or config.noise(report.source)
    if state is None:
        return initial(report, config, noise)
    z, H, R = measurement(report, noise)
    return correct(predict(state, report.t_s, config.accel_psd), z, H, R)


def to_estimate(target: str, state: TrackState) -> Estimate:
    P = state.cov
    e, n, ve, vn = state.x
    return Estimate(target, state.t_s, e, n, ve, vn, math.sqrt(max(0.0, (P[0, 0] + P[1, 1]) / 2.0)),
                    state.n_reports)


def estimate_at(target: str, state: TrackState, t_s: float, q: float) -> Estimate:
    """The estimate at t_s: predicted forward with growing sigma; for t_s before the state,
    the mean is extrapolated back and the sigma kept (no smoothing)."""
    if t_s >= state.t_s:
        return to_estimate(target, predict(state, t_s, q))
    est = to_estimate(target, state)
    e, n = est.at(t_s)
    return replace(est, t_s=float(t_s), east_m=e, north_m=n)


def _velocity(report: Report) -> Vec | None:
    ve, vn = report.vel_east_mps, report.vel_north_mps
    if ve is None or vn is None or not (math.isfinite(ve) and math.isfinite(vn)):
        return None
    return (float(ve), float(vn))


def _check(report: Report) -> None:
    if not all(math.isfinite(v) for v in (report.t_s, report.east_m, report.north_m)):
        raise ValueError(f"target {report.target}: report at t={report.t_s} has a non-finite time or position")


# -- the stateful shell ----------------------------------------------------------------------

class TrackEstimator:
    """Latest filter state per target.

    Out-of-order reports: a report older than the target's latest fused time is ignored
    (counted in `ignored`) and the current estimate returned; reports with equal times are
    all fused. A prior (`priors_from_scenario`, passed to the constructor) starts a track without a
    report; it does not count as a report for `last_report_time`.
    """

    def __init__(self, config: EstimatorConfig | None = None,
                 priors: Mapping[str, TrackState] | None = None) -> None:
        self.config = config or EstimatorConfig()
        self._states: dict[str, TrackState] = dict(priors or {})
        self._last_report: dict[str, float] = {}
        self.ignored = 0

    def update(self, report: Report, noise: NoiseModel | None = None) -> Estimate:
        """Fuse one report (noise: this report's own, overriding config) and return the estimate."""
        state = self._states.get(report.target)
        if state is not None and report.t_s < state.t_s:
            self.ignored += 1
            return to_estimate(report.target, state)
        new = step(state, report, self.config, noise)
        self._states[report.target] = new
        self._last_report[report.target] = float(report.t_s)
        return to_estimate(report.target, new)

    def estimate(self, target: str, t_s: float | None = None) -> Estimate | None:
        """The target's estimate at t_s (default: its latest state's time); None if unknown."""
        state = self._states.get(target)
        if state is None:
            return None
        return estimate_at(target, state, state.t_s if t_s is None else t_s, self.config.accel_psd)

    def state(self, target: str) -> TrackState | None:
        return self._states.get(target)

    def targets(self) -> tuple[str, ...]:
        return tuple(self._states)

    def last_report_time(self, target: str) -> float | None:
        return self._last_report.get(target)

    def drop(self, target: str) -> None:
        """Forget a target (e.g. after a target timeout with action "drop")."""
        self._states.pop(target, None)
        self._last_report.pop(target, None)


def priors_from_scenario(scenario: Any, pos_sigma_m: float, vel_sigma_mps: float,
                         t_s: float = 0.0) -> dict[str, TrackState]:
    """Priors from a scenario's targets (position at t = 0 plus velocity), propagated to t_s."""
    return {t.id: prior(t_s, t.at(t_s), tuple(t.velocity), pos_sigma_m, vel_sigma_mps) for t in scenario.targets}
