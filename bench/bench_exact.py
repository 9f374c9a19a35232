"""Time the exact subset-DP planner for n = 6..13 targets and K = 1..4 vehicles.

Writes the table into bench/RESULTS.md (section "Exact DP"), with machine and date.
Run: .venv/bin/python bench/bench_exact.py [--repeats 3]
"""
from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))
sys.path.insert(0, str(Path(__file__).resolve().parent))
from helpers import random_scenario  # noqa: E402
from results import machine_line, replace_section  # noqa: E402

from mtsp_mav.core.planners.exact import solve_exact  # noqa: E402
from mtsp_mav.core.problem import problem_from_scenario  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--max-n", type=int, default=13)
    args = ap.parse_args()
    rows = []
    for n in range(6, args.max_n + 1):
        row = [str(n)]
        for k in range(1, 5):
            times = []
            for rep in range(args.repeats):
                s = random_scenario(np.random.default_rng(100 * n + 10 * k + rep), n, k, mixed=True,
                                    speed_ratio=(0.2, 0.4))
                problem = problem_from_scenario(s)
                t0 = time.perf_counter()
                plan = solve_exact(problem)
                times.append(time.perf_counter() - t0)
                assert plan.status == "optimal"
            row.append(f"{statistics.median(times):.3f} / {max(times):.3f}")
            print(f"n={n} K={k}: median {statistics.median(times):.3f} s, worst {max(times):.3f} s", flush=True)
        rows.append(row)
    body = [machine_line(), "", f"Command: `.venv/bin/python bench/bench_exact.py --repeats {args.repeats}`", "",
            "Seconds to a proven optimum (median / worst of the repeats; random instances with mixed vehicle",
            "speeds, starts, start times and homes; targets at 20-40% of the slowest vehicle's speed).", "",
            "| n \\ K | 1 | 2 | 3 | 4 |", "|---|---|---|---|---|"]
    body += ["| " + " | ".join(r) + " |" for r in rows]
    body += ["", "Targets: n = 10, K = 3 under 1 s; n = 12, K = 3 under 10 s."]
    replace_section("Exact DP", "\n".join(body))


if __name__ == "__main__":
    main()
