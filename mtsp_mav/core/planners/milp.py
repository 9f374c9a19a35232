"""The paper's assignment MILP (Qu, Xi, Girard, sec. II), generalised and made exact.

Model (`ArcModel`): one class c per group of interchangeable vehicles (m_c copies), binary
arcs start->j (s[c,j]), i->j (x[c,i,j]) and j->home (e[c,j]); the catch time t_j of each
target (a catch takes no time, so it is also the leave time of eq. 6); r_j the return time
of the vehicle whose last target is j; z the makespan. Per class the arcs form at most
m_c paths from the start to home (eqs. 2-4 per class); with identical vehicles aggregated
into one class there is no vehicle symmetry left to break. Timing is eq. 6 with one
big-M per arc and per cut, derived from the horizon [lo_j, hi_j] of catch times of any
plan no worse than the incumbent, instead of one huge B1:

    t_j >= t_i + L(t_i) - M (1 - x[c,i,j])   for each line L under-estimating tau_ij (exact)
                                             or each piece of the interpolant (paper mode)

`solve_milp` is the exact mode: the lines are tangents of the convex catch duration, so the
MILP optimum (or HiGHS's proven dual bound) is a lower bound; the MILP's routes are timed
exactly (an upper bound), tangents are added at the departure times it used, and it is
re-solved until the bounds meet or the time runs out. Tangents at the exact times of a
route make the model exact on that route, so the loop cannot cycle.
"""
from __future__ import annotations

import math
import os
import re
import tempfile
from dataclasses import dataclass, field
from typing import Callable, Sequence

import numpy as np
import pulp

from ..errors import OperationError
from ..evaluate import build_plan, orders_value, route_times
from ..plan import Plan
from ..problem import Problem
from ..stop import StopRule
from .arcs import (TANGENT_SLACK, Horizon, argmin_convex, home_tangent, horizon, tau, tau_tangent,
                   vehicle_classes)

Progress = Callable[[str, float, float], None]


class MilpUnavailable(OperationError, RuntimeError):
    """The requested MILP solver is not installed."""


@dataclass
class SolveResult:
    """One MILP solve: the arcs chosen (if any solution), objective, proven bound, status."""

    orders: list[list[int]] | None
    objective: float
    bound: float
    status: str            # 'optimal' | 'time_limit' | 'infeasible' | 'no_solution' | 'solver_failed'
    times: dict[int, float] = field(default_factory=dict)
    cycles: list[list[int]] = field(default_factory=list)


class ArcModel:
    """The PuLP model of the assignment MILP; lines (cuts) per arc are added by the caller."""

    def __init__(self, problem: Problem, hz: Horizon, name: str = "mtsp"):
        self.p = problem
        self.hz = hz
        n = problem.n
        self.classes = vehicle_classes(problem)
        self.prob = pulp.LpProblem(name, pulp.LpMinimize)
        C = range(len(self.classes))
        T = range(n)
        self.s = {(c, j): pulp.LpVariable(f"s_{c}_{j}", cat="Binary") for c in C for j in T}
        self.x = {(c, i, j): pulp.LpVariable(f"x_{c}_{i}_{j}", cat="Binary") for c in C for i in T for j in T if i != j}
        self.e = {(c, j): pulp.LpVariable(f"e_{c}_{j}", cat="Binary") for c in C for j in T}
        self.t = {j: pulp.LpVariable(f"t_{j}", lowBound=float(hz.lo[j]), upBound=float(hz.hi[j])) for j in T}
        self.r = {j: pulp.LpVariable(f"r_{j}", lowBound=0.0) for j in T}
        self.z = pulp.LpVariable("z", lowBound=0.0)
        self.variables = {"s": self.s, "x": self.x, "e": self.e, "t": self.t, "r": self.r, "z": self.z}
        prob = self.prob
        idle = hz.idle
        for j in T:   # eq. 2: every target entered once (by one class)
            prob += pulp.lpSum(self.s[c, j] + pulp.lpSum(self.x[c, i, j] for i in T if i != j) for c in C) == 1, f"in_{j}"
        for c in C:
            for j in T:   # eq. 3 per class: leave a target (to another or home) by the class that entered it
                prob += (self.s[c, j] + pulp.lpSum(self.x[c, i, j] for i in T if i != j)
                         == self.e[c, j] + pulp.lpSum(self.x[c, j, l] for l in T if l != j)), f"flow_{c}_{j}"
            m = len(self.classes[c])
            used = pulp.lpSum(self.s[c, j] for j in T)
            if problem.use_all_vehicles:     # eq. 4, or at most m_c when vehicles may stay home
                prob += used == m, f"fleet_{c}"
            else:
                prob += used <= m, f"fleet_{c}"
            k = self.classes[c][0]
            for j in T:   # start arcs: a constant (the exact first catch, zone-aware)
                f = float(hz.first[k, j])
                if f > hz.lo[j]:
                    prob += self.t[j] >= float(hz.lo[j]) + (f - float(hz.lo[j])) * self.s[c, j], f"st_{c}_{j}"
        for j in T:
            prob += self.z >= self.r[j], f"mk_{j}"
        if problem.k:
            prob += self.z >= float(idle.max()), "mk_idle"
        # The objective is one variable (z or w): PuLP's highspy interface would drop an objective
        # constant, and the "still has to fly home" cuts below bound it directly.
        self.obj_const = 0.0
        if problem.objective == "makespan":
            self.obj = self.z
        else:
            self.w = pulp.LpVariable("w", lowBound=0.0)
            self.variables["w"] = self.w
            self.obj = self.w
            prob += (self.w == pulp.lpSum(self.r.values())
                     + pulp.lpSum(float(idle[self.classes[c][0]]) * (len(self.classes[c]) - pulp.lpSum(self.s[c, j] for j in T))
                                  for c in C)), "total"
        prob += self.obj
        self.n_cuts = 0

    def add_class_windows(self) -> None:
        """Each target's catch time within the window of the class that catches it:
        sum_c first_cj y_cj <= t_j <= sum_c cap_c y_cj, y_cj = 1 if class c enters j (eq. 2 makes
        this a choice of one class). The box [lo_j, hi_j] is the union over classes; this is the
        part of it valid for the class at hand (e.g. a vehicle starting late catches late). Only
        for the model's own arcs (a hook that adds other ways into a target must not call it)."""
        T = range(self.p.n)
        for j in T:
            ys = [(c, self.s[c, j] + pulp.lpSum(self.x[c, i, j] for i in T if i != j)) for c in range(len(self.classes))]
            first = [float(self.hz.first[self.classes[c][0], j]) for c, _ in ys]
            cap = [float(min(max(self.hz.cap[self.classes[c][0]], self.hz.lo[j]), self.hz.hi[j])) for c, _ in ys]
            if max(first) > float(self.hz.lo[j]):
                self.prob += self.t[j] >= pulp.lpSum(f * y for f, (_, y) in zip(first, ys)), f"wlo_{j}"
            if min(cap) < float(self.hz.hi[j]):
                self.prob += self.t[j] <= pulp.lpSum(u * y for u, (_, y) in zip(cap, ys)), f"whi_{j}"

    # ---- lines ------------------------------------------------------------------------
    def add_arc_lines(self, c: int, i: int, j: int, val: np.ndarray, slope: np.ndarray, at: np.ndarray) -> None:
        """t_j >= t_i + val + slope (t_i - at) when x[c,i,j] = 1, for each line."""
        lo_j, hi_i = float(self.hz.lo[j]), float(self.hz.hi[i])
        for v, g, a in zip(np.atleast_1d(val), np.atleast_1d(slope), np.atleast_1d(at)):
            v, g, a = float(v), float(g), float(a)
            const = v - g * a
            big = (1 + g) * hi_i + const - lo_j if 1 + g >= 0 else (1 + g) * float(self.hz.lo[i]) + const - lo_j
            big = max(big, 0.0)
            self.prob += (self.t[j] - (1 + g) * self.t[i] - big * self.x[c, i, j] >= const - big,
                          f"a{self.n_cuts}")
            self.n_cuts += 1

    def add_home_lines(self, c: int, i: int, val: np.ndarray, slope: np.ndarray, at: np.ndarray) -> None:
        """r_i >= t_i + val + slope (t_i - at) when e[c,i] = 1."""
        hi_i = float(self.hz.hi[i])
        for v, g, a in zip(np.atleast_1d(val), np.atleast_1d(slope), np.atleast_1d(at)):
            v, g, a = float(v), float(g), float(a)
            const = v - g * a
            big = max((1 + g) * hi_i + const, (1 + g) * float(self.hz.lo[i]) + const, 0.0)
            self.prob += self.r[i] - (1 + g) * self.t[i] - big * self.e[c, i] >= const - big, f"h{self.n_cuts}"
            self.n_cuts += 1

    def add_makespan_lines(self, c: int, i: int, val: np.ndarray, slope: np.ndarray, at: np.ndarray) -> None:
        """Objective >= t_i + val + slope (t_i - at) (+ the other vehicles' idle returns, for total)
        when class c catches i: its vehicle still has to get home. With one class no big-M is needed."""
        one = len(self.classes) == 1
        if self.p.objective == "makespan":
            extra = 0.0
        else:
            idle = self.hz.idle
            extra = float(idle.sum() - idle[self.classes[c][0]])
        hi_i, lo_i = float(self.hz.hi[i]), float(self.hz.lo[i])
        y = None if one else (self.s[c, i] + pulp.lpSum(self.x[c, l, i] for l in range(self.p.n) if l != i))
        for v, g, a in zip(np.atleast_1d(val), np.atleast_1d(slope), np.atleast_1d(at)):
            v, g, a = float(v), float(g), float(a)
            const = v - g * a + extra
            if one:
                self.prob += self.obj - (1 + g) * self.t[i] >= const, f"z{self.n_cuts}"
            else:
                big = max((1 + g) * hi_i + const, (1 + g) * lo_i + const, 0.0)
                self.prob += self.obj - (1 + g) * self.t[i] - big * y >= const - big, f"z{self.n_cuts}"
            self.n_cuts += 1

    def add_subtour_cut(self, cycle: Sequence[int]) -> None:
        """Paper eq. 7 for one cycle, in every class."""
        S = list(cycle)
        for c in range(len(self.classes)):
            self.prob += pulp.lpSum(self.x[c, i, j] for i in S for j in S if i != j) <= len(S) - 1, f"sec{self.n_cuts}"
            self.n_cuts += 1

    # ---- solutions ----------------------------------------------------------------------
    def set_start(self, orders: Sequence[Sequence[int]]) -> dict:
        """Initial values for a plan's orders (its exact times satisfy every valid line)."""
        p = self.p
        vals: dict = {}
        for v in list(self.s.values()) + list(self.x.values()) + list(self.e.values()):
            vals[v] = 0.0
        cls_of = {k: c for c, ks in enumerate(self.classes) for k in ks}
        rets = []
        for k, order in enumerate(orders):
            times, ret = route_times(p, k, order)
            rets.append(ret)
            c = cls_of[k]
            prev = None
            for j, tj in zip(order, times):
                vals[self.s[c, j] if prev is None else self.x[c, prev, j]] = 1.0
                vals[self.t[j]] = float(min(max(tj, self.hz.lo[j]), self.hz.hi[j]))
                prev = j
            if prev is not None:
                vals[self.e[c, prev]] = 1.0
                vals[self.r[prev]] = ret
        for j in range(p.n):
            vals.setdefault(self.r[j], 0.0)
        vals[self.z] = max(rets + [float(self.hz.idle.max())]) if rets else 0.0
        if self.p.objective != "makespan":
            vals[self.w] = float(sum(rets))
        return vals

    def extract(self) -> tuple[list[list[int]], list[list[int]]]:
        """Vehicle orders from the current solution, and any subtours (cycles) found."""
        n = self.p.n
        orders: list[list[int]] = [[] for _ in range(self.p.k)]
        seen: set[int] = set()
        for c, ks in enumerate(self.classes):
            succ = {}
            for (cc, i, j), v in self.x.items():
                if cc == c and (v.varValue or 0) > 0.5:
                    succ[i] = j
            firsts = [j for j in range(n) if (self.s[c, j].varValue or 0) > 0.5]
            for slot, j in enumerate(firsts):
                route = []
                while j is not None and j not in seen:
                    route.append(j)
                    seen.add(j)
                    j = succ.get(j)
                orders[ks[slot]] = route
        cycles = []
        rest = [j for j in range(n) if j not in seen]
        while rest:
            j0 = rest[0]
            cyc, j = [], j0
            succ_all = {i: j for (c, i, j), v in self.x.items() if (v.varValue or 0) > 0.5}
            while j is not None and j not in cyc and j not in seen:
                cyc.append(j)
                j = succ_all.get(j)
            cycles.append(cyc)
            seen.update(cyc)
            rest = [j for j in range(n) if j not in seen]
        return orders, cycles

    def solve(self, solver: str, time_limit_s: float, start: dict | None = None,
              gap_rel: float = 1e-7) -> SolveResult:
        """Solve once within `time_limit_s` seconds (at least 0.05); the bound is the solver's proven dual
        bound (valid also at the time limit)."""
        time_limit_s = max(float(time_limit_s), 0.05)
        if start:
            for v, val in start.items():
                v.setInitialValue(val)
        if solver == "highs":
            res = _solve_highs(self.prob, time_limit_s, start, gap_rel)
        elif solver == "cbc":
            res = _solve_cbc(self.prob, time_limit_s, bool(start), gap_rel)
        else:
            raise MilpUnavailable(f"planner.solver: unknown solver {solver!r} (highs or cbc)")
        res.objective += self.obj_const
        res.bound += self.obj_const
        if res.status in ("optimal", "time_limit") and res.orders is None:
            try:
                orders, cycles = self.extract()
            except Exception:   # no usable values
                orders, cycles = None, []
            res.orders = orders
            res.times = {j: float(self.t[j].varValue) for j in range(self.p.n) if self.t[j].varValue is not None}
            res.cycles = cycles
        return res


class _WarmHighs(pulp.HiGHS):
    """PuLP's highspy interface, plus a MIP start set on the solver before it runs."""

    def __init__(self, start=None, **kw):
        super().__init__(**kw)
        self._start = start

    def callSolver(self, lp):
        if self._start:
            items = [(v.index, float(val)) for v, val in self._start.items() if getattr(v, "index", None) is not None]
            if items:
                idx = np.array([i for i, _ in items], dtype=np.int32)
                val = np.array([x for _, x in items], dtype=np.float64)
                lp.solverModel.setSolution(len(idx), idx, val)
        lp.solverModel.run()


_BANNER_DONE = False


def _silence_highs_banner() -> None:
    """HiGHS prints a banner on stdout the first time a solver is built: swallow it (stdout may be JSON)."""
    global _BANNER_DONE
    if _BANNER_DONE:
        return
    import sys
    import highspy
    sys.stdout.flush()
    saved = os.dup(1)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 1)
            highspy.Highs()
    finally:
        os.dup2(saved, 1)
        os.close(saved)
    _BANNER_DONE = True


def _solve_highs(prob: pulp.LpProblem, time_limit_s: float, start, gap_rel: float) -> SolveResult:
    if not pulp.HiGHS().available():
        raise MilpUnavailable("planner.solver: highs (highspy) is not installed; use --solver cbc")
    import highspy
    _silence_highs_banner()
    solver = _WarmHighs(start=start, msg=False, timeLimit=time_limit_s, gapRel=gap_rel, gapAbs=1e-9, threads=1)
    prob.solve(solver)
    h = prob.solverModel
    ms = h.getModelStatus()
    info = h.getInfo()
    S = highspy.HighsModelStatus
    has_sol = info.primal_solution_status >= 2 if hasattr(info, "primal_solution_status") else True
    obj = float(info.objective_function_value) if has_sol else math.inf
    bound = float(info.mip_dual_bound)
    if ms == S.kOptimal:
        status = "optimal"
    elif ms == S.kInfeasible:
        return SolveResult(None, math.inf, math.inf, "infeasible")
    elif ms in (S.kTimeLimit, S.kInterrupt, S.kIterationLimit, S.kObjectiveBound, S.kObjectiveTarget):
        status = "time_limit"
    else:
        status = "no_solution"
    if not math.isfinite(bound) or bound > obj:
        bound = -math.inf if not has_sol else min(bound, obj) if math.isfinite(bound) else -math.inf
    if not has_sol:
        return SolveResult(None, math.inf, bound, "no_solution")
    return SolveResult(None, obj, bound, status)


_CBC_BOUND = re.compile(r"(?:Lower bound|best possible|Best possible)\s*:?\s*(-?[0-9.eE+-]+)")


def _solve_cbc(prob: pulp.LpProblem, time_limit_s: float, warm: bool, gap_rel: float) -> SolveResult:
    fd, log = tempfile.mkstemp(suffix=".log")
    os.close(fd)
    solver = pulp.PULP_CBC_CMD(msg=False, timeLimit=time_limit_s, gapRel=gap_rel, warmStart=warm, threads=1,
                               logPath=log)
    if not solver.available():
        raise MilpUnavailable("planner.solver: cbc is not available; use --solver highs")
    try:
        try:
            prob.solve(solver)
        except pulp.PulpSolverError:    # the cbc process died (seen: SIGSEGV on a MIP start with a short -sec)
            return SolveResult(None, math.inf, -math.inf, "solver_failed")
        text = open(log, errors="replace").read()
    finally:
        try:
            os.unlink(log)
        except OSError:
            pass
    obj = pulp.value(prob.objective)
    if pulp.LpStatus[prob.status] == "Infeasible":
        return SolveResult(None, math.inf, math.inf, "infeasible")
    if prob.sol_status not in (pulp.LpSolutionOptimal, pulp.LpSolutionIntegerFeasible) or obj is None:
        return SolveResult(None, math.inf, _cbc_bound(text), "no_solution")
    obj = float(obj)
    if "Result - Optimal solution found" in text:   # proven within the relative gap asked for
        return SolveResult(None, obj, obj - gap_rel * max(1.0, abs(obj)), "optimal")
    return SolveResult(None, obj, min(_cbc_bound(text), obj), "time_limit")


def _cbc_bound(text: str, default: float = -math.inf) -> float:
    vals = [float(m) for m in _CBC_BOUND.findall(text) if _isnum(m)]
    return vals[-1] if vals else default


def _isnum(s: str) -> bool:
    try:
        float(s)
        return True
    except ValueError:
        return False


# ---- the exact (lazy-tangent) mode ------------------------------------------------------

def initial_tangent_points(problem: Problem, hz: Horizon, k: int, n_points: int = 3) -> tuple[np.ndarray, ...]:
    """For every arc (i, j) of vehicle k: the departure times where the first tangents go.

    The window ends and the minimiser of tau on the window (a horizontal tangent there
    bounds tau from below by its minimum, which also rules out most subtours).
    """
    n = problem.n
    I, J = np.nonzero(~np.eye(n, dtype=bool))
    lo, hi = hz.lo[I], hz.hi[I]
    amin = argmin_convex(lambda t: tau(problem, k, I, J, t), lo, hi, iters=40)
    pts = [lo, amin, hi]
    if n_points > 3:
        pts += [lo + (hi - lo) * f for f in np.linspace(0, 1, n_points - 1)[1:-1]]
    return I, J, np.stack(pts, axis=1)


def tangent_cuts(model: ArcModel, I: np.ndarray, J: np.ndarray, A: np.ndarray) -> None:
    """Add tangents of tau_IJ at the points A (rows per arc) in every class."""
    p = model.p
    for c, ks in enumerate(model.classes):
        k = ks[0]
        val, slope = tau_tangent(p, k, I[:, None], J[:, None], A)
        val = val - TANGENT_SLACK * (1 + np.abs(val))
        for r in range(len(I)):
            model.add_arc_lines(c, int(I[r]), int(J[r]), val[r], slope[r], A[r])


def home_cuts(model: ArcModel, I: np.ndarray, A: np.ndarray) -> None:
    p = model.p
    for c, ks in enumerate(model.classes):
        k = ks[0]
        val, slope = home_tangent(p, k, I[:, None], A)
        val = val - TANGENT_SLACK * (1 + np.abs(val))
        for r in range(len(I)):
            model.add_home_lines(c, int(I[r]), val[r], slope[r], A[r])
            model.add_makespan_lines(c, int(I[r]), val[r], slope[r], A[r])


def build_tangent_model(problem: Problem, upper: float) -> ArcModel:
    """The relaxation with initial tangents, for plans no worse than `upper`."""
    hz = horizon(problem, upper)
    model = ArcModel(problem, hz, "mtsp_tangent")
    model.add_class_windows()
    n = problem.n
    if n >= 2:
        I, J, A = initial_tangent_points(problem, hz, model.classes[0][0])
        tangent_cuts(model, I, J, A)
    I = np.arange(n)
    home_cuts(model, I, np.stack([hz.lo, (hz.lo + hz.hi) / 2, hz.hi], axis=1))
    return model


def solve_milp(problem: Problem, stop: StopRule, *, solver: str = "highs", gap: float = 1e-6,
               warm_start: Sequence[Sequence[int]] | None = None, progress: Progress | None = None,
               seed: int = 0, method: str = "milp", max_rounds: int = 10_000, use_dp_bound: bool = True) -> Plan:
    """Proven-optimal plan (or the best found and the proven bound when `stop` says stop).

    With at most bounds.DP_MAX_TARGETS targets, the per-vehicle subset DPs pruned by the
    incumbent come first: for makespan they give the proven optimum (bound and plan), for
    total the exact combination (small n) or a Lagrangian bound; the tangent MILP runs only
    if a gap is left (e.g. the DPs did not finish in time). `use_dp_bound=False` is the MILP
    alone. With piecewise target motion (Problem.motion) the catch durations are not convex, so
    no tangent model is built: the result is the DP's (or the heuristic's) plan and proven bound."""
    if problem.use_all_vehicles and problem.n < problem.k:
        raise ValueError(f"planner.use_all_vehicles: {problem.k} vehicles cannot all be used with "
                         f"{problem.n} targets")
    from .arcs import simple_lower_bound
    from .heuristic import heuristic_orders
    n = problem.n
    best_orders: list[list[int]]
    if warm_start is not None:
        best_orders = [list(o) for o in warm_start]
    else:   # a quick incumbent gives the horizon (big-Ms) and the MIP start
        best_orders, _ = heuristic_orders(problem, stop.sub(min(0.1 * stop.limit_s, 2.0)), seed=seed,
                                          max_iterations=30 if n <= 30 else 5)
    best = orders_value(problem, best_orders)
    lb = simple_lower_bound(problem)
    if progress:
        progress(method, best, lb)
    rounds = 0
    status_note = ""
    dp_note: dict = {}
    if use_dp_bound and n >= 2 and best - lb > gap * max(1.0, abs(best)):
        from .bounds import dp_bound
        dp_watch = stop.sub(math.inf)   # times the DPs (stop itself bounds them)
        got = dp_bound(problem, best, stop=stop)
        if got is not None:
            dp_lb, dp_orders = got
            lb = max(lb, dp_lb)
            if dp_orders is not None:
                v = orders_value(problem, dp_orders)
                if v < best:
                    best, best_orders = v, dp_orders
            dp_note = {"dp_bound": float(dp_lb), "dp_seconds": round(dp_watch.elapsed_s(), 3)}
            if progress:
                progress(method, best, lb)
    closed = n == 0 or best - lb <= gap * max(1.0, abs(best))
    if closed or problem.motion is not None:   # tangents bound only convex (constant-velocity) durations
        note = {} if closed else {"stopped": "piecewise target motion: no tangent MILP"}
        return build_plan(problem, best_orders, method=method, lower_bound=min(lb, best),
                          solve_seconds=stop.elapsed_s(), rel_gap=gap,
                          extra={"rounds": 0, "solver": solver, **dp_note, **note})
    model = build_tangent_model(problem, best)
    best_times = {k: route_times(problem, k, o)[0] for k, o in enumerate(best_orders)}
    _add_route_tangents(model, problem, best_orders, best_times, None)
    while rounds < max_rounds:
        remaining = stop.remaining_s()
        if remaining <= 0.05:
            status_note = "time limit"
            break
        rounds += 1
        res = model.solve(solver, remaining, start=model.set_start(best_orders), gap_rel=min(gap / 10, 1e-7))
        if res.status == "solver_failed":   # keep the incumbent and the bound proven so far
            status_note = f"{solver} failed"
            break
        if res.status == "infeasible":
            # every plan no worse than the incumbent is feasible in the model: the incumbent is optimal
            lb = max(lb, best)
            break
        if math.isfinite(res.bound):
            lb = max(lb, res.bound)
        if res.orders is not None:
            cycles = res.cycles
            for cyc in cycles:
                model.add_subtour_cut(cyc)
            if not cycles:
                val = orders_value(problem, res.orders)
                times = {k: route_times(problem, k, o)[0] for k, o in enumerate(res.orders)}
                if val < best:
                    best, best_orders = val, res.orders
                _add_route_tangents(model, problem, res.orders, times, res.times)
        if progress:
            progress(method, best, lb)
        if best - lb <= gap * max(1.0, abs(best)):
            break
        if res.status != "optimal" and stop.remaining_s() <= 0.05:
            status_note = "time limit"
            break
    lb = min(lb, best)
    return build_plan(problem, best_orders, method=method, lower_bound=lb, solve_seconds=stop.elapsed_s(),
                      rel_gap=gap, extra={"rounds": rounds, "solver": solver, "cuts": model.n_cuts, **dp_note,
                                          **({"stopped": status_note} if status_note else {})})


def _add_route_tangents(model: ArcModel, problem: Problem, orders, times, milp_times) -> None:
    """Tangents at the exact (and the model's) departure times on every arc out of the routes' targets."""
    n = problem.n
    I, J, A, HI, HA = [], [], [], [], []
    for k, order in enumerate(orders):
        if not order:
            continue
        for pos, i in enumerate(order):
            pts = [times[k][pos]]
            if milp_times is not None and i in milp_times and abs(milp_times[i] - times[k][pos]) > 1e-9:
                pts.append(milp_times[i])
            for a in pts:
                for j in range(n):
                    if j != i:
                        I.append(i), J.append(j), A.append(a)
                HI.append(i), HA.append(a)
    if I:
        tangent_cuts(model, np.array(I), np.array(J), np.array(A)[:, None])
    if HI:
        home_cuts(model, np.array(HI), np.array(HA)[:, None])
