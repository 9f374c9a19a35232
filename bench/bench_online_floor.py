"""What not knowing the future costs by itself (issue 13): the stress scenarios flown by an ideal
reactive planner, against the clairvoyant optimum.

    .venv/bin/python bench/bench_online_floor.py [--scenarios 36] [--hedge M ... | --delay S] [--jobs J] [--no-write]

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

`--hedge M` (measured, not in the product) makes the same planner hedge against manoeuvres
instead of planning on present velocities alone: at each plan it draws M futures from a generic
manoeuvre model (each target manoeuvres as a Poisson process of `--hedge-rate` per second over
the next `--hedge-horizon` seconds; each manoeuvre is a stop, a turn uniform in +-180 degrees, or a
speed change of x0.5-1.5, equally likely), solves each future exactly for a candidate plan, and
flies the candidate with the least mean makespan over the M futures (orders kept, re-timed on
each; `--hedge-by worst`: the least worst makespan, a minimax choice) among those within
`--hedge-slack` of the optimum on present velocities.

`--delay S` flies the same planner beside it with one handicap: it sees each manoeuvre S seconds
after it happens (as a loop on reports must), re-plans then from the true present, and until then
its vehicles fly the plan made before; a planned catch of a target that has turned meanwhile finds
nothing there and the target stays to be caught.
"""
from __future__ import annotations

import argparse
import dataclasses
import math
import random
import statistics
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_stress import CLIMB, _at, make_scenario, retime_independently, true_track  # noqa: E402
from mtsp_mav.core.evaluate import build_plan, orders_from_plan, orders_value  # noqa: E402
from mtsp_mav.core.mission import vehicle_altitude  # noqa: E402
from mtsp_mav.core.piecewise import with_tracks  # noqa: E402
from mtsp_mav.core.planners.exact import solve_exact  # noqa: E402
from mtsp_mav.core.plan import Plan  # noqa: E402
from mtsp_mav.core.problem import Problem, problem_from_scenario  # noqa: E402

from results import machine_line, replace_section  # noqa: E402

T0_S = 0.2   # the loop's first plan, one tick in (bench_stress uses each run's own: 0.4 s since the warm-up fix, d71c05d)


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


@dataclasses.dataclass(frozen=True)
class Hedge:
    """The manoeuvre model and choice rule of `--hedge` (samples = 0: plan on present velocities)."""

    samples: int = 0
    rate_per_s: float = 0.03
    horizon_s: float = 40.0
    slack: float = 0.01
    seed: int = 0
    by: str = "mean"     # or "worst": what a candidate is judged by over the futures


def sampled_future(p: Problem, t: float, rng: random.Random, hedge: Hedge) -> Problem:
    """`p` with each target on a track drawn from the manoeuvre model from its present state at t."""
    cap = 0.9 * float(np.min(p.speed))
    tracks = []
    for j in range(p.n):
        pos, vel = p.tpos[j] + p.tvel[j] * t, np.array(p.tvel[j], dtype=np.float64)
        cruise, pts, when = max(float(np.hypot(*vel)), 1.0), [(t, float(pos[0]), float(pos[1]))], t
        while (when := when + rng.expovariate(hedge.rate_per_s)) <= t + hedge.horizon_s:
            pos = pos + vel * (when - pts[-1][0])
            pts.append((when, float(pos[0]), float(pos[1])))
            vel = _manoeuvre(vel, cruise, rng)
            if np.hypot(*vel) > cap:
                vel = vel * cap / np.hypot(*vel)
        pos = pos + vel * (1e4 - pts[-1][0])
        tracks.append(pts + [(1e4, float(pos[0]), float(pos[1]))])
    return with_tracks(p, tracks, before="hold")


def _manoeuvre(vel: np.ndarray, cruise: float, rng: random.Random) -> np.ndarray:
    """One manoeuvre of the model: a stop, a turn (a stopped target sets off at its cruise speed) or a new speed."""
    kind, speed = rng.randrange(3), float(np.hypot(*vel))
    if kind == 0:
        return np.zeros(2)
    if kind == 1 or speed == 0.0:
        h = (math.atan2(vel[1], vel[0]) if speed else 0.0) + rng.uniform(-math.pi, math.pi)
        return (speed or cruise) * np.array([math.cos(h), math.sin(h)])
    return vel * rng.uniform(0.5, 1.5)


def _index_orders(plan: Plan, p: Problem) -> tuple[tuple[int, ...], ...]:
    """The plan's visiting orders in index form, hashable (a candidate set's key)."""
    return tuple(map(tuple, orders_from_plan(p, plan)))


def hedged_plan(p: Problem, t: float, rng: random.Random, hedge: Hedge) -> Plan:
    """The exact plan on present velocities, or a candidate better on average over sampled futures."""
    nominal = solve_exact(p)
    if hedge.samples == 0:
        return nominal
    futures = [sampled_future(p, t, rng, hedge) for _ in range(hedge.samples)]
    mine = _index_orders(nominal, p)
    candidates = {mine} | {_index_orders(solve_exact(f), f) for f in futures}
    close = [c for c in sorted(candidates) if orders_value(p, c) <= (1 + hedge.slack) * nominal.value]
    judge = statistics.fmean if hedge.by == "mean" else max
    best = min(close, key=lambda c: judge([orders_value(f, c) for f in futures]))
    if best == mine:
        return nominal
    return build_plan(p, [list(o) for o in best], method="hedged", lower_bound=0.0, solve_seconds=0.0)


def informed_reactive(base: Problem, tracks, starts: np.ndarray, hedge: Hedge = Hedge(),
                      delay_s: float = 0.0) -> tuple[float, int]:
    """(makespan, plans made) of the informed reactive planner on the true tracks; with `delay_s`,
    each manoeuvre is seen that long after it happens, and the vehicles fly the plan made before it
    until then (a planned catch of a target that has turned meanwhile finds nothing there)."""
    t = float(starts.min())
    events = sorted({p[0] + delay_s for tr in tracks.values() for p in tr[1:-1] if p[0] > t})
    left = list(base.target_ids)
    where, ready = base.start.copy(), starts.astype(np.float64).copy()
    plans, rng = 0, random.Random(hedge.seed)
    while True:
        plan = hedged_plan(present_problem(base, tracks, left, t, where, ready), t, rng, hedge)
        plans += 1
        assert plan.status == "optimal" or hedge.samples, plan.status
        nxt = next((e for e in events if e > t), None)
        if nxt is None:   # every manoeuvre is behind: the plan's catches are all real
            return plan.value, plans
        done = {vis.target for r in plan.routes for vis in r.visits if vis.time_s <= nxt and _real(tracks, vis)}
        if done >= set(left):   # all caught before the next manoeuvre; the flights home do not depend on targets
            return plan.value, plans
        left = [tid for tid in left if tid not in done]
        for k, r in enumerate(plan.routes):
            if nxt > ready[k]:
                where[k] = position_on(r.path, nxt)
                ready[k] = nxt
        t = nxt


def _real(tracks, vis) -> bool:
    """Whether the target truly is where the plan meets it (not if it manoeuvred since the plan)."""
    e, n = _at(tracks[vis.target], vis.time_s)
    return math.hypot(e - vis.position[0], n - vis.position[1]) < 1e-3


def run(seed: int, tuned: bool, hedge: Hedge = Hedge(), delay_s: float = 0.0) -> dict:
    """One scenario: the clairvoyant optimum, the informed reactive planner on present velocities
    and, if the hedge samples, hedged too (`hedged`), and if `delay_s`, seeing each manoeuvre late
    (`delayed`)."""
    scn = make_scenario(seed, tuned)
    tracks = {t.id: true_track(scn, t.id) for t in scn.targets}
    starts = np.array([T0_S + vehicle_altitude(scn, v.id) / CLIMB for v in scn.vehicles])
    base = dataclasses.replace(problem_from_scenario(scn), start_time=starts)
    clair = solve_exact(with_tracks(base, tracks, before="hold"))
    check = retime_independently(scn, starts, clair.orders, tracks)
    assert abs(check - clair.value) < 1e-3 * clair.value, (seed, check, clair.value)
    value, plans = informed_reactive(base, tracks, starts)
    row = {"seed": seed, "tuned": tuned, "k": len(scn.vehicles), "n": len(scn.targets), "clairvoyant": clair.value,
           "reactive": value, "plans": plans}
    if hedge.samples:
        row["hedged"], _ = informed_reactive(base, tracks, starts, dataclasses.replace(hedge, seed=1000 + seed))
    if delay_s:
        row["delayed"], _ = informed_reactive(base, tracks, starts, delay_s=delay_s)
    for key in ("reactive", "hedged", "delayed"):
        if key in row:   # a strategy cannot beat the optimum
            assert row[key] >= clair.value - 1e-6 * clair.value, (seed, key, row[key], clair.value)
    return row


def _run_job(job: tuple[int, bool, Hedge, float]) -> dict:
    return run(*job)


def _label(r: dict) -> str:
    return f"seed {r['seed']} {'tuned' if r['tuned'] else 'default'}"


def _summary(ratios: list[float]) -> str:
    ratios = sorted(ratios)
    return (f"{statistics.median(ratios):.3f} | {statistics.fmean(ratios):.3f} | {ratios[-1]:.3f} | "
            f"{sum(x > 1.10 for x in ratios)}")


VARIANT_NAMES = {"hedged": "hedged", "delayed": "manoeuvres seen late"}


def report(rows: list[dict], command: str, variant: str | None = None) -> str:
    """The RESULTS section: the ratio by settings (and the variant, "hedged" or "delayed", beside it),
    then the worst runs or the runs the variant moved most."""
    lines = [machine_line(), "", f"Command: `{command}`", ""]
    if variant is None:
        lines += ["| settings | scenarios | informed reactive / clairvoyant: median | worst | above 1.10 |",
                  "|---|---:|---:|---:|---:|"]
        for tuned in (False, True):
            ratios = sorted(r["reactive"] / r["clairvoyant"] for r in rows if r["tuned"] == tuned)
            lines.append(f"| {'tuned' if tuned else 'default'} | {len(ratios)} | {statistics.median(ratios):.3f} | "
                         f"{ratios[-1]:.3f} | {sum(x > 1.10 for x in ratios)} |")
        worst = sorted(rows, key=lambda r: -r["reactive"] / r["clairvoyant"])[:8]
        lines += ["", "Worst: " + ", ".join(f"{_label(r)} {r['reactive'] / r['clairvoyant']:.3f}" for r in worst) + "."]
        return "\n".join(lines)
    lines += ["| settings | planner | median | mean | worst | above 1.10 |", "|---|---|---:|---:|---:|---:|"]
    for name, pick in (("default", [False]), ("tuned", [True]), ("all", [False, True])):
        sub = [r for r in rows if r["tuned"] in pick]
        for planner, key in (("present velocities", "reactive"), (VARIANT_NAMES[variant], variant)):
            lines.append(f"| {name} | {planner} | {_summary([r[key] / r['clairvoyant'] for r in sub])} |")
    better = sum(r[variant] < r["reactive"] - 1e-6 for r in rows)
    worse = sum(r[variant] > r["reactive"] + 1e-6 for r in rows)
    moved = sorted(rows, key=lambda r: -abs(r[variant] - r["reactive"]) / r["clairvoyant"])[:8]
    lines += ["", f"{VARIANT_NAMES[variant].capitalize()} against present velocities: {better} runs better, {worse} worse, "
              f"{len(rows) - better - worse} the same. Moved most: "
              + ", ".join(f"{_label(r)} {r['reactive'] / r['clairvoyant']:.3f} -> {r[variant] / r['clairvoyant']:.3f}"
                          for r in moved) + "."]
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenarios", type=int, default=36)
    ap.add_argument("--hedge", type=int, default=0, metavar="M", help="sampled futures per plan (0: no hedging)")
    ap.add_argument("--hedge-rate", type=float, default=Hedge.rate_per_s, help="manoeuvres per target per second")
    ap.add_argument("--hedge-horizon", type=float, default=Hedge.horizon_s, help="seconds ahead that manoeuvres are drawn")
    ap.add_argument("--hedge-slack", type=float, default=Hedge.slack, help="candidates within this fraction of the optimum")
    ap.add_argument("--hedge-by", choices=("mean", "worst"), default=Hedge.by,
                    help="judge a candidate by its mean or its worst makespan over the futures")
    ap.add_argument("--delay", type=float, default=0.0, metavar="S",
                    help="also fly the planner seeing each manoeuvre S seconds after it happens")
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--no-write", action="store_true")
    args = ap.parse_args()
    if args.delay < 0 or (args.delay and args.hedge):
        ap.error("--delay: a non-negative number of seconds, and not with --hedge")
    hedge = Hedge(args.hedge, args.hedge_rate, args.hedge_horizon, args.hedge_slack, by=args.hedge_by)
    variant = "hedged" if hedge.samples else "delayed" if args.delay else None
    jobs = [(seed, tuned, hedge, args.delay) for seed in range(args.scenarios) for tuned in (False, True)]
    with ProcessPoolExecutor(args.jobs) as pool:
        rows = []
        for r in pool.map(_run_job, jobs):
            rows.append(r)
            print(f"{_label(r)}: K={r['k']} n={r['n']} clairvoyant {r['clairvoyant']:.2f} reactive {r['reactive']:.2f} "
                  f"ratio {r['reactive'] / r['clairvoyant']:.3f}"
                  + (f" {variant} {r[variant] / r['clairvoyant']:.3f}" if variant else "")
                  + f" ({r['plans']} plans)", file=sys.stderr, flush=True)
    command = f".venv/bin/python bench/bench_online_floor.py --scenarios {args.scenarios}"
    if hedge.samples:
        command += (f" --hedge {hedge.samples} --hedge-rate {hedge.rate_per_s:g} --hedge-horizon {hedge.horizon_s:g}"
                    f" --hedge-slack {hedge.slack:g}" + (f" --hedge-by {hedge.by}" if hedge.by != "mean" else ""))
    if args.delay:
        command += f" --delay {args.delay:g}"
    if variant:
        command += f" --jobs {args.jobs}"
    body = report(rows, command, variant)
    print(body)
    if not args.no_write:
        replace_section({"hedged": "Informed reactive planner, hedged against manoeuvres",
                         "delayed": "Informed reactive planner, manoeuvres seen late",
                         None: "Informed reactive planner vs clairvoyant"}[variant], body)


if __name__ == "__main__":
    main()
