"""semcov: capability-aware coverage planning for heterogeneous search-and-rescue robot teams.

    import semcov
    world = semcov.load_world("worlds/default.yaml")
    plan = semcov.plan(world)                    # planner="proposed" by default
    print(semcov.evaluate(world, plan))
    semcov.plot_paths(world.grid, world.taxonomy, plan, world.team)
"""

__version__ = "0.2.0"  # the one version source: pyproject.toml reads it (tool.setuptools.dynamic)

from semcov.api import evaluate, plan  # noqa: E402
from semcov.errors import SemcovError  # noqa: E402
from semcov.planners import planner_names  # noqa: E402
from semcov.viz import plot_partition, plot_paths, plot_semantic  # noqa: E402
from semcov.world import World, load_world  # noqa: E402

__all__ = [
    "SemcovError",
    "World",
    "evaluate",
    "load_world",
    "plan",
    "planner_names",
    "plot_partition",
    "plot_paths",
    "plot_semantic",
]
