"""The heuristic's intra-route neighbourhood: exactly the or-opt and 2-opt moves, timed exactly from
the first position they change."""
import numpy as np
import pytest

from mtsp_mav.core.evaluate import route_times
from mtsp_mav.core.planners.heuristic import Evaluator, _intra_moves
from mtsp_mav.core.problem import problem_from_scenario

from helpers import random_scenario


def neighbours(route):
    """Or-opt (blocks of 1-3 moved, also reversed) and 2-opt, enumerated by hand."""
    out = set()
    L = len(route)
    for seg in (1, 2, 3):
        for i in range(L - seg + 1):
            block, rest = route[i:i + seg], route[:i] + route[i + seg:]
            for q in range(len(rest) + 1):
                if q != i:
                    out.add(tuple(rest[:q] + block + rest[q:]))
                    if seg > 1:
                        out.add(tuple(rest[:q] + block[::-1] + rest[q:]))
    for i in range(L - 1):
        for j in range(i + 2, L + 1):
            out.add(tuple(route[:i] + route[i:j][::-1] + route[j:]))
    return out


@pytest.mark.parametrize("L", [2, 3, 4, 6, 9])
def test_moves_are_the_neighbourhood_and_suffix_timing_is_exact(L):
    rng = np.random.default_rng(L)
    problem = problem_from_scenario(random_scenario(rng, L, 1))
    ev = Evaluator(problem)
    route = [int(x) for x in rng.permutation(L)]
    r = np.array(route)
    moves = _intra_moves(L)
    C = r[moves.perm(slice(0, None))]
    assert set(map(tuple, C.tolist())) == neighbours(route)
    for row, f in zip(C, moves.first):
        assert (row[:f] == r[:f]).all() and (f == L or row[f] != r[f] or f == 0)
    R = ev.batch_from(0, C, moves.first, ev.states(0, route))
    assert np.allclose(R, ev.batch(0, C), rtol=1e-12, atol=0)
    for row, value in zip(C[:25], R[:25]):
        assert np.isclose(value, route_times(problem, 0, [int(v) for v in row])[1], rtol=1e-12, atol=0)
