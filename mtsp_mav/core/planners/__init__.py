"""Planner entry point: `solve(problem, params)` picks and runs a method.

The model (a Problem) is kept apart from the solve parameters (SolveParams), as in
OR-Tools and HiGHS, so the same problem can be re-solved with other limits or methods.

Methods: `exact` (subset DP, certified, up to 15 targets), `milp` (the paper's MILP over
lazily added tangents: proven optimal or best found + proven bound), `paper` (the paper's
fixed piecewise-linear MILP, solved once, routes timed exactly), `heuristic` (regret
insertion + local search + LNS, anytime), `bnp` (branch-and-price over exact catch times:
proven optimal or best found + proven bound), `auto` (chosen by objective and size, see `choose_method`).

The core reads no clock: `params.stop` (a `core.stop.StopRule`) says when to stop, and the shell's
`adapters.planning.solve` makes it of `params.time_limit_s` on the wall clock.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

from ..errors import InputError
from ..plan import Plan
from ..problem import Problem
from ..stop import StopRule
from .exact import MAX_TARGETS, solve_exact

METHODS = ("auto", "exact", "milp", "paper", "heuristic", "bnp")

Progress = Callable[[str, float, float], None]   # (stage, incumbent value, proven lower bound)

# auto's ladder by objective and size (bench/bench_auto.py, bench/RESULTS.md "Planners: auto"):
# for the total the exact DP certifies n = 15 in seconds where milp ends at a gap; for the
# makespan milp's DP cover bound certifies as fast from n = 13 and reaches n = 20.
AUTO_EXACT_MAX = 12                 # the DP takes ~0.1 s up to here (the supervisor's re-plans rely on it)
AUTO_EXACT_TOTAL_MAX = MAX_TARGETS  # total objective: the DP up to its limit (seconds at n = 15)
AUTO_MILP_MAX = 25      # beyond this the tangent MILP rarely proves anything within a budget
AUTO_WARM_SHARE = 0.2   # share of the limit auto gives the heuristic before milp, where no DP bound runs
AUTO_BNP_MAX = 60       # branch-and-price above the DP (without zones); the heuristic beyond


class PlannerError(InputError, ValueError):
    """A method that cannot run on this problem (too large, not available): one line."""


@dataclass(frozen=True)
class SolveParams:
    """How to solve, independent of what is solved. `stop` says when to stop; without one the shell
    makes it of `time_limit_s` (`adapters.planning.solve`). A rule counts from when it is made, so it
    serves one solve."""

    method: str = "auto"
    time_limit_s: float = 30.0
    solver: str = "highs"
    breakpoints: int = 6
    gap: float = 1e-6
    seed: int = 0
    warm_start: Plan | None = None
    progress: Progress | None = None
    stop: StopRule | None = None


def params_from_scenario(scenario, **overrides) -> SolveParams:
    """Solve parameters from a scenario's `planner` section, with CLI overrides (None = keep)."""
    p = scenario.planner
    base = dict(method=p.method, time_limit_s=p.time_limit_s, solver=p.solver, breakpoints=p.breakpoints,
                gap=p.gap, seed=p.seed)
    base.update({k: v for k, v in overrides.items() if v is not None})
    return SolveParams(**base)


def choose_method(problem: Problem) -> str:
    """The method `auto` uses for this objective and size: the exact DP where it fits; for the
    makespan the MILP while its DP cover bound runs (it proves in seconds there); branch-and-price
    above, without zones (the MILP with them); the heuristic beyond."""
    from .bounds import DP_MAX_TARGETS
    if problem.n <= (AUTO_EXACT_TOTAL_MAX if problem.objective == "total" else AUTO_EXACT_MAX):
        return "exact"
    if problem.objective == "makespan" and problem.n <= DP_MAX_TARGETS:
        return "milp"
    if problem.n <= AUTO_BNP_MAX and problem.zones is None:
        return "bnp"
    if problem.n <= AUTO_MILP_MAX:
        return "milp"
    return "heuristic"


def auto_warm_share(problem: Problem) -> float:
    """Share of the time limit auto spends in the heuristic before milp: none while milp's DP bound
    runs (it proves faster than the heuristic improves, and milp takes its own quick incumbent)."""
    from .bounds import DP_MAX_TARGETS
    return 0.0 if problem.n <= DP_MAX_TARGETS else AUTO_WARM_SHARE


def _warm_orders(problem: Problem, params: SolveParams):
    if params.warm_start is None:
        return None
    from ..evaluate import orders_from_plan
    from .heuristic import complete_orders
    return complete_orders(problem, orders_from_plan(problem, params.warm_start))


def solve(problem: Problem, params: SolveParams) -> Plan:
    """Plan with the requested method under `params.stop`; `auto` says in plan.extra['auto'] what it chose."""
    stop = params.stop
    if stop is None:
        raise TypeError("solve: SolveParams.stop is None and the core reads no clock; use "
                        "mtsp_mav.adapters.planning.solve (a MaxRuntime of time_limit_s) or pass a stop rule")
    method = params.method
    if method not in METHODS:
        raise PlannerError(f"planner.method: unknown method {method!r} (choose from {', '.join(METHODS)})")
    if params.solver not in ("highs", "cbc"):
        raise PlannerError(f"planner.solver: unknown solver {params.solver!r} (highs or cbc)")
    if problem.use_all_vehicles and problem.n < problem.k:
        raise PlannerError(f"planner.use_all_vehicles: {problem.k} vehicles cannot all be used with "
                           f"{problem.n} targets")
    chosen = choose_method(problem) if method == "auto" else method
    try:
        if chosen == "exact":
            if problem.n > MAX_TARGETS:
                raise PlannerError(f"--method exact: {problem.n} targets is beyond the exact solver's limit of "
                                   f"{MAX_TARGETS}; use --method milp or heuristic")
            plan = solve_exact(problem, stop)
        elif chosen == "heuristic":
            from .heuristic import solve_heuristic
            plan = solve_heuristic(problem, stop, seed=params.seed,
                                   warm_start=_warm_orders(problem, params), progress=params.progress)
        elif chosen == "bnp":
            from .branch_price import solve_branch_price
            plan = solve_branch_price(problem, stop, gap=params.gap, seed=params.seed,
                                      warm_start=_warm_orders(problem, params), progress=params.progress)
        elif chosen == "milp":
            from .milp import solve_milp
            warm = _warm_orders(problem, params)
            share = auto_warm_share(problem) if method == "auto" else 0.0
            if share > 0:   # the heuristic's best plan is the MILP's start and horizon
                from .heuristic import heuristic_orders
                warm, _ = heuristic_orders(problem, stop.sub(share * stop.limit_s), seed=params.seed, initial=warm,
                                           progress=params.progress)
            plan = solve_milp(problem, stop.sub(max(stop.remaining_s(), 0.1)), solver=params.solver, gap=params.gap,
                              warm_start=warm, progress=params.progress, seed=params.seed)
        else:   # paper: section II, or with no-fly zones the paper's section III formulation
            if problem.zones is not None:
                from .paper_zones import solve_paper_zones as solve_paper
            else:
                from .paper import solve_paper
            plan = solve_paper(problem, stop, solver=params.solver,
                               breakpoints=params.breakpoints, progress=params.progress, seed=params.seed)
    except PlannerError:
        raise
    except ValueError as exc:
        raise PlannerError(str(exc).splitlines()[0] if str(exc) else type(exc).__name__) from None
    except RuntimeError as exc:   # MilpUnavailable and solver failures
        raise PlannerError(f"--method {chosen}: {str(exc).splitlines()[0] if str(exc) else type(exc).__name__}") from None
    if method == "auto":
        plan = Plan(**{**plan.__dict__, "solve_seconds": stop.elapsed_s(),
                       "extra": {**plan.extra, "auto": chosen}})
    return plan
