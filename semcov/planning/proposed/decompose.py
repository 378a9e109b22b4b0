"""Capability-constrained geodesic Voronoi decomposition.

Each robot's BFS wavefront expands from its start only into cells its capability set admits, giving
a grid-step distance map. Each cell that at least one robot reaches goes to the robot with the
smallest distance; a tie goes to the robot listed first. Cells no robot reaches stay unassigned.
Unknown cells are never traversed.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from semcov.core.grid import SemanticGrid
from semcov.core.gridsearch import bfs_distance
from semcov.core.team import Robot, admitted_masks


def distance_maps(grid: SemanticGrid, team: Sequence[Robot], admitted: np.ndarray | None = None) -> np.ndarray:
    """(N, R, C) int32 grid-step distances from each robot's start, -1 where unreachable.

    `admitted` optionally overrides the (N, R, C) cells each robot may occupy (default: its
    capability set on the grid), e.g. after motion grounding marks cells dynamically unreachable.
    """
    if admitted is None:
        admitted = admitted_masks(grid, team)
    return np.stack([bfs_distance(admitted[i], *robot.start) for i, robot in enumerate(team)])


def assign_cells(distances: np.ndarray) -> np.ndarray:
    """(R, C) int16 owner per cell from (N, R, C) distances (-1 unreachable): argmin over robots,
    ties to the lowest robot index, -1 where no robot reaches the cell."""
    big = np.iinfo(np.int32).max
    d = np.where(distances < 0, big, distances)
    owner = np.argmin(d, axis=0).astype(np.int16)
    owner[(distances < 0).all(axis=0)] = -1
    return owner


def geodesic_voronoi(grid: SemanticGrid, team: Sequence[Robot], admitted: np.ndarray | None = None) -> np.ndarray:
    """(R, C) int16 robot index owning each cell, -1 for unassigned. See the module docstring."""
    return assign_cells(distance_maps(grid, team, admitted))
