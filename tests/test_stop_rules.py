"""Stop rules (core/stop.py, adapters/stop_rules.py): what they count, on a clock that steps at
every read. The truth is the rules' arithmetic."""
from __future__ import annotations

import math

import pytest

from mtsp_mav.adapters.stop_rules import MaxRuntime, StepClock
from mtsp_mav.core.stop import NO_LIMIT


def test_max_runtime_counts_from_when_it_is_made_on_its_clock():
    rule = MaxRuntime(2.0, StepClock(0.5))   # reads 0.5: its limit ends at 2.5
    assert (rule.limit_s, rule.remaining_s(), rule.elapsed_s()) == (2.0, 1.5, 1.0)   # reads 1.0, then 1.5
    part = rule.sub(1.0)                     # reads 2.0: ends at 3.0, not bounded by the rule's 2.5
    assert part.limit_s == 1.0 and part.remaining_s() == 0.5                        # reads 2.5
    assert rule.remaining_s() == -0.5 and part.remaining_s() == -0.5                # reads 3.0, then 3.5


def test_a_rule_of_n_steps_lets_n_reads_pass():
    rule = MaxRuntime(3, StepClock())
    assert [rule.remaining_s() >= 0 for _ in range(5)] == [True, True, True, False, False]


def test_max_runtime_without_a_limit_still_measures():
    clock = StepClock()
    rule = MaxRuntime(math.inf, clock)
    assert rule.remaining_s() == math.inf and rule.elapsed_s() == 2.0


def test_no_limit_never_stops_and_cannot_time_a_part():
    assert NO_LIMIT.remaining_s() == math.inf and NO_LIMIT.elapsed_s() == 0.0
    assert NO_LIMIT.sub(math.inf) is NO_LIMIT
    with pytest.raises(ValueError, match="needs a clock"):
        NO_LIMIT.sub(2.0)

