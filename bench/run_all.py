"""Every benchmark that writes a section of bench/RESULTS.md, one after another (`make bench`).

    .venv/bin/python bench/run_all.py [--list] [NAME ...]

Each runs as its own process with its default arguments (a section's command line in RESULTS.md
may name others, e.g. a reduced size), so a failure in one does not stop the rest; the SITL
benchmarks are skipped when no SITL build is found. The exit status is 1 if any benchmark failed. Hours on a
2-core machine: pass names to run some.
"""
from __future__ import annotations

import argparse
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(ROOT))

from mtsp_mav.adapters.sitl import find_launcher, find_px4_launcher  # noqa: E402

BENCHES: dict[str, list[str]] = {
    "exact": ["bench_exact.py"],
    "zones": ["bench_zones.py"],
    "planners-targets": ["bench_planners.py", "targets"],
    "planners-static": ["bench_planners.py", "static"],
    "planners-grid": ["bench_planners.py", "grid"],
    "auto": ["bench_auto.py", "--write"],
    "bnp": ["bench_branch_price.py", "targets"],
    "fifo": ["bench_fifo.py"],
    "deadline": ["bench_deadline.py"],
    "upload": ["bench_upload.py"],
    "clairvoyant": ["bench_clairvoyant.py"],
    "replan": ["bench_replan.py"],
    "stress": ["bench_stress.py"],
    "stress-draws": ["bench_stress.py", "--draws", "4", "--settings", "default", "--jobs", "2"],
    "online-floor": ["bench_online_floor.py"],
    "online-floor-hedged": ["bench_online_floor.py", "--hedge", "8", "--jobs", "2"],
    "online-floor-delayed": ["bench_online_floor.py", "--delay", "2", "--jobs", "2"],
    "causal-bound": ["bench_causal_bound.py"],
    "sitl-ardupilot": ["bench_sitl.py"],
    "sitl-px4": ["bench_sitl.py", "--px4"],
}


def _missing_sitl(name: str) -> bool:
    """Whether `name` needs a SITL build that is not here."""
    if not name.startswith("sitl-"):
        return False
    return (find_px4_launcher() if name == "sitl-px4" else find_launcher()) is None


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("names", nargs="*", help=f"some of: {', '.join(BENCHES)} (default: all)")
    ap.add_argument("--list", action="store_true", help="print the benchmarks and their commands")
    args = ap.parse_args()
    unknown = [n for n in args.names if n not in BENCHES]
    if unknown:
        print(f"run_all: unknown benchmark {unknown[0]!r} (choose from {', '.join(BENCHES)})", file=sys.stderr)
        return 2
    names = args.names or list(BENCHES)
    if args.list:
        for n in names:
            print(f"{n}: .venv/bin/python bench/{' '.join(BENCHES[n])}")
        return 0
    failed = []
    for n in names:
        if _missing_sitl(n):
            print(f"{n}: skipped, no SITL build (../shared/sitl)", flush=True)
            continue
        began = time.monotonic()
        rc = subprocess.call([sys.executable, str(HERE / BENCHES[n][0]), *BENCHES[n][1:]], cwd=ROOT)
        print(f"{n}: exit {rc} after {time.monotonic() - began:.0f} s", flush=True)
        if rc != 0:
            failed.append(n)
    if failed:
        print(f"run_all: failed: {', '.join(failed)}", file=sys.stderr)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
