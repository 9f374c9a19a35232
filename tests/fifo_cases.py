"""Issue 18's instance and seeded instances built to break FIFO, with a brute force over every order."""
from __future__ import annotations

import numpy as np
from shapely.geometry import LineString, Point, Polygon

ZF2776 = {
    "name": "zf2776", "objective": "makespan",
    "vehicles": [{"id": "uav1", "speed": 10.0, "start": [-20.0, 0.0]}],
    "targets": [{"id": "X", "position": [-7.263, -6.74], "velocity": [0.684, 0.0]},
                {"id": "A", "position": [5.269, 5.726], "velocity": [0.0, 0.0]},
                {"id": "P", "position": [-35.694, -39.018], "velocity": [0.0, 0.0]},
                {"id": "Q", "position": [-13.092, -21.78], "velocity": [0.0, 0.0]}],
    "obstacles": [{"id": "wall", "polygon": [[-1, -40], [1, -40], [1, 40], [-1, 40]]}],
}
ZF2776_BEST = 21.52316   # the brute-force optimum, rounded up


def wall_scenario(seed: int, n: int | None = None, k: int | None = None) -> dict:
    """The issue's instance, varied: positions jittered by up to 3 m, the crosser's speed by
    +-25 %, the wall's length and width changed; 1-3 more targets (a second crosser, static
    or slow ones anywhere), a second vehicle on either side for n <= 6."""
    rng = np.random.default_rng(1800 + seed)
    n = 5 + seed % 3 if n is None else n
    k = (1 if n == 7 else 1 + seed % 2) if k is None else k
    L, w = rng.uniform(60, 90), rng.uniform(0.5, 2.5)
    U = Polygon([[-w / 2, -L / 2], [w / 2, -L / 2], [w / 2, L / 2], [-w / 2, L / 2]]).buffer(0.5)
    base = ZF2776["targets"]
    targets = []
    for t in base:
        q = np.array(t["position"]) + rng.uniform(-3, 3, 2)
        v = np.array(t["velocity"]) * rng.uniform(0.75, 1.25)
        targets.append({"id": t["id"], "position": [float(x) for x in q], "velocity": [float(x) for x in v]})
    if n >= 6:   # a second crosser, the other way
        targets.append({"id": "Y", "position": [float(w / 2 + rng.uniform(2, 8)), float(rng.uniform(-20, 20))],
                        "velocity": [float(-rng.uniform(0.4, 1.0)), float(rng.uniform(-0.2, 0.2))]})
    while len(targets) < n:
        q = rng.uniform(-40, 40, 2)
        v = rng.uniform(-0.5, 0.5, 2) * (rng.random() < 0.5)
        if not U.contains(Point(q)) and not LineString([q, q + 300 * v]).intersects(U):
            targets.append({"id": f"R{len(targets)}", "position": [float(x) for x in q],
                            "velocity": [float(x) for x in v]})
    vehicles = [{"id": "uav1", "speed": 10.0, "start": [float(-20 + rng.uniform(-3, 3)), float(rng.uniform(-3, 3))]}]
    if k == 2:
        x = rng.choice([-1, 1]) * rng.uniform(10, 30)
        vehicles.append({"id": "uav2", "speed": float(rng.uniform(8, 12)), "start": [float(x), float(rng.uniform(-30, 30))]})
    return {"name": f"wall{seed}", "objective": "makespan" if seed % 4 < 2 else "total", "vehicles": vehicles,
            "targets": targets,
            "obstacles": [{"id": "wall", "polygon": [[-w / 2, -L / 2], [w / 2, -L / 2], [w / 2, L / 2], [-w / 2, L / 2]]}]}


def brute_tables(p) -> list[np.ndarray]:
    """Per vehicle, the best return over every order of every target set (project's single-leg catch).

    Every sequence of distinct targets is extended by every unvisited target, layer by layer
    (vectorised over the sequences, no dominance of any kind).
    """
    out = []
    for k in range(p.k):
        best = np.full(1 << p.n, np.inf)
        best[0] = float(p.go_home(k, *p.start[k], p.start_time[k]))
        mask = np.zeros(1, dtype=np.int64)
        x, y, t = p.start[k, :1].copy(), p.start[k, 1:].copy(), p.start_time[k:k + 1].copy()
        for _ in range(p.n):
            parts = []
            for j in range(p.n):
                r = np.flatnonzero((mask >> j) & 1 == 0)
                tj = np.asarray(p.catch(k, j, x[r], y[r], t[r]))
                ok = np.isfinite(tj)
                r, tj = r[ok], tj[ok]
                qx, qy = p.target_at(j, tj)
                m2 = mask[r] | (1 << j)
                np.minimum.at(best, m2, np.asarray(p.go_home(k, qx, qy, tj)))
                parts.append((m2, np.asarray(qx), np.asarray(qy), tj))
            mask, x, y, t = (np.concatenate([q[i] for q in parts]) for i in range(4))
        out.append(best)
    return out


def brute_optimum(p, tables) -> float:
    full = (1 << p.n) - 1
    if p.k == 1:
        return float(tables[0][full])
    op = max if p.objective == "makespan" else (lambda a, b: a + b)
    return min(op(float(tables[0][m]), float(tables[1][full ^ m])) for m in range(full + 1))
