"""Planner scaling benchmark (not a test): paper, milp, exact DP, heuristic, auto and the static baseline.

    .venv/bin/python bench/bench_planners.py grid     [--ns 5,8,10 --ks 1,3 --limit 10]
    .venv/bin/python bench/bench_planners.py targets  # the issue's three targets
    .venv/bin/python bench/bench_planners.py static   # static-target baseline vs auto, 10/30/50 % speeds

Instances: identical vehicles at the origin (speed 10 m/s), targets uniform in a 400 m
square, speeds uniform in the given share of the vehicle speed, random headings; fixed
seeds. Every value is the exact evaluator's (build_plan); gap = (value - bound) / value.
Prints Markdown table rows on stdout.
"""
from __future__ import annotations

import argparse
import dataclasses
import math
import platform
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from mtsp_mav.core.evaluate import build_plan, orders_from_plan  # noqa: E402
from mtsp_mav.adapters.planning import solve  # noqa: E402
from mtsp_mav.core.planners import SolveParams  # noqa: E402
from mtsp_mav.core.problem import problem_from_scenario  # noqa: E402
from mtsp_mav.core.scenario import scenario_from_dict  # noqa: E402


def instance(n: int, k: int, seed: int, ratio=(0.2, 0.4), objective="makespan"):
    rng = np.random.default_rng(seed)
    vehicles = [{"id": f"v{i}", "speed": 10.0, "start": [0.0, 0.0]} for i in range(k)]
    targets = []
    for j in range(n):
        spd = 10.0 * float(rng.uniform(*ratio))
        ang = float(rng.uniform(0, 2 * math.pi))
        targets.append({"id": f"t{j}", "position": [float(x) for x in rng.uniform(-200, 200, 2)],
                        "velocity": [spd * math.cos(ang), spd * math.sin(ang)]})
    s = scenario_from_dict({"name": f"n{n}k{k}s{seed}", "objective": objective, "vehicles": vehicles,
                            "targets": targets})
    return problem_from_scenario(s)


def run(problem, method, limit, solver="highs"):
    t0 = time.perf_counter()
    plan = solve(problem, SolveParams(method=method, time_limit_s=limit, solver=solver))
    return plan, time.perf_counter() - t0


def static_baseline(problem, limit):
    """Plan as if every target stood still at its t = 0 position, then time those routes exactly."""
    still = dataclasses.replace(problem, tvel=np.zeros_like(problem.tvel))
    t0 = time.perf_counter()
    p = solve(still, SolveParams(method="auto", time_limit_s=limit))
    orders = orders_from_plan(problem, p)
    return build_plan(problem, orders, method="static", lower_bound=-math.inf,
                      solve_seconds=time.perf_counter() - t0)


def row(n, k, method, plan, secs):
    gap = plan.gap if math.isfinite(plan.lower_bound) else float("nan")
    return (f"| {n} | {k} | {method} | {secs:.2f} | {plan.value:.3f} | {plan.lower_bound:.3f} | "
            f"{100 * gap:.3f}% | {plan.status} |")


def grid(ns, ks, limit, methods):
    print("| n | K | method | seconds | value | lower bound | gap | status |")
    print("|---|---|---|---|---|---|---|---|")
    for n in ns:
        for k in ks:
            p = instance(n, k, seed=1000 * n + k)
            for m in methods:
                if m == "exact" and n > 12:
                    continue
                if m in ("paper", "milp") and n > 30:
                    continue
                try:
                    plan, secs = run(p, m, limit)
                except Exception as exc:   # report, keep going
                    print(f"| {n} | {k} | {m} | - | - | - | - | error: {str(exc)[:60]} |")
                    continue
                label = m if m != "auto" else f"auto({plan.extra.get('auto')})"
                print(row(n, k, label, plan, secs), flush=True)
            sb = static_baseline(p, min(limit, 10))
            print(f"| {n} | {k} | static baseline | {sb.solve_seconds:.2f} | {sb.value:.3f} | - | - | feasible |",
                  flush=True)


def targets():
    print("| target | seconds | value | lower bound | gap | status |")
    print("|---|---|---|---|---|---|")
    cases = ([(f"n=10 K=3 milp (seed {s})", instance(10, 3, s), "milp", 60, 4) for s in range(3)]
             + [(f"n=20 K=3 milp 60 s (seed {s})", instance(20, 3, s), "milp", 60, 3) for s in range(2)]
             + [(f"n=20 K=3 milp 60 s, total (seed {s})", instance(20, 3, s, objective="total"), "milp", 60, 3)
                for s in range(2)]
             + [(f"n=200 K=10 heuristic 10 s (seed {s})", instance(200, 10, s), "heuristic", 10, 1) for s in range(2)])
    for label, p, method, limit, digits in cases:
        plan, secs = run(p, method, limit)
        note = f" ({plan.extra.get('iterations')} LNS iterations)" if method == "heuristic" else ""
        print(f"| {label} | {secs:.2f} | {plan.value:.3f} | {plan.lower_bound:.3f} | "
              f"{100 * plan.gap:.{digits}f}% | {plan.status}{note} |", flush=True)


def static(ns=(8, 12, 20, 50), k=3, limit=5, seeds=2):
    print("| target speed | n | K | auto method | auto makespan (mean) | static makespan (mean) | ratio static/auto (mean, max) |")
    print("|---|---|---|---|---|---|---|")
    for share in (0.1, 0.3, 0.5):
        for n in ns:
            ratios, av, sv, used = [], [], [], set()
            for seed in range(seeds):
                p = instance(n, k, seed=7 * n + seed, ratio=(share, share))
                a, _ = run(p, "auto", limit)
                b = static_baseline(p, limit)
                used.add(a.extra.get("auto"))
                ratios.append(b.value / a.value)
                av.append(a.value)
                sv.append(b.value)
            print(f"| {int(share * 100)}% | {n} | {k} | {','.join(sorted(used))} | {np.mean(av):.2f} | "
                  f"{np.mean(sv):.2f} | {np.mean(ratios):.3f}, {np.max(ratios):.3f} |", flush=True)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("what", choices=("grid", "targets", "static"))
    ap.add_argument("--ns", default="5,8,10,12,15,20,30,50,100,200")
    ap.add_argument("--ks", default="1,3,5,10")
    ap.add_argument("--limit", type=float, default=10.0)
    ap.add_argument("--methods", default="paper,milp,exact,heuristic,auto")
    a = ap.parse_args()
    print(f"<!-- {platform.node()} {platform.processor() or platform.machine()} python {platform.python_version()} "
          f"{time.strftime('%Y-%m-%d %H:%M')} -->")
    if a.what == "grid":
        grid([int(x) for x in a.ns.split(",")], [int(x) for x in a.ks.split(",")], a.limit, a.methods.split(","))
    elif a.what == "targets":
        targets()
    else:
        static()


if __name__ == "__main__":
    main()
