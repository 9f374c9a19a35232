"""Large-fleet heuristic: regret insertion, then local search and large-neighbourhood search.

Every candidate is timed exactly (earliest catches chained as in evaluate.route_times),
but many candidates at once: a batch of visiting orders for one vehicle is advanced one
step at a time with numpy, and insertions reuse the route's prefix states so only
suffixes are re-timed. Moves: relocate and swap between vehicles, or-opt (segments of
1-3 targets moved anywhere) and 2-opt reversal inside a vehicle. The LNS removes random,
related (close at their catch times) or worst-route targets and re-inserts them by regret.

Objectives are compared lexicographically: the scenario's objective, then the sum of
return times (for makespan) or the makespan (for total), so moves off the critical route
still count. Deterministic for a given seed and stop rule: on the wall clock only where it stops
depends on the machine; `plan.extra` reports the iterations done.
"""
from __future__ import annotations

import math
from functools import lru_cache
from typing import Callable, Iterator, Sequence

import numpy as np

from ..errors import InputError
from ..evaluate import build_plan, orders_value
from ..plan import Plan
from ..problem import Problem
from ..stop import NO_LIMIT, StopRule
from ..timing import catch_and_place
from .arcs import simple_lower_bound

EPS = 1e-9


class ConstructionTimeout(InputError, ValueError):
    """The first complete plan could not be built within the time limit: the problem is too large
    for it (a plan cut short would leave targets out, so there is none to return)."""


class Evaluator:
    """Batched exact timing of candidate orders for one problem."""

    def __init__(self, problem: Problem):
        self.p = problem

    def _step(self, k, j, x, y, t):
        """Advance states (x, y, t) by catching targets j (entries < 0 leave the state unchanged)."""
        m = j >= 0
        tn, qx, qy = catch_and_place(self.p, k, np.where(m, j, 0), x, y, t)
        return np.where(m, qx, x), np.where(m, qy, y), np.where(m, tn, t)

    def home(self, k, x, y, t):
        return self.p.go_home(k, x, y, t)

    def states(self, k: int, route: Sequence[int]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(x, y, t) after 0..L targets of the route."""
        L = len(route)
        xs, ys, ts = np.empty(L + 1), np.empty(L + 1), np.empty(L + 1)
        x, y, t = float(self.p.start[k, 0]), float(self.p.start[k, 1]), float(self.p.start_time[k])
        xs[0], ys[0], ts[0] = x, y, t
        for s, j in enumerate(route):
            t = float(self.p.catch(k, j, x, y, t))
            x, y = (float(c) for c in self.p.target_at(j, t))
            xs[s + 1], ys[s + 1], ts[s + 1] = x, y, t
        return xs, ys, ts

    def batch(self, k: int, orders: np.ndarray) -> np.ndarray:
        """Return times of a batch of orders (B, L) for vehicle k; -1 entries are skipped."""
        B = orders.shape[0]
        x = np.full(B, float(self.p.start[k, 0]))
        y = np.full(B, float(self.p.start[k, 1]))
        t = np.full(B, float(self.p.start_time[k]))
        for s in range(orders.shape[1]):
            x, y, t = self._step(k, orders[:, s], x, y, t)
        return self.home(k, x, y, t)

    def batch_from(self, k: int, orders: np.ndarray, first: np.ndarray,
                   st: tuple[np.ndarray, np.ndarray, np.ndarray]) -> np.ndarray:
        """Return times of orders (B, L) that agree with the route of prefix states `st` before
        position first[b]: each is timed only from there on."""
        xs, ys, ts = st
        x, y, t = xs[first].copy(), ys[first].copy(), ts[first].copy()
        cols = np.arange(orders.shape[1])
        todo = np.where(cols[None, :] >= first[:, None], orders, -1)   # -1: already timed in the prefix
        for s in range(int(first.min()) if len(first) else orders.shape[1], orders.shape[1]):
            x, y, t = self._step(k, todo[:, s], x, y, t)
        return self.home(k, x, y, t)

    def _suffix(self, k, route_pad, start_idx, x, y, t):
        """Continue from states (x, y, t) with route[start_idx:], broadcasting over start_idx."""
        L = len(route_pad) - 1   # route_pad has a trailing -1
        if L <= 0:
            return x, y, t
        steps = L - int(np.min(start_idx)) if np.size(start_idx) else 0
        for s in range(max(steps, 0)):
            idx = np.minimum(start_idx + s, L)
            j = route_pad[idx]
            j = np.broadcast_to(j, np.broadcast_shapes(np.shape(j), np.shape(t)))
            x, y, t = self._step(k, j, x, y, t)
        return x, y, t

    def insert_returns(self, k: int, route: Sequence[int], cands: np.ndarray,
                       st: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None) -> np.ndarray:
        """(len(cands), L+1): return time when inserting cands[c] before position p."""
        L = len(route)
        xs, ys, ts = st if st is not None else self.states(k, route)
        c = np.asarray(cands, dtype=np.int64)[:, None]
        shape = (len(cands), L + 1)
        c = np.broadcast_to(c, shape)
        t, x, y = catch_and_place(self.p, k, c, xs[None, :], ys[None, :], ts[None, :])
        pad = np.append(np.asarray(route, dtype=np.int64), -1)
        pos = np.broadcast_to(np.arange(L + 1)[None, :], shape)
        x, y, t = self._suffix(k, pad, pos, x, y, t)
        return self.home(k, x, y, t)

    def remove_returns(self, k: int, route: Sequence[int],
                       st: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None) -> np.ndarray:
        """(L,): return time when removing the target at position p."""
        L = len(route)
        if L == 0:
            return np.empty(0)
        xs, ys, ts = st if st is not None else self.states(k, route)
        pad = np.append(np.asarray(route, dtype=np.int64), -1)
        pos = np.arange(L)
        x, y, t = self._suffix(k, pad, pos + 1, xs[:-1].copy(), ys[:-1].copy(), ts[:-1].copy())
        return self.home(k, x, y, t)


INTRA_CHUNK = 4096   # neighbour routes timed per batch by the intra-route local search


class _Moves:
    """Every or-opt and 2-opt move of a route of length L, as small integer columns sorted so that
    moves changing the route later come first; `perm` builds their index permutations."""

    def __init__(self, L: int) -> None:
        rows = []   # (kind, i, seg, p, rev, j): kind 0 or-opt (block i..i+seg-1 to rest position p), 1 2-opt
        for seg in (1, 2, 3):
            for i in range(L - seg + 1):
                for p in range(L - seg + 1):
                    if p != i:
                        rows.append((0, i, seg, p, 0, 0))
                        if seg > 1:
                            rows.append((0, i, seg, p, 1, 0))
        for i in range(L - 1):
            for j in range(i + 2, L + 1):
                rows.append((1, i, 0, 0, 0, j))
        m = np.array(rows, dtype=np.int64).reshape(-1, 6)
        first = np.where(m[:, 0] == 0, np.minimum(m[:, 1], m[:, 3]), m[:, 1])
        order = np.argsort(-first, kind="stable")
        self.m, self.first, self.L = m[order], first[order], L

    def perm(self, sl: slice) -> np.ndarray:
        """(rows, L) original positions of each move's new route."""
        kind, i, seg, p, rev, j = (c[:, None] for c in self.m[sl].T)
        x = np.arange(self.L)[None, :]
        rest = lambda q: np.where(q < i, q, q + seg)   # noqa: E731  rest index -> original position
        off = x - p
        block = np.where(rev == 1, i + seg - 1 - off, i + off)
        opt = np.where(x < p, rest(x), np.where(x < p + seg, block, rest(x - seg)))
        two = np.where((x >= i) & (x < j), i + j - 1 - x, x)
        return np.where(kind == 0, opt, two)


@lru_cache(maxsize=64)
def _intra_moves(L: int) -> _Moves:
    return _Moves(L)


class _State:
    """Routes with their return times and cached prefix states."""

    def __init__(self, ev: Evaluator, routes: list[list[int]]):
        self.ev = ev
        self.routes = [list(r) for r in routes]
        self.st = [ev.states(k, r) for k, r in enumerate(self.routes)]
        self.ret = np.array([float(ev.home(k, s[0][-1], s[1][-1], s[2][-1])) for k, s in enumerate(self.st)])

    def set(self, k: int, route: list[int]) -> None:
        self.routes[k] = list(route)
        self.st[k] = self.ev.states(k, self.routes[k])
        s = self.st[k]
        self.ret[k] = float(self.ev.home(k, s[0][-1], s[1][-1], s[2][-1]))

    def append(self, k: int, j: int, state: tuple[float, float, float], ret: float) -> None:
        """Target j added at the end of route k, whose state after catching it is known."""
        self.routes[k] = self.routes[k] + [j]
        self.st[k] = tuple(np.append(a, v) for a, v in zip(self.st[k], state))
        self.ret[k] = ret

    def copy(self) -> "_State":
        new = object.__new__(_State)
        new.ev, new.routes, new.st, new.ret = self.ev, [list(r) for r in self.routes], list(self.st), self.ret.copy()
        return new


APPEND_CHUNK = 64     # targets appended between checks of the stop rule: microseconds of work each


class Heuristic:
    """Anytime construction + local search + LNS; see module docstring."""

    def __init__(self, problem: Problem, seed: int = 0):
        self.p = problem
        self.ev = Evaluator(problem)
        self.rng = np.random.default_rng(seed)
        self.makespan = problem.objective == "makespan"
        self.use_all = problem.use_all_vehicles
        self.moves = 0

    # ---- objective -------------------------------------------------------------
    def key(self, ret: np.ndarray) -> tuple[float, float]:
        return (float(ret.max()), float(ret.sum())) if self.makespan else (float(ret.sum()), float(ret.max()))

    def _pair_keys(self, ret: np.ndarray, a: int, b: int, ra: np.ndarray, rb: np.ndarray):
        """Lexicographic keys of candidates changing routes a and b (b may be -1) to returns ra, rb."""
        others = np.delete(ret, [a] if b < 0 else [a, b])
        omax = others.max() if len(others) else -np.inf
        osum = others.sum()
        mx = np.maximum(ra, omax) if b < 0 else np.maximum(np.maximum(ra, rb), omax)
        sm = ra + osum if b < 0 else ra + rb + osum
        return (mx, sm) if self.makespan else (sm, mx)

    @staticmethod
    def _better(p, s, cur):
        return (p < cur[0] - EPS * max(1.0, abs(cur[0]))) | ((p <= cur[0] + 1e-12 * max(1.0, abs(cur[0])))
                                                          & (s < cur[1] - EPS * max(1.0, abs(cur[1]))))

    # ---- construction -----------------------------------------------------------
    def insert_all(self, S: _State, cands: list[int], noise: float = 0.0, stop: StopRule = NO_LIMIT) -> bool:
        """Regret-2 insertion of cands into S (fills empty vehicles first under use_all_vehicles);
        False, with S only partly filled, when the stop rule said stop first."""
        K = self.p.k
        cands = list(cands)
        if not cands:
            return True
        if stop.remaining_s() < 0:
            return False
        arr = np.array(cands, dtype=np.int64)
        alive = np.ones(len(arr), dtype=bool)
        # per vehicle: best new return and position for every candidate
        best_val = np.full((K, len(arr)), np.inf)
        best_pos = np.zeros((K, len(arr)), dtype=np.int64)

        def refresh(k):
            idx = np.flatnonzero(alive)
            if len(idx) == 0:
                return
            R = self.ev.insert_returns(k, S.routes[k], arr[idx], S.st[k])
            p = np.argmin(R, axis=1)
            best_val[k, idx] = R[np.arange(len(idx)), p]
            best_pos[k, idx] = p

        for k in range(K):
            refresh(k)
        jitter = self.rng.uniform(-1.0, 1.0, size=(K, len(arr))) * noise if noise > 0 else None
        while alive.any():
            if stop.remaining_s() < 0:
                return False
            idx = np.flatnonzero(alive)
            bv = best_val[:, idx]
            if self.makespan:
                cost = bv       # resulting return of that vehicle: balances the fleet
            else:
                cost = bv - S.ret[:, None]
            if jitter is not None:   # randomised re-insertion (LNS): perturb by a share of the typical cost
                scale = float(np.median(np.abs(cost[np.isfinite(cost)]))) if np.isfinite(cost).any() else 0.0
                cost = cost + jitter[:, idx] * (scale + 1e-9)
            empty = [k for k in range(K) if not S.routes[k]]
            if self.use_all and empty and len(idx) >= 1:
                sub = cost[empty]
                e, c = np.unravel_index(np.argmin(sub), sub.shape)
                k, ci = empty[int(e)], int(idx[int(c)])
            else:
                if K > 1:
                    part = np.partition(cost, 1, axis=0)
                    regret = part[1] - part[0]
                    # regret, then cheapest: lexsort uses the last key as primary
                    order = np.lexsort((part[0], -regret))
                    c = int(order[0])
                else:
                    c = int(np.argmin(cost[0]))
                ci = int(idx[c])
                k = int(np.argmin(cost[:, c]))
            pos = int(best_pos[k, ci])
            route = S.routes[k][:pos] + [int(arr[ci])] + S.routes[k][pos:]
            S.set(k, route)
            alive[ci] = False
            refresh(k)
        return True

    def append_rest(self, S: _State, stop: StopRule, grace_s: float = 0.0) -> bool:
        """The cheapest way to complete S once regret insertion ran out of time: each target left
        goes at the end of the route whose return it makes earliest (empty vehicles first under
        use_all_vehicles), K route timings per target and no search; False when even that runs
        `grace_s` past the end of `stop` (S then partly filled). The rule is asked once per APPEND_CHUNK
        targets, so a small plan is always completed, however loaded the machine."""
        placed = {j for r in S.routes for j in r}
        for i, j in enumerate(j for j in range(self.p.n) if j not in placed):
            if i and i % APPEND_CHUNK == 0 and stop.remaining_s() < -grace_s:
                return False
            empty = [k for k in range(self.p.k) if not S.routes[k]]
            choices = empty if self.use_all and empty else range(self.p.k)
            best: tuple[float, int, tuple[float, float, float]] | None = None
            for k in choices:       # one catch from the route's end state: O(1), not a re-timing
                end = tuple(np.array([float(a[-1])]) for a in S.st[k])
                x, y, t = (float(v[0]) for v in self.ev._step(k, np.array([j]), *end))
                ret = float(self.ev.home(k, x, y, t))
                if best is None or ret < best[0]:
                    best = (ret, k, (x, y, t))
            assert best is not None
            S.append(best[1], j, best[2], best[0])
        return True

    # ---- local search --------------------------------------------------------------
    def _intra_candidates(self, route: list[int]) -> Iterator[tuple[np.ndarray, np.ndarray]]:
        """Or-opt (blocks of 1-3, also reversed) and 2-opt neighbours of a route, as (orders, first
        changed position) in chunks of at most INTRA_CHUNK, latest-changing first: a long route has
        O(L^2) neighbours, too many to build at once, and most share a long unchanged prefix."""
        r = np.asarray(route, dtype=np.int64)
        moves = _intra_moves(len(route))
        for lo in range(0, len(moves.first), INTRA_CHUNK):
            sl = slice(lo, lo + INTRA_CHUNK)
            yield r[moves.perm(sl)], moves.first[sl]

    def improve_intra(self, S: _State, k: int, stop: StopRule = NO_LIMIT) -> bool:
        """Best improving or-opt / 2-opt move of route k (the best seen so far if the stop rule says stop first)."""
        if len(S.routes[k]) < 2:
            return False
        best_r, best_c = S.ret[k] - EPS * max(1.0, S.ret[k]), None
        for C, first in self._intra_candidates(S.routes[k]):
            R = self.ev.batch_from(k, C, first, S.st[k])
            i = int(np.argmin(R))
            if R[i] < best_r:
                best_r, best_c = float(R[i]), C[i]
            if stop.remaining_s() < 0:
                break
        if best_c is None:
            return False
        S.set(k, [int(v) for v in best_c])
        self.moves += 1
        return True

    def improve_pair(self, S: _State, a: int, b: int, stop: StopRule = NO_LIMIT) -> bool:
        """Best relocate a->b or swap between a and b, if it improves the lexicographic key."""
        cur = self.key(S.ret)
        ra_route, rb_route = S.routes[a], S.routes[b]
        La, Lb = len(ra_route), len(rb_route)
        best = None
        if La > 0 and not (self.use_all and La == 1):
            rem = self.ev.remove_returns(a, ra_route, S.st[a])                       # (La,)
            ins = self.ev.insert_returns(b, rb_route, np.array(ra_route), S.st[b])  # (La, Lb+1)
            P, Sm = self._pair_keys(S.ret, a, b, np.broadcast_to(rem[:, None], ins.shape), ins)
            ok = self._better(P, Sm, cur)
            if ok.any():
                flat = np.flatnonzero(ok.ravel())
                o = flat[np.lexsort((Sm.ravel()[flat], P.ravel()[flat]))[0]]
                i, q = divmod(int(o), Lb + 1)
                best = (P.ravel()[o], Sm.ravel()[o], "rel", i, q)
        if La > 0 and Lb > 0 and stop.remaining_s() >= 0:
            A = np.array(ra_route, dtype=np.int64)
            Bv = np.array(rb_route, dtype=np.int64)
            ca = np.repeat(A[None, :], La * Lb, axis=0)
            cb = np.repeat(Bv[None, :], La * Lb, axis=0)
            ii, jj = np.divmod(np.arange(La * Lb), Lb)
            ca[np.arange(La * Lb), ii] = Bv[jj]
            cb[np.arange(La * Lb), jj] = A[ii]
            P, Sm = self._pair_keys(S.ret, a, b, self.ev.batch(a, ca), self.ev.batch(b, cb))
            ok = self._better(P, Sm, cur)
            if ok.any():
                flat = np.flatnonzero(ok)
                o = int(flat[np.lexsort((Sm[flat], P[flat]))[0]])
                if best is None or (P[o], Sm[o]) < (best[0], best[1]):
                    best = (P[o], Sm[o], "swap", int(ii[o]), int(jj[o]))
        if best is None:
            return False
        _, _, kind, i, q = best
        if kind == "rel":
            j = ra_route[i]
            S.set(a, ra_route[:i] + ra_route[i + 1:])
            S.set(b, rb_route[:q] + [j] + rb_route[q:])
        else:
            na, nb = list(ra_route), list(rb_route)
            na[i], nb[q] = rb_route[q], ra_route[i]
            S.set(a, na)
            S.set(b, nb)
        self.moves += 1
        return True

    def local_search(self, S: _State, stop: StopRule, max_rounds: int = 1000) -> None:
        K = self.p.k
        for _ in range(max_rounds):
            if stop.remaining_s() < 0:
                return
            improved = False
            order = list(np.argsort(-S.ret)) if self.makespan else list(range(K))
            for a in order:
                a = int(a)
                while stop.remaining_s() >= 0 and self.improve_intra(S, a, stop):
                    improved = True
                if stop.remaining_s() < 0:
                    return
            for a in (list(np.argsort(-S.ret)) if self.makespan else list(range(K))):
                a = int(a)
                for b in range(K):
                    if stop.remaining_s() < 0:
                        return
                    if b != a and self.improve_pair(S, a, b, stop):
                        improved = True
            if not improved:
                return

    # ---- LNS ------------------------------------------------------------------------
    def ruin(self, S: _State) -> list[int]:
        n = self.p.n
        q = int(self.rng.integers(2, max(3, min(n, max(4, n // 5))) + 1))
        q = min(q, n)
        kind = int(self.rng.integers(3))
        where = {j: (k, s) for k, r in enumerate(S.routes) for s, j in enumerate(r)}
        if kind == 0:
            removed = list(self.rng.choice(n, size=q, replace=False))
        elif kind == 1:   # related: close to a seed target at their catch times
            seed = int(self.rng.integers(n))
            pos = np.empty((n, 2))
            for j in range(n):
                k, s = where[j]
                pos[j] = (S.st[k][0][s + 1], S.st[k][1][s + 1])
            d = np.hypot(*(pos - pos[seed]).T)
            removed = list(np.argsort(d, kind="stable")[:q])
        else:             # from the worst (or a random busy) vehicle, plus random
            k = int(np.argmax(S.ret)) if self.makespan else int(self.rng.integers(self.p.k))
            r = S.routes[k]
            m = min(len(r), q)
            start = int(self.rng.integers(0, len(r) - m + 1)) if r else 0
            removed = list(r[start:start + m])
            rest = [j for j in range(n) if j not in set(removed)]
            extra = q - len(removed)
            if extra > 0 and rest:
                removed += list(self.rng.choice(rest, size=min(extra, len(rest)), replace=False))
        removed = [int(j) for j in removed]
        rs = set(removed)
        for k in range(self.p.k):
            if any(j in rs for j in S.routes[k]):
                S.set(k, [j for j in S.routes[k] if j not in rs])
        return removed

    def run(self, stop: StopRule, max_iterations: int | None = None,
            initial: Sequence[Sequence[int]] | None = None,
            progress: Callable[[str, float, float], None] | None = None,
            bound: float = -np.inf, strict: bool = True) -> tuple[list[list[int]], dict]:
        """Best orders before `stop` says stop. `strict`: construction too is held to it (an error when
        even appending cannot finish by twice its limit); otherwise (warm starts for the MILP and
        paper modes, whose callers bound their own time) construction always completes."""
        K = self.p.k
        S = _State(self.ev, [[] for _ in range(K)])
        built = (self.insert_all(S, list(range(self.p.n)), stop=stop if strict else NO_LIMIT)
                 or self.append_rest(S, stop, grace_s=stop.limit_s))
        construct_value = orders_value(self.p, S.routes) if built else math.inf
        if initial is not None and sorted(j for r in initial for j in r) == list(range(self.p.n)):
            init = _State(self.ev, [list(r) for r in initial])
            if orders_value(self.p, init.routes) < construct_value:
                S, built = init, True
        if not built:
            placed = sum(len(r) for r in S.routes)
            raise ConstructionTimeout(
                f"heuristic: {self.p.n} targets are too many to construct a first plan within the time limit of "
                f"{stop.limit_s:g} s ({placed} placed by twice the limit); raise planner.time_limit / --time-limit")
        self.local_search(S, stop)
        best = S.copy()
        best_key = self._key_of(best)
        if progress:
            progress("heuristic", orders_value(self.p, best.routes), bound)
        it = 0
        cur = S
        cur_key = best_key
        # record-to-record travel: accept candidates within a shrinking band above the best
        proven = simple_lower_bound(self.p)
        while self.p.n >= 2 and (max_iterations is None or it < max_iterations):
            if stop.remaining_s() < 0:
                break
            if best_key[0] <= proven * (1 + 1e-12):   # already meets a proven bound: nothing to gain
                break
            it += 1
            cand = cur.copy()
            removed = self.ruin(cand)
            if not self.insert_all(cand, removed, noise=0.3 if it % 2 else 0.0, stop=stop):
                break       # a half re-built candidate is dropped; best is complete
            self.local_search(cand, stop, max_rounds=3)
            ck = self._key_of(cand)
            band = 0.01 * (1.0 - it / max_iterations) if max_iterations else 0.005
            if ck < best_key:
                best, best_key = cand.copy(), ck
                if progress:
                    progress("heuristic", orders_value(self.p, best.routes), bound)
            if ck < cur_key or ck[0] <= best_key[0] * (1 + band):
                cur, cur_key = cand, ck
            else:
                cur, cur_key = best.copy(), best_key
        return [list(r) for r in best.routes], {"iterations": it, "moves": self.moves,
                                               "construction_value": construct_value}

    def _key_of(self, S: _State) -> tuple[float, float]:
        return self.key(S.ret)


def complete_orders(problem: Problem, orders: Sequence[Sequence[int]]) -> list[list[int]]:
    """A warm start made valid: duplicates dropped, missing targets inserted by regret."""
    seen: set[int] = set()
    clean = []
    for k in range(problem.k):
        o = list(orders[k]) if k < len(orders) else []
        clean.append([j for j in o if 0 <= j < problem.n and not (j in seen or seen.add(j))])
    missing = [j for j in range(problem.n) if j not in seen]
    h = Heuristic(problem)
    S = _State(h.ev, clean)
    h.insert_all(S, missing)
    return [list(r) for r in S.routes]


def heuristic_orders(problem: Problem, stop: StopRule, seed: int = 0, max_iterations: int | None = None,
                     initial: Sequence[Sequence[int]] | None = None,
                     progress: Callable[[str, float, float], None] | None = None,
                     strict: bool = False) -> tuple[list[list[int]], dict]:
    """Best visiting orders found before `stop` says stop, and statistics (`strict`: see Heuristic.run)."""
    if problem.n == 0:
        return [[] for _ in range(problem.k)], {"iterations": 0, "moves": 0}
    return Heuristic(problem, seed).run(stop, max_iterations, initial, progress, strict=strict)


def solve_heuristic(problem: Problem, stop: StopRule, seed: int = 0, max_iterations: int | None = None,
                    warm_start: Sequence[Sequence[int]] | None = None,
                    progress: Callable[[str, float, float], None] | None = None) -> Plan:
    """Feasible plan by construction + local search + LNS, scored by the exact evaluator."""
    if problem.use_all_vehicles and problem.n < problem.k:
        raise ValueError(f"planner.use_all_vehicles: {problem.k} vehicles cannot all be used with "
                         f"{problem.n} targets")
    orders, stats = heuristic_orders(problem, stop, seed, max_iterations, warm_start, progress, strict=True)
    lb = simple_lower_bound(problem)
    return build_plan(problem, orders, method="heuristic", lower_bound=lb,
                      solve_seconds=stop.elapsed_s(), extra={**stats, "seed": seed})
