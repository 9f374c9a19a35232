"""Paper section III: zone corners as optional graph nodes and blocked leave-time windows.

Added to the paper-mode model (`paper.build_paper_model`) through its hook:

* vertex nodes w (the convex corners of the merged, margin-grown zones, eqs. 16-23): per
  vehicle class, binary arcs start->w, target i->w, w->target j, w->w' (only between corners
  that see each other) and w->home; each vertex is entered at most once and left as often
  as entered (eqs. 19, 22, 23); t_w is the time it is passed. The targets' own in/out
  constraints (eqs. 2, 3) and the fleet count (eq. 4/16) gain the vertex arcs.
* costs of the new arcs, linearised like the targets' (fixed pieces on non-uniform
  breakpoints, eq. 24): i->w is |p_i(t_i) - w| / s, w->j the straight catch from w, the
  others are constants.
* blocked intervals (eq. 30): for every time-dependent straight arc (target->target,
  target->vertex, vertex->target, target->home) the leave times at which its segment enters a
  zone are found on the arc's time window (sampled, ends refined by bisection, widened by
  a small safety step), and each interval [a, b] gets an extra binary y with
  x = 1  =>  t <= a (y = 1) or t >= b (y = 0). Arcs blocked at a constant time (start->j,
  start->w, w->w', w->home) are fixed to 0.

The routes the model picks are then timed exactly by the evaluator (zone-aware Problem.catch,
which also inserts the corners into every path), so no returned path crosses a zone even
where the sampled intervals miss a sliver; `extra['model_value']` is the model's own value.
Limits (as in the paper): a vertex is used by at most one vehicle, once.
"""
from __future__ import annotations

import math
from typing import Any

import numpy as np
import pulp

from ..intercept import catch_delay
from ..plan import Plan
from ..problem import Problem
from ..stop import StopRule
from .paper import _pieces, breakpoints_for, solve_paper

SAMPLES = 96          # leave times sampled per arc window for blocked intervals
WIDEN = 1e-3          # seconds added on each side of a blocked interval


def _blocked_intervals(blocked_at, lo: float, hi: float) -> list[tuple[float, float]]:
    """Maximal intervals of [lo, hi] where blocked_at(t) (vectorised) is true, ends refined."""
    if not hi > lo:
        return [(lo - WIDEN, hi + WIDEN)] if bool(blocked_at(np.array([lo]))[0]) else []
    ts = np.linspace(lo, hi, SAMPLES)
    b = np.asarray(blocked_at(ts), dtype=bool)
    out = []
    i = 0
    while i < len(ts):
        if not b[i]:
            i += 1
            continue
        j = i
        while j + 1 < len(ts) and b[j + 1]:
            j += 1
        a = ts[i] if i == 0 else _edge(blocked_at, ts[i - 1], ts[i])
        z = ts[j] if j == len(ts) - 1 else _edge(blocked_at, ts[j + 1], ts[j])
        out.append((a - WIDEN, z + WIDEN))
        i = j + 1
    return out


def _edge(blocked_at, free_t: float, blk_t: float, steps: int = 30) -> float:
    for _ in range(steps):
        m = 0.5 * (free_t + blk_t)
        if bool(blocked_at(np.array([m]))[0]):
            blk_t = m
        else:
            free_t = m
    return blk_t


def zones_hook(problem: Problem, breakpoints: int = 6):
    """The hook for paper.solve_paper that adds section III's vertex nodes and blocked windows."""
    space = problem.zones

    def hook(model: Any) -> None:
        stats = _add_section_iii(model, problem, space, breakpoints)
        model.section_iii = stats

    return hook


def _add_section_iii(model: Any, problem: Problem, space: Any, breakpoints: int) -> dict:
    prob, hz, n = model.prob, model.hz, problem.n
    W = space.corners_xy
    N = len(W)
    C = range(len(model.classes))
    T = range(n)
    V = range(N)
    big_t = float(np.max(hz.hi)) + 1.0
    tw = {w: pulp.LpVariable(f"tw_{w}", lowBound=0.0, upBound=big_t) for w in V}
    rv = {w: pulp.LpVariable(f"rv_{w}", lowBound=0.0) for w in V}
    vis_ww = ~space.blocked(W[:, None, 0], W[:, None, 1], W[None, :, 0], W[None, :, 1]) if N else np.zeros((0, 0), bool)
    sv, xi, xo, xw, ev = {}, {}, {}, {}, {}
    for c in C:
        for w in V:
            sv[c, w] = pulp.LpVariable(f"sv_{c}_{w}", cat="Binary")
            ev[c, w] = pulp.LpVariable(f"ev_{c}_{w}", cat="Binary")
            for i in T:
                xi[c, i, w] = pulp.LpVariable(f"xi_{c}_{i}_{w}", cat="Binary")
                xo[c, w, i] = pulp.LpVariable(f"xo_{c}_{w}_{i}", cat="Binary")
            for u in V:
                if u != w and vis_ww[w, u]:
                    xw[c, w, u] = pulp.LpVariable(f"xw_{c}_{w}_{u}", cat="Binary")
    model.variables.update({"sv": sv, "xi": xi, "xo": xo, "xw": xw, "ev": ev, "tw": tw, "rv": rv})
    cons = _Named(prob)
    for j in T:       # eq. 17: a target is entered once, now also from vertices
        cons[f"in_{j}"].expr.addInPlace(pulp.lpSum(xo[c, w, j] for c in C for w in V))
    for c in C:
        for j in T:   # eq. 20: entered == left, with vertex arcs
            cons[f"flow_{c}_{j}"].expr.addInPlace(pulp.lpSum(xo[c, w, j] for w in V)
                                                  - pulp.lpSum(xi[c, j, w] for w in V))
        cons[f"fleet_{c}"].expr.addInPlace(pulp.lpSum(sv[c, w] for w in V))
        for w in V:   # eq. 23: a vertex reached is left
            inflow = sv[c, w] + pulp.lpSum(xi[c, i, w] for i in T) + pulp.lpSum(xw[c, u, w] for u in V if (c, u, w) in xw)
            outflow = ev[c, w] + pulp.lpSum(xo[c, w, j] for j in T) + pulp.lpSum(xw[c, w, u] for u in V if (c, w, u) in xw)
            prob += inflow == outflow, f"vflow_{c}_{w}"
    for w in V:       # eqs. 19, 22: each vertex at most once
        prob += pulp.lpSum(sv[c, w] + pulp.lpSum(xi[c, i, w] for i in T)
                           + pulp.lpSum(xw[c, u, w] for u in V if (c, u, w) in xw) for c in C) <= 1, f"vonce_{w}"
    _routes_catch_a_target(prob, C, V, sv, xw, ev)
    # return times through vertices count in the objective
    for w in V:
        prob += model.z >= rv[w], f"mkv_{w}"
    if problem.objective != "makespan":   # vertex returns count, and a vehicle starting at a vertex is not idle
        cons["total"].expr.addInPlace(-pulp.lpSum(rv.values()) + pulp.lpSum(
            float(hz.idle[model.classes[c][0]]) * sv[c, w] for c in C for w in V))

    n_windows = 0
    fixed = 0

    def window(x, tvar, lo, hi, blocked_at):
        nonlocal n_windows, fixed
        for a, b in _blocked_intervals(blocked_at, lo, hi):
            if a <= lo and b >= hi:
                prob.addConstraint(x == 0, f"blk{model.n_cuts}")
                model.n_cuts += 1
                fixed += 1
                return
            M = big_t + (hi - lo) + 10.0
            y = pulp.LpVariable(f"yb_{model.n_cuts}", cat="Binary")
            prob.addConstraint(tvar <= a + M * (1 - y) + M * (1 - x), f"blo{model.n_cuts}")
            prob.addConstraint(tvar >= b - M * y - M * (1 - x), f"bhi{model.n_cuts}")
            model.n_cuts += 1
            n_windows += 1

    def big_line(lhs_var, rhs_var, x, val, slope, at, lo_rhs, hi_rhs, lo_lhs, tag):
        for v, g, a0 in zip(np.atleast_1d(val), np.atleast_1d(slope), np.atleast_1d(at)):
            const = float(v) - float(g) * float(a0)
            big = max((1 + g) * hi_rhs + const - lo_lhs, (1 + g) * lo_rhs + const - lo_lhs, 0.0)
            prob.addConstraint(lhs_var - (1 + float(g)) * rhs_var - big * x >= const - big, f"{tag}{model.n_cuts}")
            model.n_cuts += 1

    for c, ks in enumerate(model.classes):
        k = ks[0]
        s = float(problem.speed[k])
        sx, sy = (float(v) for v in problem.start[k])
        hx, hy = (float(v) for v in problem.home[k])
        t0 = float(problem.start_time[k])
        # constant arcs: start->target (straight, blocked -> forbidden; the model's start line is zone-aware)
        for j in T:
            qx, qy = problem.target_at(j, _straight_first(problem, k, j))
            if space.blocked(sx, sy, float(qx), float(qy)):
                prob += model.s[c, j] == 0, f"sblk_{c}_{j}"
                fixed += 1
        for w in V:
            wx, wy = float(W[w, 0]), float(W[w, 1])
            if space.blocked(sx, sy, wx, wy):
                prob += sv[c, w] == 0, f"svblk_{c}_{w}"
            else:
                prob += tw[w] >= t0 + math.hypot(wx - sx, wy - sy) / s - big_t * (1 - sv[c, w]), f"svt_{c}_{w}"
            if space.blocked(wx, wy, hx, hy):
                prob += ev[c, w] == 0, f"evblk_{c}_{w}"
            else:
                prob += rv[w] >= tw[w] + math.hypot(hx - wx, hy - wy) / s - big_t * (1 - ev[c, w]), f"evt_{c}_{w}"
            for u in V:
                if (c, w, u) in xw:
                    d = math.hypot(W[u, 0] - wx, W[u, 1] - wy) / s
                    prob += tw[u] >= tw[w] + d - (big_t + d) * (1 - xw[c, w, u]), f"wwt_{c}_{w}_{u}"
        # time-dependent arcs
        for i in T:
            lo, hi = float(hz.lo[i]), float(hz.hi[i])

            def pos(t, i=i):
                return problem.target_at(i, t)

            # target i -> target j: blocked windows of the straight catch segment
            for j in T:
                if i == j:
                    continue

                def blk(t, i=i, j=j):
                    px, py = pos(t)
                    d = catch_delay(problem.tpos[j, 0] + problem.tvel[j, 0] * t - px,
                                    problem.tpos[j, 1] + problem.tvel[j, 1] * t - py,
                                    problem.tvel[j, 0], problem.tvel[j, 1], s)
                    qx, qy = problem.target_at(j, t + d)
                    return space.blocked(px, py, qx, qy)
                window(model.x[c, i, j], model.t[i], lo, hi, blk)
            # target i -> home
            window(model.e[c, i], model.t[i], lo, hi, lambda t, i=i: space.blocked(*pos(t), hx, hy))
            for w in V:
                wx, wy = float(W[w, 0]), float(W[w, 1])
                # target i -> vertex w: cost |p_i(t) - w| / s
                f = lambda t, i=i, wx=wx, wy=wy: np.hypot(pos(t)[0] - wx, pos(t)[1] - wy) / s  # noqa: E731
                val, slope, at = _pieces(f, breakpoints_for(f, lo, hi, breakpoints))
                big_line(tw[w], model.t[i], xi[c, i, w], val, slope, at, lo, hi, 0.0, "iw")
                window(xi[c, i, w], model.t[i], lo, hi, lambda t, i=i, wx=wx, wy=wy: space.blocked(*pos(t), wx, wy))
        for w in V:
            wx, wy = float(W[w, 0]), float(W[w, 1])
            for j in T:
                # vertex w -> target j: the straight catch from w leaving at t_w
                lo_w, hi_w = 0.0, float(hz.hi[j])

                def g(t, j=j, wx=wx, wy=wy):
                    return catch_delay(problem.tpos[j, 0] + problem.tvel[j, 0] * t - wx,
                                       problem.tpos[j, 1] + problem.tvel[j, 1] * t - wy,
                                       problem.tvel[j, 0], problem.tvel[j, 1], s)
                val, slope, at = _pieces(g, breakpoints_for(g, lo_w, hi_w, breakpoints))
                big_line(model.t[j], tw[w], xo[c, w, j], val, slope, at, lo_w, hi_w, float(hz.lo[j]), "wj")

                def blk_w(t, j=j, wx=wx, wy=wy, g=g):
                    qx, qy = problem.target_at(j, t + g(t))
                    return space.blocked(wx, wy, qx, qy)
                window(xo[c, w, j], tw[w], lo_w, hi_w, blk_w)
    return {"vertices": N, "blocked_windows": n_windows, "fixed_arcs": fixed}


def _routes_catch_a_target(prob, C, V, sv, xw, ev) -> None:
    """No route of start and corners only: the fleet count (eq. 4/16, start arcs to targets or
    corners) then counts vehicles that catch a target, as the paper's constraint (4) means.

    free[c, w] >= 1 marks a corner reached from the start through corners only (start->w, or
    w'->w with w' marked); such a corner may not lead home. Every corner is entered at most
    once, so a marked chain cannot loop and must reach a target."""
    for c in C:
        free = {w: pulp.LpVariable(f"vfree_{c}_{w}", lowBound=0.0, upBound=1.0) for w in V}
        for w in V:
            prob += free[w] >= sv[c, w], f"vfs_{c}_{w}"
            prob += ev[c, w] + free[w] <= 1, f"vfe_{c}_{w}"
        for (cc, w, u), x in xw.items():
            if cc == c:
                prob += free[u] >= free[w] + x - 1, f"vfw_{c}_{w}_{u}"


class _Named:
    """prob's constraints by name (get_constraint_by_name where PuLP has it, else the mapping)."""

    def __init__(self, prob):
        self.prob = prob

    def __getitem__(self, name):
        get = getattr(self.prob, "get_constraint_by_name", None)
        return get(name) if get is not None else self.prob.constraints[name]


def _straight_first(problem: Problem, k: int, j: int) -> float:
    """Straight (zone-free) catch time of j from vehicle k's start."""
    from ..intercept import catch_time
    return float(catch_time(problem.start[k, 0], problem.start[k, 1], problem.start_time[k], problem.tpos[j, 0],
                            problem.tpos[j, 1], problem.tvel[j, 0], problem.tvel[j, 1], problem.speed[k]))


def _extract(model: Any):
    """Target orders following target and vertex arcs (vertices dropped); cycles among targets."""
    p = model.p
    n = p.n
    val = lambda v: (v.varValue or 0) > 0.5  # noqa: E731
    V = model.variables
    orders: list[list[int]] = [[] for _ in range(p.k)]
    seen: set[int] = set()
    for c, ks in enumerate(model.classes):
        succ: dict[Any, Any] = {}
        for (cc, i, j), v in model.x.items():
            if cc == c and val(v):
                succ[("t", i)] = ("t", j)
        for (cc, i, w), v in V["xi"].items():
            if cc == c and val(v):
                succ[("t", i)] = ("w", w)
        for (cc, w, j), v in V["xo"].items():
            if cc == c and val(v):
                succ[("w", w)] = ("t", j)
        for (cc, w, u), v in V["xw"].items():
            if cc == c and val(v):
                succ[("w", w)] = ("w", u)
        firsts = [("t", j) for j in range(n) if val(model.s[c, j])]
        firsts += [("w", w) for (cc, w), v in V["sv"].items() if cc == c and val(v)]
        for slot, node in enumerate(firsts[:len(ks)]):
            route, hops = [], 0
            while node is not None and hops <= n + len(V["tw"]) + 1:
                if node[0] == "t":
                    if node[1] in seen:
                        break
                    route.append(node[1])
                    seen.add(node[1])
                node = succ.get(node)
                hops += 1
            orders[ks[slot]] = route
    rest = [j for j in range(n) if j not in seen]
    return orders, ([rest] if rest else [])


def solve_paper_zones(problem: Problem, stop: StopRule, *, solver: str = "highs", breakpoints: int = 6,
                      progress=None, seed: int = 0) -> Plan:
    """Paper mode with section III (vertex nodes, blocked leave-time windows); routes timed exactly."""
    if problem.zones is None:
        return solve_paper(problem, stop, solver=solver, breakpoints=breakpoints,
                           progress=progress, seed=seed)
    holder: dict = {}
    inner = zones_hook(problem, breakpoints)

    def hook(model):
        inner(model)
        model.extract = lambda: _extract(model)
        base_cut = model.add_subtour_cut

        def cut(cycle):   # cycles only arise without timing; keep the paper's eq. 25 on the targets
            base_cut(cycle)
        model.add_subtour_cut = cut
        holder["stats"] = model.section_iii

    plan = solve_paper(problem, stop, solver=solver, breakpoints=breakpoints, hook=hook,
                       progress=progress, seed=seed)
    extra = {**plan.extra, "section_iii": holder.get("stats", {})}
    return Plan(**{**plan.__dict__, "extra": extra})
