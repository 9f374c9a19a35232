"""Pricing for branch-and-price: a labelling algorithm over exact FIFO catch times.

A label is a partial route of one vehicle class: last target, catch time (which fixes the
position), collected dual P and an ng-memory (the targets it may not visit next). Catch
times come from `Problem.catch`, the evaluator's own timing, one vectorised call per target
and layer. Because catching earlier never makes a later catch later (FIFO: targets are
slower than the vehicles), a label at the same target with an earlier time, a larger P and
a memory that is a subset of another's dominates it: every completion of the second is a
completion of the first that is home no later and collects as much. ng-routes (memory =
visited targets within each target's neighbourhood) keep the routes nearly elementary; a
route that does revisit a target covers it twice in the master, so the LP stays a relaxation.

Labels are extended layer by layer (one more target each); every label that can close
(arc to the depot allowed) is a candidate column. `beam` keeps only the best labels per
target and layer (heuristic pricing); without it the pricing is exact and its minimum
reduced cost is the true one, which the master turns into a Lagrangian bound.

Completion bound (exact pricing, no zones): the least reduced cost any completion of a label
can add, from a backward DP over a time grid that forgets which targets were visited (a
q-route relaxation). A vehicle at a target at t1 can follow it to where it is at t2 > t1
(targets are slower), so the best completion is non-decreasing in time, and the grid time
just before a label's own time bounds it from below; a label whose bound cannot reach a
negative reduced cost is dropped.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..problem import Problem
from ..stop import NO_LIMIT, StopRule
from ..timing import catch_and_place, positions

WINDOW = 24       # neighbours in time order compared for subset-memory dominance
STORE_LAYERS = 2  # earlier layers a new label is compared with (with positive duals, shorter labels rarely dominate)
MAX_LABELS = 400_000   # labels per layer beyond which the exact pricing gives up (memory), like a deadline
COMPLETION_SLOTS = 600   # time-grid steps of the completion bound between a class's start and its cap
COMPLETION_AFTER = 2000  # labels in a layer before the exact pricing computes the bound (~0.1 s at n = 25)


@dataclass(frozen=True, eq=False)
class PricingSpec:
    """What the pricing of one vehicle class needs besides the duals."""

    k: int                    # a representative vehicle of the class
    idle: float               # its return time with no targets
    weight: float             # column cost = weight * (return - idle): 1 for total, 0 for feasibility
    cap: float                # every route must be home by then
    allowed: NDArray[np.bool_]   # (n+1, n+1) arcs allowed, index n = the depot (start / home)
    ng: NDArray[np.int64]        # (n,) ng-neighbourhood of each target as a bit mask (includes itself)
    near: NDArray[np.bool_] | None = None   # (n+1, n) successors the beam (heuristic) pricing tries
    grid: "CompletionGrid | None" = None      # for the completion bound of the exact pricing (t_end >= cap)


@dataclass(frozen=True, eq=False)
class CompletionGrid:
    """Vehicle k's catches from every target's position at every grid time, for the completion bound."""

    t0: float
    dt: float
    t_end: float
    slot: NDArray[np.int64]     # (M+1, n, n): grid slot (floor) of the catch of i from j at grid time m; M+1 = past t_end
    home: NDArray[np.float64]   # (M+1, n): return time from j's position at grid time m


def completion_grid(problem: Problem, k: int, t_end: float, slots: int = COMPLETION_SLOTS) -> CompletionGrid:
    """The grid from vehicle k's start time to `t_end` (no zones: straight flights and FIFO)."""
    n, t0 = problem.n, float(problem.start_time[k])
    dt = max(t_end - t0, 1e-9) / slots
    ts = t0 + dt * np.arange(slots + 1)
    jj = np.repeat(np.arange(n), slots + 1)
    tt = np.tile(ts, n)
    px, py = positions(problem, jj, tt)                        # (n * (M+1),): target j at grid time m
    home = np.asarray(problem.go_home(k, px, py, tt), dtype=np.float64).reshape(n, slots + 1).T
    src = np.arange(n * (slots + 1))
    si, ii = np.repeat(src, n), np.tile(np.arange(n), n * (slots + 1))
    tc, _, _ = catch_and_place(problem, k, ii, px[si], py[si], tt[si])
    tc = np.asarray(tc, dtype=np.float64)
    raw = np.floor((tc - t0) / dt)
    slot = np.where(np.isfinite(raw) & (tc <= t_end), np.clip(raw, 0, slots), slots + 1).astype(np.int64)
    slot = slot.reshape(n, slots + 1, n).transpose(1, 0, 2)
    return CompletionGrid(t0, dt, t_end, np.ascontiguousarray(slot), home)


def completion_values(grid: CompletionGrid, spec: PricingSpec, pi: NDArray[np.float64]) -> NDArray[np.float64]:
    """(M+2, n, n+1): a lower bound on weight * (return - idle) - (duals collected after) over every
    completion from target j at grid time m that does not go straight back to the previous target
    p (p = n: none; without that, two near targets would be caught in turn for ever). Row M+1 is
    past the end: no completion."""
    M1, n = grid.home.shape
    G = np.full((M1 + 1, n, n + 1), np.inf)
    arc = spec.allowed[:n, :n].copy()
    np.fill_diagonal(arc, False)
    close = np.where(spec.allowed[:n, n][None, :] & (grid.home <= spec.cap), spec.weight * (grid.home - spec.idle),
                     np.inf)
    rows, cols = np.arange(n)[:, None], np.arange(n)[None, :]
    for m in range(M1 - 1, -1, -1):
        sl = grid.slot[m]
        A = np.where(arc & (sl > m), G[sl, cols, rows] - pi[None, :], np.inf)   # j -> i, then from i after j
        g = np.minimum(_not_back(A), close[m][:, None])
        inside = arc & (sl == m)
        if inside.any():   # (rare: two targets caught within one slot)
            g = _within_slot(g, inside, pi)
        G[m] = g
    return G


def _not_back(A: NDArray[np.float64]) -> NDArray[np.float64]:
    """(n, n+1): row minima of A (j -> i) over i != p for every previous target p (p = n: none)."""
    n = len(A)
    rows = np.arange(n)
    order = np.argsort(A, axis=1)[:, :2]
    first = A[rows, order[:, 0]]
    second = A[rows, order[:, 1]] if n > 1 else np.full(n, np.inf)
    g = np.broadcast_to(first[:, None], (n, n + 1)).copy()
    g[rows, order[:, 0]] = second              # barred from going back to p: its next best
    return g


def _within_slot(base: NDArray[np.float64], inside: NDArray[np.bool_], pi: NDArray[np.float64]) -> NDArray[np.float64]:
    """(n, n+1) values after catches that stay in one slot (`inside[j, i]`), never straight back
    (`base`: the values leaving the slot): shortest walks if they have no negative cycle; else the
    larger of those walks after n+1 passes (which cover every elementary path in the slot) and
    `_reach_bound`, both bounds for an elementary route."""
    n = len(base)
    cols = np.arange(n)[None, :]
    g = base
    for _ in range(n + 1):
        new = np.minimum(g, _not_back(np.where(inside, g[cols, np.arange(n)[:, None]] - pi[None, :], np.inf)))
        if np.array_equal(new, g):
            return g
        g = new
    return np.maximum(g, _reach_bound(base[:, n], inside, pi)[:, None])


def _reach_bound(leaving: NDArray[np.float64], inside: NDArray[np.bool_], pi: NDArray[np.float64]) -> NDArray[np.float64]:
    """(n,): the best value leaving the slot from any target in reach within it, less every positive
    dual in reach: an elementary route meets each of them at most once there."""
    reach = inside.copy()
    for _ in range(len(leaving)):
        grown = reach | ((reach.astype(np.int64) @ inside.astype(np.int64)) > 0)
        if np.array_equal(grown, reach):
            break
        reach = grown
    best = np.minimum(leaving, np.where(reach, leaving[None, :], np.inf).min(axis=1))
    return best - (reach * np.clip(pi, 0.0, None)[None, :]).sum(axis=1)


@dataclass(frozen=True)
class Priced:
    """A route found by the pricing, with its exact return time and reduced cost."""

    order: tuple[int, ...]
    ret: float
    rc: float


@dataclass
class _Layer:
    last: NDArray[np.int64]
    parent: NDArray[np.int64]
    t: NDArray[np.float64]
    x: NDArray[np.float64]
    y: NDArray[np.float64]
    home: NDArray[np.float64]
    P: NDArray[np.float64]
    mem: NDArray[np.int64]


def ng_neighbourhoods(problem: Problem, size: int, samples: int = 32) -> NDArray[np.int64]:
    """Each target's `size` nearest targets (itself included) as bit masks, made symmetric. Nearness is
    the least distance between the two targets over [0, twice the latest first catch by vehicle 0]:
    targets that travel together must remember each other, or routes would cycle between them."""
    n = problem.n
    near = np.zeros((n, n), dtype=bool)
    near[np.arange(n)[:, None], nearest_targets(problem, min(size, n), samples)] = True
    near |= near.T
    return (near.astype(np.int64) << np.arange(n, dtype=np.int64)[None, :]).sum(axis=1)


def nearest_targets(problem: Problem, size: int, samples: int = 32) -> NDArray[np.int64]:
    """(n, size): each target's `size` nearest targets, itself first, by the least distance between
    the two over [0, twice the latest first catch by vehicle 0]."""
    n = problem.n
    t0 = np.array([float(problem.catch(0, j, problem.start[0, 0], problem.start[0, 1], problem.start_time[0]))
                   for j in range(n)])
    ts = np.linspace(float(problem.start_time.min()), 2.0 * float(t0.max()), samples)
    pos = np.array([np.stack(problem.target_at(j, ts), axis=-1) for j in range(n)])   # (n, samples, 2)
    d = np.linalg.norm(pos[:, None] - pos[None, :], axis=-1).min(axis=-1)
    np.fill_diagonal(d, -1.0)
    return np.argsort(d, axis=1, kind="stable")[:, :size]


def ng_feasible(order, ng: NDArray[np.int64]) -> bool:
    """Whether a route is an ng-route for these neighbourhoods (no target while it is remembered)."""
    mem = 0
    for v in order:
        if (mem >> v) & 1:
            return False
        mem = (mem & int(ng[v])) | (1 << v)
    return True


def augment_ng(ng: NDArray[np.int64], order, limit: int) -> bool:
    """Grow the neighbourhoods so that the cycles of `order` (a target met again) become forbidden,
    as in dynamic ng-route augmentation: every target between two visits of v must remember v.
    At most `limit` targets per neighbourhood; returns whether anything changed."""
    changed = False
    last: dict[int, int] = {}
    for pos, v in enumerate(order):
        if v in last:
            for u in order[last[v] + 1:pos]:
                if not (int(ng[u]) >> v) & 1 and int(ng[u]).bit_count() < limit:
                    ng[u] = np.int64(int(ng[u]) | (1 << v))
                    changed = True
        last[v] = pos
    return changed


def near_matrix(masks: NDArray[np.int64]) -> NDArray[np.bool_]:
    """(n+1, n) successor matrix of neighbourhood masks; the depot (row n) may go anywhere."""
    n = len(masks)
    out = np.ones((n + 1, n), dtype=bool)
    out[:n] = ((masks[:, None] >> np.arange(n, dtype=np.int64)[None, :]) & 1) == 1
    return out


def undominated(j, t, P, mem, old: tuple[np.ndarray, ...], window: int = WINDOW) -> NDArray[np.int64]:
    """Indices of the new labels (j, t, P, mem) that no stored label (`old`, same fields) nor another new
    one dominates. Exact among labels with the same target and memory (a running maximum of P in time
    order); for a memory that is a strict subset, only the `window` labels just before in time order
    are compared. Missing a dominance costs time, never correctness."""
    S = len(old[1])
    J, T, PP, M = (np.concatenate([o, a]) for o, a in zip(old, (j, t, P, mem)))
    new = np.arange(len(T)) >= S
    _, rank = np.unique(PP, return_inverse=True)
    R = np.int64(rank.max() + 1) if len(rank) else np.int64(1)
    dom = np.zeros(len(T), dtype=bool)
    o = np.lexsort((new, -PP, T, M, J))
    start = np.ones(len(o), dtype=bool)
    start[1:] = (J[o][1:] != J[o][:-1]) | (M[o][1:] != M[o][:-1])
    base = (np.cumsum(start) - 1).astype(np.int64) * R
    run = np.maximum.accumulate(base + rank[o])
    prev = np.concatenate([[np.int64(-1)], run[:-1]])
    dom[o] = (~start) & (prev - base >= rank[o])
    o = np.lexsort((new, np.bitwise_count(M), -PP, T, J))
    for w in range(1, min(window, len(o) - 1) + 1):
        a, b = o[w:], o[:-w]
        dom[a] |= (J[b] == J[a]) & (PP[b] >= PP[a]) & ((M[b] & ~M[a]) == 0)
    return np.nonzero(new & ~dom)[0] - S


def _best_per_target(j: NDArray[np.int64], score: NDArray[np.float64], beam: int) -> NDArray[np.int64]:
    """Indices of the `beam` lowest scores of each target."""
    o = np.lexsort((score, j))
    js = j[o]
    first = np.searchsorted(js, js, side="left")
    return o[np.arange(len(o)) - first < beam]


def _start(problem: Problem, spec: PricingSpec) -> _Layer:
    k = spec.k
    return _Layer(np.array([problem.n]), np.array([-1]), np.array([float(problem.start_time[k])]),
                  np.array([float(problem.start[k, 0])]), np.array([float(problem.start[k, 1])]),
                  np.array([spec.idle]), np.zeros(1), np.zeros(1, dtype=np.int64))


def _extend(problem: Problem, spec: PricingSpec, cur: _Layer, pi: NDArray[np.float64], near: bool):
    """Every label of `cur` extended by every target it may catch next (with `near`, only the near
    ones), within the cap."""
    n = problem.n
    free = ((cur.mem[:, None] >> np.arange(n, dtype=np.int64)[None, :]) & 1) == 0
    ok = spec.allowed[cur.last][:, :n] & free
    if near and spec.near is not None:
        ok &= spec.near[cur.last]
    li, j = np.nonzero(ok)
    tj, xj, yj = catch_and_place(problem, spec.k, j, cur.x[li], cur.y[li], cur.t[li])
    h = np.asarray(problem.go_home(spec.k, xj, yj, tj), dtype=np.float64)
    ok = h <= spec.cap
    li, j = li[ok], j[ok]
    mem = (cur.mem[li] & spec.ng[j]) | (np.int64(1) << j.astype(np.int64))
    return _Layer(j, li, tj[ok], xj[ok], yj[ok], h[ok], cur.P[li] + pi[j], mem)


def price(problem: Problem, spec: PricingSpec, pi: NDArray[np.float64], mu: float, *,
          beam: int | None = None, max_routes: int = 60, tol: float = 1e-6,
          stop: StopRule = NO_LIMIT, bound_after: int = COMPLETION_AFTER) -> tuple[list[Priced], float] | None:
    """Routes of negative reduced cost (best first, at most `max_routes`) and the least reduced cost seen
    (the true minimum when `beam` is None); None if `stop` says stop first or a layer
    outgrows MAX_LABELS. The exact pricing uses the completion bound (`spec.grid`) from the first
    layer of more than `bound_after` labels."""
    n = problem.n
    empty = (np.empty(0, dtype=np.int64), np.empty(0), np.empty(0), np.empty(0, dtype=np.int64))
    layers = [_start(problem, spec)]
    best_rc = math.inf
    G = None           # the completion bound, computed once a layer is large enough to pay for it
    pruned = False
    closing: list[tuple[float, int, int, float]] = []   # (rc, layer, index, return)
    while len(layers[-1].t):
        if stop.remaining_s() < 0:
            return None
        if beam is not None and len(closing) >= max_routes:
            break
        cand = _extend(problem, spec, layers[-1], pi, beam is not None)
        if G is None and beam is None and spec.grid is not None and len(cand.t) > bound_after:
            G = completion_values(spec.grid, spec, pi)
        if G is not None and len(cand.t):
            slot = np.clip(np.floor((cand.t - spec.grid.t0) / spec.grid.dt), 0, len(G) - 2).astype(np.int64)
            hope = G[slot, cand.last, layers[-1].last[cand.parent]] - cand.P - mu < -tol   # may still price out
            if not hope.all():
                pruned = True
                cand = _Layer(*(getattr(cand, f)[hope] for f in ("last", "parent", "t", "x", "y", "home", "P", "mem")))
        recent = layers[-STORE_LAYERS:]
        store = tuple(np.concatenate([e] + [getattr(q, f) for q in recent]) for e, f in zip(empty, ("last", "t", "P", "mem")))
        if beam is None:
            keep = undominated(cand.last, cand.t, cand.P, cand.mem, store)
        else:   # heuristic: the best few per target by the reduced cost of closing now, then dominance
            score = spec.weight * (cand.home - spec.idle) - cand.P + 1e-9 * cand.home
            pre = _best_per_target(cand.last, score, 3 * beam)
            keep = pre[undominated(cand.last[pre], cand.t[pre], cand.P[pre], cand.mem[pre], store, window=8)]
            keep = keep[_best_per_target(cand.last[keep], score[keep], beam)]
        nxt = _Layer(*(getattr(cand, f)[keep] for f in ("last", "parent", "t", "x", "y", "home", "P", "mem")))
        if len(nxt.t) > MAX_LABELS:
            return None
        layers.append(nxt)
        rc = np.where(spec.allowed[nxt.last, n], spec.weight * (nxt.home - spec.idle) - nxt.P - mu, np.inf)
        if len(rc):
            best_rc = min(best_rc, float(rc.min()))
        neg = np.nonzero(rc < -tol)[0]
        if len(neg) > max_routes:
            neg = neg[np.argpartition(rc[neg], max_routes)[:max_routes]]
        closing.extend((float(rc[i]), len(layers) - 1, int(i), float(nxt.home[i])) for i in neg)
    if pruned:   # a dropped label's routes all price at -tol or more
        best_rc = min(best_rc, -tol)
    closing.sort()
    out = []
    seen: set[tuple[int, ...]] = set()
    for rc_v, li, i, ret in closing:
        order = _trace(layers, li, i)
        if order not in seen:
            seen.add(order)
            out.append(Priced(order, ret, rc_v))
        if len(out) >= max_routes:
            break
    return out, best_rc


def _trace(layers: list[_Layer], li: int, i: int) -> tuple[int, ...]:
    order = []
    while li > 0:
        order.append(int(layers[li].last[i]))
        i = int(layers[li].parent[i])
        li -= 1
    return tuple(order[::-1])
