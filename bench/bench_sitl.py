"""The closed loop on real ArduCopter or PX4 SITL: time to armable, upload and re-plan latency, and
the realised makespan against the clairvoyant optimum.

    .venv/bin/python bench/bench_sitl.py [--runs 3] [--speedup 3] [--px4] [--no-write]

Each run starts three SITL copters (homes 25 m apart; `--px4`: PX4 SITL, real time, instances 40-49)
and five constant-velocity mock targets stepped on mission time (`runner.targets_follow`), and flies
`run_live` to the end.
- Armable: mission seconds from the first position to the accepted `mission start` (the arm is
  retried until the firmware accepts it).
- Upload latency: wall seconds of each `mission_client.upload` the loop made (monkeypatched timer).
- Re-plan latency: wall seconds from a re-plan's start to its last upload acknowledged; and, for
  a flying copter, mission seconds from the re-plan's start to the loop's journalled confirmation
  of the item it set current (MISSION_CURRENT, seen on a later tick of `supervisor.step`).
- Confirmation wait: mission seconds from each catch's pass to the end of the pursuit that made it
  (what the copter still spends on its target after the pass; `journal_figures`).
- Clairvoyant: `solve_exact` on the same vehicles starting where and when they really started
  (their takeoff accepted), plus their climb at the mission's climb rate, with the targets'
  true constant-velocity motion; realised = the last copter back within 3 m of home.
Figures are as measured on this machine with whatever else it was running (load average given).
"""
from __future__ import annotations

import argparse
import asyncio
import json
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from mtsp_mav.app import supervisor as supervisor_module  # noqa: E402
from mtsp_mav.adapters.link import mission_client  # noqa: E402
from mtsp_mav.core.planners.exact import solve_exact  # noqa: E402
from mtsp_mav.core.problem import problem_from_scenario  # noqa: E402
from mtsp_mav.app.runner import RunOptions, run_live, targets_follow  # noqa: E402
from mtsp_mav.core.scenario import scenario_from_dict  # noqa: E402
from mtsp_mav.adapters.sitl import Px4Fleet, SitlFleet, SitlSpec, find_launcher, find_px4_launcher, free_udp_port  # noqa: E402
from mtsp_mav.core.geodesy import Origin  # noqa: E402
from journal_figures import confirmation_waits  # noqa: E402
from results import machine_line, replace_section  # noqa: E402

HOME = Origin(-35.363261, 149.165230, 584.0)
PX4_INSTANCES = range(40, 50)
HOMES = [(0.0, 0.0), (25.0, 0.0), (0.0, 25.0)]
TARGET_SETS = [
    [([70, 50], [0.8, 0.0]), ([-60, 60], [0.0, -0.5]), ([60, -70], [-0.5, 0.5]), ([-70, -50], [0.6, 0.3]),
     ([10, 90], [0.0, 0.0])],
    [([90, 20], [-0.6, 0.6]), ([-40, 80], [0.7, 0.0]), ([20, -90], [0.0, 0.8]), ([-90, -10], [0.5, -0.5]),
     ([60, 60], [-0.4, -0.4])],
    [([50, -40], [1.0, 0.0]), ([-80, 30], [0.0, 0.9]), ([30, 100], [-0.7, 0.0]), ([-50, -80], [0.6, 0.6]),
     ([100, -10], [0.0, -0.7])],
]


def scenario_doc(targets, autopilot: str = "ardupilot") -> dict:
    return {
        "name": "sitl-bench", "objective": "makespan",
        "origin": {"lat": HOME.lat, "lon": HOME.lon, "alt": HOME.alt},
        "vehicles": [{"id": f"c{i + 1}", "sysid": i + 1, "speed": 8.0, "start": list(HOMES[i]), "altitude": 15,
                      "autopilot": autopilot} for i in range(3)],
        "targets": [{"id": f"T{j}", "sysid": 101 + j, "position": p, "velocity": v} for j, (p, v) in enumerate(targets)],
        "mission": {"capture_radius": 3.0, "altitude_step": 5.0},
        "supervisor": {"drift_threshold": 8.0, "target_timeout": 30.0},
        "sim": {"seed": 1, "targets": {f"T{j}": {"rate_hz": 2, "noise_m": 0.3} for j in range(len(targets))}},
    }


def fleet_for(launcher: Path, px4: bool, speedup: float):
    """Three copters at HOMES: PX4 SITL (real time) or ArduCopter SITL at `speedup`."""
    specs = [SitlSpec(i + 1, *HOME.to_geodetic(*HOMES[i], 0.0)[:2], HOME.alt) for i in range(3)]
    if px4:
        return Px4Fleet(specs, launcher=launcher, instances=PX4_INSTANCES)
    return SitlFleet(specs, launcher=launcher, speedup=speedup)


def confirm_latencies(records: list[dict]) -> list[float]:
    """Mission seconds from each re-plan's start to the confirmed current item of every flying copter
    it uploaded to (the first confirmation after the upload)."""
    out, replan_t, started = [], None, set()
    for k, r in enumerate(records):
        if r["event"] == "replan":
            replan_t = r["t"]
        elif r["event"] == "command" and r["command"] == "mission start" and r["ok"]:
            started.add(r["vehicle"])
        elif r["event"] == "upload" and r["ok"] and r["vehicle"] in started and replan_t is not None:
            done = next((c["t"] for c in records[k + 1:] if c["event"] == "command" and c["vehicle"] == r["vehicle"]
                         and c["command"].startswith("confirmed current")), None)
            if done is not None:
                out.append(done - replan_t)
    return out


def one_run(launcher: Path, targets, speedup: float, px4: bool = False) -> dict:
    from sitl_mocks.fleet import MockFleet
    doc = scenario_doc(targets, "px4" if px4 else "ardupilot")
    scn = scenario_from_dict(doc)
    emit = scenario_from_dict({**doc, "vehicles": [{"id": "idle", "sysid": 250, "speed": 8.0, "start": [0, 0]}]})
    uploads: list[float] = []
    replans: list[float] = []
    real_upload, real_replan = mission_client.upload, supervisor_module.Supervisor._replan

    async def timed_upload(*a, **kw):
        t0 = time.perf_counter()
        try:
            return await real_upload(*a, **kw)
        finally:
            uploads.append(time.perf_counter() - t0)

    async def timed_replan(self, reasons):
        t0 = time.perf_counter()
        await real_replan(self, reasons)
        replans.append(time.perf_counter() - t0)

    mission_client.upload = timed_upload
    supervisor_module.Supervisor._replan = timed_replan
    gcs_port = free_udp_port()
    journal = Path(tempfile.mkdtemp(prefix="mtsp-bench-sitl-")) / "j.jsonl"
    wall0 = time.monotonic()
    try:
        with fleet_for(launcher, px4, speedup) as sitl, \
                MockFleet(emit, stepped=True, gcs=("127.0.0.1", gcs_port), physics_dt=1.0) as fleet:
            opts = RunOptions("run", journal, vehicle_urls={v.spec.sysid: v.url for v in sitl.vehicles},
                              target_urls=(f"udpin:127.0.0.1:{gcs_port}",), quiet=True,
                              on_tick=targets_follow(fleet))
            summary = asyncio.run(asyncio.wait_for(run_live(scn, opts), 900))
    finally:
        mission_client.upload, supervisor_module.Supervisor._replan = real_upload, real_replan
    wall = time.monotonic() - wall0
    records = [json.loads(line) for line in journal.read_text().splitlines()]
    start_t = records[0]["t"]
    started = {r["vehicle"]: r["t"] for r in records if r["event"] == "command" and r["command"] == "mission start"
               and r["ok"]}
    # clairvoyant: the same copters from where and when they really left, climbing at the planned rate
    alt = {v.id: v.altitude_m + i * scn.mission.altitude_step_m for i, v in enumerate(scn.vehicles)}
    clair = scenario_from_dict({**doc, "vehicles": [
        {**vd, "start_time": started[vd["id"]] + alt[vd["id"]] / scn.supervisor.climb_rate_mps}
        for vd in doc["vehicles"]]})
    best = solve_exact(problem_from_scenario(clair))
    realised = summary["makespan_realised"]
    return {"caught": sum(t["caught_by"] is not None for t in summary["targets"]), "n": len(targets),
            "armable_s": max(started.values()) - start_t, "realised": realised, "clairvoyant": best.value,
            "ratio": realised / best.value if realised else None, "uploads": uploads, "replans": replans,
            "confirms": confirm_latencies(records),
            "waits": confirmation_waits(records), "wall_s": wall, "mission_s": records[-1]["t"]}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--speedup", type=float, default=3.0)
    ap.add_argument("--px4", action="store_true", help="PX4 SITL copters (real time; --speedup ignored)")
    ap.add_argument("--no-write", action="store_true")
    args = ap.parse_args()
    launcher = find_px4_launcher() if args.px4 else find_launcher()
    if launcher is None:
        print("bench_sitl: no SITL launcher ($MTSP_PX4_SITL / $MTSP_ARDUPILOT_SITL or ../shared/sitl/)", file=sys.stderr)
        return 2
    speedup = 1.0 if args.px4 else args.speedup
    rows = []
    for k in range(args.runs):
        r = one_run(launcher, TARGET_SETS[k % len(TARGET_SETS)], speedup, args.px4)
        rows.append(r)
        print(json.dumps({key: v for key, v in r.items() if key not in ("uploads", "replans", "confirms", "waits")}), flush=True)
    ups = [u for r in rows for u in r["uploads"]]
    rps = [u for r in rows for u in r["replans"]]
    cfs = [u for r in rows for u in r["confirms"]]
    waits = [u for r in rows for u in r["waits"]]
    firmware = "PX4 SITL (SIH quad X, real time)" if args.px4 else f"ArduCopter SITL at --speedup {speedup:g}"
    command = "--px4" if args.px4 else f"--speedup {speedup:g}"
    ratios = [r["ratio"] for r in rows if r["ratio"]]
    lines = [machine_line(), f"Load average at the end: {', '.join(f'{x:.1f}' for x in os.getloadavg())} "
             f"(the machine was shared).", "",
             f"Command: `.venv/bin/python bench/bench_sitl.py --runs {args.runs} {command}` "
             f"(three {firmware} copters, five constant-velocity targets).", "",
             "| run | caught | start accepted after (mission s) | realised s | clairvoyant s | ratio | wall s |",
             "|---|---|---|---|---|---|---|"]
    for k, r in enumerate(rows):
        realised = "-" if r["realised"] is None else f"{r['realised']:.1f}"
        ratio = "-" if r["ratio"] is None else f"{r['ratio']:.3f}"
        lines.append(f"| {k} | {r['caught']}/{r['n']} | {r['armable_s']:.1f} | {realised} | "
                     f"{r['clairvoyant']:.1f} | {ratio} | {r['wall_s']:.0f} |")
    lines += ["", f"Uploads: {len(ups)}, wall s median {statistics.median(ups):.3f}, worst {max(ups):.3f}. "
              f"Re-plans (start to last upload acknowledged): {len(rps)}, wall s median {statistics.median(rps):.3f}, "
              f"worst {max(rps):.3f}."]
    if cfs:
        lines.append(f"Re-plan start to a flying copter's set item confirmed through MISSION_CURRENT (mission s, "
                     f"seen on the loop's later ticks): {len(cfs)}, median {statistics.median(cfs):.2f}, "
                     f"worst {max(cfs):.2f}.")
    if waits:
        lines.append(f"Pass to the end of its pursuit (mission s): {len(waits)} catches, "
                     f"median {statistics.median(waits):.2f}, worst {max(waits):.2f}, "
                     f"{sum(waits) / len(rows):.1f} s a run.")
    if ratios:
        lines.append(f"Realised / clairvoyant: median {statistics.median(ratios):.3f}, worst {max(ratios):.3f}.")
    text = "\n".join(lines)
    print(text)
    if not args.no_write:
        replace_section("Closed loop on PX4 SITL" if args.px4 else "Closed loop on ArduCopter SITL", text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
