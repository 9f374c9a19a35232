"""The plausibility gate: which target reports the loop may believe.

A report steers vehicles only if it could be true. Four tests, cheapest first:

* absolute: within `max_range_m` of the scenario's origin, and a reported velocity no faster than
  `speed_bound_mps` (the fastest vehicle: the scenario refuses targets a vehicle cannot catch);
* physical jump: no farther from the target's last accepted report than `speed_bound_mps * dt`
  plus the noise of both reports (`jump_sigmas` position sigmas each);
* declared start: a target's first report (none accepted yet) no farther from where the scenario
  declared it (its anchor: its position at t = 0, mission time zero) than the same reach, with the
  declaration in the part of the last report: `speed_bound_mps * |t|` plus the jump test's margin
  of report noise (the declaration itself is taken as exact, so this errs towards believing). A
  report from before the declared time is as far from it in time as one after;
* innovation: the squared Mahalanobis distance of the reported position from the filter's
  prediction (chi-square, 2 degrees of freedom) at most `chi2_threshold` (18.42: p = 1e-4).

A target that really turns leaves the prediction behind, so innovation, jump and declared-start
rejections are "suspects": `reacquire_after` consecutive suspects that are physically consistent
with each other restart the track from them (so a stale declaration costs those few reports, not
the target). Absolute rejections never do. A target without an anchor (one the scenario does not
declare) has its first report checked only absolutely. A target with `untrusted_after`
rejected reports and none accepted is untrusted: the loop flags it instead of chasing its prior.

Pure functions over frozen dataclasses, plus `GatedEstimator`, the `TrackEstimator` that uses them.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Mapping, Sequence

import numpy as np

from .estimate import (EstimatorConfig, NoiseModel, Report, TrackEstimator, TrackState, _velocity, measurement,
                       predict, step)

CHI2_2DOF_P1E4 = -2.0 * math.log(1e-4)   # chi-square survival with 2 dof is exp(-x/2)

Anchor = tuple[float, float, float]   # (t_s, east_m, north_m): where a target was declared to be, and when


@dataclass(frozen=True)
class GateConfig:
    """Bounds a report must meet (see the module docstring). `anchors`: target id -> where and
    when the scenario declared it (`Anchor`), against which its first report is judged."""

    speed_bound_mps: float
    max_range_m: float
    chi2_threshold: float = CHI2_2DOF_P1E4
    jump_sigmas: float = 3.0
    reacquire_after: int = 3
    untrusted_after: int = 5
    anchors: Mapping[str, Anchor] = field(default_factory=dict, hash=False)

    def __post_init__(self) -> None:   # (a copy: the caller's dict changing later does not change the gate)
        object.__setattr__(self, "anchors", {tid: tuple(map(float, a)) for tid, a in self.anchors.items()})


@dataclass(frozen=True)
class Verdict:
    """What the gate made of one report: accepted, or rejected with a one-line reason.
    `suspect`: rejected only for disagreeing with the track, or with the target's declared start
    (may start a reacquisition)."""

    accepted: bool
    reason: str | None = None
    suspect: bool = False
    reacquired: bool = False


ACCEPT = Verdict(True)


def gate_for(scenario: Any, horizon_s: float = 3600.0) -> GateConfig:
    """The gate of a scenario: speed bound = its fastest vehicle; range = its farthest point from
    the origin plus what that speed covers in `horizon_s` (or the run's `max_duration`); each
    target anchored at its declared position at t = 0 (mission time zero)."""
    speed = max(v.speed_mps for v in scenario.vehicles)
    points = [p for v in scenario.vehicles for p in (v.start, v.home_point)] + [t.position for t in scenario.targets]
    horizon = scenario.supervisor.max_duration_s or horizon_s
    anchors = {t.id: (0.0, float(t.position[0]), float(t.position[1])) for t in scenario.targets}
    return GateConfig(speed, max(math.hypot(*p) for p in points) + speed * horizon, anchors=anchors)


def absolute_check(report: Report, gate: GateConfig, noise: NoiseModel) -> str | None:
    """Why the report cannot be true whatever the track says (None: it can)."""
    if not all(math.isfinite(v) for v in (report.t_s, report.east_m, report.north_m)):
        return "non-finite time or position"
    dist = math.hypot(report.east_m, report.north_m)
    if dist > gate.max_range_m:
        return f"{dist / 1000:.1f} km from the origin, beyond the {gate.max_range_m / 1000:.1f} km any target can be"
    vel = _velocity(report)
    if vel is not None and math.hypot(*vel) > gate.speed_bound_mps + gate.jump_sigmas * noise.vel_sigma_mps:
        return f"speed {math.hypot(*vel):.1f} m/s above the fastest vehicle's {gate.speed_bound_mps:g} m/s"
    return None


def reach_m(elapsed_s: float, gate: GateConfig, noise: NoiseModel) -> float:
    """How far a target can be from where it was `elapsed_s` earlier: the speed bound over that
    time (none if negative) plus the noise of both positions (`jump_sigmas` sigmas each)."""
    return gate.speed_bound_mps * max(elapsed_s, 0.0) + 2.0 * gate.jump_sigmas * noise.pos_sigma_m


def jump_check(last: Report, report: Report, gate: GateConfig, noise: NoiseModel) -> str | None:
    """Why the move from `last` to `report` is impossible at the speed bound (None: possible)."""
    dt = report.t_s - last.t_s
    moved = math.hypot(report.east_m - last.east_m, report.north_m - last.north_m)
    reach = reach_m(dt, gate, noise)
    if moved > reach:
        return f"jumped {moved:.1f} m in {dt:.2f} s, more than {reach:.1f} m possible at {gate.speed_bound_mps:g} m/s"
    return None


def anchor_check(anchor: Anchor, report: Report, gate: GateConfig, noise: NoiseModel) -> str | None:
    """Why a first report cannot be the target the scenario declared at `anchor` (None: it can).
    The reach is `jump_check`'s over the time between the declaration and the report, either way
    (a report from before the declared time is as far from it as one after)."""
    t0, east, north = anchor
    dt = report.t_s - t0
    off = math.hypot(report.east_m - east, report.north_m - north)
    reach = reach_m(abs(dt), gate, noise)
    if off > reach:
        return (f"first report {off:.1f} m from where the scenario declared {report.target} (at {t0:g} s), "
                f"more than {reach:.1f} m possible in {abs(dt):.2f} s at {gate.speed_bound_mps:g} m/s")
    return None


def innovation_nis(state: TrackState, report: Report, config: EstimatorConfig, noise: NoiseModel) -> float:
    """Normalised innovation squared of the report's position against the prediction at its time."""
    pred = predict(state, report.t_s, config.accel_psd)
    z, H, R = measurement(report, noise)
    y = z[:2] - H[:2] @ pred.mean
    S = H[:2] @ pred.cov @ H[:2].T + R[:2, :2]
    return float(y @ np.linalg.solve(S, y))


def judge(state: TrackState | None, last: Report | None, report: Report, gate: GateConfig,
          config: EstimatorConfig, noise: NoiseModel) -> Verdict:
    """The gate's verdict on one report given the track and its last accepted report (None: the
    target's first report, judged against its anchor when the gate has one)."""
    reason = absolute_check(report, gate, noise)
    if reason is not None:
        return Verdict(False, reason)
    if state is not None and report.t_s < state.t_s:
        return Verdict(False, f"older ({report.t_s:g} s) than the track ({state.t_s:g} s)")
    if last is not None and (reason := jump_check(last, report, gate, noise)) is not None:
        return Verdict(False, reason, suspect=True)
    if last is None and (anchor := gate.anchors.get(report.target)) is not None \
            and (reason := anchor_check(anchor, report, gate, noise)) is not None:
        return Verdict(False, reason, suspect=True)
    if state is not None:
        nis = innovation_nis(state, report, config, noise)
        if nis > gate.chi2_threshold:
            return Verdict(False, f"innovation chi-square {nis:.1f} above {gate.chi2_threshold:.1f}", suspect=True)
    return ACCEPT


def consistent(reports: Sequence[Report], gate: GateConfig, noise: NoiseModel) -> bool:
    """Whether consecutive reports could all be one target moving within the speed bound."""
    return all(jump_check(a, b, gate, noise) is None for a, b in zip(reports, reports[1:]))


def restart(reports: Sequence[Report], config: EstimatorConfig, noise: NoiseModel | None) -> TrackState:
    """A fresh track from consecutive reports (a reacquisition), fused in order."""
    state: TrackState | None = None
    for r in reports:
        state = step(state, r, config, noise)
    assert state is not None
    return state


class GatedEstimator(TrackEstimator):
    """A `TrackEstimator` that fuses only reports the gate accepts.

    Counts: `rejected[target]`, `accepted[target]`; `untrusted(target)` once a target has
    `untrusted_after` rejected reports and none accepted."""

    def __init__(self, gate: GateConfig, config: EstimatorConfig | None = None) -> None:
        super().__init__(config)
        self.gate = gate
        self.rejected: dict[str, int] = {}
        self.accepted: dict[str, int] = {}
        self._last: dict[str, Report] = {}
        self._suspects: dict[str, list[Report]] = {}

    def offer(self, report: Report, noise: NoiseModel | None = None) -> Verdict:
        """Judge one report; fuse it if accepted (or if it completes a reacquisition)."""
        tid = report.target
        noise_used = noise or self.config.noise(report.source)
        verdict = judge(self._states.get(tid), self._last.get(tid), report, self.gate, self.config, noise_used)
        if verdict.accepted:
            super().update(report, noise)
            self._fuse(report)
            return verdict
        if verdict.suspect:
            suspects = [*self._suspects.get(tid, []), report]
            if not consistent(suspects, self.gate, noise_used):
                suspects = [report]
            if len(suspects) >= self.gate.reacquire_after:
                self._states[tid] = restart(suspects, self.config, noise)
                self._last_report[tid] = float(report.t_s)
                self._fuse(report)
                return Verdict(True, f"reacquired after {len(suspects)} consistent reports ({verdict.reason})",
                               reacquired=True)
            self._suspects[tid] = suspects
        self.rejected[tid] = self.rejected.get(tid, 0) + 1
        return verdict

    def update(self, report: Report, noise: NoiseModel | None = None):   # type: ignore[override]
        """`offer`, then the target's estimate (None while it has no accepted report)."""
        self.offer(report, noise)
        return self.estimate(report.target)

    def _fuse(self, report: Report) -> None:
        self.accepted[report.target] = self.accepted.get(report.target, 0) + 1
        self._last[report.target] = report
        self._suspects.pop(report.target, None)

    def untrusted(self, target: str) -> bool:
        return not self.accepted.get(target) and self.rejected.get(target, 0) >= self.gate.untrusted_after

    def drop(self, target: str) -> None:
        super().drop(target)
        self._last.pop(target, None)
        self._suspects.pop(target, None)
