"""Planner registry: every planner maps (grid, team) to a Plan with the same signature.

    planner(grid: SemanticGrid, team: Sequence[Robot], *, seed: int = 0, **params) -> Plan

The proposed capability-aware planner lives here; the capability-blind baselines register
themselves in `semcov.baselines.BASELINES` under the names used by `--planner`.
"""

from __future__ import annotations

import importlib
import time
from typing import Callable, Sequence

import numpy as np

from semcov.coverage import coverage_path
from semcov.decompose import geodesic_voronoi
from semcov.errors import SemcovError
from semcov.grid import SemanticGrid
from semcov.plan import Plan
from semcov.team import Robot, admitted_masks, check_team

PlannerFn = Callable[..., Plan]


def plan_capability_aware(
    grid: SemanticGrid, team: Sequence[Robot], *, seed: int = 0, admitted: np.ndarray | None = None
) -> Plan:
    """The proposed planner: capability-constrained geodesic Voronoi, then greedy coverage per robot.

    Args:
        grid: the semantic map.
        team: robots, in priority order for distance ties.
        seed: unused (the method is deterministic); accepted for a uniform planner signature.
        admitted: optional (N, R, C) bool override of the cells each robot may occupy (defaults to
            its capability set on the grid); motion grounding uses it to exclude cells a robot's
            dynamics cannot reach.
    """
    del seed
    t0 = time.perf_counter()
    if admitted is None:
        admitted = admitted_masks(grid, team)
    owner = geodesic_voronoi(grid, team, admitted)
    allocation = owner[None, :, :] == np.arange(len(team))[:, None, None]
    paths = []
    for i, robot in enumerate(team):
        path, missed = coverage_path(admitted[i], allocation[i], robot.start)
        assert len(missed) == 0, "a Voronoi cell is reachable by construction"
        paths.append(path)
    return Plan("proposed", allocation, paths, time.perf_counter() - t0)


def _registry() -> dict[str, PlannerFn | str]:
    from semcov.baselines import BASELINES

    return {"proposed": plan_capability_aware, "balanced": "semcov.planners_balanced:plan_balanced", **BASELINES}


def planner_names() -> list[str]:
    """Names accepted by `make_plan` and `--planner`."""
    return list(_registry())


def get_planner(name: str) -> PlannerFn:
    """The planner function registered under `name` (baselines are imported on first use)."""
    registry = _registry()
    if name not in registry:
        raise SemcovError(f"planner: unknown planner {name!r}; expected one of {list(registry)}")
    entry = registry[name]
    if isinstance(entry, str):
        module, _, attr = entry.partition(":")
        entry = getattr(importlib.import_module(module), attr)
    return entry


def make_plan(
    grid: SemanticGrid, team: Sequence[Robot], planner: str = "proposed", *, seed: int = 0, **params
) -> Plan:
    """Check the team against the grid, then run the named planner. Runtime is measured here."""
    check_team(grid, team)
    fn = get_planner(planner)
    t0 = time.perf_counter()
    result = fn(grid, team, seed=seed, **params)
    result.runtime_s = time.perf_counter() - t0
    return result
