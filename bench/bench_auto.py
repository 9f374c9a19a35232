"""Which method `auto` should take, by objective and size (issue 19): before/after (not a test).

    .venv/bin/python bench/bench_auto.py [--limit 30] [--seeds 0,1] [--write]

Instances as bench_planners.py (identical vehicles at the origin, 10 m/s, targets in a 400 m
square at 20-40 % of the vehicle speed). "before" is auto as it was: exact DP up to 12
targets, above that 0.2 x the limit in the heuristic and then milp warm-started from it;
"after" is `solve(method="auto")` now. Each row: wall and CPU seconds to the end of the solve,
status and gap. Prints Markdown rows; --write puts them into bench/RESULTS.md.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_planners import instance  # noqa: E402
from results import machine_line, replace_section  # noqa: E402

from mtsp_mav.adapters.planning import solve  # noqa: E402
from mtsp_mav.adapters.stop_rules import MaxRuntime  # noqa: E402
from mtsp_mav.core.planners import SolveParams, choose_method  # noqa: E402
from mtsp_mav.core.planners.heuristic import heuristic_orders  # noqa: E402
from mtsp_mav.core.planners.milp import solve_milp  # noqa: E402


def timed(f):
    w, c = time.perf_counter(), time.process_time()
    plan = f()
    return plan, time.perf_counter() - w, time.process_time() - c


def before(p, limit: float):
    """auto's old ladder for n > 12: 0.2 x limit of heuristic, then milp from its plan."""
    stop = MaxRuntime(limit)
    warm, _ = heuristic_orders(p, stop.sub(0.2 * limit))
    return solve_milp(p, stop.sub(max(stop.remaining_s(), 0.1)), warm_start=warm)


def row(objective, n, k, seed, what, method, res) -> str:
    plan, wall, cpu = res
    return (f"| {objective} | {n} | {k} | {seed} | {what} | {method} | {plan.status} | {100 * plan.gap:.2f} % "
            f"| {wall:.1f} | {cpu:.1f} | {plan.value:.3f} |")


def summary(rows: list[str]) -> str:
    """Per objective and variant: proven optimal out of runs, CPU seconds (median, worst), largest gap."""
    groups: dict[tuple[str, str], list[list[str]]] = {}
    for r in rows:
        c = [x.strip() for x in r.strip("|").split("|")]
        groups.setdefault((c[0], c[4]), []).append(c)
    out = []
    for (objective, what), cs in groups.items():
        cpu = sorted(float(c[9]) for c in cs)
        gaps = max(float(c[7].rstrip(" %")) for c in cs)
        opt = sum(c[6] == "optimal" for c in cs)
        out.append(f"- {objective}, {what}: {opt}/{len(cs)} proven optimal; CPU s median "
                   f"{cpu[len(cpu) // 2]:.1f}, worst {cpu[-1]:.1f}; largest gap {gaps:.2f} %")
    return "\n".join(out)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--limit", type=float, default=30.0)
    ap.add_argument("--seeds", default="0,1")
    ap.add_argument("--write", action="store_true")
    a = ap.parse_args()
    seeds = [int(s) for s in a.seeds.split(",")]
    grid = [("total", n, k) for n in (13, 14, 15) for k in (3, 5)]
    grid += [("makespan", n, k) for n in (13, 15, 18, 20) for k in (3, 5)]
    rows = []
    for objective, n, k in grid:
        for seed in seeds:
            p = instance(n, k, seed, objective=objective)
            runs = [("before", "milp", lambda: before(p, a.limit)),
                    ("after", choose_method(p), lambda: solve(p, SolveParams(method="auto", time_limit_s=a.limit)))]
            if objective == "makespan" and n <= 15:
                runs.append(("reference", "exact", lambda: solve(p, SolveParams(method="exact"))))
            for what, method, f in runs:
                rows.append(row(objective, n, k, seed, what, method, timed(f)))
                print(rows[-1], flush=True)
    head = ("| objective | n | K | seed | auto | method | status | gap | wall s | CPU s | value |\n"
            "|---|---|---|---|---|---|---|---|---|---|---|")
    body = (f"{machine_line()} Command: `.venv/bin/python bench/bench_auto.py --limit {a.limit:g} "
            f"--seeds {a.seeds} --write`. The machine was shared with other jobs (wall > CPU). "
            f"The makespan's reference rows (exact) are why auto keeps the DP at 12 there: "
            f"from 13 on milp's DP cover bound proves within the same second or two.\n\n"
            f"{head}\n" + "\n".join(rows) + "\n\n" + summary(rows))
    if a.write:
        replace_section("Planners: auto, before and after (issue 19)", body)


if __name__ == "__main__":
    main()
