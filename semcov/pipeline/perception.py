"""The adapter between a `World` and the perception stage (`semcov.perception`).

The stage takes plain values (an `ImageMapSpec`, grids, (name, capability set) pairs) and never a
`World` or the schema; this module is the one place that reads those off a world document or a
loaded world.
"""

from __future__ import annotations

import numpy as np

from semcov.config.maps import ImageSource
from semcov.config.world import World
from semcov.core.grid import SemanticGrid
from semcov.core.plans import Plan
from semcov.core.team import Robot, admitted_masks
from semcov.core.perception_report import PlanTruthFigures
from semcov.perception.source import ImageMapSpec, truth_plan_figures


def image_map_spec(source: ImageSource) -> ImageMapSpec:
    """The plain values of a world's validated `map.image` section (`semcov.config.maps.ImageSource`)."""
    return ImageMapSpec(path=source.path, rows=source.rows, cols=source.cols, segmenter=source.segmenter,
                        weights=source.weights, mask=source.mask, truth=source.truth, device=source.device,
                        gsd_m=source.gsd_m, min_confidence=source.min_confidence, views=source.views,
                        class_map=dict(source.class_map) if source.class_map is not None else None)


def plan_truth_figures(world: World, plan: Plan, truth_grid: SemanticGrid | None = None) -> PlanTruthFigures | None:
    """`semcov.perception.source.truth_plan_figures` of a world's plan: against `truth_grid`
    (default the world's map.image truth grid, `world.perception.truth_grid`), for the world's team.
    None when the world has no truth grid."""
    if truth_grid is None and world.perception is not None:
        truth_grid = world.perception.truth_grid
    truth = truth_grid
    return truth_plan_figures(plan, truth, [(r.name, r.capabilities) for r in world.team])


POSTERIOR_ROUNDING = 1e-6
"""Slack of the threshold comparison: the grid keeps its posterior in float32 (about 7 digits), so a
mass written as 0.7 reads 0.69999999; a mass this close to the threshold counts as reaching it."""


def posterior_admitted(grid: SemanticGrid, team: list[Robot], threshold: float) -> np.ndarray | None:
    """(N, R, C) bool: per robot, the cells its capability set admits by class whose posterior mass
    on that set (`grid.posterior` summed over the set's classes, 0..1) is at least `threshold`
    (within `POSTERIOR_ROUNDING`);
    each robot's start cell stays admitted to it (it stands there). None when the grid has no
    posterior or `threshold` is 0 (the class masks alone)."""
    if grid.posterior is None or threshold <= 0:
        return None
    post = np.asarray(grid.posterior, dtype=np.float64)
    k = post.shape[2]
    out = admitted_masks(grid, team)
    for i, robot in enumerate(team):
        ids = sorted(c for c in robot.capabilities if 0 <= c < k)
        out[i] &= post[:, :, ids].sum(axis=2) >= threshold - POSTERIOR_ROUNDING
        r, c = robot.start
        if 0 <= r < grid.shape[0] and 0 <= c < grid.shape[1] and grid.admitted(robot.capabilities)[r, c]:
            out[i, r, c] = True
    return out


def planning_admitted(world: World) -> np.ndarray | None:
    """The cells each robot of the world may be planned (`posterior_admitted` of the world's grid,
    team and `safety.planning_threshold`), or None where the class masks alone decide (no
    posterior, threshold 0, or `safety.enabled: false`)."""
    if not world.safety.enabled:
        return None
    return posterior_admitted(world.grid, list(world.team), world.safety.planning_threshold)


def with_planning_admitted(world: World, planner: str, params: dict) -> dict:
    """`params` for `planner` on the world, with `admitted=` the world's `planning_admitted`
    masks where the planner takes them, the caller gave none, and the threshold holds cells back."""
    from semcov.planning.registry import get_planner

    if "admitted" in params or not get_planner(planner).capability_aware:
        return params
    held = planning_admitted(world)
    return params if held is None else {**params, "admitted": held}


def confine_admitted(world: World, admitted: np.ndarray) -> np.ndarray:
    """(N, R, C) `admitted` (e.g. the cells motion grounding lets each robot reach) less the cells
    the world's planning threshold holds back (`planning_admitted`)."""
    held = planning_admitted(world)
    return admitted if held is None else admitted & held
