"""Fixed-work heuristic timing (not a test), to compare two versions of the code on the same load.

    .venv/bin/python bench/bench_timing.py [ROOT]   # ROOT: a checkout to import mtsp_mav from (default: this one)

Runs the heuristic on bench_planners.instance(50, 5, 0) with construction, local search and 5 LNS
iterations (no time limit, so every version does the same moves) and prints the CPU seconds and
the number of moves. Alternate runs of two checkouts (e.g. a `git archive` of the commit before)
to compare them on a shared machine.
"""
from __future__ import annotations

import sys
import time
from pathlib import Path

root = Path(sys.argv[1]).resolve() if len(sys.argv) > 1 else Path(__file__).resolve().parents[1]
sys.path.insert(0, str(root))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_planners import instance  # noqa: E402
from mtsp_mav.core.planners.heuristic import Heuristic  # noqa: E402

try:
    from mtsp_mav.core.stop import NO_LIMIT as no_limit
except ImportError:   # a checkout from before the stop rules took a limit in seconds
    no_limit = 1e9

problem = instance(50, 5, 0)
t0 = time.process_time()
orders, stats = Heuristic(problem, 0).run(no_limit, max_iterations=5)
print(f"{root}: {time.process_time() - t0:.2f} CPU s, {stats['moves']} moves")
