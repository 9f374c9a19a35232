"""Proven makespan bounds (and optimal plans) from per-vehicle subset DPs pruned by an incumbent.

For every vehicle class, `pruned_table` runs the subset DP of `exact.py` (earliest catch
of every target set ending with each target) but drops every partial route that can no
longer get home by the incumbent's value U: from any state, flying straight home is the
fastest way back, so such a state cannot be part of a route returning by U. Every set whose
best return is <= U keeps its exact value; the others are >= U or infinite.

`makespan_cover_bound` turns the tables into the exact makespan optimum (as a proven lower
bound, and a plan reaching it): with D_k[S] = min over S' >= S of best_k[S'] (a route of a
superset, restricted to S, returns no later), the families F_k(l) = {S : D_k[S] <= l} are
down-closed, and the optimum is the least l for which one set per vehicle, set k in
F_k(l), covers all targets. Whether they cover is counted exactly: the number of pairs
(A, B), A in G, B in F, with A | B = S is the Moebius transform of zeta(G) * zeta(F), which
is at most 4^n and so exact in uint64 arithmetic (n <= 31) even where intermediate sums
wrap. l runs by bisection over the table values. The bound is valid for any tables that
never overestimate a set's best return, which the pruning preserves for values <= U, and
which the DP's labels preserve where no-fly zones break FIFO; a table whose labels did
not suffice (`VehicleTable.exact` False) gives routes but no bound.
"""
from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ..evaluate import orders_value
from ..problem import Problem
from ..stop import NO_LIMIT, StopRule
from .arcs import vehicle_classes
from .exact import VehicleTable, vehicle_table

DP_MAX_TARGETS = 20      # 2^20 x 20 states per vehicle class: ~0.5 GB of work arrays
REL_SAFETY = 1e-9        # the bound is lowered by this relative amount against rounding


def pruned_table(problem: Problem, k: int, upper: float, stop: StopRule = NO_LIMIT) -> VehicleTable | None:
    """Vehicle k's subset DP without the partial routes that cannot return by `upper` (None if `stop` says stop)."""
    return vehicle_table(problem, k, upper=upper, stop=stop)


def _superset_min(best: NDArray[np.float64], n: int) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """D[S] = min over supersets S' of best[S'], and an S' reaching it."""
    D = best.copy()
    src = np.arange(1 << n, dtype=np.int64)
    for i in range(n):
        d = D.reshape(-1, 2, 1 << i)
        s = src.reshape(-1, 2, 1 << i)
        better = d[:, 1, :] < d[:, 0, :]
        d[:, 0, :] = np.where(better, d[:, 1, :], d[:, 0, :])
        s[:, 0, :] = np.where(better, s[:, 1, :], s[:, 0, :])
    return D, src


def _zeta(a: NDArray[np.uint64], n: int) -> NDArray[np.uint64]:
    a = a.copy()
    for i in range(n):
        v = a.reshape(-1, 2, 1 << i)
        v[:, 1, :] += v[:, 0, :]
    return a


def _mobius(a: NDArray[np.uint64], n: int) -> NDArray[np.uint64]:
    for i in range(n):
        v = a.reshape(-1, 2, 1 << i)
        v[:, 1, :] -= v[:, 0, :]
    return a


def _join(G: NDArray[np.bool_], F: NDArray[np.bool_], n: int) -> NDArray[np.bool_]:
    """{A | B : A in G, B in F}, counted exactly (wrap-around uint64 arithmetic, true counts < 2^64)."""
    with np.errstate(over="ignore"):
        prod = _zeta(G.astype(np.uint64), n) * _zeta(F.astype(np.uint64), n)
        return _mobius(prod, n) > 0


def _covers(fams: list[NDArray[np.bool_]], n: int, keep: bool = False):
    """Whether one set from each family (in order) covers all n targets; with keep, the joins too."""
    full = (1 << n) - 1
    joins = [fams[0]]
    for F in fams[1:-1]:
        joins.append(_join(joins[-1], F, n))
    if len(fams) == 1:
        ok = bool(fams[0][full])
    else:
        A = np.arange(1 << n)
        ok = bool(np.any(fams[-1] & joins[-1][full ^ A]))
    return (ok, joins) if keep else ok


def makespan_cover_bound(problem: Problem, tables: list[VehicleTable], upper: float):
    """(proven lower bound on the makespan, orders of a plan at that bound or None) from per-vehicle tables.

    tables[k] is vehicle k's table (pruned at `upper` or not). Requires makespan.
    """
    n = problem.n
    cap = upper * (1 + 1e-9) + 1e-9
    Ds, srcs = [], []
    cache: dict[int, tuple] = {}
    for tb in tables:
        if id(tb) not in cache:
            cache[id(tb)] = _superset_min(tb.best_return, n)
        D, src = cache[id(tb)]
        Ds.append(D)
        srcs.append(src)
    fam = _families(problem, Ds)
    vals = np.unique(np.concatenate([D[np.isfinite(D) & (D <= cap)] for D in Ds]))
    if len(vals) == 0 or not _covers(fam(vals[-1]), n):
        return -np.inf, None    # cannot happen for tables that are exact up to a feasible `upper`
    lo, hi = 0, len(vals) - 1   # vals[hi] covers; find the least covering value
    while lo < hi:
        mid = (lo + hi) // 2
        if _covers(fam(vals[mid]), n):
            hi = mid
        else:
            lo = mid + 1
    lam = float(vals[hi])
    bound = lam - REL_SAFETY * max(1.0, abs(lam))
    return bound, _recover(problem, tables, fam(lam), srcs)


def _families(problem: Problem, Ds):
    """l -> the vehicles' families F_k(l); without the empty set when every vehicle must be used."""
    def fam(lam):
        out = [D <= lam for D in Ds]
        if problem.use_all_vehicles:
            for F in out:
                F[0] = False
        return out
    return fam


def _recover(problem: Problem, tables, fams, srcs) -> list[list[int]] | None:
    """One set per vehicle covering all targets (families at the optimal level), as exactly timed orders."""
    n, K = problem.n, problem.k
    ok, joins = _covers(fams, n, keep=True)
    if not ok:
        return None
    A_all = np.arange(1 << n, dtype=np.int64)
    S = (1 << n) - 1
    sets = [0] * K
    for k in range(K - 1, 0, -1):
        sub = A_all[(A_all & ~S) == 0]
        good = sub[fams[k][sub] & joins[k - 1][S ^ sub]]
        if len(good) == 0:
            return None
        a = int(good[-1])
        sets[k] = a
        S ^= a
    sets[0] = S
    orders = []
    for k in range(K):
        a = sets[k]
        full_order = tables[k].order(int(srcs[k][a]))
        orders.append([j for j in full_order if (a >> j) & 1])
    if sorted(j for o in orders for j in o) != list(range(n)):
        return None
    return orders


def dp_makespan_bound(problem: Problem, upper: float, stop: StopRule = NO_LIMIT):
    """(bound, orders or None) for a makespan problem within DP_MAX_TARGETS targets; None if `stop` says stop."""
    if problem.objective != "makespan" or problem.n > DP_MAX_TARGETS or problem.n == 0 or problem.k == 0:
        return None
    tables = _class_tables(problem, [upper] * problem.k, stop)
    if tables is None or stop.remaining_s() < 0:
        return None
    bound, orders = makespan_cover_bound(problem, tables, upper)
    if not all(tb.exact for tb in tables):   # a non-FIFO state outgrew its labels: routes, no bound
        bound = -np.inf
    if orders is not None and not np.isfinite(orders_value(problem, orders)):
        orders = None
    return bound, orders


TOTAL_COMBINE_MAX = 14   # exact min-sum combination of the tables (3^n pairs) up to here; Lagrangian beyond


def _class_tables(problem: Problem, caps: list[float], stop: StopRule) -> list[VehicleTable] | None:
    by_class: dict[int, VehicleTable] = {}
    for cls in vehicle_classes(problem):
        tb = pruned_table(problem, cls[0], caps[cls[0]], stop)
        if tb is None:
            return None
        for k in cls:
            by_class[k] = tb
    return [by_class[k] for k in range(problem.k)]


def lagrangian_total_bound(problem: Problem, tables: list[VehicleTable], upper: float, iters: int = 150,
                           stop: StopRule = NO_LIMIT) -> float:
    """Set-partitioning Lagrangian bound on the total: sum mu_j + sum_k min_S (best_k[S] - mu(S)).

    Valid for every mu (each vehicle's set is chosen freely, overlaps allowed), so the best
    value over the subgradient iterations is a proven bound as long as every table is exact
    on the sets of an optimal plan (pruned tables are, for plans no worse than `upper`).
    """
    n = problem.n
    bests = []
    for tb in tables:
        b = tb.best_return.copy()
        if problem.use_all_vehicles:
            b[0] = np.inf
        bests.append(b)
    bit = np.zeros((n, 1 << n), dtype=bool)
    masks = np.arange(1 << n)
    for j in range(n):
        bit[j] = (masks >> j) & 1 == 1
    mu = np.zeros(n)
    best_L = -np.inf
    theta = 1.0
    stall = 0
    for _ in range(iters):
        if stop.remaining_s() < 0:
            break
        musum = np.zeros(1 << n)
        for j in range(n):
            v = musum.reshape(-1, 2, 1 << j)
            v[:, 1, :] += mu[j]
        L = float(mu.sum())
        cover = np.zeros(n)
        for b in bests:
            red = b - musum
            s = int(np.argmin(red))
            L += float(red[s])
            cover += bit[:, s]
        if L > best_L + 1e-12 * max(1.0, abs(L)):
            best_L, stall = L, 0
        else:
            stall += 1
            if stall >= 5:
                theta, stall = theta / 2, 0
        g = 1.0 - cover
        gg = float(g @ g)
        if gg == 0 or not np.isfinite(L):
            break
        mu = mu + theta * (upper - L) / gg * g
    return best_L - REL_SAFETY * max(1.0, abs(best_L))


def dp_bound(problem: Problem, upper: float, stop: StopRule = NO_LIMIT):
    """(proven lower bound, orders of a plan or None) from pruned per-vehicle DPs, either objective.

    None when the problem is too large for the DPs or `stop` said stop. Makespan: the
    exact optimum (cover bound). Total: the exact min-sum combination up to
    TOTAL_COMBINE_MAX targets (or one vehicle), else the Lagrangian bound (no plan).
    """
    if problem.n > DP_MAX_TARGETS or problem.n == 0 or problem.k == 0:
        return None
    if problem.objective == "makespan":
        return dp_makespan_bound(problem, upper, stop)
    from .exact import combine_tables, return_caps
    tables = _class_tables(problem, return_caps(problem, upper), stop)   # each return, in plans <= upper
    if tables is None or stop.remaining_s() < 0:
        return None
    if problem.k == 1 or problem.n <= TOTAL_COMBINE_MAX:
        bests = [tb.best_return.copy() for tb in tables]
        if problem.use_all_vehicles:
            for b in bests:
                b[0] = np.inf
        value, masks = combine_tables("total", bests, problem.n)
        if not np.isfinite(value):
            return None
        orders = [tables[k].order(m) for k, m in enumerate(masks)]
        if not np.isfinite(orders_value(problem, orders)):
            orders = None
        if not all(tb.exact for tb in tables):
            return -np.inf, orders
        return value - REL_SAFETY * max(1.0, abs(value)), orders
    if not all(tb.exact for tb in tables):
        return None
    return lagrangian_total_bound(problem, tables, upper, stop=stop), None
