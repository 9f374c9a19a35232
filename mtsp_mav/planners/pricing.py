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
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..problem import Problem

BLOCK = 1 << 22   # booleans per dominance comparison block
MAX_LABELS = 400_000   # labels per layer beyond which the exact pricing gives up (memory), like a deadline


@dataclass(frozen=True, eq=False)
class PricingSpec:
    """What the pricing of one vehicle class needs besides the duals."""

    k: int                    # a representative vehicle of the class
    idle: float               # its return time with no targets
    weight: float             # column cost = weight * (return - idle): 1 for total, 0 for feasibility
    cap: float                # every route must be home by then
    allowed: NDArray[np.bool_]   # (n+1, n+1) arcs allowed, index n = the depot (start / home)
    ng: NDArray[np.int64]        # (n,) ng-neighbourhood of each target as a bit mask (includes itself)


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


def ng_neighbourhoods(problem: Problem, size: int) -> NDArray[np.int64]:
    """Each target's `size` nearest targets (itself included), nearness = catch delay from where it is
    caught first by vehicle 0."""
    n = problem.n
    size = min(size, n)
    t0 = np.array([float(problem.catch(0, j, problem.start[0, 0], problem.start[0, 1], problem.start_time[0]))
                   for j in range(n)])
    masks = np.zeros(n, dtype=np.int64)
    for j in range(n):
        x, y = problem.target_at(j, t0[j])
        d = np.array([float(problem.catch(0, i, float(x), float(y), float(t0[j]))) - t0[j] for i in range(n)])
        d[j] = -1.0
        for i in np.argsort(d, kind="stable")[:size]:
            masks[j] |= np.int64(1) << np.int64(i)
    return masks


def undominated(t, P, mem, st_t, st_P, st_mem) -> NDArray[np.int64]:
    """Indices of the labels (t, P, mem) that neither a stored label nor an earlier one of them dominates."""
    order = np.lexsort((np.bitwise_count(mem), -P, t))
    t, P, mem = t[order], P[order], mem[order]
    m = len(t)
    keep = np.ones(m, dtype=bool)
    rows = max(1, BLOCK // max(1, len(st_t) + m))
    pos = np.arange(m)
    for a in range(0, m, rows):
        b = min(m, a + rows)
        tc, Pc, mc = t[a:b, None], P[a:b, None], mem[a:b, None]
        if len(st_t):
            dom = (st_t[None, :] <= tc) & (st_P[None, :] >= Pc) & ((st_mem[None, :] & ~mc) == 0)
            keep[a:b] &= ~dom.any(axis=1)
        dom = (t[None, :b] <= tc) & (P[None, :b] >= Pc) & ((mem[None, :b] & ~mc) == 0) & (pos[None, :b] < pos[a:b, None])
        keep[a:b] &= ~dom.any(axis=1)
    return order[keep]


def _start(problem: Problem, spec: PricingSpec) -> _Layer:
    k = spec.k
    return _Layer(np.array([problem.n]), np.array([-1]), np.array([float(problem.start_time[k])]),
                  np.array([float(problem.start[k, 0])]), np.array([float(problem.start[k, 1])]),
                  np.array([spec.idle]), np.zeros(1), np.zeros(1, dtype=np.int64))


def _extend(problem: Problem, spec: PricingSpec, cur: _Layer, j: int, pi: NDArray[np.float64]):
    """Labels of `cur` extended by catching target j, within the cap: (parent index, t, x, y, home, P, mem)."""
    sel = spec.allowed[cur.last, j] & (((cur.mem >> j) & 1) == 0)
    idx = np.nonzero(sel)[0]
    if len(idx) == 0:
        return None
    tj = np.asarray(problem.catch(spec.k, j, cur.x[idx], cur.y[idx], cur.t[idx]), dtype=np.float64)
    xj, yj = (np.asarray(a, dtype=np.float64) for a in problem.target_at(j, tj))
    h = np.asarray(problem.go_home(spec.k, xj, yj, tj), dtype=np.float64)
    ok = h <= spec.cap
    if not ok.any():
        return None
    idx = idx[ok]
    mem = (cur.mem[idx] & spec.ng[j]) | (np.int64(1) << np.int64(j))
    return idx, tj[ok], xj[ok], yj[ok], h[ok], cur.P[idx] + pi[j], mem


def price(problem: Problem, spec: PricingSpec, pi: NDArray[np.float64], mu: float, *,
          beam: int | None = None, max_routes: int = 60, tol: float = 1e-6,
          deadline: float = math.inf) -> tuple[list[Priced], float] | None:
    """Routes of negative reduced cost (best first, at most `max_routes`) and the least reduced cost seen
    (the true minimum when `beam` is None); None if `deadline` (perf_counter) passes first or a layer
    outgrows MAX_LABELS."""
    n = problem.n
    store: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = [(np.empty(0), np.empty(0), np.empty(0, dtype=np.int64))] * n
    layers = [_start(problem, spec)]
    best_rc = math.inf
    closing: list[tuple[float, int, int, float]] = []   # (rc, layer, index, return)
    while len(layers[-1].t):
        if time.perf_counter() > deadline:
            return None
        cur = layers[-1]
        parts = []
        for j in range(n):
            if time.perf_counter() > deadline:
                return None
            ext = _extend(problem, spec, cur, j, pi)
            if ext is None:
                continue
            idx, tj, xj, yj, h, P, mem = ext
            st_t, st_P, st_m = store[j]
            keep = undominated(tj, P, mem, st_t, st_P, st_m)
            if beam is not None and len(keep) > beam:
                score = spec.weight * (h[keep] - spec.idle) - P[keep] + 1e-9 * h[keep]
                keep = keep[np.argsort(score, kind="stable")[:beam]]
            store[j] = (np.concatenate([st_t, tj[keep]]), np.concatenate([st_P, P[keep]]),
                        np.concatenate([st_m, mem[keep]]))
            parts.append((np.full(len(keep), j), idx[keep], tj[keep], xj[keep], yj[keep], h[keep], P[keep], mem[keep]))
        if not parts:
            break
        nxt = _Layer(*(np.concatenate([p[i] for p in parts]) for i in range(8)))
        if len(nxt.t) > MAX_LABELS:
            return None
        layers.append(nxt)
        can_close = spec.allowed[nxt.last, n]
        rc = spec.weight * (nxt.home - spec.idle) - nxt.P - mu
        rc = np.where(can_close, rc, np.inf)
        if len(rc):
            best_rc = min(best_rc, float(rc.min()))
        neg = np.nonzero(rc < -tol)[0]
        if len(neg) > max_routes:
            neg = neg[np.argpartition(rc[neg], max_routes)[:max_routes]]
        closing.extend((float(rc[i]), len(layers) - 1, int(i), float(nxt.home[i])) for i in neg)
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
