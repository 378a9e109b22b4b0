"""Seeded partitions of the balanced planner: regions grown around seed cells spread over the team's reach, not around the starts.

The start-based partition (`semcov.planning.balanced.search`, steps 2-4) hands a shared cell to the
reaching robot nearest to it from its start. With starts close together (a team deployed from one
staging area) the distance differences between robots are at most the size of the area, so the
offsets can only cut the map into a few coarse sectors, and boundary editing cannot help: the cells
on the border of a short robot's region lie near the starts, where the long robot passes anyway,
so handing them over shortens nothing. A seeded partition instead grows each robot's region around
a seed cell of its own reach, so a region may lie beyond cells other robots own: the robot travels
through them (through its own admitted cells; travel is free to cross, coverage is what is
assigned) and covers only its region. The guarantees stay: a shared cell only ever goes to a robot
that reaches it from its start (a seed lies in the robot's reach, so a cell reached from the seed
through its admitted cells is reached from its start), fixed cells (reached by one robot only, and
the start cells) stay with their robot.

Seeds (`centroidal_seeds`): farthest-first over the team's reach (the first robot's seed the cell
of its reach farthest from its start, each next robot's the cell of its reach farthest from the
seeds chosen before; the planner tries robots 0, 1, 2 first in turn, `SEED_RESTARTS`), grid steps through each seed robot's admitted cells; ties to the first cell in
row-major order), then Lloyd iterations: partition by least grid-step distance from the seeds
(ties to the robot listed first; fixed cells fixed), move each seed to the cell of its region
nearest (Euclidean, in cells) to the region's centroid, until no seed moves or `LLOYD_ITERATIONS`.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from semcov.core.gridsearch import bfs_distance

LLOYD_ITERATIONS = 10
SEED_RESTARTS = 3  # seeded partitions tried per plan: farthest-first from robots 0, 1, 2 in turn


def seed_distances(admitted: np.ndarray, seeds: Sequence[tuple[int, int]]) -> np.ndarray:
    """(N, R, C) int32 grid steps from robot i's seed through its admitted cells (-1 unreached)."""
    return np.stack([bfs_distance(np.ascontiguousarray(admitted[i], dtype=bool), int(s[0]), int(s[1]))
                     for i, s in enumerate(seeds)])


def _nearest_owner(dist: np.ndarray, reach: np.ndarray, fixed_owner: np.ndarray) -> np.ndarray:
    """(R, C) int16 owner: fixed cells keep theirs, the other reached cells go to the reaching robot
    with the least dist (ties: the lowest index), -1 where no robot reaches."""
    key = np.where(reach & (dist >= 0), dist.astype(float), np.inf)
    owner = np.argmin(key, axis=0).astype(np.int16)
    owner[~np.isfinite(key.min(axis=0))] = -1
    return np.where(fixed_owner >= 0, fixed_owner, owner).astype(np.int16)


def _farthest_first(admitted: np.ndarray, reach: np.ndarray, starts: Sequence[tuple[int, int]], first: int = 0) -> list[tuple[int, int]]:
    """Initial seeds, robots taken in the order first, first + 1, ... (cyclically): the first one's
    the cell of its reach farthest from its start, each next robot's the cell of its reach
    farthest (least grid-step distance over the seeds chosen so far) from them; a robot whose
    reach is only its start keeps it. Returned in team order."""
    chosen: dict[int, tuple[int, int]] = {}
    near = None  # (R, C) least grid steps from the chosen seeds (inf where none reaches)
    for i in [(first + j) % len(starts) for j in range(len(starts))]:
        start = starts[i]
        if near is None:
            d = bfs_distance(np.ascontiguousarray(admitted[i], dtype=bool), int(start[0]), int(start[1])).astype(float)
            score = np.where(reach[i], d, -np.inf)
        else:
            score = np.where(reach[i], near, -np.inf)
        if not np.isfinite(score).any() or not reach[i].any():
            seed = (int(start[0]), int(start[1]))
        else:
            seed = divmod(int(np.argmax(score)), reach.shape[2])  # (cells no seed reaches are inf: farthest)
        chosen[i] = (int(seed[0]), int(seed[1]))
        d = bfs_distance(np.ascontiguousarray(admitted[i], dtype=bool), *chosen[i]).astype(float)
        d[d < 0] = np.inf
        near = d if near is None else np.minimum(near, d)
    return [chosen[i] for i in range(len(starts))]


def centroidal_seeds(admitted: np.ndarray, reach: np.ndarray, fixed_owner: np.ndarray,
                     starts: Sequence[tuple[int, int]], first: int = 0) -> tuple[list[tuple[int, int]], np.ndarray]:
    """(seed cell per robot, (N, R, C) int32 grid steps from the seeds) by farthest-first seeding
    and Lloyd iterations (module docstring). Every seed lies in its robot's reach.

    Args:
        admitted: (N, R, C) bool cells each robot may occupy.
        reach: (N, R, C) bool cells each robot reaches from its start through them.
        fixed_owner: (R, C) int16 the robot a cell is fixed to, -1 for shared and unreached cells.
        starts: each robot's start (row, col).
        first: the robot whose seed farthest-first seeding places first.
    """
    seeds = _farthest_first(admitted, reach, starts, first)
    dist = seed_distances(admitted, seeds)
    rows, cols = np.indices(fixed_owner.shape)
    for _ in range(LLOYD_ITERATIONS):
        owner = _nearest_owner(dist, reach, fixed_owner)
        moved = []
        for i, seed in enumerate(seeds):
            region = owner == i
            if not region.any():
                moved.append(seed)
                continue
            cr, cc = rows[region].mean(), cols[region].mean()
            cells = np.argwhere(region)
            best = cells[int(np.argmin((cells[:, 0] - cr) ** 2 + (cells[:, 1] - cc) ** 2))]
            moved.append((int(best[0]), int(best[1])))
        if moved == seeds:
            break
        seeds = moved
        dist = seed_distances(admitted, seeds)
    return seeds, dist
