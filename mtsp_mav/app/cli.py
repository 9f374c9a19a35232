"""Command line: `mtsp-mav plan | export | upload | download | run | replay | report | demo`.

Bad input of any kind ends in one line on stderr naming the field and the problem, and
exit status 2; nothing is written before the input has been validated.
"""
from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path
from typing import NoReturn, Sequence

from ..adapters.files import read_text
from ..adapters.fleets import load_checked
from ..core.errors import MtspError, UsageError
from ..core.text import parse_json
from .argtypes import int_range, positive_float


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:   # one line, not usage + error
        raise UsageError(f"{self.prog}: {message}")


def _cmd_plan(args: argparse.Namespace) -> int:
    from ..adapters.planning import solve
    from ..core.planners import params_from_scenario
    from ..core.plan import plan_to_json
    from ..core.problem import problem_from_scenario
    from .report import plan_table

    scenario = load_checked(args.scenario)   # a sim: section demo refuses is refused here too
    params = params_from_scenario(scenario, method=args.method, time_limit_s=args.time_limit, solver=args.solver,
                                  breakpoints=getattr(args, "breakpoints", None), seed=getattr(args, "seed", None))
    if args.plot is not None:
        _check_writable(args.plot, ".png", "--plot")
    progress = None if args.json else _stderr_progress()
    plan = solve(problem_from_scenario(scenario), _with_progress(params, progress))
    if args.plot is not None:      # before anything is printed: a failed write is one line, no half output
        from ..adapters.files import write_atomic
        from .plot import plot_plan
        try:
            write_atomic(args.plot, plot_plan(scenario, plan))
        except OSError as exc:
            raise UsageError(f"--plot: cannot write {args.plot} ({exc.strerror or exc})") from None
    if args.json:
        print(plan_to_json(plan))
    else:
        plan_table(plan)
        if args.plot is not None:
            print(f"wrote {args.plot}")
    return 0


def _with_progress(params, progress):
    from dataclasses import replace
    return replace(params, progress=progress) if progress is not None else params


def _stderr_progress():
    """Progress lines (incumbent and bound) on stderr, only once a solve has run about a second."""
    import time
    start = time.monotonic()

    def report(stage: str, value: float, bound: float) -> None:
        if time.monotonic() - start >= 1.0:
            gap = (value - bound) / value * 100 if value and value < float("inf") else float("inf")
            print(f"  [{time.monotonic() - start:6.1f}s] {stage}: incumbent {value:.4f}  bound {bound:.4f}  "
                  f"gap {gap:.3f}%", file=sys.stderr, flush=True)
    return report


def _check_writable(path: str, suffix: str, flag: str) -> None:
    p = Path(path)
    if p.suffix.lower() != suffix:
        raise UsageError(f"{flag}: {path} must end in {suffix}")
    if not p.parent.exists():
        raise UsageError(f"{flag}: directory {p.parent} does not exist")
    if p.is_dir():
        raise UsageError(f"{flag}: {path} is a directory")
    if not p.parent.is_dir() or not os.access(p.parent, os.W_OK):
        raise UsageError(f"{flag}: cannot write in {p.parent}" + ("" if p.parent.is_dir() else " (not a directory)"))


def _cmd_export(args: argparse.Namespace) -> int:
    """Plan (when given a scenario) and write per-vehicle QGC .plan and/or WPL files."""
    from ..core.export import render_files
    from ..adapters.files import write_files
    from ..core.mission import build_missions, fence_polygons
    from ..core.plan import plan_from_dict

    source = Path(args.input)
    doc = None
    if source.suffix.lower() == ".json":
        doc = parse_json(read_text(source, "plan or scenario"), str(source))
    if isinstance(doc, dict) and "routes" in doc:      # a plan document (`mtsp-mav plan --json`)
        if args.scenario is None:
            raise UsageError(f"export: {source} is a plan; give its scenario with --scenario FILE "
                             f"(for the origin and the vehicles)")
        from ..core.evaluate import plan_misfit
        from ..core.problem import problem_from_scenario
        scenario = load_checked(args.scenario)
        try:
            plan = plan_from_dict(doc)
        except (KeyError, TypeError, ValueError, IndexError) as exc:
            raise UsageError(f"{source}: not a valid plan document ({type(exc).__name__}: {exc})") from None
        misfit = plan.scenario == scenario.name and plan_misfit(problem_from_scenario(scenario), plan)
        if misfit:     # (another scenario's name is build_missions' to refuse)
            raise UsageError(f"{source}: not a plan of {args.scenario} as it is now: {misfit}; plan it again")
    else:
        if args.scenario is not None:
            raise UsageError(f"export: --scenario is only for a plan JSON; {source} is a scenario")
        from ..adapters.planning import solve
        from ..core.planners import params_from_scenario
        from ..core.problem import problem_from_scenario
        scenario = load_checked(source)
        if scenario.anchor is None:     # refuse before spending time planning
            raise UsageError(f"scenario {scenario.name}: no origin, so its local plan cannot become a mission "
                             f"(add origin: {{lat: .., lon: .., alt: ..}})")
        plan = solve(problem_from_scenario(scenario), params_from_scenario(scenario))
    formats = ("plan", "wpl") if args.format == "both" else (args.format,)
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out: {out} exists and is not a directory")
    missions = build_missions(scenario, plan)       # every mission validated before anything is written
    files = render_files(scenario.name, missions, formats, fence_polygons(scenario))
    if not files:
        raise UsageError("export: plan gives no vehicle anything to fly; nothing to write")
    try:
        written = write_files(out, files)
    except OSError as exc:
        raise UsageError(f"--out: cannot write into {out} ({exc.strerror or exc})") from None
    for p in written:
        print(f"wrote {p}")
    return 0


def _cmd_upload(args: argparse.Namespace) -> int:
    from .cli_link import cmd_upload
    return cmd_upload(args)


def _cmd_download(args: argparse.Namespace) -> int:
    from .cli_link import cmd_download
    return cmd_download(args)


def _cmd_report(args: argparse.Namespace) -> int:
    """Summarise a run journal: tables (or the summary JSON with --json) and a PNG of the run."""
    import json

    from ..adapters.journal import read_journal
    from ..core.journal_shape import check_records
    from .runreport import plot_run, print_summary, summary_from_journal

    png = args.png if args.png is not None else str(Path(args.journal).with_suffix(".png"))
    _check_writable(png, ".png", "--png")
    records = check_records(read_journal(args.journal), args.journal)
    if not records:
        raise UsageError(f"{args.journal}: no events in the journal")
    summary = summary_from_journal(records)
    try:   # (before the summary is printed: an error leaves no half output)
        plot_run(records, png)
    except OSError as exc:
        raise UsageError(f"--png: cannot write {png} ({exc.strerror or exc})") from None
    if args.json:
        print(json.dumps(summary, indent=2, allow_nan=False))
    else:
        print_summary(summary)
        print(f"wrote {png}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    from ..core.planners import METHODS

    parser = _Parser(prog="mtsp-mav", description="Plan, upload and supervise UAV intercepts of moving targets.")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    p = sub.add_parser("plan", help="plan a scenario and print the routes")
    p.add_argument("scenario", help="scenario file (YAML or JSON)")
    p.add_argument("--method", choices=METHODS, default=None, help="planner (default: the scenario's, else auto)")
    p.add_argument("--time-limit", type=positive_float(), default=None, metavar="SECONDS")
    p.add_argument("--solver", choices=("highs", "cbc"), default=None, help="MILP solver")
    p.add_argument("--breakpoints", type=int_range(2, 64), default=None, metavar="N",
                   help="--method paper: piecewise-linear points per cost (2-64, default: the scenario's, else 6)")
    p.add_argument("--seed", type=int_range(0, None), default=None, metavar="N",
                   help="heuristic seed, 0 or more (default: the scenario's, else 0)")
    p.add_argument("--json", action="store_true", help="print the plan document as JSON on stdout")
    p.add_argument("--plot", default=None, metavar="FILE.png", help="draw the plan")
    p.set_defaults(func=_cmd_plan)

    e = sub.add_parser("export", help="write per-vehicle QGC .plan and WPL mission files")
    e.add_argument("input", metavar="SCENARIO_OR_PLAN", help="scenario (planned first) or plan JSON (needs --scenario)")
    e.add_argument("--scenario", default=None, metavar="FILE", help="the scenario of a plan JSON")
    e.add_argument("--format", choices=("plan", "wpl", "both"), default="both", help="file format (default both)")
    e.add_argument("--out", default=".", metavar="DIR", help="output directory (created if missing)")
    e.set_defaults(func=_cmd_export)

    from .cli_link import add_connection_args
    u = sub.add_parser("upload", help="upload a .plan or .waypoints mission file to one vehicle")
    u.add_argument("file", metavar="FILE", help="QGC .plan or QGC WPL 110 .waypoints file")
    add_connection_args(u)
    u.add_argument("--no-verify", action="store_true", help="skip the check by downloading the mission back")
    u.set_defaults(func=_cmd_upload)

    w = sub.add_parser("download", help="download one vehicle's mission into a .plan or .waypoints file")
    add_connection_args(w)
    w.add_argument("--out", required=True, metavar="FILE", help="FILE.plan or FILE.waypoints (format from the suffix)")
    w.set_defaults(func=_cmd_download)

    from .run_cli import add_run_commands
    add_run_commands(sub)

    r = sub.add_parser("report", help="summarise a run journal: tables and a picture of the run")
    r.add_argument("journal", metavar="JOURNAL", help="run journal (JSON lines written by run/replay/demo)")
    r.add_argument("--png", default=None, metavar="FILE.png", help="picture of the run (default: JOURNAL.png)")
    r.add_argument("--json", action="store_true", help="print the summary as JSON on stdout")
    r.set_defaults(func=_cmd_report)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the `mtsp-mav` console script."""
    try:
        args = build_parser().parse_args(argv)
        return int(args.func(args) or 0)
    except MtspError as exc:   # the one mapping from an error to an exit status
        lines = str(exc).splitlines() or [type(exc).__name__]
        print(f"mtsp-mav: error: {lines[0]}", file=sys.stderr)
        return exc.exit_status
    except KeyboardInterrupt:
        print("mtsp-mav: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
