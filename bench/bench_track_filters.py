"""How well the target filter knows a velocity on the stress scenarios' tracks (issue 13), against
single-model and two-model alternatives that are not in the product.

    .venv/bin/python bench/bench_track_filters.py [--scenarios 36]

Every target of bench_stress.py's scenarios (1-3 unannounced turns, stops or speed changes in the
first 40 s) reported at 2 Hz with 1 m Gaussian noise per axis for 100 s. Rows: the product's filter
(`core.estimate.TrackEstimator`, its defaults: q = 0.5 m^2/s^3, 3 m assumed report noise), the same
constant-velocity filter with other q and R written out here, and an interacting-multiple-model
filter (IMM: a quiet and a manoeuvring constant-velocity model, Markov switching 0.95). Scored from
5 s on: the velocity error (m/s) and the error of the position predicted 20 s ahead on the
estimate's velocity against the true track (m), median and 90th percentile. The loop plans on that
prediction; its noise is what moves intercept points between re-plans.
"""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_stress import _at, make_scenario, true_track  # noqa: E402
from mtsp_mav.core.estimate import TrackEstimator  # noqa: E402
from mtsp_mav.core.target_report import TargetReport  # noqa: E402

H = np.array([[1.0, 0, 0, 0], [0, 1.0, 0, 0]])


def _f(dt: float) -> np.ndarray:
    return np.array([[1.0, 0, dt, 0], [0, 1.0, 0, dt], [0, 0, 1.0, 0], [0, 0, 0, 1.0]])


def _q(dt: float, q: float) -> np.ndarray:
    a = q * np.array([[dt ** 3 / 3, dt ** 2 / 2], [dt ** 2 / 2, dt]])
    m = np.zeros((4, 4))
    m[np.ix_([0, 2], [0, 2])] = a
    m[np.ix_([1, 3], [1, 3])] = a
    return m


class ConstantVelocity:
    """A constant-velocity Kalman filter with white-acceleration density q and report variance r."""

    def __init__(self, q: float, r: float) -> None:
        self.q, self.R, self.x, self.P, self.t = q, r * np.eye(2), None, None, 0.0

    def predict(self, t: float) -> None:
        F = _f(t - self.t)
        self.x, self.P, self.t = F @ self.x, F @ self.P @ F.T + _q(t - self.t, self.q), t

    def correct(self, z: np.ndarray) -> float:
        """Update on z; the measurement's likelihood (for the IMM)."""
        S = H @ self.P @ H.T + self.R
        r = z - H @ self.x
        K = self.P @ H.T @ np.linalg.inv(S)
        self.x, self.P = self.x + K @ r, (np.eye(4) - K @ H) @ self.P
        return math.exp(-0.5 * r @ np.linalg.solve(S, r)) / (2 * math.pi * math.sqrt(np.linalg.det(S)))

    def step(self, t: float, z: np.ndarray) -> np.ndarray:
        if self.x is None:
            self.x, self.P, self.t = np.array([z[0], z[1], 0.0, 0.0]), np.diag([self.R[0, 0]] * 2 + [100.0] * 2), t
        else:
            self.predict(t)
            self.correct(z)
        return self.x


class Imm:
    """Interacting multiple models over constant-velocity filters of different q."""

    def __init__(self, qs: list[float], r: float, stay: float = 0.95) -> None:
        n = len(qs)
        self.models = [ConstantVelocity(q, r) for q in qs]
        self.mu = np.full(n, 1.0 / n)
        self.T = np.full((n, n), (1.0 - stay) / (n - 1))
        np.fill_diagonal(self.T, stay)

    def step(self, t: float, z: np.ndarray) -> np.ndarray:
        if self.models[0].x is None:
            return [m.step(t, z) for m in self.models][0]
        c = self.T.T @ self.mu
        w = self.T * self.mu[:, None] / c[None, :]
        xs, Ps = [m.x for m in self.models], [m.P for m in self.models]
        like = np.zeros(len(self.models))
        for j, m in enumerate(self.models):
            x0 = sum(w[i, j] * xs[i] for i in range(len(xs)))
            m.x, m.P = x0, sum(w[i, j] * (Ps[i] + np.outer(xs[i] - x0, xs[i] - x0)) for i in range(len(xs)))
            m.predict(t)
            like[j] = m.correct(z)
        self.mu = c * like + 1e-300
        self.mu /= self.mu.sum()
        return sum(self.mu[j] * m.x for j, m in enumerate(self.models))


class Product:
    """The product's filter with its defaults."""

    def __init__(self) -> None:
        self.f = TrackEstimator()

    def step(self, t: float, z: np.ndarray) -> np.ndarray:
        e = self.f.update(TargetReport("T", 101, t, float(z[0]), float(z[1]), None, None, "bench"))
        return np.array([e.east_m, e.north_m, *e.velocity])


FILTERS = {
    "product (q 0.5, R 3 m)": Product,
    "CV q 0.5, R 1 m": lambda: ConstantVelocity(0.5, 1.0),
    "CV q 0.1, R 1 m": lambda: ConstantVelocity(0.1, 1.0),
    "CV q 0.02, R 1 m": lambda: ConstantVelocity(0.02, 1.0),
    "IMM q 0.005 / 1.0, R 3 m": lambda: Imm([0.005, 1.0], 9.0),
    "IMM q 0.005 / 1.0, R 1 m": lambda: Imm([0.005, 1.0], 1.0),
}


def velocity_at(track, t: float) -> np.ndarray:
    for (t0, e0, n0), (t1, e1, n1) in zip(track, track[1:]):
        if t < t1:
            return np.array([(e1 - e0) / (t1 - t0), (n1 - n0) / (t1 - t0)])
    return np.zeros(2)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenarios", type=int, default=36)
    args = ap.parse_args()
    rng = np.random.default_rng(1)
    vel: dict[str, list[float]] = {k: [] for k in FILTERS}
    ahead: dict[str, list[float]] = {k: [] for k in FILTERS}
    for seed in range(args.scenarios):
        scn = make_scenario(seed)
        for target in scn.targets:
            track = true_track(scn, target.id)
            reports = [(k * 0.5, np.array(_at(track, k * 0.5)) + rng.normal(0.0, 1.0, 2)) for k in range(200)]
            for name, make in FILTERS.items():
                f = make()
                for t, z in reports:
                    x = f.step(t, z)
                    if t >= 5.0:
                        vel[name].append(float(np.linalg.norm(x[2:4] - velocity_at(track, t))))
                        ahead[name].append(float(np.linalg.norm(x[:2] + 20.0 * x[2:4] - np.array(_at(track, t + 20.0)))))
    print(f"Command: `.venv/bin/python bench/bench_track_filters.py --scenarios {args.scenarios}`\n")
    print("| filter | velocity error m/s: median | p90 | 20 s prediction error m: median | p90 |")
    print("|---|---:|---:|---:|---:|")
    for name in FILTERS:
        v, a = np.array(vel[name]), np.array(ahead[name])
        print(f"| {name} | {np.median(v):.3f} | {np.percentile(v, 90):.3f} | {np.median(a):.2f} | {np.percentile(a, 90):.2f} |")


if __name__ == "__main__":
    main()
