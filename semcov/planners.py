"""Planner interface and registry: every planner maps (grid, team) to a Plan with one signature.

    planner(grid: SemanticGrid, team: Sequence[Robot], *, seed: int = 0, **params) -> Plan

`PLANNERS` holds one `RegisteredPlanner` per `--planner` name: the proposed capability-aware
planner (here), the `balanced` planner (`semcov.planners_balanced`; mission time in seconds), its
`balanced_steps` variant (makespan in moves) and the capability-blind baselines (`semcov.baselines`), each behind the `Planner` protocol.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Protocol, Sequence

import numpy as np

from semcov.baselines.boustrophedon import plan_boustrophedon
from semcov.baselines.darp import plan_darp
from semcov.baselines.lsmcpp import plan_lsmcpp
from semcov.baselines.mfc import plan_mfc
from semcov.coverage import coverage_path
from semcov.decompose import geodesic_voronoi
from semcov.errors import SemcovError
from semcov.grid import SemanticGrid
from semcov.plans import Plan
from semcov.planners_balanced import plan_balanced, plan_balanced_steps
from semcov.team import Robot, admitted_masks, check_team



class Planner(Protocol):
    """A coverage planner. `seed` seeds any randomness; a planner's own options (the world's
    `planner.params`) are further keyword arguments with defaults. Planners that take grounding
    feedback also accept `admitted=`: an (N, R, C) bool override of the cells each robot may occupy."""

    def __call__(self, grid: SemanticGrid, team: Sequence[Robot], *, seed: int = 0) -> Plan: ...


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


@dataclass(frozen=True)
class RegisteredPlanner:
    """One entry of `PLANNERS`.

    Attributes:
        name: the `--planner` name, also `Plan.planner` of its plans.
        plan: the planner.
        capability_aware: whether it honours each robot's capability set (the baselines do not).
        takes_admitted: whether it accepts `admitted=` (motion grounding re-decomposes with it).
    """

    name: str
    plan: Planner
    capability_aware: bool
    takes_admitted: bool


PLANNERS: dict[str, RegisteredPlanner] = {
    p.name: p
    for p in (
        RegisteredPlanner("proposed", plan_capability_aware, capability_aware=True, takes_admitted=True),
        RegisteredPlanner("balanced", plan_balanced, capability_aware=True, takes_admitted=True),
        RegisteredPlanner("balanced_steps", plan_balanced_steps, capability_aware=True, takes_admitted=True),
        RegisteredPlanner("darp", plan_darp, capability_aware=False, takes_admitted=False),
        RegisteredPlanner("boustrophedon", plan_boustrophedon, capability_aware=False, takes_admitted=False),
        RegisteredPlanner("mfc", plan_mfc, capability_aware=False, takes_admitted=False),
        RegisteredPlanner("lsmcpp", plan_lsmcpp, capability_aware=False, takes_admitted=False),
    )
}


def planner_names() -> list[str]:
    """Names accepted by `make_plan` and `--planner`."""
    return list(PLANNERS)


def get_planner(name: str) -> RegisteredPlanner:
    """The planner registered under `name`; SemcovError naming the choices otherwise."""
    if name not in PLANNERS:
        raise SemcovError(f"planner: unknown planner {name!r}; expected one of {list(PLANNERS)}")
    return PLANNERS[name]


def make_plan(
    grid: SemanticGrid, team: Sequence[Robot], planner: str = "proposed", *, seed: int = 0, **params
) -> Plan:
    """Check the team against the grid, then run the named planner. Runtime is measured here."""
    check_team(grid, team)
    entry = get_planner(planner)
    t0 = time.perf_counter()
    result = entry.plan(grid, team, seed=seed, **params)
    result.runtime_s = time.perf_counter() - t0
    return result
