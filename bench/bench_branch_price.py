"""Branch-and-price benchmark (not a test): the issue's targets for `--method bnp`.

    .venv/bin/python bench/bench_branch_price.py targets [--seeds 5 --limit 60]   # n=20 K=3 total; n=25, 30 K=5 both
    .venv/bin/python bench/bench_branch_price.py gap     [--seeds 3 --limit 60]   # n=40 K=5, both objectives
    .venv/bin/python bench/bench_branch_price.py case N K OBJECTIVE [--seeds 5 --limit 60]
    .venv/bin/python bench/bench_branch_price.py mixed [--seeds 5 --limit 60]     # n=20 K=3, mixed vehicles
    .venv/bin/python bench/bench_branch_price.py zones [--seeds 3 --limit 60]     # n=12, 16 K=3, 3 no-fly zones

Instances: bench_planners.instance (identical vehicles at the origin at 10 m/s, targets uniform
in a 400 m square at 20-40 % of the vehicle speed, seeds 0..seeds-1). Per seed a row; per case
a summary: how many proven optimal, median and worst seconds, worst gap. `mixed`: the same
targets, vehicles of 8-12 m/s starting anywhere within 100 m of the origin at 0-5 s, half of
them with another home. `zones`: bench_zones.instance (3 star-shaped zones, targets at 0.5-3 m/s,
vehicles at 10 m/s from the origin). Prints Markdown.
"""
from __future__ import annotations

import argparse
import dataclasses
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench_planners import instance  # noqa: E402
from mtsp_mav.adapters.planning import solve  # noqa: E402
from mtsp_mav.core.planners import SolveParams  # noqa: E402


def mixed_instance(n: int, k: int, seed: int, objective: str):
    """bench_planners.instance with heterogeneous vehicles (speed, start, start time, home)."""
    p = instance(n, k, seed, objective=objective)
    rng = np.random.default_rng(10_000 + seed)
    start = rng.uniform(-100, 100, (k, 2))
    home = np.where(rng.random((k, 1)) < 0.5, rng.uniform(-100, 100, (k, 2)), start)
    return dataclasses.replace(p, speed=rng.uniform(8, 12, k), start=start, start_time=rng.uniform(0, 5, k),
                               home=home)


def zones_instance(n: int, k: int, seed: int, objective: str):
    """bench_zones.instance with three no-fly zones."""
    from bench_zones import instance as zoned
    from mtsp_mav.core.problem import problem_from_scenario
    return problem_from_scenario(zoned(seed, 3, n, k, objective))


def case(n: int, k: int, objective: str, seeds: int, limit: float, make=instance) -> str:
    secs, gaps, optimal = [], [], 0
    for seed in range(seeds):
        problem = make(n, k, seed, objective=objective)
        t0 = time.perf_counter()
        plan = solve(problem, SolveParams(method="bnp", time_limit_s=limit))
        s = time.perf_counter() - t0
        secs.append(s)
        gaps.append(plan.gap)
        optimal += plan.status == "optimal"
        print(f"| {n} | {k} | {objective} | {seed} | {s:.1f} | {plan.value:.3f} | {plan.lower_bound:.3f} | "
              f"{100 * plan.gap:.3f}% | {plan.status} | {plan.extra.get('nodes')} |", flush=True)
    worst = max(range(seeds), key=lambda i: (gaps[i], secs[i]))
    return (f"| {n} | {k} | {objective} | {optimal}/{seeds} | {statistics.median(secs):.1f} | "
            f"{max(secs):.1f} (seed {worst}) | {100 * max(gaps):.3f}% |")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("what", choices=("targets", "gap", "case", "mixed", "zones"))
    ap.add_argument("args", nargs="*")
    ap.add_argument("--seeds", type=int, default=None)
    ap.add_argument("--limit", type=float, default=60.0)
    a = ap.parse_args()
    print(f"<!-- {platform.node()} {platform.processor() or platform.machine()} python {platform.python_version()} "
          f"{time.strftime('%Y-%m-%d %H:%M')} -->")
    if a.what == "targets":
        cases = [(20, 3, "total"), (25, 5, "makespan"), (25, 5, "total"), (30, 5, "makespan"), (30, 5, "total")]
        seeds = a.seeds or 5
    elif a.what == "gap":
        cases, seeds = [(40, 5, "makespan"), (40, 5, "total")], a.seeds or 3
    elif a.what == "mixed":
        cases, seeds = [(20, 3, "makespan"), (20, 3, "total")], a.seeds or 5
    elif a.what == "zones":
        cases = [(12, 3, "makespan"), (12, 3, "total"), (16, 3, "makespan"), (16, 3, "total")]
        seeds = a.seeds or 3
    else:
        cases, seeds = [(int(a.args[0]), int(a.args[1]), a.args[2])], a.seeds or 5
    print("| n | K | objective | seed | seconds | value | lower bound | gap | status | nodes |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    make = {"mixed": mixed_instance, "zones": zones_instance}.get(a.what, instance)
    summary = [case(n, k, obj, seeds, a.limit, make) for n, k, obj in cases]
    print()
    print("| n | K | objective | proven optimal | median s | worst s | worst gap |")
    print("|---|---|---|---|---|---|---|")
    print("\n".join(summary))


if __name__ == "__main__":
    main()
