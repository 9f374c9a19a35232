"""What no loop can reach (issue 13): a certified lower bound on realised/clairvoyant for any loop
that does not know the future, on a pair of scenarios of the stress family.

    .venv/bin/python bench/bench_causal_bound.py [--cell-m 0.6] [--tau 24] [--dist-m 80] [--jitter 10]
                                                 [--spread-m 180] [--flee-mps 3.5] [--no-fly] [--no-write]

The stress bench (bench_stress.py) scores the loop against the clairvoyant optimum: the exact plan
made knowing every target's whole true track, manoeuvres included. The argument here is the
standard one for online problems. Take two futures S and S' of one scenario that are identical up
to a time tau and differ after it (here every target manoeuvres at tau, differently in each). Up to
tau a loop cannot tell them apart (nor, with the same report noise in both, can its reports), so
it has flown its vehicles to the same positions p = (p_1, .., p_K) in both; a loop that draws
random numbers does so for each seed. From tau
on, grant it everything: it learns which future it is in and flies that future's exact optimum
from p. Its best ratio in future X is then R_X(p) = opt_X(p, tau) / C_X, and whatever it did
before tau,

    worst ratio over {S, S'} >= min over reachable p of max(R_S(p), R_S'(p)).

Vehicle k can be anywhere within speed * (tau - s_k) of its pad at tau (s_k: when it has climbed,
as in bench_stress.py), and tau is chosen before any catch is possible, so no target is caught by
tau in either future. The bound is for the idealised problem the clairvoyant reference is exact
in: point catches, no capture radius, no turn radius, no link, no re-planning time, perfect
knowledge of the present. A real loop pays for those on top.

The minimum over p is taken rigorously, by branch and bound over pairs of square cells (K = 2):
the optimum from p moves by at most L |dp| when one vehicle's position moves by |dp|, with
L = (1 + u/v) / (v - u) * ((v + u) / (v - u)) ** (m - 1) for a route of up to m catches of targets
no faster than u (a pursuer displaced by d catches its first target at most d / (v - u) later; a
catch delayed by dt starts the next leg from at most u dt away, dt late: at most
(v + u) dt / (v - u) later; the return home adds u / v of the last delay; L = 1 / v for a vehicle
that only flies home). Over a pair of cells, the value at their centres with every route made
faster by its L times the cells' half-diagonal is a lower bound; pairs whose lower bound is above
the best value found at a reachable pair of points cannot hold the minimum and are dropped, as are
cells that do not touch their vehicle's disk; the others split in four each way, until the cells
are `--cell-m` wide; the bound is the least lower bound left. Everything here is this file's own:
the catch (closed form, leg by leg, as bench_stress.catch_on_track but over arrays), the subset DP
over orders, and the clairvoyant value, which is cross-checked against the project's `solve_exact`.

The scenario (`futures()`) is a member of the stress family: K = 2 vehicles at 10 m/s starting 10
m apart at the centre, n = 4 targets in the 400 m square at least 40 m from the centre at 1-4 m/s,
each with 1-3 manoeuvres in the first 40 s (turns of 60-150 degrees, stops, new speeds of 1-4
m/s). It was found by a small search over such two-cluster layouts, not taken from the bench's
seeds.
"""
from __future__ import annotations

import argparse
import dataclasses
import itertools
import math
import random
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_stress import CLIMB, NOISE_M, RATE_HZ, catch_on_track, run_one, true_track  # noqa: E402
from mtsp_mav.core.mission import vehicle_altitude  # noqa: E402
from mtsp_mav.core.piecewise import with_tracks  # noqa: E402
from mtsp_mav.core.planners.exact import solve_exact  # noqa: E402
from mtsp_mav.core.problem import problem_from_scenario  # noqa: E402
from mtsp_mav.core.scenario import Scenario, scenario_from_dict  # noqa: E402

from results import machine_line, replace_section  # noqa: E402

SPEED = 10.0
T0_S = 0.4   # the loop's first plan on the stepped clock (bench_stress: every run's since d71c05d)


# -- the scenario ------------------------------------------------------------------------------

def _doc(name: str, targets: list[dict], legs: dict[str, list[dict]]) -> dict:
    """A scenario as bench_stress.make_scenario writes one (so the loop can fly it the same way)."""
    vehicles = [{"id": f"uav{i + 1}", "sysid": i + 1, "speed": SPEED, "start": [10.0 * i - 5.0, 0.0],
                 "autopilot": "ardupilot" if i % 2 == 0 else "px4"} for i in range(2)]
    return {"name": name, "objective": "makespan", "origin": {"lat": 47.397742, "lon": 8.545594, "alt": 488.0},
            "vehicles": vehicles, "targets": [{**t, "sysid": 101 + j} for j, t in enumerate(targets)],
            "sim": {"seed": 0, "vehicles": {v["id"]: {"climb_rate": CLIMB} for v in vehicles},
                    "targets": {tid: {"rate_hz": RATE_HZ, "noise_m": NOISE_M, "legs": lg} for tid, lg in legs.items()}}}


def futures(tau: float = 24.0, dist_m: float = 80.0, spread_m: float = 180.0,
            speed_mps: float = 4.0, turn_deg: float = 150.0, flee_mps: float = 3.5, *,
            jitter: int | None = None) -> tuple[Scenario, Scenario]:
    """Two clusters of two targets, north and south of the centre, all fleeing outward at
    `speed_mps`. At tau, in S, the north pair slows to `flee_mps` and flees on while the south pair
    turns back by `turn_deg`; in S' the pairs swap parts. Before tau the two are the same scenario.
    `jitter` (a seed): each target's start moved by up to 10 m each way, its speed 3.5-4 m/s, its
    manoeuvre anywhere in tau +- 1 s and its turn 140-150 degrees, the same in S and S' (which
    then agree up to the earliest manoeuvre)."""
    rng = random.Random(jitter)
    targets, flee, back = [], {}, {}
    for j, (side, dx) in enumerate(itertools.product((1, -1), (-1, 1))):
        tid = f"T{j + 1}"
        move, spd, t_j, turn = ((rng.uniform(-10, 10), rng.uniform(-10, 10)), rng.uniform(3.5, 4.0),
                                tau + rng.uniform(-1, 1), rng.uniform(140, 150)) if jitter is not None \
            else ((0.0, 0.0), speed_mps, tau, turn_deg)
        pos = [round(dx * spread_m / 2 + move[0], 3), round(side * dist_m + move[1], 3)]
        vel = [0.0, round(side * spd, 6)]
        targets.append({"id": tid, "position": pos, "velocity": vel})
        c, s = math.cos(math.radians(turn) * dx), math.sin(math.radians(turn) * dx)
        t_j = round(t_j, 3)
        flee[tid] = [{"t": 0, "velocity": vel}, {"t": t_j, "velocity": [0.0, side * min(flee_mps, spd - 0.1)]}]
        back[tid] = [{"t": 0, "velocity": vel}, {"t": t_j, "velocity": [round(-s * vel[1], 6), round(c * vel[1], 6)]}]
    north = [t["id"] for t in targets if t["position"][1] > 0]
    s_legs = {tid: (flee if tid in north else back)[tid] for tid in flee}
    s2_legs = {tid: (back if tid in north else flee)[tid] for tid in flee}
    return (scenario_from_dict(_doc("bound-S", targets, s_legs)), scenario_from_dict(_doc("bound-S2", targets, s2_legs)))


def parting(s1: Scenario, s2: Scenario) -> float:
    """When two futures of one scenario part: the earliest time their targets' legs differ."""
    out = math.inf
    for t in s1.targets:
        a, b = s1.sim["targets"][t.id]["legs"], s2.sim["targets"][t.id]["legs"]
        for la, lb in zip(a, b):
            if la != lb:
                out = min(out, float(min(la["t"], lb["t"])))
                break
    return out


def in_family(scn: Scenario) -> list[str]:
    """What keeps `scn` out of the stress family (empty: it is in it)."""
    bad = []
    if not 2 <= len(scn.vehicles) <= 5 or not 4 <= len(scn.targets) <= 12:
        bad.append("K or n")
    for t in scn.targets:
        if max(abs(c) for c in t.position) > 200.0 or math.hypot(*t.position) < 40.0:
            bad.append(f"{t.id} start")
        legs = scn.sim["targets"][t.id]["legs"]
        if not 1 <= len(legs) - 1 <= 3 or any(not 2.0 <= lg["t"] <= 40.0 for lg in legs[1:]):
            bad.append(f"{t.id} manoeuvres")
        for a, b in zip(legs, legs[1:]):
            sa, sb = math.hypot(*a["velocity"]), math.hypot(*b["velocity"])
            if sb == 0.0:
                continue
            angle = 0.0 if sa == 0.0 else math.degrees(abs(math.atan2(
                a["velocity"][0] * b["velocity"][1] - a["velocity"][1] * b["velocity"][0],
                a["velocity"][0] * b["velocity"][0] + a["velocity"][1] * b["velocity"][1])))
            if not (1.0 <= sb <= 4.0 + 1e-6 and (angle < 1e-6 or 60.0 - 1e-3 <= angle <= 150.0 + 1e-3)):
                bad.append(f"{t.id} manoeuvre at {b['t']}")
        if not 1.0 <= math.hypot(*legs[0]["velocity"]) <= 4.0:
            bad.append(f"{t.id} speed")
    return bad


# -- catches over arrays ------------------------------------------------------------------------

def catch_many(px: np.ndarray, py: np.ndarray, t_from: np.ndarray, s: float, track) -> np.ndarray:
    """Earliest t >= t_from with |track(t) - p| = s (t - t_from), for arrays of p and t_from."""
    out = np.full(px.shape, np.inf)
    for (t0, e0, n0), (t1, e1, n1) in zip(track, track[1:]):
        todo = np.isinf(out) & (t_from <= t1)
        if not todo.any():
            continue
        ve, vn = (e1 - e0) / (t1 - t0), (n1 - n0) / (t1 - t0)
        a = np.maximum(t0, t_from[todo])
        qe, qn = e0 + ve * (a - t0), n0 + vn * (a - t0)
        dx, dy, r0 = qe - px[todo], qn - py[todo], s * (a - t_from[todo])
        A = ve * ve + vn * vn - s * s
        B = 2 * (dx * ve + dy * vn) - 2 * r0 * s
        C = dx * dx + dy * dy - r0 * r0
        disc = B * B - 4 * A * C
        # A < 0 (the target is slower): with C > 0 the roots have opposite signs; this is the positive one
        tau = (-B - np.sqrt(np.maximum(disc, 0.0))) / (2 * A)
        hit = np.where(C <= 0, a, np.where(tau <= t1 - a + 1e-9, a + tau, np.inf))
        sub = out[todo]
        out[todo] = np.where(np.isinf(sub), hit, sub)
    return out


def position_at(track, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    times = np.array([p[0] for p in track])
    return np.interp(t, times, [p[1] for p in track]), np.interp(t, times, [p[2] for p in track])


def route_values(px: np.ndarray, py: np.ndarray, t_from: float, tracks: list, home: tuple[float, float],
                 s: float) -> dict[int, np.ndarray]:
    """For every subset (bitmask) of the targets: the least time at which a vehicle at p at
    t_from can catch all of them in some order and be home (the subset DP over the last target;
    exact because a vehicle faster than every target that catches one earlier can always follow it
    and be where a later catch would be)."""
    n = len(tracks)
    start = np.full(px.shape, float(t_from))
    best: dict[tuple[int, int], np.ndarray] = {}
    for j in range(n):
        best[(1 << j, j)] = catch_many(px, py, start, s, tracks[j])
    for size in range(2, n + 1):
        for subset in itertools.combinations(range(n), size):
            mask = sum(1 << j for j in subset)
            for j in subset:
                prev = mask & ~(1 << j)
                cand = []
                for i in subset:
                    if i == j:
                        continue
                    t_i = best[(prev, i)]
                    qx, qy = position_at(tracks[i], t_i)
                    cand.append(catch_many(qx, qy, t_i, s, tracks[j]))
                best[(mask, j)] = np.minimum.reduce(cand)
    done = {0: start + np.hypot(px - home[0], py - home[1]) / s}
    for mask in range(1, 1 << n):
        ends = []
        for j in range(n):
            if mask >> j & 1:
                qx, qy = position_at(tracks[j], best[(mask, j)])
                ends.append(best[(mask, j)] + np.hypot(qx - home[0], qy - home[1]) / s)
        done[mask] = np.minimum.reduce(ends)
    return done


def fleet_value(v1: dict[int, np.ndarray], v2: dict[int, np.ndarray], n: int,
                rows: np.ndarray | None = None, cols: np.ndarray | None = None) -> np.ndarray:
    """min over splits of the targets of the later vehicle's time home, for the pairs (rows[i],
    cols[i]) of a vehicle-1 point and a vehicle-2 point (default: every pair, as a matrix)."""
    full = (1 << n) - 1
    out = None
    for mask in range(1 << n):
        a, b = v1[mask], v2[full & ~mask]
        m = np.maximum(a[:, None], b[None, :]) if rows is None else np.maximum(a[rows], b[cols])
        out = m if out is None else np.minimum(out, m)
    return out


def fleet_time(points, starts, tracks: list, homes, speed: float) -> float:
    """The optimum makespan with vehicle k at points[k] from time starts[k]: every target caught and
    every vehicle home (K = 2)."""
    vals = [route_values(np.array([p[0]]), np.array([p[1]]), t, tracks, home, speed)
            for p, t, home in zip(points, starts, homes)]
    return float(fleet_value(*vals, len(tracks))[0, 0])


# -- the scenario's numbers ---------------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class Setting:
    """One future, ready for the bound: tracks in target order, pads, start times, clairvoyant value."""

    tracks: list
    pads: list[tuple[float, float]]
    starts: list[float]
    clairvoyant: float


def setting(scn: Scenario) -> Setting:
    tracks = [true_track(scn, t.id) for t in scn.targets]
    pads = [tuple(v.start) for v in scn.vehicles]
    starts = [T0_S + vehicle_altitude(scn, v.id) / CLIMB for v in scn.vehicles]
    mine = fleet_time(pads, starts, tracks, [tuple(v.home_point) for v in scn.vehicles], scn.vehicles[0].speed_mps)
    base = problem_from_scenario(scn)
    exact = solve_exact(with_tracks(dataclasses.replace(base, start_time=np.array(starts)),
                                    {t.id: tr for t, tr in zip(scn.targets, tracks)}, before="hold"))
    assert exact.status == "optimal" and abs(exact.value - mine) < 1e-6 * mine, (exact.value, mine)
    return Setting(tracks, pads, starts, mine)


def earliest_catch(st: Setting, speed: float) -> float:
    """The earliest any vehicle can catch any target (no policy catches anything before it)."""
    return min(catch_on_track(p, s, speed, tr) for p, s in zip(st.pads, st.starts) for tr in st.tracks)


def lipschitz(m: int, v: float, u: float) -> float:
    """Seconds per metre of start position by which a route of m catches of targets no faster than
    u, and home, can move (m = 0: straight home)."""
    if m == 0:
        return 1 / v
    return (1 + u / v) / (v - u) * ((v + u) / (v - u)) ** (m - 1)


# -- branch and bound ---------------------------------------------------------------------------

def lattice(centre: tuple[float, float], radius: float, cell: float) -> np.ndarray:
    """Centres of square cells of side `cell` covering the disk (cells that only touch it too)."""
    k = int(math.ceil(radius / cell)) + 1
    offs = (np.arange(-k, k + 1) + 0.5) * cell
    xx, yy = np.meshgrid(offs, offs)
    keep = np.hypot(xx, yy) <= radius + cell / math.sqrt(2)
    return np.column_stack([centre[0] + xx[keep], centre[1] + yy[keep]])


def children(cells: np.ndarray, cell: float) -> np.ndarray:
    q = cell / 4
    return np.concatenate([cells + (dx, dy) for dx in (-q, q) for dy in (-q, q)])


CHUNK = 2_000_000   # cell pairs evaluated at once (memory: a few hundred MB)


def bound(s1: Setting, s2: Setting, tau: float, speed: float, u: float, cell_stop: float, log=print) -> dict:
    """The certified min over reachable (p_1, p_2) of max(R_S, R_S'), by branch and bound."""
    n = len(s1.tracks)
    radii = [max(0.0, speed * (tau - s)) for s in s1.starts]
    cell = max(radii) / 4
    cells = [lattice(p, r, cell) for p, r in zip(s1.pads, radii)]
    rows, cols = [a.ravel().astype(np.int32) for a in
                  np.meshgrid(np.arange(len(cells[0])), np.arange(len(cells[1])), indexing="ij")]
    best_upper, best_pair = math.inf, None   # the least max-ratio found at a reachable pair of points, and where
    while True:
        half_diagonal = cell / math.sqrt(2)
        per_future = []
        for st in (s1, s2):
            vals = [route_values(c[:, 0], c[:, 1], tau, st.tracks, st.pads[k], speed) for k, c in enumerate(cells)]
            # within a cell a route of m catches is at most lipschitz(m) x half-diagonal faster than at its centre
            low = [{m: v - lipschitz(bin(m).count("1"), speed, u) * half_diagonal for m, v in vk.items()} for vk in vals]
            per_future.append((st.clairvoyant, vals, low))
        reach = [np.hypot(*(c - p).T) <= r + 1e-9 for c, p, r in zip(cells, s1.pads, radii)]
        least, keep = math.inf, np.zeros(rows.size, bool)
        for start in range(0, rows.size, CHUNK):
            r_, c_ = rows[start:start + CHUNK], cols[start:start + CHUNK]
            ratio = np.maximum.reduce([fleet_value(*vals, n, r_, c_) / clair for clair, vals, _ in per_future])
            lower = np.maximum.reduce([fleet_value(*low, n, r_, c_) / clair for clair, _, low in per_future])
            at_reach = np.where(reach[0][r_] & reach[1][c_], ratio, np.inf)
            if float(at_reach.min()) < best_upper:
                i = int(at_reach.argmin())
                best_upper, best_pair = float(at_reach[i]), (tuple(cells[0][r_[i]]), tuple(cells[1][c_[i]]))
            least = min(least, float(lower.min()))
            # (a pair whose lower bound is above a value found at reachable points cannot hold the min)
            keep[start:start + CHUNK] = lower < best_upper
        log(f"cell {cell:7.3f} m: {rows.size:>10} cell pairs open, bound >= {least:.4f}, "
            f"best reachable pair {best_upper:.4f}")
        if cell <= cell_stop or not keep.any():
            # (a pair pruned earlier held nothing below the best value then found, which this does not exceed)
            return {"bound": min(least, best_upper), "upper": best_upper, "upper_at": best_pair, "cell_m": cell,
                    "pairs": int(rows.size)}
        rows, cols = rows[keep], cols[keep]
        used = [np.unique(rows), np.unique(cols)]
        rows, cols = np.searchsorted(used[0], rows).astype(np.int32), np.searchsorted(used[1], cols).astype(np.int32)
        # children() stacks four shifted copies of the parents: child b of parent i is i + b * len(parents)
        rows = np.concatenate([rows + np.int32(b * len(used[0])) for b in range(4) for _ in range(4)])
        cols = np.concatenate([cols + np.int32(b * len(used[1])) for _ in range(4) for b in range(4)])
        cells, cell = [children(c[idx], cell) for c, idx in zip(cells, used)], cell / 2
        # a child cell that does not touch its vehicle's disk holds no reachable point: drop it and its pairs
        touch = [np.hypot(*(c - p).T) <= r + cell / math.sqrt(2) for c, p, r in zip(cells, s1.pads, radii)]
        both = touch[0][rows] & touch[1][cols]
        new_index = [np.cumsum(t).astype(np.int32) - 1 for t in touch]
        rows, cols = new_index[0][rows[both]], new_index[1][cols[both]]
        cells = [c[t] for c, t in zip(cells, touch)]


def worst_ratio_at(points: list[tuple[float, float]], s1: Setting, s2: Setting, tau: float, speed: float) -> float:
    """max(R_S, R_S') for the vehicles at `points` at tau: what a loop that put them there gets at best."""
    return max(fleet_time(points, [tau] * len(points), st.tracks, st.pads, speed) / st.clairvoyant for st in (s1, s2))


def self_check(scn: Scenario, st: Setting, tau: float, speed: float, rng: np.random.Generator, points: int = 20) -> None:
    """This file's catch against bench_stress's scalar one, and its DP against the project's exact
    solver from random present states at tau (both must agree to rounding)."""
    px, py, t0 = rng.uniform(-150, 150, 200), rng.uniform(-150, 150, 200), rng.uniform(0, 40, 200)
    for tr in st.tracks:
        want = np.array([catch_on_track((a, b), t, speed, tr) for a, b, t in zip(px, py, t0)])
        assert np.allclose(catch_many(px, py, t0, speed, tr), want, rtol=0, atol=1e-9)
    base = problem_from_scenario(scn)
    tracks = {t.id: tr for t, tr in zip(scn.targets, st.tracks)}
    for _ in range(points):
        where = []
        for pad, s in zip(st.pads, st.starts):
            r, a = speed * max(0.0, tau - s) * math.sqrt(rng.uniform()), rng.uniform(0, 2 * math.pi)
            where.append((pad[0] + r * math.cos(a), pad[1] + r * math.sin(a)))
        mine = fleet_time(where, [tau] * len(where), st.tracks, st.pads, speed)
        present = dataclasses.replace(base, start=np.array(where), start_time=np.full(len(where), tau))
        exact = solve_exact(with_tracks(present, tracks, before="hold"))
        assert exact.status == "optimal" and abs(exact.value - mine) <= 1e-9 * mine, (exact.value, mine)
        assert mine >= st.clairvoyant * (1 - 1e-12)     # (no present beats knowing the future from the start)


def certify(s_scn: Scenario, s2_scn: Scenario, cell_m: float, log=print) -> dict:
    """The bound for a pair of futures, after checking that they are in the family, that nothing can
    be caught before they part, and this file's catch and DP against independent code."""
    for scn in (s_scn, s2_scn):
        assert not in_family(scn), in_family(scn)
    tau = parting(s_scn, s2_scn)
    s1, s2 = setting(s_scn), setting(s2_scn)
    first = min(earliest_catch(s1, SPEED), earliest_catch(s2, SPEED))
    assert tau < first, (tau, first)
    rng = np.random.default_rng(0)
    for scn, st in ((s_scn, s1), (s2_scn, s2)):
        self_check(scn, st, tau, SPEED, rng)
    u = max(math.hypot(*lg["velocity"]) for scn in (s_scn, s2_scn) for tl in scn.sim["targets"].values()
            for lg in tl["legs"])
    return {**bound(s1, s2, tau, SPEED, u, cell_m, log), "tau": tau, "first": first, "settings": (s1, s2)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--cell-m", type=float, default=0.6, help="stop splitting at cells this wide")
    ap.add_argument("--tau", type=float, default=24.0, help="when the futures part (s)")
    ap.add_argument("--dist-m", type=float, default=80.0, help="the clusters' distance north and south of the centre")
    ap.add_argument("--spread-m", type=float, default=180.0, help="the distance between a cluster's two targets")
    ap.add_argument("--flee-mps", type=float, default=3.5, help="the fleeing pair's speed after tau")
    ap.add_argument("--no-fly", action="store_true", help="skip flying the loop itself on both futures")
    ap.add_argument("--jitter", type=int, default=10, metavar="N", help="also bound N perturbed copies of the pair")
    ap.add_argument("--no-write", action="store_true")
    args = ap.parse_args()
    lines: list[str] = []

    def say(text: str) -> None:
        print(text, flush=True)
        lines.append(text)

    wall = time.perf_counter()
    s_scn, s2_scn = futures(args.tau, args.dist_m, args.spread_m, flee_mps=args.flee_mps)
    head = certify(s_scn, s2_scn, args.cell_m)
    s1, s2, tau, out = head["settings"][0], head["settings"][1], head["tau"], head
    say(f"- Clairvoyant optimum: S {s1.clairvoyant:.3f} s, S' {s2.clairvoyant:.3f} s (both vehicles climb until "
        f"{s1.starts[0]:.1f} s); the earliest catch any loop could make is at {head['first']:.2f} s, after "
        f"tau = {tau:g} s. This file's catch and DP agree with bench_stress's catch and with `solve_exact` from "
        f"20 random present states per future.")
    reach = [SPEED * (tau - s) for s in s1.starts]
    named = {"both hold over their pads": list(s1.pads),
             "both fly north": [(p[0], p[1] + r) for p, r in zip(s1.pads, reach)],
             "both fly south": [(p[0], p[1] - r) for p, r in zip(s1.pads, reach)],
             "one north, one south": [(s1.pads[0][0], s1.pads[0][1] + reach[0]),
                                      (s1.pads[1][0], s1.pads[1][1] - reach[1])]}
    say("- Best a loop can then do, worst of S and S', by where its vehicles are at tau: " + "; ".join(
        f"{name} {worst_ratio_at(pts, s1, s2, tau, SPEED):.3f}" for name, pts in named.items()) + ".")
    (x1, y1), (x2, y2) = out["upper_at"]
    say(f"- **Any loop: worst of S and S' >= {out['bound']:.3f} x clairvoyant** (branch and bound to "
        f"{out['cell_m']:.3f} m cells, {out['pairs']} cell pairs open at the end). The best positions found, "
        f"({x1:.1f}, {y1:.1f}) and ({x2:.1f}, {y2:.1f}) at tau, give {out['upper']:.3f}: the least worst ratio lies "
        f"between the two.")
    if args.jitter:
        found = [certify(*futures(args.tau, args.dist_m, args.spread_m, flee_mps=args.flee_mps, jitter=k),
                         args.cell_m, log=lambda _m: None) for k in range(args.jitter)]
        bounds = sorted(f["bound"] for f in found)
        say(f"- The same pair perturbed ({args.jitter} seeds, `--jitter`: every start moved up to 10 m each way, "
            f"speeds 3.5-4 m/s, manoeuvres at 23-25 s, turns of 140-150 degrees): bound least {bounds[0]:.3f}, "
            f"median {bounds[len(bounds) // 2]:.3f}, most {bounds[-1]:.3f}; above 1.10 on {sum(b > 1.10 for b in bounds)} "
            f"of {len(bounds)}.")
    if not args.no_fly:
        flown = []
        for scn in (s_scn, s2_scn):
            for source in ("legs", "csv"):
                r = run_one(0, False, source, scn=scn)
                ratio = "-" if not r["realised"] else f"{r['realised'] / r['clairvoyant']:.3f}"
                flown.append(f"{scn.name} {source} {ratio} ({r['caught']}/{r['n']} caught; informed reactive "
                             f"{r['reactive'] / r['clairvoyant']:.3f})")
        say("- This loop, flown as bench_stress.py flies a scenario (default settings, seed 0): " + "; ".join(flown) + ".")
    wall = time.perf_counter() - wall
    say(f"- Wall time {wall:.0f} s.")
    if not args.no_write:
        command = "`.venv/bin/python bench/bench_causal_bound.py`" + (" " + " ".join(sys.argv[1:]) if sys.argv[1:] else "")
        replace_section("What no loop can reach: a causal lower bound (issue 13)",
                        f"{machine_line()}\n\nCommand: {command}\n\n" + "\n".join(lines) + "\n\n" + NOTE)


NOTE = """What it says: the stress bench's target, worst realised/clairvoyant <= 1.10, cannot be met by
any loop that does not know the future on the family of scenarios that bench draws from. S and S'
are one scenario of that family each (K = 2 at 10 m/s from the centre, n = 4 targets in the 400 m
square at 1-4 m/s, one manoeuvre each at 24 s: a turn of 150 degrees or a new speed), identical for
the first 24 s. Whatever a loop has done by then, on one of the two its makespan is at least the
bound times the clairvoyant optimum, even if it is granted perfect knowledge of the present, re-plans
that take no time, point catches and, from 24 s on, the knowledge of which future it is in. The
bound is certified (the docstring of bench/bench_causal_bound.py has the argument and the
Lipschitz constant it rests on). The perturbed copies show that the pair is no knife edge: each
of ten neighbours in the family is bounded above 1.10 too. On this pair the loop itself (1.242
with mock legs, its worst of the two) is within the least worst ratio's bracket, 1.240-1.244:
there it does about as well as any loop can (its capture radius is a small help the point-catch
bound does not get). It does not say how close a loop can come on the bench's own 72
seeds: there, a loop that hedged better than this one might do better, and the informed reactive
planner (section "Informed reactive planner vs clairvoyant"), which plans on present velocities
alone, is one causal loop, not the best one."""


if __name__ == "__main__":
    main()
