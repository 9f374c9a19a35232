"""Where the demo's simulated vehicles and targets come from: a plug-in point, so that the product
never imports its own test doubles. A fleet is any class registered under the entry-point group
`mtsp_mav.fleets`; this project's `sitl_mocks` registers its mock fleet as `mock` (pyproject.toml)."""
from __future__ import annotations

from importlib.metadata import entry_points
from pathlib import Path
from typing import Any

from ..core.errors import UsageError
from ..core.scenario import Scenario
from .files import load_scenario

GROUP = "mtsp_mav.fleets"


def _installed(name: str) -> Any | None:
    """The fleet class registered as `name`, or None when no such fleet is installed."""
    found = entry_points(group=GROUP, name=name)
    return next(iter(found)).load() if found else None


def fleet_class(name: str = "mock") -> Any:
    """The fleet class registered as `name`; a one-line UsageError when none is installed."""
    cls = _installed(name)
    if cls is None:
        raise UsageError(f"no '{name}' fleet is installed (entry point group {GROUP}): "
                         f"install mtsp-mav with its sitl_mocks package (pip install -e .)")
    return cls


def check_sim(scenario: Scenario, *, base_dir: str | Path, name: str = "mock") -> None:
    """Refuse a scenario whose `sim:` section the fleet would refuse (a ScenarioError, one line), so
    that `plan`, `export`, `run` and `replay` reject the same file `demo` does, with the same line,
    before any work. The section belongs to the fleet, so only the fleet can judge it: with no
    `sim:` section, no fleet installed, or a fleet that offers no `check`, there is nothing to do.
    `base_dir` is the scenario file's directory, which its relative `sim.targets.<id>.file:` paths
    are read from (as demo's fleet reads them); the message names the scenario as demo's does."""
    if scenario.sim is None:
        return
    cls = _installed(name)
    check = getattr(cls, "check", None)
    if check is not None:
        check(scenario, base_dir=base_dir)


def load_checked(path: str | Path) -> Scenario:
    """The scenario file at `path`, its `sim:` section checked (`check_sim`) against the file's folder."""
    scenario = load_scenario(path)
    check_sim(scenario, base_dir=Path(path).parent)
    return scenario
