"""Seeded benchmark configurations for Table II: a 20 x 20 scene plus a ground robot and a UAV.

Configuration k of a sweep with seed s is fully determined by (s, k): a generator seeded with
[s, k] draws the scene seed and then each robot's start, uniformly among the cells its own
capability set admits. The scene uses `BENCH_SCENE`, a preset of the scene generator (the
generator's defaults are left alone): compared with them it has more flood water, tree groves,
occlusions (unknown cells) and pools, which brings the share of cells outside each profile close to
the paper's regime (capability-blind planners then allocate about a fifth of their cells
infeasibly) and makes the known cells split into several components in a few per cent of the
scenes, the case on which DARP refuses to plan.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from semcov.core.grid import SemanticGrid
from semcov.maps.scenes import SceneParams, generate_grid
from semcov.core.taxonomy import DEFAULT_PROFILES
from semcov.core.team import Robot

GRID_SIZE = 20
BENCH_SCENE = SceneParams(
    building_fill=0.85,
    tree_clusters_per_100_cells=5.0,
    pools_per_100_cells=1.5,
    flood_share=0.15,
    unknown_share=0.08,
)


@dataclass(frozen=True)
class Config:
    """One benchmark instance: its index in the sweep, the sweep seed and the drawn scene seed."""

    index: int
    sweep_seed: int
    scene_seed: int
    grid: SemanticGrid
    team: tuple[Robot, ...]


class NoStartCell(Exception):
    """The scene has no cell that a robot's capability set admits (the configuration is skipped)."""


def make_config(index: int, sweep_seed: int = 0, scene: SceneParams = BENCH_SCENE, size: int = GRID_SIZE) -> Config:
    """Configuration `index` of the sweep seeded `sweep_seed` (see the module docstring).

    Raises:
        NoStartCell: if a profile admits no cell of the scene.
    """
    rng = np.random.default_rng([int(sweep_seed), int(index)])
    scene_seed = int(rng.integers(2**31 - 1))
    grid, _ = generate_grid(size, size, seed=scene_seed, params=scene)
    team = []
    for name, platform in (("ground", "quadruped"), ("uav", "uav")):
        caps = DEFAULT_PROFILES[name]
        cells = np.argwhere(grid.admitted(caps))
        if len(cells) == 0:
            raise NoStartCell(f"no cell admitted by profile {name!r}")
        r, c = cells[rng.integers(len(cells))]
        team.append(Robot(name, platform, (int(r), int(c)), caps))
    return Config(index, int(sweep_seed), scene_seed, grid, tuple(team))
