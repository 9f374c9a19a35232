"""Command line: `mtsp-mav plan | export | upload | download | run | replay | report | demo`.

Bad input of any kind ends in one line on stderr naming the field and the problem, and
exit status 2; nothing is written before the input has been validated.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import NoReturn, Sequence

from .scenario import ScenarioError, load_scenario

EXIT_BAD_INPUT = 2


class UsageError(Exception):
    """A problem with what the user asked for: reported in one line with exit status 2."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:   # one line, not usage + error
        raise UsageError(f"{self.prog}: {message}")


def _cmd_plan(args: argparse.Namespace) -> int:
    from .planners import PlannerError, params_from_scenario, solve
    from .plan import plan_to_json
    from .problem import problem_from_scenario
    from .report import plan_table

    scenario = load_scenario(args.scenario)
    params = params_from_scenario(scenario, method=args.method, time_limit_s=args.time_limit, solver=args.solver)
    if args.plot is not None:
        _check_writable(args.plot, ".png", "--plot")
    progress = None if args.json else _stderr_progress()
    try:
        plan = solve(problem_from_scenario(scenario), _with_progress(params, progress))
    except PlannerError as exc:
        raise UsageError(str(exc)) from None
    if args.json:
        print(plan_to_json(plan))
    else:
        plan_table(plan)
    if args.plot is not None:
        from .plot import plot_plan
        plot_plan(scenario, plan, args.plot)
        if not args.json:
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


def _cmd_demo(args: argparse.Namespace) -> int:
    """Until the supervisor exists: plan the paper's two-UAV case and print the plan."""
    args.scenario = str(_default_config("paper_two_uav.yaml"))
    args.method, args.time_limit, args.solver, args.json = None, None, None, False
    args.plot = args.plot
    return _cmd_plan(args)


def _default_config(name: str) -> Path:
    here = Path(__file__).resolve().parent
    for candidate in (here / "data" / name, here.parent / "configs" / name):
        if candidate.exists():
            return candidate
    raise UsageError(f"demo: default scenario {name} not found")


def build_parser() -> argparse.ArgumentParser:
    from .planners import METHODS

    parser = _Parser(prog="mtsp-mav", description="Plan, upload and supervise UAV intercepts of moving targets.")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    p = sub.add_parser("plan", help="plan a scenario and print the routes")
    p.add_argument("scenario", help="scenario file (YAML or JSON)")
    p.add_argument("--method", choices=METHODS, default=None, help="planner (default: the scenario's, else auto)")
    p.add_argument("--time-limit", type=_positive_float, default=None, metavar="SECONDS")
    p.add_argument("--solver", choices=("highs", "cbc"), default=None, help="MILP solver")
    p.add_argument("--json", action="store_true", help="print the plan document as JSON on stdout")
    p.add_argument("--plot", default=None, metavar="FILE.png", help="draw the plan")
    p.set_defaults(func=_cmd_plan)

    d = sub.add_parser("demo", help="the main job on an embedded default scenario")
    d.add_argument("--plot", default=None, metavar="FILE.png")
    d.set_defaults(func=_cmd_demo)
    return parser


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not value > 0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"must be a positive number, got {text!r}")
    return value


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the `mtsp-mav` console script."""
    try:
        args = build_parser().parse_args(argv)
        return int(args.func(args) or 0)
    except (ScenarioError, UsageError) as exc:
        print(f"mtsp-mav: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("mtsp-mav: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
