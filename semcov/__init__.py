"""semcov: capability-aware coverage planning for heterogeneous search-and-rescue robot teams.

    import semcov
    world = semcov.load_world("worlds/default.yaml")
    plan = semcov.plan(world)                    # planner="proposed" by default
    print(semcov.evaluate(world, plan))
    semcov.plot_paths(world.grid, world.taxonomy, plan, world.team)

The names below are loaded on first use, so that importing one module of the package (say
`semcov.core.errors`) does not import every layer of it.
"""

from __future__ import annotations

import importlib
from typing import Any

__version__ = "0.2.0"  # the one version source: pyproject.toml reads it (tool.setuptools.dynamic)

_PUBLIC = {
    "SemcovError": "semcov.core.errors",
    "World": "semcov.config.world",
    "evaluate": "semcov.pipeline.api",
    "load_world": "semcov.pipeline.api",
    "plan": "semcov.pipeline.api",
    "plan_world": "semcov.pipeline.api",
    "planner_names": "semcov.planning.registry",
    "plot_partition": "semcov.planning.viz",
    "plot_paths": "semcov.planning.viz",
    "plot_semantic": "semcov.planning.viz",
}
__all__ = ["SemcovError", "World", "evaluate", "load_world", "plan", "plan_world", "planner_names", "plot_partition",
           "plot_paths", "plot_semantic"]


def __getattr__(name: str) -> Any:
    """Load a public name from its module on first use (PEP 562)."""
    module = _PUBLIC.get(name)
    if module is None:
        raise AttributeError(f"module 'semcov' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted([*globals(), *_PUBLIC])
