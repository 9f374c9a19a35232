"""Closed loop vs clairvoyant: the supervisor's realised makespan against the exact optimum that knows
every target's true track in advance.

    .venv/bin/python bench/bench_clairvoyant.py [--no-write]

Scenarios (the generator of bench_replan.py, other sizes and seeds): 3-4 mock vehicles at 12 m/s,
6-8 targets, about 3 in 4 with scripted `legs` maneuvers (turns, stops, speed-ups) between 3 s
and 40 s, i.e. also while the vehicles are flying. Each runs under the supervisor with
`run_with_mocks` (stepped clock, seeded noise); makespan_realised (last vehicle back within 3 m
of home) and makespan_planned (the initial plan's prediction, made from the constant-velocity
prior) come from the summary.

The clairvoyant plan is `solve_exact` on the same vehicles with every target on its true track
(`piecewise.with_tracks`): the mocks' `fleet.target_position(id, t)` sampled at t = 0, at every
leg's breakpoint and at a far horizon (legs are piecewise-linear, so these points are exact).
Fair start: the supervisor plans at t0 (the first tick after warm-up) and the vehicles then climb
vertically to their mission altitude before flying (altitude + index x mission.altitude_step, at
the mock's climb rate), so the clairvoyant vehicle i starts from its pad at
t0 + altitude_i / climb_rate. Its catches are exact meetings, where the loop's count as caught
within the 3 m capture radius (which slightly favours the loop).
"""
from __future__ import annotations

import argparse
import asyncio
import dataclasses
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from mtsp_mav.core.evaluate import orders_value  # noqa: E402
from mtsp_mav.core.mission import vehicle_altitude  # noqa: E402
from mtsp_mav.core.piecewise import with_tracks  # noqa: E402
from mtsp_mav.core.planners.exact import solve_exact  # noqa: E402
from mtsp_mav.core.problem import problem_from_scenario  # noqa: E402
from mtsp_mav.app.runner import RunOptions, run_with_mocks  # noqa: E402

from bench_replan import make_scenario  # noqa: E402
from results import machine_line, replace_section  # noqa: E402

CASES = [  # (seed, vehicles, targets)
    (11, 3, 6), (12, 3, 7), (13, 4, 8), (14, 4, 7), (15, 3, 8), (16, 4, 6),
]
WINDOW = (3.0, 40.0)
ALTITUDE_STEP = 5.0
HORIZON_S = 1.0e4


def run_case(seed: int, k: int, n: int) -> dict:
    scn = make_scenario(seed, k, n, window=WINDOW, name="bench-clairvoyant", altitude_step=ALTITUDE_STEP)
    tracks: dict[str, list[tuple[float, float, float]]] = {}

    def prepare(fleet) -> None:   # the truth, straight from the mocks' motion models
        for t in scn.targets:
            legs = (scn.sim or {}).get("targets", {}).get(t.id, {}).get("legs") or []
            times = sorted({0.0, *(float(leg["t"]) for leg in legs), HORIZON_S})
            tracks[t.id] = [(tt, *fleet.target_position(t.id, tt)) for tt in times]

    with tempfile.TemporaryDirectory() as tmp:
        journal = Path(tmp) / "journal.jsonl"
        opts = RunOptions(mode="demo", journal_path=journal, seed=seed, quiet=True)
        wall = time.perf_counter()
        summary = asyncio.run(run_with_mocks(scn, opts, prepare=prepare))
        wall = time.perf_counter() - wall
        events = [json.loads(line) for line in journal.read_text().splitlines()]
    t0 = summary["replans"][0]["t"]
    sim_v = (scn.sim or {}).get("vehicles", {})
    start_time = np.array([t0 + vehicle_altitude(scn, v.id) / float(sim_v.get(v.id, {}).get("climb_rate", 3.0))
                           for v in scn.vehicles])
    base = problem_from_scenario(scn)
    clair_problem = with_tracks(dataclasses.replace(base, start_time=start_time), tracks, before="hold")
    clair = solve_exact(clair_problem)
    # a bound: no climb at all (the mock flies horizontally at full speed while climbing, which the loop
    # gets whenever a re-plan during the climb skips the rest of the vertical takeoff)
    bound = solve_exact(dataclasses.replace(clair_problem, start_time=np.full(base.k, t0))).value
    # the initial plan's orders, flown with perfect knowledge of the tracks (no re-plan needed to re-time)
    first_plan = next(e for e in events if e["event"] == "plan")
    index = {tid: j for j, tid in enumerate(clair_problem.target_ids)}
    by_v = {r["vehicle"]: [index[x["target"]] for x in r["visits"]] for r in first_plan["routes"]}
    initial_orders_true = orders_value(clair_problem, [by_v.get(v, []) for v in clair_problem.vehicle_ids])
    # when each vehicle really left its pad (first whole-second fix more than 1 m from its start)
    depart = {}
    for e in events:
        if e["event"] == "vehicle" and e["vehicle"] not in depart:
            v = scn.vehicle(e["vehicle"])
            if abs(e["east"] - v.start[0]) + abs(e["north"] - v.start[1]) > 1.0:
                depart[e["vehicle"]] = e["t"]
    caught = sum(1 for t in summary["targets"] if t["caught_by"])
    return {"seed": seed, "k": k, "n": n, "maneuvering": sum(1 for t in scn.targets
                                                             if (scn.sim or {})["targets"][t.id].get("legs")),
            "planned": summary["makespan_planned"], "realised": summary["makespan_realised"],
            "clairvoyant": clair.value, "bound": bound, "clair_status": clair.status, "initial_orders_true": initial_orders_true,
            "replans": len(summary["replans"]) - 1, "caught": caught, "t0": t0,
            "start_times": start_time.tolist(), "depart": depart, "wall": wall,
            "realised_orders": _orders_from_summary(summary), "clair_orders": clair.orders}


def _orders_from_summary(summary: dict) -> dict[str, list[str]]:
    out: dict[str, list[tuple[float, str]]] = {}
    for t in summary["targets"]:
        if t["caught_by"]:
            out.setdefault(t["caught_by"], []).append((t["time"], t["id"]))
    return {v: [tid for _, tid in sorted(xs)] for v, xs in sorted(out.items())}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--no-write", action="store_true")
    args = ap.parse_args()
    rows = []
    for seed, k, n in CASES:
        r = run_case(seed, k, n)
        rows.append(r)
        print(f"seed {seed}: K={k} n={n} realised {r['realised']} clairvoyant {r['clairvoyant']:.2f} "
              f"planned {r['planned']:.2f} re-plans {r['replans']} caught {r['caught']}/{n} ({r['wall']:.1f} s wall); "
              f"depart {r['depart']} vs {['%.1f' % x for x in r['start_times']]}", file=sys.stderr)
    ratios = [r["realised"] / r["clairvoyant"] for r in rows if r["realised"]]

    def fmt(x):
        return "-" if x is None else f"{x:.1f}"

    table = ["| seed | vehicles | targets (maneuvering) | re-plans | caught | initial plan predicted (s) | "
             "initial orders on true tracks (s) | realised (s) | clairvoyant optimum (s) | realised / clairvoyant | "
             "clairvoyant without climb (s) | realised / that |",
             "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        ratio = "-" if not r["realised"] else f"{r['realised'] / r['clairvoyant']:.3f}"
        table.append(f"| {r['seed']} | {r['k']} | {r['n']} ({r['maneuvering']}) | {r['replans']} | "
                     f"{r['caught']}/{r['n']} | {fmt(r['planned'])} | {fmt(r['initial_orders_true'])} | "
                     f"{fmt(r['realised'])} | {r['clairvoyant']:.1f} | {ratio} | {r['bound']:.1f} | "
                     f"{'-' if not r['realised'] else '%.3f' % (r['realised'] / r['bound'])} |")
    depart_err = [r["depart"][v.id] - st for r in rows
                  for v, st in zip(make_scenario(r["seed"], r["k"], r["n"], window=WINDOW,
                                                 altitude_step=ALTITUDE_STEP).vehicles, r["start_times"])
                  if v.id in r["depart"]]
    body = "\n".join([
        machine_line(),
        "",
        "Command: `.venv/bin/python bench/bench_clairvoyant.py`",
        "",
        "Scenarios from `bench_replan.make_scenario(seed, vehicles, targets, window=(3, 40), altitude_step=5)`: "
        "vehicles at 12 m/s near the origin (mission altitude 30 m + 5 m per vehicle index), targets 150-300 m "
        "out at 1.5-3 m/s, about 3 in 4 with scripted `legs` (turns, stops, speed-ups to 4.5 m/s) between 3 s "
        "and 40 s; reports at 2 Hz with 1 m noise; supervisor budget 1 s, drift threshold 8 m, capture radius 3 m. "
        "Realised = `makespan_realised` of `run_with_mocks` (last vehicle back within 3 m of home). "
        "Clairvoyant = `solve_exact` (certified optimum) with every target on its true track "
        "(`mtsp_mav.core.piecewise.with_tracks`, points from `fleet.target_position` at t = 0, each leg breakpoint "
        f"and t = {HORIZON_S:g} s: exact for legs). Fair start: the supervisor plans at t0 (first tick after "
        "warm-up) and each vehicle then climbs vertically to its mission altitude at the mock's 3 m/s before "
        "flying, so clairvoyant vehicle i leaves its pad at t0 + altitude_i / 3 "
        f"(measured departures from the journal, whole-second fixes, lag that by {min(depart_err):.1f} to "
        f"{max(depart_err):.1f} s). "
        "\"Initial orders on true tracks\" = the initial plan's visiting orders timed exactly on the true tracks "
        "(what the first plan is worth if only its timing, not its orders, is corrected).",
        "",
        *table,
        "",
        f"Realised / clairvoyant: median {np.median(ratios):.3f}, worst {max(ratios):.3f}, best {min(ratios):.3f} "
        f"over {len(ratios)} scenarios. Against the no-climb bound: median "
        f"{np.median([r['realised'] / r['bound'] for r in rows if r['realised']]):.3f}.",
        "",
        "Both sides fly the same way: a vertical takeoff to the mission altitude, then horizontal legs "
        "(a vehicle re-planned while still climbing keeps its takeoff item). Ratios a few tenths of a "
        "per cent below 1 come from how 'home' is counted in the loop: the first 0.2 s step at which "
        "the vehicle is within 3 m of home, up to 0.25 s before it is there. The no-climb column bounds "
        "what any plan can do on these mocks.",
    ])
    print(body)
    if not args.no_write:
        replace_section("Closed loop vs clairvoyant", body)


if __name__ == "__main__":
    main()
