"""The small public API shared by the CLI and the notebooks (re-exported by `semcov`)."""

from __future__ import annotations

from semcov.planning.metrics import Metrics, evaluate as _evaluate
from semcov.pipeline import load_world, plan_coverage, plan_world
from semcov.core.plans import Plan
from semcov.config.world import World

__all__ = ["evaluate", "load_world", "plan", "plan_world"]


def plan(world: World, planner: str | None = None, seed: int | None = None, **params) -> Plan:
    """Plan coverage for the world's team on its grid with the named planner (default: the
    world's planner, with the world's parameters updated by `params`); no motion grounding
    (`plan_world` grounds)."""
    return plan_coverage(world, planner, seed, **params)


def evaluate(world: World, plan: Plan) -> Metrics:
    """Coverage, infeasible allocation, makespan and the other metrics of `plan` on `world`."""
    return _evaluate(world.grid, world.team, plan)
