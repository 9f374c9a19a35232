"""Exact DP where no-fly zones break FIFO: time, labels and certificates on thin-wall instances.

Instances are tests/fifo_cases.wall_scenario (issue 18's instance varied, targets walking
through a wall). Per size: seconds of solve_exact, the labels per state it could hold,
how many it certified, and on how many the one-label DP (FIFO assumed) was worse than the
certified optimum (what the old planner would have called optimal).
Writes the section "Exact DP with crossing targets" of bench/RESULTS.md.
Run: .venv/bin/python bench/bench_fifo.py [--seeds 5]
"""
from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))
sys.path.insert(0, str(Path(__file__).resolve().parent))
from fifo_cases import wall_scenario  # noqa: E402
from results import machine_line, replace_section  # noqa: E402

from mtsp_mav.core.planners.exact import _best_orders, _tables, solve_exact  # noqa: E402
from mtsp_mav.core.problem import problem_from_scenario  # noqa: E402
from mtsp_mav.core.scenario import scenario_from_dict  # noqa: E402

SIZES = [(6, 1), (8, 1), (8, 2), (10, 1), (10, 2), (12, 1), (12, 3)]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=5)
    args = ap.parse_args()
    rows = []
    for n, k in SIZES:
        secs, labels, certified, fooled = [], [], 0, 0
        for seed in range(args.seeds):
            p = problem_from_scenario(scenario_from_dict(wall_scenario(seed, n, k)))
            t0 = time.perf_counter()
            plan = solve_exact(p)
            secs.append(time.perf_counter() - t0)
            labels.append(int(plan.extra.get("dp_labels", 1)))
            certified += plan.status == "optimal"
            one, _ = _best_orders(p, _tables(p, [float("inf")] * p.k, 1))
            fooled += one > plan.value * (1 + 1e-9) + 1e-9
        rows.append(f"| {n} | {k} | {statistics.median(secs):.3f} / {max(secs):.3f} | {max(labels)} | "
                    f"{certified}/{args.seeds} | {fooled}/{args.seeds} |")
        print(rows[-1], flush=True)
    load = ", ".join(f"{x:.1f}" for x in os.getloadavg())
    body = [machine_line(), f"Load average at the end (1, 5, 15 min): {load} (shared machine).", "", f"Command: `.venv/bin/python bench/bench_fifo.py --seeds {args.seeds}`", "",
            "Thin-wall instances with one or two targets walking through the wall (issue 18's instance",
            "varied, tests/fifo_cases.wall_scenario, seeds 0..; makespan where seed % 4 < 2, else total).",
            "Seconds of `solve_exact` (median / worst), labels per state the table could hold, plans",
            "certified optimal, and plans on which the one-label DP (FIFO assumed, the DP before issue 18)",
            "was worse than the certified optimum. Without crossing targets one label is kept and n = 12",
            "takes well under a second (section \"Exact DP\"); the labels cost the difference.", "",
            "| n | K | seconds | labels | optimal | one-label DP worse |", "|---|---|---|---|---|---|"]
    replace_section("Exact DP with crossing targets", "\n".join(body + rows))


if __name__ == "__main__":
    main()
