"""The exact pricing's completion bound (`pricing.completion_values`) against brute force: it is
below the true value of every elementary completion of every route prefix, and the exact pricing
that drops labels by it still finds the least reduced cost and the same negative columns."""
from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from helpers import random_scenario
from mtsp_mav.core.evaluate import route_times
from mtsp_mav.core.planners.pricing import PricingSpec, completion_grid, completion_values, price
from mtsp_mav.core.problem import problem_from_scenario


def _case(rng, weight: float, slots: int):
    n = int(rng.integers(2, 6))
    problem = problem_from_scenario(random_scenario(rng, n, 1))
    idle = route_times(problem, 0, [])[1]
    full = route_times(problem, 0, list(range(n)))[1]
    cap = float(rng.uniform(idle, full + 20))
    elementary = np.full(n, (1 << n) - 1, dtype=np.int64)
    allowed = ~np.eye(n + 1, dtype=bool)
    allowed[:n, :n] &= rng.random((n, n)) < 0.85          # as a branch forbids arcs
    spec = PricingSpec(0, idle, weight, cap, allowed, elementary, grid=completion_grid(problem, 0, cap, slots))
    pi = rng.uniform(-5, 60, n)
    return problem, spec, pi, float(rng.uniform(-30, 0))


def _arcs_ok(spec, order, n):
    legs = zip((n,) + tuple(order), tuple(order) + (n,))
    return all(spec.allowed[a, b] for a, b in legs)


@pytest.mark.parametrize("weight,slots", [(1.0, 600), (1.0, 7), (0.0, 600), (0.0, 7)])
def test_the_bound_is_below_every_elementary_completion(weight, slots):
    rng = np.random.default_rng(23 + slots)
    for _ in range(8):
        problem, spec, pi, _ = _case(rng, weight, slots)
        n, grid = problem.n, spec.grid
        G = completion_values(grid, spec, pi)
        for L in range(1, n + 1):
            for order in itertools.permutations(range(n), L):
                times, ret = route_times(problem, 0, order)
                if ret > spec.cap or not _arcs_ok(spec, order, n):
                    continue
                for pos in range(L):       # the label after catching order[pos] at times[pos]
                    rest = weight * (ret - spec.idle) - sum(pi[j] for j in order[pos + 1:])
                    m = int(np.clip(math.floor((times[pos] - grid.t0) / grid.dt), 0, len(G) - 2))
                    prev = order[pos - 1] if pos else n
                    assert G[m, order[pos], prev] <= rest + 1e-9, (order, pos)


@pytest.mark.parametrize("weight,slots", [(1.0, 600), (1.0, 7), (0.0, 600), (0.0, 7)])
def test_pricing_with_the_bound_finds_what_pricing_without_it_finds(weight, slots):
    rng = np.random.default_rng(5 + slots)
    for _ in range(8):
        problem, spec, pi, mu = _case(rng, weight, slots)
        with_bound = price(problem, spec, pi, mu, max_routes=10_000, bound_after=0)
        without = price(problem, PricingSpec(*(getattr(spec, f) for f in ("k", "idle", "weight", "cap", "allowed",
                                                                             "ng"))), pi, mu, max_routes=10_000)
        assert with_bound is not None and without is not None
        tol = 1e-6
        if without[1] < -tol:
            assert math.isclose(with_bound[1], without[1], rel_tol=1e-9, abs_tol=1e-9)
        else:
            assert without[1] >= with_bound[1] >= -tol - 1e-12   # a lower bound on the least reduced cost
        assert {c.order for c in with_bound[0]} == {c.order for c in without[0]}
