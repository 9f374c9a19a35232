"""What not knowing the future costs by itself (issue 13): the stress scenarios flown by an ideal
reactive planner, against the clairvoyant optimum.

    .venv/bin/python bench/bench_online_floor.py [--scenarios 36] [--no-write]

The closed loop is judged against the clairvoyant optimum (the exact plan made knowing every
target's whole true track in advance). Part of any gap is not the loop's fault: a target that
turns after it was assigned cannot be foreseen. This bench measures that part alone. Its
*informed reactive* planner knows every target's true position and velocity at every moment
(no noise, no estimate, no link, no capture radius, no turn radius, re-planning takes no time)
but not the future: at the start and at the instant of every manoeuvre it makes the exact
optimum (`solve_exact`, certified) for targets moving straight on at their present velocity,
from where every vehicle is at that instant, and its vehicles fly that plan on the true tracks
until the next manoeuvre. Between manoeuvres the plan is exact, so a catch planned before the
next manoeuvre happens as planned. The makespan after the last manoeuvre is its value.

Its ratio to the clairvoyant optimum is what a loop that plans on present velocities loses to
the turns alone; the loop's own ratio (bench_stress.py) can be near 1.0 reliably only where this
one is (elsewhere only by luck: a plan made on a wrong velocity can turn out better).
Scenarios, tracks, start times and the clairvoyant reference are bench_stress.py's (same seeds,
the same default and tuned settings; the loop's first plan at t0 = T0_S).
"""
from __future__ import annotations

import argparse
import dataclasses
import statistics
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_stress import CLIMB, _at, make_scenario, retime_independently, true_track  # noqa: E402
from mtsp_mav.core.mission import vehicle_altitude  # noqa: E402
from mtsp_mav.core.piecewise import with_tracks  # noqa: E402
from mtsp_mav.core.planners.exact import solve_exact  # noqa: E402
from mtsp_mav.core.problem import Problem, problem_from_scenario  # noqa: E402

from results import machine_line, replace_section  # noqa: E402

T0_S = 0.2   # the loop's first plan, one tick in (bench_stress uses each run's own: 1.2 s in the CSV replays)


def velocity_at(track, t: float) -> tuple[float, float]:
    """The true velocity just after t (a manoeuvre at t counts)."""
    for (t0, e0, n0), (t1, e1, n1) in zip(track, track[1:]):
        if t < t1:
            return (e1 - e0) / (t1 - t0), (n1 - n0) / (t1 - t0)
    return 0.0, 0.0


def position_on(path, t: float) -> tuple[float, float]:
    """Where a vehicle flying `path` ((east, north, time) points) is at time t."""
    if t <= path[0][2]:
        return path[0][0], path[0][1]
    for (x0, y0, t0), (x1, y1, t1) in zip(path, path[1:]):
        if t <= t1:
            f = 0.0 if t1 == t0 else (t - t0) / (t1 - t0)
            return x0 + f * (x1 - x0), y0 + f * (y1 - y0)
    return path[-1][0], path[-1][1]


def present_problem(base: Problem, tracks, left: list[str], t: float, where: np.ndarray,
                    ready: np.ndarray) -> Problem:
    """The targets in `left` moving straight on from their true state at t; vehicles at `where`,
    free from `ready` (each at least t)."""
    vel = np.array([velocity_at(tracks[tid], t) for tid in left], dtype=np.float64).reshape(-1, 2)
    pos = np.array([_at(tracks[tid], t) for tid in left], dtype=np.float64).reshape(-1, 2)
    return dataclasses.replace(base, target_ids=tuple(left), tpos=pos - vel * t, tvel=vel,
                               start=where.copy(), start_time=ready.copy(), motion=None)


def informed_reactive(base: Problem, tracks, starts: np.ndarray) -> tuple[float, int]:
    """(makespan, plans made) of the informed reactive planner on the true tracks."""
    t = float(starts.min())
    events = sorted({p[0] for tr in tracks.values() for p in tr[1:-1] if p[0] > t})
    left = list(base.target_ids)
    where, ready = base.start.copy(), starts.astype(np.float64).copy()
    plans = 0
    while True:
        plan = solve_exact(present_problem(base, tracks, left, t, where, ready))
        plans += 1
        assert plan.status == "optimal", plan.status
        nxt = next((e for e in events if e > t), None)
        if nxt is None:
            return plan.value, plans
        done = {vis.target for r in plan.routes for vis in r.visits if vis.time_s <= nxt}
        if done >= set(left):   # all caught before the next manoeuvre; the flights home do not depend on targets
            return plan.value, plans
        left = [tid for tid in left if tid not in done]
        for k, r in enumerate(plan.routes):
            if nxt > ready[k]:
                where[k] = position_on(r.path, nxt)
                ready[k] = nxt
        t = nxt


def run(seed: int, tuned: bool) -> dict:
    scn = make_scenario(seed, tuned)
    tracks = {t.id: true_track(scn, t.id) for t in scn.targets}
    starts = np.array([T0_S + vehicle_altitude(scn, v.id) / CLIMB for v in scn.vehicles])
    base = dataclasses.replace(problem_from_scenario(scn), start_time=starts)
    clair = solve_exact(with_tracks(base, tracks, before="hold"))
    check = retime_independently(scn, starts, clair.orders, tracks)
    assert abs(check - clair.value) < 1e-3 * clair.value, (seed, check, clair.value)
    value, plans = informed_reactive(base, tracks, starts)
    assert value >= clair.value - 1e-6 * clair.value, (seed, value, clair.value)   # a strategy cannot beat the optimum
    return {"seed": seed, "tuned": tuned, "k": len(scn.vehicles), "n": len(scn.targets), "clairvoyant": clair.value,
            "reactive": value, "plans": plans}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenarios", type=int, default=36)
    ap.add_argument("--no-write", action="store_true")
    args = ap.parse_args()
    rows = []
    for seed in range(args.scenarios):
        for tuned in (False, True):
            r = run(seed, tuned)
            rows.append(r)
            print(f"seed {seed} {'tuned' if tuned else 'default'}: K={r['k']} n={r['n']} clairvoyant "
                  f"{r['clairvoyant']:.2f} reactive {r['reactive']:.2f} ratio {r['reactive'] / r['clairvoyant']:.3f} "
                  f"({r['plans']} plans)", file=sys.stderr, flush=True)
    lines = [machine_line(), "", f"Command: `.venv/bin/python bench/bench_online_floor.py --scenarios {args.scenarios}`",
             "", "| settings | scenarios | informed reactive / clairvoyant: median | worst | above 1.10 |",
             "|---|---:|---:|---:|---:|"]
    for tuned in (False, True):
        ratios = sorted(r["reactive"] / r["clairvoyant"] for r in rows if r["tuned"] == tuned)
        lines.append(f"| {'tuned' if tuned else 'default'} | {len(ratios)} | {statistics.median(ratios):.3f} | "
                     f"{ratios[-1]:.3f} | {sum(x > 1.10 for x in ratios)} |")
    worst = sorted(rows, key=lambda r: -r["reactive"] / r["clairvoyant"])[:8]
    lines += ["", "Worst: " + ", ".join(f"seed {r['seed']} {'tuned' if r['tuned'] else 'default'} "
                                        f"{r['reactive'] / r['clairvoyant']:.3f}" for r in worst) + "."]
    body = "\n".join(lines)
    print(body)
    if not args.no_write:
        replace_section("Informed reactive planner vs clairvoyant", body)


if __name__ == "__main__":
    main()
