"""The adapter between a `World` and the perception stage (`semcov.perception`).

The stage takes plain values (an `ImageMapSpec`, grids, (name, capability set) pairs) and never a
`World` or the schema; this module is the one place that reads those off a world document or a
loaded world.
"""

from __future__ import annotations

from semcov.config.maps import ImageSource
from semcov.config.world import World
from semcov.core.plans import Plan
from semcov.perception.source import ImageMapSpec, truth_plan_figures


def image_map_spec(source: ImageSource) -> ImageMapSpec:
    """The plain values of a world's validated `map.image` section (`semcov.config.maps.ImageSource`)."""
    return ImageMapSpec(path=source.path, rows=source.rows, cols=source.cols, segmenter=source.segmenter,
                        weights=source.weights, mask=source.mask, truth=source.truth, device=source.device,
                        gsd_m=source.gsd_m, min_confidence=source.min_confidence, views=source.views,
                        class_map=dict(source.class_map) if source.class_map is not None else None)


def plan_truth_figures(world: World, plan: Plan, truth_grid=None) -> dict:
    """`semcov.perception.source.truth_plan_figures` of a world's plan: against `truth_grid`
    (default the world's map.image truth grid, `world.perception.truth_grid`), for the world's team.
    {} when the world has no truth grid."""
    truth = truth_grid if truth_grid is not None else getattr(world.perception, "truth_grid", None)
    return truth_plan_figures(plan, truth, [(r.name, r.capabilities) for r in world.team])
