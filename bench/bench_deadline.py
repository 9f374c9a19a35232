"""`--time-limit` against the wall clock for large heuristic problems (issue 17).

    .venv/bin/python bench/bench_deadline.py [--n 400 1000 3000 20000] [--k 3] [--time-limit 2 30] [--no-write]

For each n, a random scenario (tests/helpers.random_scenario_dict, seed 1, 2 km area, K vehicles)
is planned by `planners.solve` with method heuristic, timed in wall seconds from the call to
its return (imports and scenario loading excluded). The outcome is the plan's value or the
error the planner gives when the first plan cannot be built in time. Results go to
bench/RESULTS.md under "Heuristic time limit".
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from helpers import random_scenario_dict  # noqa: E402
from mtsp_mav.adapters.planning import solve  # noqa: E402
from mtsp_mav.core.planners import PlannerError, SolveParams  # noqa: E402
from mtsp_mav.core.problem import problem_from_scenario  # noqa: E402
from mtsp_mav.core.scenario import scenario_from_dict  # noqa: E402

from results import machine_line, replace_section  # noqa: E402


def measure(n: int, k: int, limit: float) -> tuple[float, str]:
    """Wall seconds of one heuristic solve, and what came out."""
    scenario = scenario_from_dict(random_scenario_dict(np.random.default_rng(1), n, k, area=2000.0))
    problem = problem_from_scenario(scenario)
    t0 = time.perf_counter()
    try:
        plan = solve(problem, SolveParams(method="heuristic", time_limit_s=limit))
        outcome = f"plan, value {plan.value:.1f} s, {plan.extra.get('iterations', 0)} LNS iterations"
    except PlannerError as exc:
        outcome = f"error: {str(exc)[:90]}..."
    return time.perf_counter() - t0, outcome


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, nargs="+", default=[400, 1000, 3000, 20000])
    ap.add_argument("--k", type=int, default=3)
    ap.add_argument("--time-limit", type=float, nargs="+", default=[2.0, 30.0])
    ap.add_argument("--no-write", action="store_true")
    a = ap.parse_args()
    rows = []
    for limit in a.time_limit:
        for n in a.n:
            wall, outcome = measure(n, a.k, limit)
            rows.append(f"| {n} | {a.k} | {limit:g} | {wall:.2f} | {outcome} |")
            print(rows[-1], flush=True)
    body = "\n".join([machine_line(), "",
                      f"Command: `.venv/bin/python bench/bench_deadline.py --n {' '.join(map(str, a.n))} "
                      f"--k {a.k} --time-limit {' '.join(f'{x:g}' for x in a.time_limit)}`", "",
                      "Wall seconds of `solve(method='heuristic')` (scenario loading excluded) against the limit.",
                      "", "| n | K | limit s | wall s | outcome |", "|---|---|---|---|---|", *rows])
    if not a.no_write:
        replace_section("Heuristic time limit", body)


if __name__ == "__main__":
    main()
