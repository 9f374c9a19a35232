"""Certified optimum by dynamic programming over subsets of targets, vectorised with numpy.

Per vehicle: T[m, j] is the earliest time it can have caught every target in mask m,
ending with j (earliest is best, so this is exact). Its best return time for exactly the
set m follows. The vehicles' sets are then combined exactly (a min-max or min-sum
subset convolution over all (set, subset) pairs), which also handles vehicles that
differ in speed, start, start time and home.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numpy.typing import NDArray

from ..evaluate import build_plan
from ..plan import Plan
from ..problem import Problem

MAX_TARGETS = 15   # 3^15 (set, subset) pairs is the memory ceiling on a 24 GiB machine with room to spare


@dataclass(frozen=True, eq=False)
class VehicleTable:
    """One vehicle's DP: best return time and traceback for every target subset."""

    best_return: NDArray[np.float64]   # (2^n,)
    last: NDArray[np.int64]            # (2^n,) last target of the best order, -1 for the empty set
    pred: NDArray[np.int8]             # (2^n, n) predecessor of j in the best order ending with j

    def order(self, mask: int) -> list[int]:
        """The optimal visiting order of exactly the targets in `mask`."""
        out: list[int] = []
        j = int(self.last[mask])
        while mask and j >= 0:
            out.append(j)
            i = int(self.pred[mask, j])
            mask ^= 1 << j
            j = i
        return out[::-1]


@lru_cache(maxsize=4)
def _layers(n: int) -> tuple[NDArray[np.int64], ...]:
    masks = np.arange(1 << n, dtype=np.int64)
    pop = np.zeros(1 << n, dtype=np.int64)
    for i in range(n):
        pop += (masks >> i) & 1
    return tuple(masks[pop == c] for c in range(n + 1))


def vehicle_table(problem: Problem, k: int, upper: float = math.inf,
                  deadline: float = math.inf) -> VehicleTable | None:
    """Run the subset DP for vehicle k. With a finite `upper`, partial routes that cannot be home by
    then are dropped (flying straight home is the fastest way back, so every set whose best return
    is within `upper` keeps its exact value); None if `deadline` (perf_counter) passes first."""
    n = problem.n
    size = 1 << n
    cap = upper * (1 + 1e-9) + 1e-9
    T = np.full((size, n), np.inf)
    X = np.zeros((size, n))
    Y = np.zeros((size, n))
    pred = np.full((size, n), -1, dtype=np.int8)
    sx, sy = (float(c) for c in problem.start[k])
    t0 = float(problem.start_time[k])
    for j in range(n):
        m = 1 << j
        tj = float(problem.catch(k, j, sx, sy, t0))
        x, y = (float(c) for c in problem.target_at(j, tj))
        if float(problem.go_home(k, x, y, tj)) <= cap:
            T[m, j], X[m, j], Y[m, j] = tj, x, y
    layers = _layers(n)
    for c in range(2, n + 1):
        if time.perf_counter() > deadline:
            return None
        layer = layers[c]
        alive = False
        for j in range(n):
            ms = layer[((layer >> j) & 1) == 1]
            prev = ms ^ (1 << j)
            tp = T[prev]
            ok = np.isfinite(tp)
            rows = ok.any(axis=1)
            if not rows.any():
                continue
            ms, prev, tp, ok = ms[rows], prev[rows], tp[rows], ok[rows]
            r, i = np.nonzero(ok)
            pr = prev[r]
            cand = np.full(ok.shape, np.inf)
            cand[r, i] = problem.catch(k, j, X[pr, i], Y[pr, i], tp[r, i])
            best_i = np.argmin(cand, axis=1)
            tj = cand[np.arange(len(ms)), best_i]
            x, y = problem.target_at(j, tj)
            keep = np.asarray(problem.go_home(k, x, y, tj)) <= cap
            if keep.any():
                alive = True
                mk = ms[keep]
                T[mk, j] = tj[keep]
                X[mk, j] = np.asarray(x)[keep]
                Y[mk, j] = np.asarray(y)[keep]
                pred[mk, j] = best_i[keep]
        if not alive:
            break
    home = np.full((size, n), np.inf)
    for j in range(n):
        f = np.isfinite(T[:, j])
        home[f, j] = problem.go_home(k, X[f, j], Y[f, j], T[f, j])
    last = np.argmin(home, axis=1).astype(np.int64)
    best = home[np.arange(size), last]
    best[0] = float(problem.go_home(k, sx, sy, t0))
    last[0] = -1
    last[~np.isfinite(best)] = -1
    return VehicleTable(best, last, pred)


@lru_cache(maxsize=2)
def _submask_pairs(n: int) -> tuple[NDArray[np.int32], NDArray[np.int32]]:
    """All (S, T) with T a subset of S, via base-3 digits (0: not in S, 1: in S only, 2: in both)."""
    idx = np.arange(3 ** n, dtype=np.int64)
    S = np.zeros(idx.shape, dtype=np.int32)
    T = np.zeros(idx.shape, dtype=np.int32)
    for i in range(n):
        d = idx % 3
        idx //= 3
        S |= (d > 0).astype(np.int32) << i
        T |= (d == 2).astype(np.int32) << i
    return S, T


def combine_tables(objective: str, bests: list[NDArray[np.float64]], n: int) -> tuple[float, list[int]]:
    """Exact best split of all n targets among vehicles; returns value and each vehicle's mask."""
    op = np.maximum if objective == "makespan" else np.add
    full = (1 << n) - 1
    F = bests[0]
    choices: list[NDArray[np.int32]] = []
    for k in range(1, len(bests) - 1):
        S, T = _submask_pairs(n)
        vals = op(F[S ^ T], bests[k][T])
        F_new = np.full(1 << n, np.inf)
        np.minimum.at(F_new, S, vals)
        win = vals <= F_new[S]
        choice = np.zeros(1 << n, dtype=np.int32)
        choice[S[win]] = T[win]
        choices.append(choice)
        F = F_new
    if len(bests) == 1:
        return float(F[full]), [full]
    Ts = np.arange(1 << n, dtype=np.int64)
    vals = op(F[full ^ Ts], bests[-1][Ts])
    t_last = int(np.argmin(vals))
    masks = [t_last]
    rest = full ^ t_last
    for choice in reversed(choices):
        t = int(choice[rest])
        masks.append(t)
        rest ^= t
    masks.append(rest)
    return float(vals[t_last]), masks[::-1]


def solve_exact(problem: Problem) -> Plan:
    """Proven-optimal plan for either objective; raises ValueError beyond MAX_TARGETS targets."""
    if problem.n > MAX_TARGETS:
        raise ValueError(f"exact: {problem.n} targets is beyond the exact solver's {MAX_TARGETS}; "
                         "use --method milp or heuristic")
    if problem.use_all_vehicles and problem.n < problem.k:
        raise ValueError(f"planner.use_all_vehicles: {problem.k} vehicles cannot all be used with {problem.n} targets")
    t_start = time.perf_counter()
    tables: list[VehicleTable] = []
    for k in range(problem.k):
        twin = next((i for i in range(k) if problem.same_vehicle(i, k)), None)
        tables.append(tables[twin] if twin is not None else vehicle_table(problem, k))
    bests = [t.best_return.copy() for t in tables]
    if problem.use_all_vehicles:
        for b in bests:
            b[0] = np.inf
    value, masks = combine_tables(problem.objective, bests, problem.n)
    orders = [tables[k].order(m) for k, m in enumerate(masks)]
    elapsed = time.perf_counter() - t_start
    plan = build_plan(problem, orders, method="exact", lower_bound=value, solve_seconds=elapsed)
    # The DP value and the evaluator's value are the same arithmetic; guard against drift all the same.
    if not np.isclose(plan.value, value, rtol=1e-9, atol=1e-9):
        raise AssertionError(f"exact: DP value {value} disagrees with evaluated routes {plan.value}")
    return plan
