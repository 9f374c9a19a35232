"""`mtsp-mav demo | replay | run`: the closed loop from the command line, with its summary and picture."""
from __future__ import annotations

import argparse
import asyncio
import json
import sys
from pathlib import Path
from typing import Any

from ..adapters.files import load_scenario
from ..adapters.fleets import check_sim
from ..core.errors import UsageError
from .liveview import LiveView

DEMO_SCENARIO = Path(__file__).resolve().parents[1] / "data" / "demo.yaml"


def add_run_commands(sub: Any) -> None:
    """Register demo, replay and run on the CLI's sub-parsers."""

    d = sub.add_parser("demo", help="the main job: mock fleet and targets in-process, re-planning to the end")
    d.add_argument("--scenario", default=str(DEMO_SCENARIO), help="scenario with a sim: section (default: embedded)")
    d.add_argument("--sitl", nargs="?", const="", default=None, metavar="LAUNCHER",
                   help="fly real ArduCopter SITL copters instead of the mocks (default launcher: "
                        "$MTSP_ARDUPILOT_SITL or ../shared/sitl/ardupilot-sitl)")
    d.add_argument("--speedup", type=float, default=1.0, help="with --sitl: SITL speed-up (vehicle seconds per second)")
    _outputs(d)
    d.set_defaults(func=cmd_demo)

    r = sub.add_parser("replay", help="drive the loop from recorded target tracks (CSV or .tlog)")
    r.add_argument("tracks", metavar="TRACKS", help="CSV (time,target,lat,lon or time,target,east,north) or .tlog")
    r.add_argument("--scenario", required=True, metavar="FILE")
    r.add_argument("--vehicle", action="append", default=[], metavar="SYSID=URL",
                   help="a real vehicle endpoint instead of the in-process mocks (repeatable)")
    _outputs(r)
    r.set_defaults(func=cmd_replay)

    u = sub.add_parser("run", help="fly a scenario with real vehicles over MAVLink")
    u.add_argument("scenario", metavar="SCENARIO")
    u.add_argument("--vehicle", action="append", default=[], metavar="SYSID=URL",
                   help="vehicle endpoint, e.g. 1=udpin:0.0.0.0:14550 (default: vehicles[].connect)")
    u.add_argument("--targets", action="append", default=[], metavar="URL",
                   help="a further link carrying target reports (ADS-B receiver, target telemetry; repeatable)")
    u.add_argument("--signing-key", default=None, metavar="FILE", help="MAVLink 2 signing key (or $MTSP_MAV_SIGNING_KEY)")
    _outputs(u)
    u.set_defaults(func=cmd_run)


def _outputs(p: argparse.ArgumentParser) -> None:
    p.add_argument("--journal", default=None, metavar="FILE.jsonl", help="run journal (default runs/<scenario>.jsonl)")
    p.add_argument("--png", default=None, metavar="FILE.png", help="picture of the run (default: journal's name)")
    p.add_argument("--json", action="store_true", help="print the summary as one JSON document on stdout")
    p.add_argument("--seed", type=int, default=None, help="seed of the mock fleet (noise, faults)")
    p.add_argument("--quiet", action="store_true", help="no progress lines on stderr")


def _paths(args: argparse.Namespace, name: str) -> tuple[Path, Path]:
    journal = Path(args.journal) if args.journal else Path("runs") / f"{name}.jsonl"
    png = Path(args.png) if args.png else journal.with_suffix(".png")
    if journal.suffix != ".jsonl":
        raise UsageError(f"--journal: {journal} must end in .jsonl")
    if png.suffix.lower() != ".png":
        raise UsageError(f"--png: {png} must end in .png")
    for p, flag in ((journal, "--journal"), (png, "--png")):
        if p.parent.exists() and not p.parent.is_dir():
            raise UsageError(f"{flag}: {p.parent} is not a directory")
        if p.is_dir():
            raise UsageError(f"{flag}: {p} is a directory")
        try:
            p.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise UsageError(f"{flag}: cannot make directory {p.parent} ({exc.strerror or exc})") from None
        try:   # written now and removed: what cannot be written is said before the run, not after it
            p.write_bytes(b"")   # (and a journal is one run; it is appended to as the run goes)
            p.unlink()
        except OSError as exc:
            raise UsageError(f"{flag}: cannot write {p} ({exc.strerror or exc})") from None
    return journal, png


def _vehicle_urls(specs: list[str], scenario) -> dict[int, str]:
    urls: dict[int, str] = {}
    for spec in specs:
        sysid, sep, url = spec.partition("=")
        if not sep or not sysid.isdigit() or not url:
            raise UsageError(f"--vehicle: expected SYSID=URL, got {spec!r}")
        urls[int(sysid)] = url
    for v in scenario.vehicles:
        if v.sysid not in urls and v.connect:
            urls[v.sysid] = v.connect
    return urls


def _run(coro) -> dict[str, Any]:
    """Run the loop; a run that cannot start (no plan, no vehicle answering: an OperationError,
    which `main` reports) is a one-line error, and so is a wait that timed out."""
    try:
        return asyncio.run(coro)
    except TimeoutError as exc:
        raise UsageError(str(exc).splitlines()[0] if str(exc) else "a wait timed out") from None


def _flyable(path: str, what: str):
    """The scenario at `path`, refused before any vehicle is touched unless missions can be made from
    it and its `sim:` section is one `demo` takes; and its folder (the sim section's relative files)."""
    scenario = load_scenario(path)
    _need_origin(scenario, what)
    base_dir = Path(path).parent
    check_sim(scenario, base_dir=base_dir)   # (run ignores sim:, but one file has one rule; --sitl checks before any copter)
    return scenario, base_dir


def _need_origin(scenario, what: str) -> None:
    """Before any vehicle is touched: the scenario must be one that missions can be made from."""
    from ..core.problem import problem_from_scenario
    if scenario.anchor is None:
        raise UsageError(f"{what}: scenario {scenario.name} has no origin, so no mission can be made "
                         f"(add origin: {{lat: .., lon: .., alt: ..}})")
    try:
        problem = problem_from_scenario(scenario)   # zone geometry and reachability are checked here
    except ValueError as exc:   # (the ScenarioErrors among them are MtspErrors too)
        raise UsageError(str(exc).splitlines()[0]) from None
    if scenario.planner.use_all_vehicles and problem.n < problem.k:
        raise UsageError(f"planner.use_all_vehicles: {problem.k} vehicles cannot all be used with {problem.n} targets")


def _finish(summary: dict[str, Any], journal: Path, png: Path, as_json: bool) -> int:
    from ..adapters.journal import read_journal
    from .runreport import plot_run, print_summary
    try:   # checked before the run, but the run is done: its summary is printed whatever happens here
        plot_run(read_journal(journal), png)
        failed = None
    except OSError as exc:
        failed = f"--png: cannot write {png} ({exc.strerror or exc})"
    if as_json:
        print(json.dumps({**summary, "png": None if failed else str(png)}, indent=2, allow_nan=False))
    else:
        print_summary(summary)
        print(f"journal {journal}" + ("" if failed else f"\npicture {png}"))
    status = _exit_status(summary)
    if failed:
        print(f"mtsp-mav: error: {failed}", file=sys.stderr)
    return status or (1 if failed else 0)


def _why_dropped(target: dict[str, Any]) -> str:
    """Why the loop gave a target up: silence, or (flagged too) every report it sent was rejected."""
    if "dropped_at" not in target:
        return ""
    return " (dropped: every report rejected)" if "flagged_at" in target else " (dropped: silent)"


SIGNAL_EXIT = {"SIGINT": 130, "SIGTERM": 143}
END_STATES = {"returning": "returning home (RTL confirmed), not home yet", "landed": "landed away from home",
              "rtl_unconfirmed": "RTL not confirmed: it may still be flying its mission",
              "flying": "not sent home"}


def _vehicle_missing(v: dict[str, Any]) -> str | None:
    """What is wrong with a vehicle at the end of a run (None: home, or never flown)."""
    state = v.get("state") or ("home" if v.get("home_time") is not None else "flying")
    if state in ("home", "not flown") or (v.get("lost") and "state" not in v):
        return None
    unusable = f" (cannot be used: {v['unusable']})" if v.get("unusable") else ""
    return f"vehicle {v['id']}{' (link lost)' if v.get('lost') else ''} {END_STATES.get(state, state)}{unusable}"


def _exit_status(summary: dict[str, Any]) -> int:
    """0 only for a run that did its job (every target caught, every vehicle it flew home); otherwise
    one line saying how the run stopped and what is missing, with each vehicle's state (returning,
    RTL not confirmed, ...), and 1 (130 after SIGINT, 143 after SIGTERM: an interrupted run never
    exits 0)."""
    missing = [f"target {t['id']} not caught" + (f" ({t['why']})" if t.get("why") else _why_dropped(t))
               for t in summary["targets"] if t["caught_by"] is None]
    missing += [m for m in map(_vehicle_missing, summary["vehicles"]) if m is not None]
    stopped = summary.get("stopped") or ("SIGINT" if summary.get("interrupted") else "done")
    detail = f": {'; '.join(missing)}" if missing else ""
    if stopped in SIGNAL_EXIT:
        print(f"mtsp-mav: run interrupted ({stopped}){detail}", file=sys.stderr)
        return SIGNAL_EXIT[stopped]
    if stopped == "deadline":
        print(f"mtsp-mav: run stopped at its time limit (supervisor.max_duration){detail}", file=sys.stderr)
        return 1
    if stopped != "done":
        print(f"mtsp-mav: run stopped by an {stopped}{detail}", file=sys.stderr)
        return 1
    if missing:
        print(f"mtsp-mav: run incomplete{detail}", file=sys.stderr)
        return 1
    return 0


def cmd_demo(args: argparse.Namespace) -> int:
    from .runner import RunOptions, run_with_mocks
    scenario, base_dir = _flyable(args.scenario, "demo")
    journal, png = _paths(args, scenario.name)
    opts = RunOptions("demo", journal, base_dir=base_dir, seed=args.seed, quiet=args.quiet)
    if args.sitl is not None:
        from .runner import run_with_sitl
        from ..adapters.sitl import find_launcher
        launcher = find_launcher(args.sitl or None)
        if launcher is None:
            raise UsageError(f"--sitl: no ArduCopter SITL launcher at {args.sitl!r}" if args.sitl else
                             "--sitl: no ArduCopter SITL launcher ($MTSP_ARDUPILOT_SITL or ../shared/sitl/ardupilot-sitl)")
        if not 0.1 <= args.speedup <= 20:
            raise UsageError(f"--speedup: {args.speedup:g} is outside 0.1 to 20")
        summary = _run(run_with_sitl(scenario, opts, launcher=launcher, speedup=args.speedup))
    else:
        summary = _run(run_with_mocks(scenario, opts))
    return _finish(summary, journal, png, args.json)


def cmd_replay(args: argparse.Namespace) -> int:
    from .runner import RunOptions, run_live, run_with_mocks
    from ..adapters.track_files import read_tracks
    scenario, base_dir = _flyable(args.scenario, "replay")
    try:
        reports = read_tracks(args.tracks, scenario, allow_new=True)
    except OSError as exc:   # (a TrackFileError is an MtspError, which `main` reports)
        raise UsageError(str(exc).splitlines()[0]) from None
    if not reports:
        raise UsageError(f"{args.tracks}: no target reports in the file")
    journal, png = _paths(args, scenario.name + "-replay")
    urls = _vehicle_urls(args.vehicle, scenario)
    opts = RunOptions("replay", journal, vehicle_urls=urls, recorded=reports, base_dir=base_dir, seed=args.seed,
                      quiet=args.quiet)
    summary = _run(run_live(scenario, opts) if args.vehicle else run_with_mocks(scenario, opts))
    return _finish(summary, journal, png, args.json)


def cmd_run(args: argparse.Namespace) -> int:
    from ..adapters.link.connection import LinkError, check_url
    from ..adapters.link.signing import command_line_signing, load_key
    from .runner import RunOptions, run_live
    scenario, _ = _flyable(args.scenario, "run")
    urls = _vehicle_urls(args.vehicle, scenario)
    missing = [v.id for v in scenario.vehicles if v.sysid not in urls]
    if missing:
        raise UsageError(f"run: no endpoint for vehicle {missing[0]} (give --vehicle SYSID=URL or vehicles[].connect)")
    key = load_key(args.signing_key)
    journal, png = _paths(args, scenario.name)
    view = LiveView() if sys.stderr.isatty() and not (args.quiet or args.json) else None
    for url in args.targets:
        try:
            check_url(url)
        except LinkError as exc:
            raise UsageError(f"--targets: {exc}") from None
    opts = RunOptions("run", journal, vehicle_urls=urls, target_urls=tuple(args.targets),
                      signing=command_line_signing(key),
                      quiet=args.quiet or view is not None, on_tick=view)
    try:
        summary = _run(run_live(scenario, opts))
    finally:
        if view is not None:
            view.close()
    return _finish(summary, journal, png, args.json)
