"""Where the demo's simulated vehicles and targets come from: a plug-in point, so that the product
never imports its own test doubles. A fleet is any class registered under the entry-point group
`mtsp_mav.fleets`; this project's `sitl_mocks` registers its mock fleet as `mock` (pyproject.toml)."""
from __future__ import annotations

from importlib.metadata import entry_points
from typing import Any

from ..core.errors import UsageError

GROUP = "mtsp_mav.fleets"


def fleet_class(name: str = "mock") -> Any:
    """The fleet class registered as `name`; a one-line UsageError when none is installed."""
    found = entry_points(group=GROUP, name=name)
    if not found:
        raise UsageError(f"no '{name}' fleet is installed (entry point group {GROUP}): "
                         f"install mtsp-mav with its sitl_mocks package (pip install -e .)")
    return next(iter(found)).load()
