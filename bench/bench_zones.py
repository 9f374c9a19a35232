"""No-fly zones: cost of one obstacle-aware catch evaluation, and plans with 1, 3 and 8 zones.

For each zone count, random instances (star-shaped, often non-convex zones with a 2 m margin,
targets outside the zones at t = 0, vehicles at 10 m/s from the origin) are planned with
every method; the per-catch time is measured (a) on scalar calls from random free points
(split into "direct segment free" and "blocked" calls) and (b) inside the exact DP, which
calls Problem.catch on arrays (total time in FreeSpace.catch / catch evaluations).

Writes the section "No-fly zones" of bench/RESULTS.md, with machine and date.
Run: .venv/bin/python bench/bench_zones.py [--repeats 3] [--time-limit 20]
"""
from __future__ import annotations

import argparse
import math
import statistics
import sys
import time
from pathlib import Path

import numpy as np
from shapely.geometry import Point, Polygon
from shapely.ops import unary_union

sys.path.insert(0, str(Path(__file__).resolve().parent))
from results import machine_line, replace_section  # noqa: E402

from mtsp_mav.adapters.planning import solve  # noqa: E402
from mtsp_mav.adapters.stop_rules import MaxRuntime  # noqa: E402
from mtsp_mav.core.planners import PlannerError, SolveParams  # noqa: E402
from mtsp_mav.core.planners.paper_zones import solve_paper_zones  # noqa: E402
from mtsp_mav.core.problem import problem_from_scenario  # noqa: E402
from mtsp_mav.core.scenario import scenario_from_dict  # noqa: E402
from mtsp_mav.core.zones import FreeSpace, path_violations  # noqa: E402


def star(rng, centre, r_lo, r_hi):
    m = int(rng.integers(3, 8))
    ang = np.sort(rng.uniform(0, 2 * math.pi, m)) + np.arange(m) * 1e-3
    rad = rng.uniform(r_lo, r_hi, m)
    pts = [[float(centre[0] + r * math.cos(a)), float(centre[1] + r * math.sin(a))] for a, r in zip(ang, rad)]
    return pts if Polygon(pts).is_valid and Polygon(pts).area > 1 else None


def instance(seed: int, zones: int, n: int, k: int, objective: str = "makespan"):
    rng = np.random.default_rng(seed)
    polys = []
    while len(polys) < zones:
        c = rng.uniform(-90, 90, 2)
        if np.hypot(*c) < 25:
            continue
        p = star(rng, c, 6, 20)
        if p is not None:
            polys.append(p)
    U = unary_union([Polygon(p).buffer(2.5) for p in polys])
    targets = []
    while len(targets) < n:
        pos = rng.uniform(-110, 110, 2)
        if U.contains(Point(pos)):
            continue
        spd, ang = rng.uniform(0.5, 3.0), rng.uniform(0, 2 * math.pi)
        targets.append({"id": f"t{len(targets)}", "position": [float(x) for x in pos],
                        "velocity": [float(spd * math.cos(ang)), float(spd * math.sin(ang))]})
    doc = {"name": f"zones{zones}", "objective": objective,
           "vehicles": [{"id": f"v{i}", "speed": 10.0} for i in range(k)], "targets": targets,
           "obstacles": [{"id": f"z{i}", "polygon": p} for i, p in enumerate(polys)],
           "planner": {"obstacle_margin": 2.0}}
    return scenario_from_dict(doc)


def scalar_catch_us(problem, rng, count=300):
    """Mean microseconds per scalar catch from random free points, (direct free, blocked)."""
    space: FreeSpace = problem.zones
    free_t, blk_t = [], []
    pts = []
    while len(pts) < count:
        p = rng.uniform(-110, 110, 2)
        if not space.union.buffer(0.1).contains(Point(p)):
            pts.append(p)
    for i, p in enumerate(pts):
        j = i % problem.n
        t = float(rng.uniform(0, 10))
        qx, qy = problem.target_at(j, t)
        blocked = bool(space.blocked(p[0], p[1], float(qx), float(qy)))
        t0 = time.perf_counter()
        problem.catch(0, j, float(p[0]), float(p[1]), t)
        (blk_t if blocked else free_t).append(time.perf_counter() - t0)
    mean = lambda xs: 1e6 * statistics.mean(xs) if xs else math.nan  # noqa: E731
    return mean(free_t), mean(blk_t), len(blk_t) / count


class CatchTimer:
    """Wraps FreeSpace.catch to total the time spent in it and the points evaluated."""

    def __init__(self, space: FreeSpace):
        self.space, self.seconds, self.points = space, 0.0, 0
        self.inner = space.catch

        def timed(problem, k, j, px, py, t):
            t0 = time.perf_counter()
            out = self.inner(problem, k, j, px, py, t)
            self.seconds += time.perf_counter() - t0
            self.points += np.size(out)
            return out
        space.catch = timed

    def restore(self):
        self.space.catch = self.inner


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--time-limit", type=float, default=20.0)
    ap.add_argument("--n", type=int, default=8)
    ap.add_argument("--k", type=int, default=2)
    args = ap.parse_args()
    methods = ("exact", "milp", "paper", "paper+III", "heuristic")
    timing_rows, plan_rows = [], []
    for zones in (1, 3, 8):
        free_us, blk_us, share, dp_us, dp_pts = [], [], [], [], []
        per = {m: [] for m in methods}
        for rep in range(args.repeats):
            s = instance(1000 * zones + rep, zones, args.n, args.k)
            problem = problem_from_scenario(s)
            f, b, sh = scalar_catch_us(problem, np.random.default_rng(rep))
            free_us.append(f)
            blk_us.append(b)
            share.append(sh)
            for m in methods:
                timer = CatchTimer(problem.zones) if m == "exact" else None
                t0 = time.perf_counter()
                try:
                    if m == "paper+III":
                        plan = solve_paper_zones(problem, MaxRuntime(args.time_limit))
                    else:
                        plan = solve(problem, SolveParams(method=m, time_limit_s=args.time_limit))
                except PlannerError as exc:
                    per[m].append((math.nan, math.nan, str(exc)[:60]))
                    continue
                finally:
                    if timer:
                        timer.restore()
                dt = time.perf_counter() - t0
                if timer:
                    dp_us.append(1e6 * timer.seconds / max(1, timer.points))
                    dp_pts.append(timer.points)
                bad = sum(len(path_violations(problem.zones, r.path)) for r in plan.routes)
                note = plan.status + (f", model {plan.extra['model_value']:.3f}"
                                      if isinstance(plan.extra.get("model_value"), float) else "")
                note += f", {bad} crossing segments" if bad else ""
                per[m].append((dt, plan.value, note))
                print(f"zones={zones} rep={rep} {m}: {dt:.3f} s value {plan.value:.4f} ({note})", flush=True)
        fin = lambda xs: [x for x in xs if not math.isnan(x)]  # noqa: E731
        timing_rows.append(f"| {zones} | {statistics.median(fin(free_us)):.0f} | "
                           f"{statistics.median(fin(blk_us)) if fin(blk_us) else math.nan:.0f} | "
                           f"{100 * statistics.mean(share):.0f}% | {statistics.median(dp_us):.1f} | "
                           f"{int(statistics.median(dp_pts))} |")
        exact_vals = [v for _, v, _ in per["exact"]]
        for m in methods:
            ts = [d for d, _, _ in per[m]]
            vals = [v for _, v, _ in per[m]]
            gaps = [100 * (v / e - 1) for v, e in zip(vals, exact_vals) if not math.isnan(v)]
            notes = "; ".join(sorted({x for _, _, x in per[m]}))
            plan_rows.append(f"| {zones} | {m} | {statistics.median(ts):.3f} / {max(ts):.3f} | "
                             f"{' '.join(f'{v:.3f}' for v in vals)} | "
                             f"{max(gaps) if gaps else math.nan:+.2f}% | {notes} |")
    body = [machine_line(), "",
            f"Command: `.venv/bin/python bench/bench_zones.py --repeats {args.repeats} --time-limit "
            f"{args.time_limit:g} --n {args.n} --k {args.k}`", "",
            f"Random instances: 1, 3 or 8 star-shaped (often non-convex) zones with a 2 m margin, n = {args.n} "
            f"targets (0.5-3 m/s, outside the zones at t = 0), K = {args.k} vehicles at 10 m/s from the origin, "
            "makespan.", "",
            "Obstacle-aware timing, microseconds per catch evaluation (median over instances): scalar calls from "
            "random free points whose direct segment is free or blocked, and inside the exact DP (array calls; "
            "time in FreeSpace.catch divided by points evaluated).", "",
            "| zones | scalar, direct free (us) | scalar, blocked (us) | blocked share | in the DP (us/point) | "
            "points per DP |", "|---|---|---|---|---|---|", *timing_rows, "",
            "Plans: seconds (median / worst), exact value of each instance's routes, worst excess over the "
            "exact optimum, status (and the paper model's own value). `paper` is `--method paper` as wired "
            "today (section II model, routes timed with zones); `paper+III` adds section III through the paper "
            "hook (mtsp_mav/core/planners/paper_zones.py: vertex nodes, blocked leave-time windows).", "",
            "| zones | method | seconds | values | vs exact | notes |", "|---|---|---|---|---|---|", *plan_rows]
    replace_section("No-fly zones", "\n".join(body))


if __name__ == "__main__":
    main()
