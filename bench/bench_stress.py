"""Seeded stress test of the closed loop (issue 13): does it leave a target behind, and how far from
the clairvoyant optimum does it end?

    .venv/bin/python bench/bench_stress.py [--quick] [--scenarios N] [--first-seed S] [--jobs J]
                                           [--noise-m M] [--draws R] [--settings S] [--no-write]

Scenarios (`make_scenario(seed)`): K = 2-5 vehicles at 10 m/s starting 10 m apart at the centre
of a 400 m square, n = 4-12 targets placed uniformly in it (at least 40 m from the centre) at
1-4 m/s, each making 1-3 unannounced manoeuvres (a turn of 60-150 degrees, a stop, or a new
speed of 1-4 m/s) at random times in the first 40 s. Each scenario is flown four ways, all with
`run_with_mocks` (stepped clock, seeded):

- `legs`: the mock targets fly the manoeuvres as `sim.targets.*.legs` and report over MAVLink
  at 2 Hz with 1 m noise (as `mtsp-mav demo --scenario`);
- `csv`: the same true tracks sampled at 2 Hz with 1 m Gaussian noise per axis, written as a
  CSV and read back with `read_tracks` (as `mtsp-mav replay`);

each with the project's defaults (no `mission:` / `supervisor:` sections) and with tuned
settings (the demo's: capture radius 3 m, drift threshold 8 m, altitude step 5 m).

The clairvoyant reference is the exact subset DP (`solve_exact`) on the true tracks: the legs
integrated here (`true_track`, not by the mocks) and given to `piecewise.with_tracks`, so its
catch times are exact meetings on the real motion; the vehicles start from their pads at
t0 + altitude / climb rate (t0 = the loop's first plan, climb 3 m/s as the mock's default), as in
bench_clairvoyant.py. Its optimality is certified by the DP itself (`status: optimal`); its
value is cross-checked by `retime_independently`, which re-times the clairvoyant routes with
this file's own closed-form leg-by-leg catch (no project code). Realised = the summary's
`makespan_realised` (last vehicle within 3 m of home) over runs that caught every target.
Beside it, each run's *informed reactive* planner (bench_online_floor.py, same start times): the
exact plan re-made at every manoeuvre knowing every target's true present state but not its
future, which is what not foreseeing the turns costs by itself.

`--jobs J` flies the runs in J processes (each run is on its own stepped clock, so the results are
the same as one process's); `--noise-m M` reports the targets with M m of noise per axis instead of
1 m, both as mocks and in the CSV (0: the true positions, what the loop loses to noise). A run at
another noise, or on seeds other than 0-35 (`--first-seed`, `--scenarios`, `--quick`: cases the
loop was not tuned on), writes its own section of RESULTS.md beside the benchmark's.

`--draws R` flies every run R times with different noise (the mock targets' and links' seeds and
the CSV's noise: seed + 1000 r for draw r; draw 0 is the benchmark's own run) and reports how far
one run's ratio moves with the noise alone: the tracks, settings and start are the same in every
draw. `--settings default` or `tuned` flies only those.

Every claimed catch is also scored against the truth: the mock vehicles' true positions, sampled
at every tick of the stepped clock, against the targets' true tracks. A *false catch* is a claim
whose true closest approach (within 1.5 s of the claim, swept linearly between samples) exceeds
the capture radius (by more than 5 cm, the sampling's own error); a *late claim* is a target that
some vehicle truly came within the capture radius of more than 3 s before the loop claimed it (a
real pass the loop did not count). Each claim also says how likely its pass was within the radius
on its evidence (at least `mission.confirm_probability`, 0.8 unless `--confirm-probability`
sets another); the false catches those probabilities expect are the sum of 1 - p over the claims,
beside the false catches counted. The *confirmation wait* is the
mission time from a catch's pass to the end of the pursuit that made it (what the vehicle still
spends on its target after the pass): its median over the catches, and its total per run.
"""
from __future__ import annotations

import argparse
import asyncio
import dataclasses
import math
import random
import statistics
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from mtsp_mav.core.mission import vehicle_altitude  # noqa: E402
from mtsp_mav.core.piecewise import with_tracks  # noqa: E402
from mtsp_mav.core.planners.exact import solve_exact  # noqa: E402
from mtsp_mav.core.problem import problem_from_scenario  # noqa: E402
from mtsp_mav.app.runner import RunOptions, run_with_mocks  # noqa: E402
from mtsp_mav.core.scenario import Scenario, scenario_from_dict  # noqa: E402
from mtsp_mav.adapters.track_files import read_tracks  # noqa: E402

from journal_figures import confirmation_waits  # noqa: E402
from results import machine_line, replace_section  # noqa: E402

SPEED, HALF, WINDOW_S, RATE_HZ, NOISE_M, CLIMB = 10.0, 200.0, 40.0, 2.0, 1.0, 3.0
TUNED = {"mission": {"capture_radius": 3.0, "altitude_step": 5.0}, "supervisor": {"drift_threshold": 8.0}}
HORIZON_S = 1.0e4
RECORD_S = 240.0   # the CSV recordings last this long (the 120 s before 2026-12-17 ran out under seed 19 default csv)


def make_scenario(seed: int, tuned: bool = False, noise_m: float = NOISE_M,
                  confirm_probability: float | None = None) -> Scenario:
    """The seed's scenario under the default or tuned settings (`confirm_probability`: the catch
    rule's `mission.confirm_probability` instead of its default)."""
    rng = random.Random(seed)
    k, n = rng.randint(2, 5), rng.randint(4, 12)
    vehicles = [{"id": f"uav{i + 1}", "sysid": i + 1, "speed": SPEED, "start": [10.0 * i - 5.0 * (k - 1), 0.0],
                 "autopilot": "ardupilot" if i % 2 == 0 else "px4"} for i in range(k)]
    targets, sim_targets = [], {}
    for j in range(n):
        while True:
            p = [round(rng.uniform(-HALF, HALF), 1), round(rng.uniform(-HALF, HALF), 1)]
            if math.hypot(*p) >= 40.0:
                break
        spd, h = rng.uniform(1.0, 4.0), rng.uniform(0, 2 * math.pi)
        vel = [round(spd * math.cos(h), 3), round(spd * math.sin(h), 3)]
        legs = [{"t": 0, "velocity": vel}]
        times = sorted(round(rng.uniform(2.0, WINDOW_S), 1) for _ in range(rng.randint(1, 3)))
        for t in times:
            ve, vn = legs[-1]["velocity"]
            kind = rng.choice(["turn", "stop", "speed"])
            if kind == "turn" or (kind == "speed" and ve == vn == 0.0):
                turn = rng.choice([-1, 1]) * rng.uniform(math.pi / 3, 5 * math.pi / 6)
                if ve == vn == 0.0:
                    ve, vn = spd, 0.0
                c, s = math.cos(turn), math.sin(turn)
                new = [ve * c - vn * s, ve * s + vn * c]
            elif kind == "stop":
                new = [0.0, 0.0]
            else:
                f = rng.uniform(1.0, 4.0) / math.hypot(ve, vn)
                new = [ve * f, vn * f]
            if t > legs[-1]["t"]:
                legs.append({"t": t, "velocity": [round(new[0], 3), round(new[1], 3)]})
        tid = f"T{j + 1}"
        targets.append({"id": tid, "sysid": 101 + j, "position": p, "velocity": vel})
        sim_targets[tid] = {"rate_hz": RATE_HZ, "noise_m": noise_m, "legs": legs}
    doc = {"name": f"stress-{seed}", "objective": "makespan",
           "origin": {"lat": 47.397742, "lon": 8.545594, "alt": 488.0},
           "vehicles": vehicles, "targets": targets,
           "sim": {"seed": seed, "vehicles": {v["id"]: {"climb_rate": CLIMB} for v in vehicles},
                   "targets": sim_targets}}
    if tuned:
        doc.update(TUNED)
    if confirm_probability is not None:
        doc["mission"] = {**doc.get("mission", {}), "confirm_probability": confirm_probability}
    return scenario_from_dict(doc)


def true_track(scn: Scenario, tid: str) -> list[tuple[float, float, float]]:
    """(t, east, north) at t = 0, every leg's start and HORIZON_S: exact for legs (integrated here)."""
    start = next(t for t in scn.targets if t.id == tid)
    legs = scn.sim["targets"][tid]["legs"]
    pts, (e, n), t_prev, vel = [(0.0, *start.position)], start.position, 0.0, tuple(legs[0]["velocity"])
    for leg in legs[1:] + [{"t": HORIZON_S, "velocity": (0.0, 0.0)}]:
        t = float(leg["t"])
        e, n = e + vel[0] * (t - t_prev), n + vel[1] * (t - t_prev)
        pts.append((t, e, n))
        t_prev, vel = t, tuple(leg["velocity"])
    return pts


def _at(track, t: float) -> tuple[float, float]:
    for (t0, e0, n0), (t1, e1, n1) in zip(track, track[1:]):
        if t <= t1:
            f = 0.0 if t1 == t0 else (max(t, t0) - t0) / (t1 - t0)
            return e0 + f * (e1 - e0), n0 + f * (n1 - n0)
    return track[-1][1:]


def catch_on_track(p: tuple[float, float], t_from: float, s: float, track) -> float:
    """Earliest t >= t_from with |track(t) - p| = s (t - t_from): leg by leg, closed form."""
    for (t0, e0, n0), (t1, e1, n1) in zip(track, track[1:]):
        if t1 < t_from:
            continue
        a = max(t0, t_from)
        ve, vn = (e1 - e0) / (t1 - t0), (n1 - n0) / (t1 - t0)
        qe, qn = _at(track, a)
        dx, dy, r0 = qe - p[0], qn - p[1], s * (a - t_from)
        # |d + v tau| = r0 + s tau, tau in [0, t1 - a]
        A, B, C = ve * ve + vn * vn - s * s, 2 * (dx * ve + dy * vn) - 2 * r0 * s, dx * dx + dy * dy - r0 * r0
        if C <= 0:
            return a
        disc = B * B - 4 * A * C
        if disc >= 0:
            roots = sorted(r for r in ((-B - math.sqrt(disc)) / (2 * A), (-B + math.sqrt(disc)) / (2 * A)) if r >= 0)
            if roots and roots[0] <= t1 - a + 1e-9:
                return a + roots[0]
    raise ValueError("no catch within the horizon")


def retime_independently(scn: Scenario, start_times, orders: dict[str, list[str]], tracks) -> float:
    """Makespan of the given orders with this file's own catch (no project timing code)."""
    worst = 0.0
    for v, t in zip(scn.vehicles, start_times):
        here = tuple(v.start)
        for tid in orders.get(v.id, []):
            t = catch_on_track(here, t, v.speed_mps, tracks[tid])
            here = _at(tracks[tid], t)
        worst = max(worst, t + math.dist(here, v.home_point) / v.speed_mps)
    return worst


def write_csv(scn: Scenario, tracks, path: Path, seed: int, noise_m: float = NOISE_M) -> None:
    rng = np.random.default_rng(seed)
    rows = ["time,target,east,north"]
    for k in range(int(RECORD_S * RATE_HZ) + 1):
        t = k / RATE_HZ
        for tid, tr in tracks.items():
            e, n = _at(tr, t)
            rows.append(f"{t:.2f},{tid},{e + rng.normal(0, noise_m):.3f},{n + rng.normal(0, noise_m):.3f}")
    path.write_text("\n".join(rows) + "\n")


def _segment_gap(a0, a1, b0, b1) -> float:
    """Least distance between two points moving linearly a0->a1 and b0->b1 over the same interval."""
    de, dn = a0[0] - b0[0], a0[1] - b0[1]
    ve, vn = (a1[0] - a0[0]) - (b1[0] - b0[0]), (a1[1] - a0[1]) - (b1[1] - b0[1])
    vv = ve * ve + vn * vn
    u = 0.0 if vv == 0 else min(1.0, max(0.0, -(de * ve + dn * vn) / vv))
    return math.hypot(de + u * ve, dn + u * vn)


def true_approach(samples, track, t_from: float, t_to: float) -> float:
    """How close a vehicle (true samples (t, e, n)) came to a target's true track in [t_from, t_to]."""
    rows = [s for s in samples if t_from <= s[0] <= t_to]
    best = min((math.dist(s[1:], _at(track, s[0])) for s in rows), default=math.inf)
    for (t0, *p0), (t1, *p1) in zip(rows, rows[1:]):
        best = min(best, _segment_gap(p0, p1, _at(track, t0), _at(track, t1)))
    return best


def first_true_pass(samples_by_vehicle, track, radius: float) -> float | None:
    """The first sample time at which any vehicle was truly within `radius` of the target."""
    hits = [t0 for rows in samples_by_vehicle.values() for (t0, *p0), (t1, *p1) in zip(rows, rows[1:])
            if _segment_gap(p0, p1, _at(track, t0), _at(track, t1)) <= radius]
    return min(hits, default=None)


def score_catches(records, samples, tracks, radius: float) -> dict:
    """False catches and late claims (module docstring), from the journal's catch records, and the false
    catches the claims themselves expect: the sum over claims of 1 - the probability each gave its pass
    (what a catch test whose probabilities are right makes on average)."""
    catches = [r for r in records if r["event"] == "catch"]
    approaches = [true_approach(samples[r["vehicle"]], tracks[r["target"]], r["t"] - 1.5, r["t"] + 1.5)
                  for r in catches]
    late = 0
    for r in catches:
        first = first_true_pass(samples, tracks[r["target"]], radius)
        late += first is not None and r["t"] - first > 3.0
    return {"false_catches": sum(a > radius + 0.05 for a in approaches), "late_claims": late,
            "worst_approach": max(approaches, default=0.0),
            "expected_false": sum(1.0 - r.get("probability", 1.0) for r in catches)}


def reassignments(records) -> int:
    """Targets handed from one vehicle to another between consecutive adopted plans (the journal's `plan`
    records): how often the loop changed its mind about who catches what, the churn hysteresis is for."""
    moved, before = 0, None
    for r in records:
        if r["event"] != "plan":
            continue
        now = {v["target"]: route["vehicle"] for route in r["routes"] for v in route["visits"]}
        if before is not None:
            moved += sum(1 for tid, vid in now.items() if tid in before and before[tid] != vid)
        before = now
    return moved


def run_one(seed: int, tuned: bool, source: str, noise_m: float = NOISE_M, scn: Scenario | None = None,
            draw: int = 0, confirm_probability: float | None = None) -> dict:
    """One stress run (`scn`: fly this scenario instead of the seed's own; the seed still seeds the run;
    `draw` r > 0: the same run with other noise, seeded seed + 1000 r)."""
    import json
    scn = scn or make_scenario(seed, tuned, noise_m, confirm_probability)
    noise_seed = seed + 1000 * draw
    tracks = {t.id: true_track(scn, t.id) for t in scn.targets}
    samples: dict[str, list[tuple[float, float, float]]] = {v.id: [] for v in scn.vehicles}
    fleet_box = []

    def sample(_sup) -> None:
        if fleet_box:
            for vid in samples:
                snap = fleet_box[0].vehicle(vid)
                samples[vid].append((snap.t, snap.position[0], snap.position[1]))
    with tempfile.TemporaryDirectory() as tmp:
        opts = RunOptions(mode="demo" if source == "legs" else "replay", journal_path=Path(tmp) / "j.jsonl",
                          seed=noise_seed, quiet=True, on_tick=sample)
        if source == "csv":
            csv = Path(tmp) / "tracks.csv"
            write_csv(scn, tracks, csv, noise_seed, noise_m)
            opts = dataclasses.replace(opts, recorded=read_tracks(csv, scn, allow_new=True))
        wall = time.perf_counter()
        summary = asyncio.run(run_with_mocks(scn, opts, prepare=fleet_box.append))
        wall = time.perf_counter() - wall
        records = [json.loads(line) for line in opts.journal_path.read_text().splitlines()]
    truth = score_catches(records, samples, tracks, scn.mission.capture_radius_m)
    t0 = summary["replans"][0]["t"]
    starts = np.array([t0 + vehicle_altitude(scn, v.id) / CLIMB for v in scn.vehicles])
    base = problem_from_scenario(scn)
    clair = solve_exact(with_tracks(dataclasses.replace(base, start_time=starts), tracks, before="hold"))
    check = retime_independently(scn, starts, clair.orders, tracks)
    assert abs(check - clair.value) < 1e-3 * clair.value, (seed, check, clair.value)
    from bench_online_floor import informed_reactive   # (that bench builds on this one's scenarios)
    reactive, _ = informed_reactive(dataclasses.replace(base, start_time=starts), tracks, starts)
    caught = sum(1 for t in summary["targets"] if t["caught_by"])
    return {"seed": seed, "tuned": tuned, "source": source, "draw": draw, "k": len(scn.vehicles), "n": len(scn.targets),
            "caught": caught, "realised": summary["makespan_realised"], "clairvoyant": clair.value, "reactive": reactive,
            "clair_status": clair.status, "replans": len(summary["replans"]) - 1, "wall": wall,
            "reassigned": reassignments(records), "waits": confirmation_waits(records),
            "by_report": sum(1 for t in summary["targets"] if t.get("evidence") == "report"),
            "unusable": [v["id"] for v in summary["vehicles"] if v.get("unusable")], **truth}


def _complete(rows: list[dict]) -> list[dict]:
    """The runs that caught every target and came home (the ones a ratio is measured on)."""
    return [r for r in rows if r["caught"] == r["n"] and r["realised"]]


def _stats(rows: list[dict]) -> str:
    total = sum(r["n"] for r in rows)
    caught = sum(r["caught"] for r in rows)
    full = _complete(rows)
    ratios = [r["realised"] / r["clairvoyant"] for r in full]
    ratio = f"median {statistics.median(ratios):.3f}, worst {max(ratios):.3f}" if ratios else "-"
    floor = sorted(r["reactive"] / r["clairvoyant"] for r in rows)
    ratio += f" (informed reactive planner: median {statistics.median(floor):.3f}, worst {floor[-1]:.3f})"
    return (f"{caught}/{total} targets caught ({100.0 * caught / total:.1f} %), {len(full)}/{len(rows)} runs "
            f"complete; realised/clairvoyant {ratio}; re-plans median {statistics.median(r['replans'] for r in rows):.0f}; "
            f"targets reassigned {sum(r['reassigned'] for r in rows)}; {_waits(rows)}; "
            f"false catches {sum(r['false_catches'] for r in rows)} ({sum(r['expected_false'] for r in rows):.1f} "
            f"expected by the claims' own probabilities; worst true approach "
            f"{max(r['worst_approach'] for r in rows):.2f} m), late claims {sum(r['late_claims'] for r in rows)}; "
            f"above 1.10: {sum(1 for x in ratios if x > 1.10)}")


def _waits(rows: list[dict]) -> str:
    """The confirmation wait (`journal_figures.confirmation_waits`) over the runs' catches."""
    waits = [w for r in rows for w in r["waits"]]
    if not waits:
        return "no pursuit ended in a catch"
    return (f"pass to pursuit's end median {statistics.median(waits):.2f} s, "
            f"{sum(waits) / len(rows):.1f} s a run")


def _run_spec(spec: tuple[int, bool, str, float, int, float | None]) -> dict:
    seed, tuned, source, noise_m, draw, confirm_probability = spec
    return run_one(seed, tuned, source, noise_m, draw=draw, confirm_probability=confirm_probability)


def _run_name(r: dict) -> str:
    """A run as the output names it: seed, settings and target source ("seed 6 default csv")."""
    return (f"seed {r['seed']} {'tuned' if r['tuned'] else 'default'} {r['source']}"
            + (f" draw {r['draw']}" if r.get("draw") else ""))


def _line(r: dict) -> str:
    ratio = "-" if not r["realised"] else f"{r['realised'] / r['clairvoyant']:.3f}"
    return (f"{_run_name(r)}: K={r['k']} n={r['n']} caught "
            f"{r['caught']}/{r['n']} realised {r['realised']} clairvoyant {r['clairvoyant']:.1f} "
            f"reactive {r['reactive']:.1f} "
            f"ratio {ratio} re-plans {r['replans']} reassigned {r['reassigned']} unusable {r['unusable']} false {r['false_catches']} "
            f"(worst {r['worst_approach']:.2f} m) late {r['late_claims']} ({r['wall']:.1f} s)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="12 scenarios instead of 36")
    ap.add_argument("--scenarios", type=int, default=None)
    ap.add_argument("--first-seed", type=int, default=0)
    ap.add_argument("--jobs", type=int, default=1, help="runs in parallel processes (stepped clocks: same results)")
    ap.add_argument("--noise-m", type=float, default=NOISE_M,
                    help=f"report noise per axis, m (default {NOISE_M:g}; others write their own section)")
    ap.add_argument("--draws", type=int, default=1, help="noise draws per run (draw 0 is the benchmark's own)")
    ap.add_argument("--settings", choices=("both", "default", "tuned"), default="both")
    ap.add_argument("--confirm-probability", type=float, default=None,
                    help="mission.confirm_probability for every run (default: the settings' own; others write their own section)")
    ap.add_argument("--no-write", action="store_true")
    args = ap.parse_args()
    count = args.scenarios or (12 if args.quick else 36)
    settings = {"both": (False, True), "default": (False,), "tuned": (True,)}[args.settings]
    specs = [(seed, tuned, source, args.noise_m, draw, args.confirm_probability) for seed in range(args.first_seed, args.first_seed + count)
             for tuned in settings for source in ("legs", "csv") for draw in range(max(1, args.draws))]
    rows = []
    with ProcessPoolExecutor(max_workers=max(1, args.jobs)) as pool:
        for r in pool.map(_run_spec, specs):
            rows.append(r)
            print(_line(r), file=sys.stderr, flush=True)
    flags = ((" --quick" if args.quick else "") + (f" --scenarios {args.scenarios}" if args.scenarios else "")
             + (f" --first-seed {args.first_seed}" if args.first_seed else "") + (f" --jobs {args.jobs}" if args.jobs > 1 else "")
             + (f" --noise-m {args.noise_m:g}" if args.noise_m != NOISE_M else "")
             + (f" --draws {args.draws}" if args.draws > 1 else "")
             + (f" --settings {args.settings}" if args.settings != "both" else "")
             + (f" --confirm-probability {args.confirm_probability:g}" if args.confirm_probability is not None else ""))
    if args.draws > 1:
        body = "\n".join([machine_line(), "", f"Command: `.venv/bin/python bench/bench_stress.py{flags}` ({count} "
                          f"scenarios, seeds {args.first_seed}-{args.first_seed + count - 1}, report noise "
                          f"{args.noise_m:g} m)", "", _draws_report(rows, args.draws)])
        print(body)
        if not args.no_write:
            replace_section(_section(args.first_seed, count, args.noise_m, args.draws, args.settings,
                                     args.confirm_probability), body)
        return
    lines = [machine_line(), "",
             f"Command: `.venv/bin/python bench/bench_stress.py{flags}` ({count} scenarios, seeds "
             f"{args.first_seed}-{args.first_seed + count - 1}, {2 * len(settings)} runs each, report noise {args.noise_m:g} m)", "",
             "See the docstring of bench/bench_stress.py for the scenarios, the clairvoyant reference "
             "(exact DP on the true tracks, certified optimal, re-timed by the bench's own catch code) and the "
             "informed reactive planner (bench_online_floor.py; section \"Informed reactive planner vs clairvoyant\").", "",
             "| settings | targets | result |", "|---|---|---|"]
    for tuned in settings:
        for source in ("legs", "csv"):
            sel = [r for r in rows if r["tuned"] == tuned and r["source"] == source]
            lines.append(f"| {'tuned' if tuned else 'default'} | {source} | {_stats(sel)} |")
    lines += [""] + [f"All {'tuned' if tuned else 'default'} runs: {_stats([r for r in rows if r['tuned'] == tuned])}."
                     for tuned in settings]
    lines += [f"All runs: {_stats(rows)}; realised/clairvoyant mean {_mean_ratio(rows):.3f}.", "",
              "Runs not complete or worse than 1.10: " + (", ".join(
                  f"{_run_name(r)} ({r['caught']}/{r['n']}, {'-' if not r['realised'] else '%.3f' % (r['realised'] / r['clairvoyant'])}; "
                  f"informed reactive {r['reactive'] / r['clairvoyant']:.3f})"
                  for r in rows if r["caught"] < r["n"] or not r["realised"] or r["realised"] / r["clairvoyant"] > 1.10)
                  or "none") + "."]
    full = _complete(rows)
    if full:
        gaps = [(r["realised"] - r["reactive"]) / r["clairvoyant"] for r in full]
        worst = full[gaps.index(max(gaps))]
        lines += ["", f"Loop above the informed reactive planner (realised - reactive, over clairvoyant): median "
                      f"{statistics.median(gaps):+.3f}, worst {max(gaps):+.3f} ({_run_name(worst)}); runs above 1.10 whose informed "
                      f"reactive planner is within 1.10 too: "
                      f"{sum(1 for r in full if r['realised'] / r['clairvoyant'] > 1.10 and r['reactive'] / r['clairvoyant'] <= 1.10)}."]
    body = "\n".join(lines)
    print(body)
    if not args.no_write:
        replace_section(_section(args.first_seed, count, args.noise_m, args.draws, args.settings,
                                 args.confirm_probability), body)


def _draws_report(rows: list[dict], draws: int) -> str:
    """How far a run's ratio moves with the noise alone: per run (seed, settings, source), its draws."""
    cells: dict[tuple, list[dict]] = {}
    for r in rows:
        cells.setdefault((r["seed"], r["tuned"], r["source"]), []).append(r)
    lines = ["| settings | targets | runs | draws complete | targets caught | draw 0: worst | median of a run's "
             "spread (max - min) | widest spread | worst draw | worst median of a run's draws | runs with every "
             "draw above 1.10 | runs with some draw above 1.10 |", "|---|---|---:|---:|---|---:|---:|---:|---:|---:|---:|---:|"]
    for tuned in sorted({k[1] for k in cells}):
        for source in ("legs", "csv"):
            group = {k: v for k, v in cells.items() if k[1] == tuned and k[2] == source}
            if not group:
                continue
            done = {k: _complete(v) for k, v in group.items()}
            ratios = {k: [r["realised"] / r["clairvoyant"] for r in v] for k, v in done.items()}
            full = {k: x for k, x in ratios.items() if len(x) == draws}
            if not full:
                lines.append(f"| {'tuned' if tuned else 'default'} | {source} | {len(group)} | no run complete in every draw |")
                continue
            spread = {k: max(x) - min(x) for k, x in full.items()}
            widest = max(spread, key=spread.get)
            first = [r["realised"] / r["clairvoyant"] for v in done.values() for r in v if r["draw"] == 0]
            lines.append(
                f"| {'tuned' if tuned else 'default'} | {source} | {len(group)} | "
                f"{sum(len(x) for x in ratios.values())}/{sum(len(v) for v in group.values())} | "
                f"{sum(r['caught'] for v in group.values() for r in v)}/{sum(r['n'] for v in group.values() for r in v)} | "
                f"{max(first):.3f} | {statistics.median(spread.values()):.3f} | {spread[widest]:.3f} (seed {widest[0]}: "
                f"{min(full[widest]):.3f}-{max(full[widest]):.3f}) | {max(max(x) for x in full.values()):.3f} | "
                f"{max(statistics.median(x) for x in full.values()):.3f} | {sum(min(x) > 1.10 for x in full.values())} | "
                f"{sum(max(x) > 1.10 for x in full.values())} |")
    return "\n".join(lines)


def _section(first_seed: int, count: int, noise_m: float, draws: int = 1, settings: str = "both",
             confirm_probability: float | None = None) -> str:
    """The RESULTS.md section a run writes: the 36 seeds from 0 at 1 m of noise, one draw, both
    settings at their own confirm probability are the benchmark's own; other seeds, noise, draws,
    settings or confirm probability write beside it, not over it."""
    name = "Closed-loop stress"
    if (first_seed, count) != (0, 36):
        name += f", seeds {first_seed}-{first_seed + count - 1}"
    if noise_m != NOISE_M:
        name += f", report noise {noise_m:g} m"
    if draws > 1:
        name += f", {draws} noise draws"
    if settings != "both":
        name += f", {settings} settings"
    if confirm_probability is not None:
        name += f", confirm probability {confirm_probability:g}"
    return name


def _mean_ratio(rows: list[dict]) -> float:
    full = _complete(rows)
    return statistics.mean(r["realised"] / r["clairvoyant"] for r in full) if full else math.nan


if __name__ == "__main__":
    main()
