"""Branch-and-price over exact catch times: set partitioning over routes, for either objective.

Master: one column per (vehicle class, route), the route timed by `Problem.catch` (the
evaluator's timing); every target covered exactly once, at most (with `use_all_vehicles`
exactly) as many non-empty routes per class as the class has vehicles. Artificial columns
keep every node's LP feasible; they only make it a relaxation, so its value stays a bound.

- total: the master minimises the sum of (return - idle return); its LP value, with the
  Lagrangian term sum_c m_c * min(0, least reduced cost) from exact pricing, bounds each node.
  Routes longer than the incumbent allows are never priced (they cannot be in a better plan).
- makespan: "can the routes, each home by T, cover every target?" as a phase-one LP
  (minimise the artificials; positive = infeasible, proven by exact pricing). First a
  bisection on T with the root LP alone (the bound if time runs out), then T = incumbent *
  (1 - gap/2) decided by a depth-first tree: infeasible proves the incumbent optimal,
  feasible gives a better incumbent and the next T. Every infeasible T is a proof.

Branching: the number of routes of a class, then arcs (i -> j, depot included) per class.
Pricing: `pricing.price` (beam first, exact to prove) over ng-routes; where the LP uses a
route that meets a target twice, the neighbourhoods grow until it cannot (`solve_node`).
Warm start: the heuristic's routes; a restricted-master IP over the columns so far gives
incumbents. With no-fly zones the result is a proof only where FIFO is shown for every catch
window (`zones_fifo`, targets whose tracks stay in one free sojourn); elsewhere the status
stays `feasible` and the bound is the simple one (`arcs.simple_lower_bound`).
"""
from __future__ import annotations

import heapq
import math
from dataclasses import dataclass, field
from typing import Callable, Sequence

import numpy as np
from numpy.typing import NDArray

from ..evaluate import build_plan, orders_value, route_times
from ..plan import Plan
from ..problem import Problem
from ..stop import StopRule
from .arcs import horizon, vehicle_classes
from .pricing import (CompletionGrid, PricingSpec, augment_ng, completion_grid, near_matrix, ng_feasible,
                      ng_neighbourhoods, price)

EPS = 1e-6          # integrality and LP tolerances
NG_SIZE = 8
NG_LIMIT = 16       # neighbourhoods grow up to this size where the LP uses routes with cycles
NEAR_SIZE = 30      # successors per target tried by the heuristic pricing (fewer found worse columns)
BEAM = 30
MAX_ROUTES = 40
IP_EVERY = 10       # nodes between restricted-master IPs (quick incumbents from the columns so far)
IP_SECONDS = 2.0


@dataclass(frozen=True)
class Column:
    """A route of one vehicle class and its exact return time."""

    cls: int
    order: tuple[int, ...]
    ret: float


@dataclass(frozen=True)
class Node:
    """A branch: arcs (class, i, j) forbidden (depot = n) and per-class route-count bounds."""

    forbid: frozenset[tuple[int, int, int]]
    counts: tuple[tuple[int, int], ...]
    depth: int = 0


@dataclass
class Context:
    """One solve's fixed data and its growing column pool."""

    problem: Problem
    classes: list[list[int]]
    idle: list[float]
    weight: float
    ng: NDArray[np.int64]
    stop: StopRule
    gap: float
    caps: list[float]
    near: NDArray[np.bool_] | None = None
    pool: dict[tuple[int, tuple[int, ...]], Column] = field(default_factory=dict)
    grids: dict[int, CompletionGrid] = field(default_factory=dict)   # per class: pricing.completion_grid
    stats: dict[str, int] = field(default_factory=lambda: {"nodes": 0, "lp_solves": 0, "pricing": 0})

    def add(self, col: Column) -> None:
        self.pool.setdefault((col.cls, col.order), col)


@dataclass
class NodeResult:
    bound: float                 # proven bound on the node's master (master units)
    obj: float
    cols: list[Column]
    x: NDArray[np.float64]
    art: float                   # artificial total in the LP solution
    finished: bool = True        # False: the deadline (or the label limit) stopped the pricing


def arcs_of(order: Sequence[int], n: int) -> list[tuple[int, int]]:
    """Arcs of a route, the depot (start and home) as n."""
    seq = [n, *order, n]
    return list(zip(seq[:-1], seq[1:]))


def allowed_arcs(n: int, n_classes: int, node: Node) -> list[NDArray[np.bool_]]:
    """Per class, which arcs a route may use at this node."""
    out = []
    for _ in range(n_classes):
        a = np.ones((n + 1, n + 1), dtype=bool)
        np.fill_diagonal(a, False)
        out.append(a)
    for c, i, j in node.forbid:
        out[c][i, j] = False
    return out


def compatible(col: Column, allowed: list[NDArray[np.bool_]], n: int) -> bool:
    a = allowed[col.cls]
    return all(a[i, j] for i, j in arcs_of(col.order, n))


def _silence() -> None:
    from .milp import _silence_highs_banner
    _silence_highs_banner()


class MasterLP:
    """The restricted master of one node in HiGHS: partition rows, class rows, artificials, routes."""

    def __init__(self, ctx: Context, node: Node, art_cost: float, cols: list[Column]):
        import highspy
        _silence()
        self.ctx, self.node = ctx, node
        n, C = ctx.problem.n, len(ctx.classes)
        h = highspy.Highs()
        h.setOptionValue("output_flag", False)
        h.setOptionValue("threads", 1)
        lo = np.concatenate([np.ones(n), [float(node.counts[c][0]) for c in range(C)]])
        hi = np.concatenate([np.ones(n), [float(node.counts[c][1]) for c in range(C)]])
        h.addRows(n + C, lo, hi, 0, np.array([], dtype=np.int32), np.array([], dtype=np.int32), np.array([]))
        m = n + C
        h.addCols(m, np.full(m, art_cost), np.zeros(m), np.full(m, highspy.kHighsInf), m,
                  np.arange(m, dtype=np.int32), np.arange(m, dtype=np.int32), np.ones(m))
        self.h, self.n_art, self.cols, self.keys = h, m, [], set()
        self.add(cols)

    def add(self, cols: list[Column]) -> int:
        """Add the columns not already present; returns how many were new."""
        import highspy
        new = [c for c in cols if (c.cls, c.order) not in self.keys]
        if not new:
            return 0
        n = self.ctx.problem.n
        starts, idx, val, cost = [], [], [], []
        for col in new:
            starts.append(len(idx))
            cnt: dict[int, int] = {}
            for j in col.order:
                cnt[j] = cnt.get(j, 0) + 1
            for j, v in sorted(cnt.items()):
                idx.append(j)
                val.append(float(v))
            idx.append(n + col.cls)
            val.append(1.0)
            cost.append(self.ctx.weight * (col.ret - self.ctx.idle[col.cls]))
            self.keys.add((col.cls, col.order))
            self.ctx.add(col)
        self.h.addCols(len(new), np.array(cost), np.zeros(len(new)), np.full(len(new), highspy.kHighsInf), len(idx),
                       np.array(starts, dtype=np.int32), np.array(idx, dtype=np.int32), np.array(val))
        self.cols.extend(new)
        return len(new)

    def solve(self) -> tuple[float, NDArray[np.float64], float, NDArray[np.float64], NDArray[np.float64]]:
        """LP optimum: objective, route values, artificial total, target duals, class duals."""
        self.ctx.stats["lp_solves"] += 1
        self.h.run()
        sol = self.h.getSolution()
        n = self.ctx.problem.n
        xv = np.asarray(sol.col_value)
        duals = np.asarray(sol.row_dual)
        obj = float(self.h.getInfo().objective_function_value)
        return obj, xv[self.n_art:], float(xv[:self.n_art].sum()), duals[:n].copy(), duals[n:].copy()


def _spec(ctx: Context, c: int, allowed: NDArray[np.bool_]) -> PricingSpec:
    cap = ctx.caps[c] * (1 + 1e-12)
    return PricingSpec(ctx.classes[c][0], ctx.idle[c], ctx.weight, cap, allowed, ctx.ng, ctx.near, _grid(ctx, c, cap))


def _grid(ctx: Context, c: int, cap: float) -> CompletionGrid | None:
    """The class's completion-bound grid, (re)built when the cap outgrows it or shrinks to half of
    it (its resolution); none with no-fly zones (no straight flights) or with no finite cap."""
    if ctx.problem.zones is not None or not math.isfinite(cap):
        return None
    g = ctx.grids.get(c)
    if g is None or g.t_end < cap or cap - g.t0 < 0.5 * (g.t_end - g.t0):
        g = ctx.grids[c] = completion_grid(ctx.problem, ctx.classes[c][0], cap)
    return g


def _price_all(ctx: Context, allowed, pi, mu, beam):
    """Pricing of every class: (columns, least reduced cost per class), or None at the deadline."""
    cols, mins = [], []
    for c in range(len(ctx.classes)):
        ctx.stats["pricing"] += 1
        r = price(ctx.problem, _spec(ctx, c, allowed[c]), pi, float(mu[c]), beam=beam, max_routes=MAX_ROUTES,
                  stop=ctx.stop)
        if r is None:
            return None
        cols.extend(Column(c, p.order, p.ret) for p in r[0])
        mins.append(r[1])
    return cols, mins


def column_generation(ctx: Context, node: Node, allowed, lp: MasterLP, prune_at: float,
                      start_bound: float) -> NodeResult:
    """Solve the node's master LP by column generation; stops early once its bound reaches `prune_at`.
    `finished` is False if the deadline (or the pricing's label limit) stopped it: only `bound` is valid."""
    bound = start_bound
    use_beam = True
    while True:
        obj, x, art, pi, mu = lp.solve()
        if ctx.weight == 0 and obj <= EPS * 1e-3:
            return NodeResult(max(bound, 0.0), obj, lp.cols, x, art)
        added = 0
        if use_beam:
            r = _price_all(ctx, allowed, pi, mu, BEAM)
            if r is None:
                return NodeResult(bound, obj, lp.cols, x, art, finished=False)
            added = lp.add(r[0])
            use_beam = added > 0
        if not added:
            r = _price_all(ctx, allowed, pi, mu, None)
            if r is None:
                return NodeResult(bound, obj, lp.cols, x, art, finished=False)
            lag = obj + sum(node.counts[c][1] * min(0.0, m) for c, m in enumerate(r[1]))
            bound = max(bound, lag)
            added = lp.add(r[0])
            if bound >= prune_at or not added:
                return NodeResult(bound, obj, lp.cols, x, art)
            use_beam = True


def solve_node(ctx: Context, node: Node, art_cost: float, prune_at: float,
               start_bound: float) -> tuple[NodeResult, MasterLP]:
    """Column generation at a node; while its LP uses routes that meet a target twice, the ng
    neighbourhoods grow to forbid those cycles, the routes that are no longer ng-routes leave the
    pool and the LP is solved again (a tighter relaxation, still containing every elementary route)."""
    allowed = allowed_arcs(ctx.problem.n, len(ctx.classes), node)
    bound = start_bound
    while True:
        lp = MasterLP(ctx, node, art_cost, _node_columns(ctx, allowed))
        res = column_generation(ctx, node, allowed, lp, prune_at, bound)
        bound = res.bound
        if not res.finished or res.bound >= prune_at:
            return res, lp
        cyclic = [c.order for c, v in zip(res.cols, res.x) if v > EPS and len(set(c.order)) < len(c.order)]
        if not any([augment_ng(ctx.ng, o, NG_LIMIT) for o in cyclic]):
            return res, lp
        ctx.stats["ng_growths"] = ctx.stats.get("ng_growths", 0) + 1
        ctx.pool = {key: c for key, c in ctx.pool.items() if ng_feasible(c.order, ctx.ng)}


def integral_columns(res: NodeResult) -> list[Column] | None:
    """The chosen routes if the LP solution is integral and uses no artificial."""
    if res.art > EPS or np.any(np.abs(res.x - np.round(res.x)) > EPS):
        return None
    return [c for c, v in zip(res.cols, res.x) if v > 0.5]


def branch(ctx: Context, node: Node, res: NodeResult) -> list[Node] | None:
    """Children of a fractional node: route count of a class, else the most fractional arc."""
    n, C = ctx.problem.n, len(ctx.classes)
    counts = np.zeros(C)
    flow: dict[tuple[int, int, int], float] = {}
    for col, v in zip(res.cols, res.x):
        if v <= EPS:
            continue
        counts[col.cls] += v
        for i, j in arcs_of(col.order, n):
            flow[(col.cls, i, j)] = flow.get((col.cls, i, j), 0.0) + v
    for c in range(C):
        f = counts[c] - math.floor(counts[c])
        if EPS < f < 1 - EPS:
            lo, hi = node.counts[c]
            down = tuple((lo, math.floor(counts[c])) if q == c else node.counts[q] for q in range(C))
            up = tuple((math.ceil(counts[c]), hi) if q == c else node.counts[q] for q in range(C))
            return [Node(node.forbid, up, node.depth + 1), Node(node.forbid, down, node.depth + 1)]
    frac = [(abs(v - math.floor(v) - 0.5), key) for key, v in flow.items() if EPS < v - math.floor(v) < 1 - EPS]
    if not frac:
        return None
    _, (c, i, j) = min(frac)
    force = set()
    if i != n:
        force |= {(c, i, q) for q in range(n + 1) if q != j}
    if j != n:
        force |= {(c, q, j) for q in range(n + 1) if q != i}
    for c2 in range(C):
        if c2 != c:
            for v in (i, j):
                if v != n:
                    force |= {(c2, v, q) for q in range(n + 1)} | {(c2, q, v) for q in range(n + 1)}
    return [Node(node.forbid | force, node.counts, node.depth + 1),
            Node(node.forbid | {(c, i, j)}, node.counts, node.depth + 1)]


def restricted_ip(ctx: Context, node: Node, cols: list[Column], time_limit: float) -> list[Column] | None:
    """Best integer combination of the given columns (HiGHS MIP), a quick incumbent; None if none found."""
    import highspy
    _silence()
    n, C = ctx.problem.n, len(ctx.classes)
    if not cols or time_limit <= 0:
        return None
    h = highspy.Highs()
    h.setOptionValue("output_flag", False)
    h.setOptionValue("threads", 1)
    h.setOptionValue("time_limit", float(time_limit))
    lo = np.concatenate([np.ones(n), [float(node.counts[c][0]) for c in range(C)]])
    hi = np.concatenate([np.ones(n), [float(node.counts[c][1]) for c in range(C)]])
    h.addRows(n + C, lo, hi, 0, np.array([], dtype=np.int32), np.array([], dtype=np.int32), np.array([]))
    starts, idx, val = [], [], []
    for col in cols:
        starts.append(len(idx))
        for j in sorted(set(col.order)):
            idx.append(j)
            val.append(float(col.order.count(j)))
        idx.append(n + col.cls)
        val.append(1.0)
    cost = np.array([(ctx.weight or 1e-3) * (c.ret - ctx.idle[c.cls]) for c in cols])
    m = len(cols)
    h.addCols(m, cost, np.zeros(m), np.ones(m), len(idx), np.array(starts, dtype=np.int32),
              np.array(idx, dtype=np.int32), np.array(val))
    h.changeColsIntegrality(m, np.arange(m, dtype=np.int32), np.array([highspy.HighsVarType.kInteger] * m))
    h.run()
    if h.getInfo().primal_solution_status < 2:
        return None
    xv = np.asarray(h.getSolution().col_value)
    return [c for c, v in zip(cols, xv) if v > 0.5]


def orders_of(ctx: Context, cols: list[Column]) -> list[list[int]]:
    """Visiting order per vehicle from chosen columns (repeated visits dropped, vehicles of a class in turn)."""
    orders: list[list[int]] = [[] for _ in range(ctx.problem.k)]
    used = [0] * len(ctx.classes)
    seen: set[int] = set()
    for col in cols:
        k = ctx.classes[col.cls][used[col.cls]]
        used[col.cls] += 1
        orders[k] = [j for j in col.order if not (j in seen or seen.add(j))]
    return orders


def _columns_of_orders(ctx: Context, orders: Sequence[Sequence[int]]) -> list[Column]:
    cls_of = {k: c for c, ks in enumerate(ctx.classes) for k in ks}
    out = []
    for k, o in enumerate(orders):
        if o:
            out.append(Column(cls_of[k], tuple(o), route_times(ctx.problem, k, o)[1]))
    return out


def _node_columns(ctx: Context, allowed) -> list[Column]:
    n = ctx.problem.n
    return [c for c in ctx.pool.values() if c.ret <= ctx.caps[c.cls] * (1 + 1e-12) and compatible(c, allowed, n)]


def _root(ctx: Context) -> Node:
    use_all = ctx.problem.use_all_vehicles
    return Node(frozenset(), tuple((len(ks) if use_all else 0, len(ks)) for ks in ctx.classes))


def solve_total(ctx: Context, orders: list[list[int]], progress) -> tuple[list[list[int]], float, bool]:
    """Best-first branch-and-price for the sum of return times: (orders, proven bound, finished)."""
    p = ctx.problem
    const = float(sum(ctx.idle[c] * len(ks) for c, ks in enumerate(ctx.classes)))
    best, ub = orders, orders_value(p, orders)
    for col in _columns_of_orders(ctx, orders):
        ctx.add(col)

    def set_caps() -> None:
        ctx.caps = [ctx.idle[c] + (ub - const) for c in range(len(ctx.classes))]

    set_caps()
    heap: list[tuple[float, int, Node]] = [(-math.inf, 0, _root(ctx))]
    tick, unresolved = 1, []
    while heap:
        b, _, node = heapq.heappop(heap)
        thr = ub - const - ctx.gap * max(1.0, ub)
        if b >= thr:
            continue
        if ctx.stop.remaining_s() < 0:
            heapq.heappush(heap, (b, 0, node))
            break
        ctx.stats["nodes"] += 1
        res, lp = solve_node(ctx, node, ub - const + 1.0, thr, b)
        if not res.finished:
            heapq.heappush(heap, (res.bound, 0, node))
            break
        if res.bound >= thr:
            continue
        chosen = integral_columns(res)
        if chosen is None and node.depth == 0:
            chosen = restricted_ip(ctx, node, lp.cols, min(5.0, ctx.stop.remaining_s()))
        if chosen is not None:
            cand = orders_of(ctx, chosen)
            val = orders_value(p, cand)
            if val < ub:
                best, ub = cand, val
                set_caps()
                if progress:
                    progress("bnp", ub, const + min([res.bound] + [h[0] for h in heap]))
            if integral_columns(res) is not None:
                continue
            if res.bound >= ub - const - ctx.gap * max(1.0, ub):
                continue
        kids = branch(ctx, node, res)
        if kids is None:
            unresolved.append(res.bound)
            continue
        for kid in kids:
            heapq.heappush(heap, (res.bound, tick, kid))
            tick += 1
    lb = const + min([ub - const] + [h[0] for h in heap] + unresolved)
    return best, max(lb, total_floor(ctx)), not heap and not unresolved


def feasible_at(ctx: Context, T: float) -> tuple[str, list[Column] | None]:
    """Decide whether routes home by T can cover every target: 'infeasible' (proven), 'feasible'
    (with the routes), or 'unknown' (deadline, or a node the branching cannot split)."""
    if T < max(ctx.idle):
        return "infeasible", None
    ctx.caps = [T] * len(ctx.classes)
    stack = [_root(ctx)]
    unknown = False
    while stack:
        node = stack.pop()
        if ctx.stop.remaining_s() < 0:
            return "unknown", None
        ctx.stats["nodes"] += 1
        res, lp = solve_node(ctx, node, 1.0, EPS, 0.0)
        if not res.finished:
            return "unknown", None
        if res.bound >= EPS:
            continue
        chosen = integral_columns(res)
        if chosen is None and ctx.stats["nodes"] % IP_EVERY == 1:   # the columns so far may already cover
            chosen = restricted_ip(ctx, node, lp.cols, min(IP_SECONDS, ctx.stop.remaining_s()))
        if chosen is not None:
            return "feasible", chosen
        kids = branch(ctx, node, res)
        if kids is None:
            unknown = True
            continue
        stack.extend(reversed(kids))
    return ("unknown" if unknown else "infeasible"), None


def _single_target_returns(ctx: Context) -> NDArray[np.float64]:
    """(classes, n) return times of the routes with one target."""
    p = ctx.problem
    return np.array([[route_times(p, ks[0], [j])[1] for j in range(p.n)] for ks in ctx.classes])


def total_floor(ctx: Context) -> float:
    """A proven total bound: every vehicle's idle return, plus the dearest target's cheapest detour."""
    extra = _single_target_returns(ctx) - np.array(ctx.idle)[:, None]
    return float(sum(ctx.idle[c] * len(ks) for c, ks in enumerate(ctx.classes)) + extra.min(axis=0).max())


def makespan_floor(ctx: Context) -> float:
    """A proven makespan bound: every vehicle returns, and every target's best single-target route."""
    return max(max(ctx.idle), float(_single_target_returns(ctx).min(axis=0).max()))


def root_lp_infeasible(ctx: Context, T: float) -> bool | None:
    """Whether the root master LP with routes home by T is infeasible (a proof), None at the deadline."""
    if T < max(ctx.idle):
        return True
    ctx.caps = [T] * len(ctx.classes)
    res, _ = solve_node(ctx, _root(ctx), 1.0, EPS, 0.0)
    return (res.bound >= EPS) if res.finished else None


def lp_floor(ctx: Context, lo: float, hi: float, rel: float = 1e-4, share: float = 0.3) -> float:
    """Bisect on T with the root LP alone: the largest T proven infeasible (at least `lo`), to relative
    precision `rel`, within `share` of the remaining time. Every infeasible T is a proof."""
    part = ctx.stop.sub(share * max(0.0, ctx.stop.remaining_s()))
    while hi - lo > rel * hi and part.remaining_s() > 0:
        mid = 0.5 * (lo + hi)
        verdict = root_lp_infeasible(ctx, mid)
        if verdict is None:
            break
        lo, hi = (mid, hi) if verdict else (lo, mid)
    return lo


def solve_makespan(ctx: Context, orders: list[list[int]], progress) -> tuple[list[list[int]], float, bool]:
    """Test T = incumbent * (1 - gap) until infeasible: (orders, proven bound, finished)."""
    p = ctx.problem
    best, ub = orders, orders_value(p, orders)
    for col in _columns_of_orders(ctx, orders):
        ctx.add(col)
    lb = lp_floor(ctx, makespan_floor(ctx), ub)
    while ub - lb > ctx.gap * max(1.0, ub):
        T = ub - 0.5 * ctx.gap * max(1.0, ub)   # proving T infeasible leaves a gap within `gap`
        status, chosen = feasible_at(ctx, T)
        if status == "infeasible":
            lb = max(lb, T)
            break
        elif status == "feasible":
            cand = orders_of(ctx, chosen)
            val = orders_value(p, cand)
            if val < ub:
                best, ub = cand, val
        else:
            return best, lb, False
        if progress:
            progress("bnp", ub, lb)
    return best, lb, True


def zones_fifo(problem: Problem, upper: float) -> bool:
    """Whether, with no-fly zones, every catch is FIFO in every plan of value <= upper (the final
    incumbent): each target's track meets at most one free sojourn over its catch window
    (`fifo.is_fifo`, the exact DP's one-label rule). Then the pricing's dominance (an earlier
    label completes no later) holds for every route of such a plan, so every bound of the tree
    is valid for the plans that could beat the incumbent, as without zones."""
    from .. import fifo
    hz = horizon(problem, upper)
    return fifo.is_fifo(problem, hz.lo, min(float(hz.hi.max()), problem.zones.horizon_s))


def solve_branch_price(problem: Problem, stop: StopRule, gap: float = 1e-6, seed: int = 0,
                       warm_start: Sequence[Sequence[int]] | None = None,
                       progress: Callable[[str, float, float], None] | None = None,
                       heuristic: bool = True) -> Plan:
    """Branch-and-price plan: proven optimal within `gap`, or the best found with its proven bound.
    `heuristic=False` starts from `warm_start` (completed) alone, so the tree does all the work."""
    from .heuristic import complete_orders, heuristic_orders
    if problem.use_all_vehicles and problem.n < problem.k:
        raise ValueError(f"planner.use_all_vehicles: {problem.k} vehicles cannot all be used with "
                         f"{problem.n} targets")
    if heuristic:
        orders, _ = heuristic_orders(problem, stop.sub(min(0.1 * stop.limit_s, 0.05 * problem.n)), seed=seed,
                                     initial=warm_start)
    else:
        orders = complete_orders(problem, warm_start or [])
    if problem.n == 0:
        return build_plan(problem, orders, method="bnp", lower_bound=orders_value(problem, orders),
                          solve_seconds=stop.elapsed_s())
    classes = vehicle_classes(problem)
    idle = [float(problem.go_home(ks[0], problem.start[ks[0], 0], problem.start[ks[0], 1],
                                  problem.start_time[ks[0]])) for ks in classes]
    ctx = Context(problem, classes, idle, 1.0 if problem.objective == "total" else 0.0,
                  ng_neighbourhoods(problem, NG_SIZE), stop, gap, [math.inf] * len(classes),
                  near_matrix(ng_neighbourhoods(problem, NEAR_SIZE)))
    solver = solve_total if problem.objective == "total" else solve_makespan
    best, lb, finished = solver(ctx, orders, progress)
    status = None
    if problem.zones is not None and not zones_fifo(problem, orders_value(problem, best)):
        from .arcs import simple_lower_bound   # FIFO not shown: nothing above is a proof
        status, lb = "feasible", min(lb, simple_lower_bound(problem))
    extra = {**ctx.stats, "columns": len(ctx.pool), **({} if finished else {"stopped": "time limit"})}
    return build_plan(problem, best, method="bnp", lower_bound=lb, solve_seconds=stop.elapsed_s(),
                      status=status, extra=extra, rel_gap=gap)
