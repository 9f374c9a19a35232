"""Where "earliest catch is best" (FIFO) holds, and what the subset DP must keep where it fails.

The model (the seed paper's): a route is a visiting order; every target is caught at the
earliest moment the vehicle can reach it after the previous catch (no waiting, no later
catch), then the vehicle flies home. C_ij(t) is the catch time of j leaving target i's
position q_i(t) at time t.

FIFO means C_ij is non-decreasing in t. It holds on any time span in which target i's
track stays out of the zones' interior: leaving at t, the vehicle can shadow i (it is
faster and i's straight track is free) and be at q_i(t') at t', so everything reachable
from the later state is reachable from the earlier one. Without zones that is always
the case. With zones a target's track splits into free sojourns (closed time intervals
outside the zones, `zones.FreeSpace.inside_intervals` gives the gaps), and catches always
fall in a free sojourn (a target inside a zone is caught when it comes out). So:

* Target i is FIFO on a window W of catch times if at most one free sojourn meets W;
  `threshold(inside, lo, hi)` is the least time after which this holds on [t, hi]
  (-inf if it holds on all of [lo, hi]). Static targets and targets whose relevant track
  stays in one free region are FIFO.
* Two arrival times T <= T' at the same target j (the same DP state: targets visited,
  last one j) with T and T' in the same free sojourn of j: C_jl(T) <= C_jl(T') for every l
  and the return home too. The later label can be dropped when, in addition, every target
  not yet visited is FIFO on [T, hi] (T > its threshold): then, by induction along any
  completion, every later catch from T is no later than from T' and in the same sojourn.
  Otherwise both labels are kept. `sojourn_class` and `unvisited_max` give the DP what it
  needs for this rule; the rule is exact for every route whose catches are all <= hi.

Catch times within EPS_T of a sojourn boundary are never merged with others (their class
is ambiguous), and thresholds are compared with the same margin, so rounding can only
keep more labels, never fewer.
"""
from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.float64]

EPS_T = 1e-6   # seconds: margin against rounding of catch and crossing times

NO_INTERVALS = np.zeros((0, 2))


def inside_intervals(problem, j: int) -> Array:
    """(m, 2) open intervals of time in which target j is inside a zone (none without zones)."""
    if problem.zones is None:
        return NO_INTERVALS
    tgt = (*(float(c) for c in problem.tpos[j]), *(float(c) for c in problem.tvel[j]))
    return problem.zones.inside_intervals(tgt)


def _sojourns(inside: Array) -> Array:
    """(m + 1, 2) closed free sojourns [start, end] around the inside intervals."""
    starts = np.concatenate([[-np.inf], inside[:, 1]])
    ends = np.concatenate([inside[:, 0], [np.inf]])
    return np.stack([starts, ends], axis=1)


def threshold(inside: Array, lo: float, hi: float) -> float:
    """-inf if at most one free sojourn meets [lo, hi]; else the end of the last-but-one that does.

    For every t above the result, at most one free sojourn meets [t, hi], so the target's
    departures at catch times in [t, hi] are FIFO.
    """
    if len(inside) == 0 or not lo <= hi:
        return -math.inf
    soj = _sojourns(inside)
    meets = (soj[:, 0] <= hi + EPS_T) & (soj[:, 1] >= lo - EPS_T)
    ends = soj[meets, 1]
    return float(ends[-2]) if len(ends) >= 2 else -math.inf


def thresholds(problem, lo: ArrayLike, hi: float) -> Array:
    """(n,) threshold of every target for catch windows [lo_j, hi]."""
    lo = np.broadcast_to(np.asarray(lo, dtype=np.float64), (problem.n,))
    return np.array([threshold(inside_intervals(problem, j), float(lo[j]), hi) for j in range(problem.n)])


def is_fifo(problem, lo: ArrayLike, hi: float) -> bool:
    """Whether every arc is FIFO for catch times in [lo_j, hi] (so one earliest time per DP state is exact)."""
    return bool(np.all(np.isneginf(thresholds(problem, lo, hi))))


def sojourn_class(inside: Array, t: ArrayLike) -> NDArray[np.int64]:
    """Index of the free sojourn containing each catch time t; -1 where within EPS_T of a boundary."""
    t = np.asarray(t, dtype=np.float64)
    if len(inside) == 0:
        return np.zeros(t.shape, dtype=np.int64)
    cls = np.searchsorted(inside[:, 1], t, side="right").astype(np.int64)
    bounds = inside.ravel()
    bounds = bounds[np.isfinite(bounds)]
    with np.errstate(invalid="ignore"):
        near = np.any(np.abs(t[..., None] - bounds) <= EPS_T, axis=-1) if len(bounds) else np.zeros(t.shape, bool)
    return np.where(near, -1, cls)


def unvisited_max(thr: Array) -> Array:
    """(2^n,) max threshold over the targets not in each mask (-inf for the full set)."""
    n = len(thr)
    masks = np.arange(1 << n, dtype=np.int64)
    out = np.full(1 << n, -np.inf)
    for j in range(n):
        if np.isfinite(thr[j]):
            out = np.where((masks >> j) & 1 == 0, np.maximum(out, thr[j]), out)
    return out
