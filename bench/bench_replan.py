"""Re-plan latency of the closed loop: from the trigger to every changed mission acknowledged.

    .venv/bin/python bench/bench_replan.py [--seeds 0 1 2 3 4] [--no-write]

Each seed makes one scenario (4 mock vehicles, 10 targets 150-300 m out, most of them with
scripted `legs` maneuvers between t = 2 s and 14 s, while every target is still uncaught, so
the re-plans see all 10 targets) and runs the supervisor on it with `run_with_mocks` (stepped
clock, seeded noise). A Supervisor subclass times, in wall seconds, every `_replan` (the whole
step: present scenario, planning, choice, mission translation, `upload_all` until every changed
vehicle has sent its MISSION_ACK, and set-current until its COMMAND_ACK), and inside it
`_solve` (planning) and `_point_at_first_item` (set-current, plus mode AUTO if needed); upload
is timed by wrapping the supervisor module's `upload_all`. The MISSION_CURRENT confirmation
comes on later ticks and is not part of `_replan`. The initial plan is reported apart.
Results go to bench/RESULTS.md under "Re-plan latency".
"""
from __future__ import annotations

import argparse
import asyncio
import math
import random
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
sys.path.insert(0, str(Path(__file__).resolve().parent))

import mtsp_mav.app.runner as runner  # noqa: E402
import mtsp_mav.app.supervisor as supervisor  # noqa: E402
from mtsp_mav.app.runner import RunOptions, run_with_mocks  # noqa: E402
from mtsp_mav.core.scenario import Scenario, scenario_from_dict  # noqa: E402

from results import machine_line, replace_section  # noqa: E402

N_VEHICLES, N_TARGETS = 4, 10


def make_scenario(seed: int, n_vehicles: int = N_VEHICLES, n_targets: int = N_TARGETS, *,
                  window: tuple[float, float] = (2.0, 14.0), name: str = "bench-replan",
                  altitude_step: float = 0.0) -> Scenario:
    """Vehicles near the origin, targets 150-300 m out; about 3 in 4 maneuver (legs) within `window` s
    (default: early, while every target is still uncaught)."""
    rng = random.Random(seed)
    lo, hi = window
    vehicles = [{"id": f"uav{i + 1}", "sysid": i + 1, "speed": 12.0, "start": [10.0 * i - 15.0, 0.0], "altitude": 30,
                 "autopilot": "ardupilot" if i % 2 == 0 else "px4"} for i in range(n_vehicles)]
    targets, sim_targets = [], {}
    for j in range(n_targets):
        r, a = rng.uniform(150, 300), rng.uniform(0, 2 * math.pi)
        spd, h = rng.uniform(1.5, 3.0), rng.uniform(0, 2 * math.pi)
        vel = [round(spd * math.cos(h), 3), round(spd * math.sin(h), 3)]
        tid = f"T{j + 1}"
        targets.append({"id": tid, "sysid": 101 + j, "position": [round(r * math.cos(a), 1), round(r * math.sin(a), 1)],
                        "velocity": vel})
        cfg = {"rate_hz": 2, "noise_m": 1.0}
        if rng.random() < 0.75:
            legs = [{"t": 0, "velocity": vel}]
            t = 0.0
            for _ in range(rng.choice([1, 1, 2])):
                t = round(rng.uniform(max(lo, t + 2.0), hi), 1) if t < hi - 2.0 else t + 2.0
                kind = rng.choice(["turn", "stop", "speed-up"])
                ve, vn = legs[-1]["velocity"]
                if kind == "turn":
                    turn = rng.choice([-1, 1]) * rng.uniform(math.pi / 3, 2 * math.pi / 3)
                    c, s = math.cos(turn), math.sin(turn)
                    new = [ve * c - vn * s, ve * s + vn * c]
                elif kind == "stop":
                    new = [0.0, 0.0]
                else:
                    f = 4.5 / max(1e-9, math.hypot(ve, vn))
                    new = [ve * f, vn * f]
                legs.append({"t": t, "velocity": [round(new[0], 3), round(new[1], 3)]})
            cfg["legs"] = legs
        sim_targets[tid] = cfg
    return scenario_from_dict({
        "name": f"{name}-{seed}", "objective": "makespan",
        "origin": {"lat": 47.397742, "lon": 8.545594, "alt": 488.0},
        "vehicles": vehicles, "targets": targets,
        "mission": {"capture_radius": 3.0, "acceptance_radius": 1.0, "finish": "rtl", "altitude_step": altitude_step},
        "supervisor": {"replan_budget": 1.0, "drift_threshold": 8.0, "target_timeout": 15.0, "climb_rate": 3.0},
        "sim": {"seed": seed, "vehicles": {v["id"]: {"max_speed": 15, "climb_rate": 3.0} for v in vehicles},
                "targets": sim_targets},
    })


RECORDS: list[dict] = []
_CURRENT: list[dict] = []   # the record of the re-plan in progress (at most one)


class TimedSupervisor(supervisor.Supervisor):
    async def _replan(self, reasons):
        rec = {"scenario": self.scenario.name, "t": self.t, "reasons": [r.text for r in reasons],
               "targets": len(self._remaining_targets()), "vehicles": len(self._vehicles_now()),
               "solve": 0.0, "upload": 0.0, "set_current": 0.0, "changed": 0}
        _CURRENT.append(rec)
        t0 = time.perf_counter()
        try:
            await super()._replan(reasons)
        finally:
            rec["total"] = time.perf_counter() - t0
            _CURRENT.pop()
            RECORDS.append(rec)

    async def _solve(self, *args, **kw):
        t0 = time.perf_counter()
        try:
            return await super()._solve(*args, **kw)
        finally:
            if _CURRENT:
                _CURRENT[-1]["solve"] += time.perf_counter() - t0

    async def _point_at_first_item(self, *args, **kw):
        t0 = time.perf_counter()
        try:
            await super()._point_at_first_item(*args, **kw)
        finally:
            if _CURRENT:
                _CURRENT[-1]["set_current"] += time.perf_counter() - t0


_upload_all = supervisor.upload_all


async def timed_upload_all(gs, missions, **kw):
    t0 = time.perf_counter()
    try:
        return await _upload_all(gs, missions, **kw)
    finally:
        if _CURRENT:
            _CURRENT[-1]["upload"] += time.perf_counter() - t0
            _CURRENT[-1]["changed"] += len(missions)


def run(seed: int) -> dict:
    scn = make_scenario(seed)
    with tempfile.TemporaryDirectory() as tmp:
        opts = RunOptions(mode="demo", journal_path=Path(tmp) / "journal.jsonl", seed=seed, quiet=True)
        return asyncio.run(run_with_mocks(scn, opts))


def pct(xs: list[float], q: float) -> float:
    xs = sorted(xs)
    return xs[min(len(xs) - 1, max(0, math.ceil(q * len(xs)) - 1))]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    ap.add_argument("--no-write", action="store_true")
    args = ap.parse_args()
    runner.Supervisor = TimedSupervisor          # the runner builds the supervisor by this name
    supervisor.upload_all = timed_upload_all     # _act calls the module's upload_all
    summaries = {}
    for seed in args.seeds:
        t0 = time.perf_counter()
        s = run(seed)
        summaries[seed] = s
        caught = sum(1 for t in s["targets"] if t["caught_by"])
        print(f"seed {seed}: {len(s['replans']) - 1} re-plans, {caught}/{N_TARGETS} caught, makespan planned "
              f"{s['makespan_planned']:.1f} s realised {s['makespan_realised']} ({time.perf_counter() - t0:.1f} s wall)",
              file=sys.stderr)

    initial = [r for r in RECORDS if r["reasons"] == ["initial plan"]]
    replans = [r for r in RECORDS if r["reasons"] != ["initial plan"]]
    full = [r for r in replans if r["targets"] == N_TARGETS and r["vehicles"] == N_VEHICLES]
    acting = [r for r in full if r["changed"]]

    def row(name: str, rs: list[dict]) -> str:
        if not rs:
            return f"| {name} | 0 | | | | | | |"
        tot = [r["total"] for r in rs]
        return (f"| {name} | {len(rs)} | {statistics.median(tot) * 1e3:.0f} | {pct(tot, 0.9) * 1e3:.0f} | "
                f"{max(tot) * 1e3:.0f} | {statistics.median([r['solve'] for r in rs]) * 1e3:.0f} | "
                f"{statistics.median([r['upload'] for r in rs]) * 1e3:.0f} | "
                f"{statistics.median([r['set_current'] for r in rs]) * 1e3:.0f} |")

    share = {}
    for key in ("solve", "upload", "set_current"):
        share[key] = sum(r[key] for r in full) / max(1e-12, sum(r["total"] for r in full))
    other = 1.0 - sum(share.values())
    lines = [
        machine_line(),
        "",
        f"Command: `.venv/bin/python bench/bench_replan.py --seeds {' '.join(map(str, args.seeds))}`",
        "",
        f"{len(args.seeds)} scenarios (one per seed): {N_VEHICLES} mock vehicles (ArduPilot and PX4 alternating, "
        f"12 m/s, 30 m up), {N_TARGETS} targets 150-300 m out at 1.5-3 m/s, about 3 in 4 with scripted `legs` "
        "maneuvers (turns, stops, speed-ups) between 2 s and 14 s, reports at 2 Hz with 1 m noise; "
        "supervisor on the stepped clock (`run_with_mocks`), exact planner (auto, n <= 12), budget 1 s. "
        "Wall time of `Supervisor._replan` (trigger to every changed mission's MISSION_ACK and each "
        "set-current's COMMAND_ACK); planning = `_solve`, upload = `upload_all`, set-current = "
        "`_point_at_first_item`. Times in ms.",
        "",
        "| re-plans | count | median | p90 | worst | median planning | median upload | median set-current |",
        "|---|---:|---:|---:|---:|---:|---:|---:|",
        row(f"{N_TARGETS} targets left, {N_VEHICLES} vehicles", full),
        row("  of which uploaded >= 1 mission", acting),
        row("all re-plans (any number left)", replans),
        row("initial plan (4 uploads, no set-current)", initial),
        "",
        f"Share of the {len(full)} re-plans' wall time with {N_TARGETS} targets left: planning "
        f"{share['solve']:.0%}, upload {share['upload']:.0%}, set-current {share['set_current']:.0%}, "
        f"other (present scenario, keep-or-switch, mission translation, journal) {other:.0%}. "
        f"Missions uploaded per re-plan: median {statistics.median([r['changed'] for r in full]) if full else 0:g} "
        f"of {N_VEHICLES}. Loopback UDP without loss; the MISSION_CURRENT "
        "confirmation that follows on later ticks is not included.",
        "",
        "Per run: " + "; ".join(
            f"seed {sd}: {len(s['replans']) - 1} re-plans, makespan planned {s['makespan_planned']:.1f} s, "
            f"realised {s['makespan_realised'] if s['makespan_realised'] is None else round(s['makespan_realised'], 1)} s"
            for sd, s in summaries.items()) + ".",
    ]
    body = "\n".join(lines)
    print(body)
    if not args.no_write:
        replace_section("Re-plan latency", body)


if __name__ == "__main__":
    main()
