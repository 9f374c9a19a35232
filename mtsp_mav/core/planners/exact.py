"""Certified optimum by dynamic programming over subsets of targets, vectorised with numpy.

Per vehicle: T[m, j, :] are the times at which it can have caught every target in mask m,
ending with j, each by chaining earliest catches (the model, see `mtsp_mav.core.fifo`). Where
the catch is FIFO (always without zones, and with zones while the targets' tracks stay out
of them) the earliest time is best and one label per state is exact. Where a target's
track crosses a zone, a later arrival can lead to an earlier catch further on, so the
state keeps a small set of labels (times) that no other label provably dominates
(`fifo` gives the rule); a state that needs more labels than the table holds makes the
table inexact (`VehicleTable.exact`), and nothing is certified from it. Its best return
time for exactly the set m follows. The vehicles' sets are then combined exactly (a
min-max or min-sum subset convolution over all (set, subset) pairs), which also handles
vehicles that differ in speed, start, start time and home.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace
from functools import lru_cache

import numpy as np
from numpy.typing import NDArray

from .. import fifo, timing
from ..evaluate import build_plan
from ..plan import Plan
from ..problem import Problem
from ..stop import NO_LIMIT, StopRule
from . import arcs

MAX_TARGETS = 15   # 3^15 (set, subset) pairs is the memory ceiling on a 24 GiB machine with room to spare
LABEL_BUDGET = 1 << 22   # (set, last target, label) entries of one table when labels are needed


@dataclass(frozen=True, eq=False)
class VehicleTable:
    """One vehicle's DP: best return time and traceback for every target subset.

    Labels are coded j * labels + r (label r of last target j). `exact` is False when some
    state needed more labels than the table holds: its values are then still those of real
    routes (upper bounds) but may exceed the best return of their set.
    """

    best_return: NDArray[np.float64]   # (2^n,)
    last: NDArray[np.int64]            # (2^n,) code of the best final label, -1 for the empty set
    pred: NDArray[np.signedinteger]    # (2^n, n, labels) code of the predecessor label, -1 for none (int16 or int32)
    labels: int = 1
    exact: bool = True

    def order(self, mask: int) -> list[int]:
        """The optimal visiting order of exactly the targets in `mask`."""
        out: list[int] = []
        code = int(self.last[mask])
        while mask and code >= 0:
            j, r = divmod(code, self.labels)
            out.append(j)
            code = int(self.pred[mask, j, r])
            mask ^= 1 << j
        return out[::-1]


@lru_cache(maxsize=4)
def _layers(n: int) -> tuple[NDArray[np.int64], ...]:
    masks = np.arange(1 << n, dtype=np.int64)
    pop = np.zeros(1 << n, dtype=np.int64)
    for i in range(n):
        pop += (masks >> i) & 1
    return tuple(masks[pop == c] for c in range(n + 1))


def label_capacity(n: int, crossing: bool) -> int:
    """Labels per state: 1 when no target ever enters a zone, else what the budget allows (at most (n-1)!)."""
    if not crossing:
        return 1
    return int(max(1, min(LABEL_BUDGET // ((1 << n) * n), math.factorial(max(n - 1, 1)))))


def _select(row: NDArray[np.int64], t: NDArray[np.float64], inside: NDArray[np.float64],
            theta: NDArray[np.float64]) -> NDArray[np.bool_]:
    """Which candidate labels of one target's states must be kept (inputs sorted by row, then time).

    Kept: distinct times, except that among the times above the row's `theta` (every
    unvisited target FIFO from there) only the earliest of each free sojourn of the last
    target survives (fifo's dominance rule); times at a sojourn's edge (the target caught as
    it leaves a zone) are always kept.
    """
    keep = np.ones(len(t), dtype=bool)
    keep[1:] = (row[1:] != row[:-1]) | (t[1:] != t[:-1])
    cls = fifo.sojourn_class(inside, t)
    idx = np.flatnonzero(keep & (t > theta[row] + fifo.EPS_T) & (cls >= 0))
    idx = idx[np.lexsort((t[idx], cls[idx], row[idx]))]
    later = np.zeros(len(idx), dtype=bool)
    later[1:] = (row[idx][1:] == row[idx][:-1]) & (cls[idx][1:] == cls[idx][:-1])
    keep[idx[later]] = False
    return keep


def _candidates(problem: Problem, k: int, j: int, XY: tuple[NDArray[np.float64], NDArray[np.float64]],
                prev: NDArray[np.int64], tp: NDArray[np.float64], inside, theta):
    """(row, time, predecessor code) of the labels state rows keep for target j, sorted by row and time.

    `tp` (rows, n * labels) are the predecessor labels' times, XY[.][prev] their positions. Where
    no state can need a second label (j never in a zone, every unvisited target FIFO) only
    each row's earliest catch is taken, without sorting.
    """
    r, i = np.nonzero(np.isfinite(tp))
    tc = np.asarray(problem.catch(k, j, XY[0][prev[r], i], XY[1][prev[r], i], tp[r, i]), dtype=np.float64)
    if len(inside) == 0 and np.all(np.isneginf(theta)):
        cand = np.full(tp.shape, np.inf)
        cand[r, i] = tc
        code = np.argmin(cand, axis=1)
        t = cand[np.arange(len(cand)), code]
        row = np.flatnonzero(np.isfinite(t))
        return row, t[row], code[row]
    fin = np.isfinite(tc)
    r, i, tc = r[fin], i[fin], tc[fin]
    o = np.lexsort((tc, r))
    r, i, tc = r[o], i[o], tc[o]
    keep = _select(r, tc, inside, theta)
    return r[keep], tc[keep], i[keep]


@lru_cache(maxsize=4)
def _layer_pairs(n: int) -> tuple[tuple[NDArray[np.int64], NDArray[np.int64]], ...]:
    """Per layer c: every (mask, last target) state with |mask| = c, as two index arrays."""
    out = []
    for layer in _layers(n):
        r, j = np.nonzero((layer[:, None] >> np.arange(n)) & 1)
        out.append((layer[r], j.astype(np.int64)))
    return tuple(out)


def _fill_layer(problem: Problem, k: int, ms: NDArray[np.int64], js: NDArray[np.int64], T: NDArray[np.float64],
                XY: tuple[NDArray[np.float64], NDArray[np.float64]], pred: NDArray[np.signedinteger],
                cap: float) -> bool:
    """One layer of the DP where every catch is FIFO (one label per state, the earliest): all
    states (ms, js) at once, each from its best predecessor label. Returns whether any state is reachable."""
    size, n, R = T.shape
    X, Y = (a.reshape(size, n, R) for a in XY)
    prev = ms ^ (np.int64(1) << js)
    tp = T[prev].reshape(len(ms), n * R)
    r, i = np.nonzero(np.isfinite(tp))
    if r.size == 0:
        return False
    cand = np.full(tp.shape, np.inf)
    cand[r, i] = timing.catch_many(problem, k, js[r], XY[0][prev[r], i], XY[1][prev[r], i], tp[r, i])
    code = np.argmin(cand, axis=1)
    t = cand[np.arange(len(cand)), code]
    row = np.flatnonzero(np.isfinite(t))
    t, j = t[row], js[row]
    x, y = timing.positions(problem, j, t)
    ok = np.asarray(problem.go_home(k, x, y, t)) <= cap
    row, t, j, x, y = row[ok], t[ok], j[ok], x[ok], y[ok]
    mk = ms[row]
    T[mk, j, 0], X[mk, j, 0], Y[mk, j, 0] = t, x, y
    pred[mk, j, 0] = code[row]
    return row.size > 0


def vehicle_table(problem: Problem, k: int, upper: float = math.inf, stop: StopRule = NO_LIMIT,
                  labels: int | None = None) -> VehicleTable | None:
    """Run the subset DP for vehicle k. With a finite `upper`, partial routes that cannot be home by
    then are dropped (flying straight home is the fastest way back, so every set whose best return
    is within `upper` keeps its exact value); None if `stop` says stop first.
    `labels` caps the labels per state (default: `label_capacity`); the table says if it sufficed."""
    n = problem.n
    size = 1 << n
    cap = upper * (1 + 1e-9) + 1e-9
    sx, sy = (float(c) for c in problem.start[k])
    t0 = float(problem.start_time[k])
    first = np.array([float(problem.catch(k, j, sx, sy, t0)) for j in range(n)])
    hi = min(cap, problem.zones.horizon_s) if problem.zones is not None else cap
    thr = fifo.thresholds(problem, first, hi)
    inside = [fifo.inside_intervals(problem, j) for j in range(n)]
    theta = fifo.unvisited_max(thr)
    R = labels if labels is not None else label_capacity(n, any(len(a) for a in inside))
    T = np.full((size, n, R), np.inf)
    X = np.zeros((size, n, R))
    Y = np.zeros((size, n, R))
    pred = np.full((size, n, R), -1, dtype=np.int16 if n * R < 1 << 15 else np.int32)
    for j in range(n):
        x, y = (float(c) for c in problem.target_at(j, first[j]))
        if float(problem.go_home(k, x, y, first[j])) <= cap:
            T[1 << j, j, 0], X[1 << j, j, 0], Y[1 << j, j, 0] = first[j], x, y
    XY = (X.reshape(size, n * R), Y.reshape(size, n * R))   # views: (mask, code) -> position
    exact = True
    layers = _layers(n)
    one_label = not any(len(a) for a in inside) and bool(np.all(np.isneginf(theta)))
    for c in range(2, n + 1):
        if stop.remaining_s() < 0:
            return None
        if one_label:
            if not _fill_layer(problem, k, *_layer_pairs(n)[c], T, XY, pred, cap):
                break
            continue
        alive = False
        for j in range(n):
            ms = layers[c][((layers[c] >> j) & 1) == 1]
            prev = ms ^ (1 << j)
            tp = T[prev].reshape(len(ms), n * R)
            rows = np.isfinite(tp).any(axis=1)
            if not rows.any():
                continue
            ms, prev, tp = ms[rows], prev[rows], tp[rows]
            row, tj, code = _candidates(problem, k, j, XY, prev, tp, inside[j], theta[ms])
            x, y = problem.target_at(j, tj)
            ok = np.asarray(problem.go_home(k, x, y, tj)) <= cap
            row, tj, code = row[ok], tj[ok], code[ok]
            if row.size == 0:
                continue
            idx = np.arange(row.size)
            rank = idx - np.maximum.accumulate(np.where(np.r_[True, row[1:] != row[:-1]], idx, 0))
            exact &= not bool(np.any(rank >= R))
            sel = rank < R
            alive = True
            mk, slot, tj, code = ms[row[sel]], rank[sel], tj[sel], code[sel]
            x, y = problem.target_at(j, tj)
            T[mk, j, slot], X[mk, j, slot], Y[mk, j, slot] = tj, x, y
            pred[mk, j, slot] = code
        if not alive:
            break
    home = np.full((size, n * R), np.inf)
    f = np.isfinite(T.reshape(size, n * R))
    home[f] = problem.go_home(k, X.reshape(size, n * R)[f], Y.reshape(size, n * R)[f], T.reshape(size, n * R)[f])
    last = np.argmin(home, axis=1).astype(np.int64)
    best = home[np.arange(size), last]
    best[0] = float(problem.go_home(k, sx, sy, t0))
    last[0] = -1
    last[~np.isfinite(best)] = -1
    return VehicleTable(best, last, pred, R, exact)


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


def return_caps(problem: Problem, upper: float) -> list[float]:
    """Latest return of each vehicle in any plan no worse than `upper` (`arcs.return_caps`)."""
    return [float(c) for c in arcs.return_caps(problem, upper, arcs.idle_returns(problem))]


def _tables(problem: Problem, caps: list[float], labels: int | None,
            stop: StopRule = NO_LIMIT) -> list[VehicleTable] | None:
    tables: list[VehicleTable] = []
    for k in range(problem.k):
        twin = next((i for i in range(k) if problem.same_vehicle(i, k) and caps[i] == caps[k]), None)
        tb = tables[twin] if twin is not None else vehicle_table(problem, k, caps[k], stop, labels)
        if tb is None:
            return None
        tables.append(tb)
    return tables


def _best_orders(problem: Problem, tables: list[VehicleTable]) -> tuple[float, list[list[int]]]:
    """The optimal split and orders. For the makespan, among the splits that reach it, the one with
    the least sum of return times (as the heuristic compares): the makespan alone leaves every
    route but the longest free, and a re-plan would then move targets between vehicles for nothing."""
    bests = [t.best_return.copy() for t in tables]
    if problem.use_all_vehicles:
        for b in bests:
            b[0] = np.inf
    value, masks = combine_tables(problem.objective, bests, problem.n)
    if problem.objective == "makespan" and np.isfinite(value) and len(bests) > 1:
        cap = value * (1 + 1e-12) + 1e-12
        within = [np.where(b <= cap, b, np.inf) for b in bests]
        _, masks = combine_tables("total", within, problem.n)
    return value, [tables[k].order(m) for k, m in enumerate(masks)]


def relaxed_bound(problem: Problem) -> float:
    """A proven bound that needs no FIFO: the optimum without zones (shorter paths, FIFO again),
    and the direct-catch bound with them."""
    from .arcs import simple_lower_bound
    if problem.zones is None:
        return simple_lower_bound(problem)
    free, _ = _best_orders(problem, _tables(replace(problem, zones=None), [math.inf] * problem.k, 1))
    return max(free, simple_lower_bound(problem))


def solve_exact(problem: Problem, stop: StopRule = NO_LIMIT) -> Plan:
    """Proven-optimal plan for either objective; raises ValueError beyond MAX_TARGETS targets.

    First one label per state; if that is not provably exact (a target crosses a zone), again
    with labels, the routes pruned at the first value. If the labels did not suffice either,
    or `stop` ended that second run, the plan is the best found, `feasible`, with the bound of
    `relaxed_bound`. (The first run is not stopped: it is the plain DP.) `solve_seconds` is
    `stop.elapsed_s()` (0 under the default NO_LIMIT, which reads no clock).
    """
    if problem.n > MAX_TARGETS:
        raise ValueError(f"exact: {problem.n} targets is beyond the exact solver's {MAX_TARGETS}; "
                         "use --method milp or heuristic")
    if problem.use_all_vehicles and problem.n < problem.k:
        raise ValueError(f"planner.use_all_vehicles: {problem.k} vehicles cannot all be used with {problem.n} targets")
    tables = _tables(problem, [math.inf] * problem.k, 1)
    value, orders = _best_orders(problem, tables)
    extra: dict = {}
    exact = all(t.exact for t in tables)
    if not exact and np.isfinite(value):
        again = _tables(problem, return_caps(problem, value), None, stop)
        if again is None:
            extra["stopped"] = "time limit"
        else:
            v2, o2 = _best_orders(problem, again)
            if v2 <= value:
                value, orders = v2, o2
            exact = all(t.exact for t in again)
            extra["dp_labels"] = max(t.labels for t in again)
    lower = value if exact else relaxed_bound(problem)
    if not exact:
        extra["bound"] = "zone-free relaxation"
    plan = build_plan(problem, orders, method="exact", lower_bound=lower, solve_seconds=stop.elapsed_s(),
                      extra=extra)
    # The DP value and the evaluator's value are the same arithmetic; guard against drift all the same.
    if not np.isclose(plan.value, value, rtol=1e-9, atol=1e-9):
        raise AssertionError(f"exact: DP value {value} disagrees with evaluated routes {plan.value}")
    return plan
