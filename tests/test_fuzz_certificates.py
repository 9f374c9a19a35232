"""Seeded fuzz test of every certificate (issue 15): hundreds of small instances with mixed
vehicles (speeds, starts, start times, homes), both objectives, use_all_vehicles on and off,
some with no-fly zones. Every method's status, value and lower_bound is checked against the
optimum: the exact DP without zones; with zones, a brute force over every assignment and
every visiting order (earliest catches, the evaluator's model), since the DP itself assumes
FIFO there (issue 18; half the zone instances are thin walls that targets walk across, where
FIFO can fail; none of these seeds trips the DP today, and one that did would be marked xfail
for issue 18, not loosened). No lower_bound may exceed the optimum, no value may beat it, and
`optimal` only where the value is the optimum."""
from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from mtsp_mav.adapters.planning import solve
from mtsp_mav.adapters.stop_rules import MaxRuntime
from mtsp_mav.core.evaluate import combine
from mtsp_mav.core.planners import SolveParams
from mtsp_mav.core.planners.exact import solve_exact
from mtsp_mav.core.planners.milp import solve_milp
from mtsp_mav.core.problem import Problem, problem_from_scenario
from mtsp_mav.core.scenario import ScenarioError, scenario_from_dict

SEEDS = range(240)
REL = 1e-6          # `optimal` must equal the optimum within this relative tolerance
SAFE = 1e-9         # bounds and values may cross the optimum by rounding only


def zones_for(seed: int) -> bool:
    return seed % 10 == 7


def fuzz_case(seed: int) -> dict:
    """Instance `seed`: n <= 7 (<= 5 with zones, for the brute force), K 1-3, mixed vehicles."""
    rng = np.random.default_rng(10_000 + seed)
    zoned = zones_for(seed)
    k = int(rng.integers(1, 4))
    use_all = bool(rng.random() < 0.3)
    n = int(rng.integers(max(1, k if use_all else 1), (5 if zoned else 7) + 1))
    vehicles = []
    for i in range(k):
        v = {"id": f"v{i}", "speed": float(rng.choice([8.0, 10.0, 13.5])),
             "start": [float(x) for x in rng.uniform(-60, 60, 2)]}
        if rng.random() < 0.5:
            v["start_time"] = float(rng.choice([0.0, rng.uniform(0, 20), 60.0]))
        if rng.random() < 0.4:
            v["home"] = [float(x) for x in rng.uniform(-60, 60, 2)]
        vehicles.append(v)
    if k >= 2 and rng.random() < 0.3:   # interchangeable vehicles: one class of two
        vehicles[1] = {**vehicles[0], "id": "v1"}
    slow = min(v["speed"] for v in vehicles)
    targets = []
    for j in range(n):
        spd = 0.0 if rng.random() < 0.15 else float(rng.uniform(0.05, 0.7)) * slow
        ang = float(rng.uniform(0, 2 * math.pi))
        targets.append({"id": f"t{j}", "position": [float(x) for x in rng.uniform(-100, 100, 2)],
                        "velocity": [spd * math.cos(ang), spd * math.sin(ang)]})
    doc = {"name": f"fuzz{seed}", "objective": "total" if rng.random() < 0.5 else "makespan",
           "vehicles": vehicles, "targets": targets, "planner": {"use_all_vehicles": use_all}}
    if zoned and rng.random() < 0.5:   # a thin wall that targets walk across: where FIFO can fail
        doc["obstacles"] = [{"id": "wall", "polygon": [[-1, -40], [1, -40], [1, 40], [-1, 40]]}]
        for t in targets[: int(rng.integers(1, 3))]:
            side = 1.0 if rng.random() < 0.5 else -1.0
            t["position"] = [side * float(rng.uniform(2, 15)), float(rng.uniform(-30, 30))]
            t["velocity"] = [-side * float(rng.uniform(0.05, 0.3)) * slow, 0.0]
    elif zoned:
        doc["obstacles"] = [_rect(rng, i) for i in range(int(rng.integers(1, 3)))]
    return doc


def _rect(rng: np.random.Generator, i: int) -> dict:
    (cx, cy), (w, h) = rng.uniform(-40, 40, 2), rng.uniform(4, 30, 2) / 2
    return {"id": f"z{i}", "polygon": [[cx - w, cy - h], [cx + w, cy - h], [cx + w, cy + h], [cx - w, cy + h]]}


def fuzz_problem(seed: int) -> Problem | None:
    """The instance's problem, or None when it is refused (a start inside a zone, an uncatchable target)."""
    try:
        return problem_from_scenario(scenario_from_dict(fuzz_case(seed)))
    except (ScenarioError, ValueError):
        return None


def brute_force_value(p: Problem) -> float:
    """Optimum over every assignment of targets to vehicles and every order, earliest catches.

    Per vehicle, every order is walked (a depth-first search sharing prefixes, no dominance),
    giving the best return for each target set; then every assignment of the sets is combined."""
    best = [_best_returns(p, k) for k in range(p.k)]
    out = math.inf
    for assign in itertools.product(range(p.k), repeat=p.n):
        masks = [sum(1 << j for j, a in enumerate(assign) if a == k) for k in range(p.k)]
        if p.use_all_vehicles and not all(masks):
            continue
        out = min(out, combine(p.objective, [best[k][m] for k, m in enumerate(masks)]))
    return out


def _best_returns(p: Problem, k: int) -> list[float]:
    best = [math.inf] * (1 << p.n)

    def walk(mask: int, x: float, y: float, t: float) -> None:
        best[mask] = min(best[mask], float(p.go_home(k, x, y, t)))
        for j in range(p.n):
            if not mask >> j & 1:
                tc = float(p.catch(k, j, x, y, t))
                qx, qy = (float(c) for c in p.target_at(j, tc))
                walk(mask | 1 << j, qx, qy, tc)

    walk(0, float(p.start[k, 0]), float(p.start[k, 1]), float(p.start_time[k]))
    return best


def check(plan, truth: float, what: str) -> None:
    """The certificate rules against the true optimum."""
    tol = SAFE * max(1.0, abs(truth))
    assert plan.lower_bound <= truth + tol, f"{what}: lower_bound {plan.lower_bound!r} above the optimum {truth!r}"
    assert plan.value >= truth - tol, f"{what}: value {plan.value!r} below the optimum {truth!r}"
    if plan.status == "optimal":
        assert abs(plan.value - truth) <= REL * max(1.0, abs(truth)), \
            f"{what}: 'optimal' at {plan.value!r}, the optimum is {truth!r}"


def methods(seed: int, p: Problem):
    """(name, plan) of every method on the instance; the costly MILPs on a share of the seeds.
    Short time limits: a method stopped early must still state only what it proved."""
    yield "exact", solve(p, SolveParams(method="exact"))
    yield "auto", solve(p, SolveParams(method="auto", time_limit_s=1))
    yield "heuristic", solve(p, SolveParams(method="heuristic", time_limit_s=0.05, seed=seed))
    yield "milp", solve(p, SolveParams(method="milp", time_limit_s=0.5))
    yield "bnp", solve(p, SolveParams(method="bnp", time_limit_s=1))
    if seed % 4 == 0 and p.n <= 6:
        yield "tangent milp", solve_milp(p, MaxRuntime(0.5), use_dp_bound=False)
    if seed % 8 == 1 and p.n >= 2 and p.n <= (3 if p.zones is not None else 5):
        yield "paper", solve(p, SolveParams(method="paper", time_limit_s=1))


@pytest.mark.parametrize("seed", SEEDS, ids=lambda s: f"seed{s}")
def test_every_certificate_holds(seed):
    p = fuzz_problem(seed)
    if p is None:
        pytest.skip("instance refused by the scenario checks")
    if p.zones is None:
        truth = solve_exact(p).value
        if seed % 5 == 0:   # the DP itself, against the brute force
            assert math.isclose(brute_force_value(p), truth, rel_tol=1e-9)
    else:
        truth = brute_force_value(p)
    assert math.isfinite(truth)
    for what, plan in methods(seed, p):
        assert sorted(t for o in plan.orders.values() for t in o) == sorted(p.target_ids), what
        check(plan, truth, f"seed {seed}, {what}")
    if p.zones is None:
        assert solve_exact(p).status == "optimal"


def test_the_fuzz_covers_what_it_claims():
    """The seeds span the kinds of instances the test is meant to cover."""
    docs = [fuzz_case(s) for s in SEEDS]
    probs = [fuzz_problem(s) for s in SEEDS]
    kept = [(d, p) for d, p in zip(docs, probs) if p is not None]
    assert len(kept) >= 200
    assert {len(d["vehicles"]) for d, _ in kept} == {1, 2, 3}
    assert {d["objective"] for d, _ in kept} == {"makespan", "total"}
    assert {d["planner"]["use_all_vehicles"] for d, _ in kept} == {True, False}
    assert sum(p.zones is not None for _, p in kept) >= 20
    assert max(p.n for _, p in kept) == 7
    assert any(len({(v["speed"], tuple(v["start"]), v.get("start_time", 0)) for v in d["vehicles"]}) < len(d["vehicles"])
               for d, _ in kept)   # some interchangeable vehicles
