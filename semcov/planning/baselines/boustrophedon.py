"""Modified boustrophedon baseline: equal column bands, alternating row-wise sweep.

The grid's columns are cut into N contiguous bands of equal width (the first C mod N bands one
column wider), one per robot, without looking at terrain classes or capabilities. Bands go to
robots in the order of their start columns (leftmost start, leftmost band; ties by team order), so
no robot has to cross another's band to reach its own.

Each robot's targets are the known cells of its band, ordered by a boustrophedon sweep: row by
row, alternating direction (left to right, then right to left, ...). Of the four sweeps (starting
at the top or the bottom row, first row left to right or right to left) the robot takes the one
whose first target is nearest its start (Manhattan distance; ties in that order). Consecutive
targets are joined by shortest 4-connected routes on the shared terrain graph (all known cells;
A*), so a route may leave the band to get around unknown cells. A target already passed on the way
is not revisited. A target the shared graph cannot reach from the start is dropped and counted in
`info["unreachable"]`.

Allocation: the band cells the walk covers (its targets that were reached), i.e. the robot's
region as far as the shared graph lets it reach; cells of other bands that a route merely crosses
are not allocated.
"""

from __future__ import annotations

import time
from typing import Sequence

import numpy as np

from semcov.planning.baselines.common import terrain_graph, walk_plan
from semcov.core.grid import SemanticGrid
from semcov.core.gridsearch import astar_path
from semcov.core.plans import Plan
from semcov.core.team import Robot

NAME = "boustrophedon"


def column_bands(n_cols: int, n_robots: int) -> list[tuple[int, int]]:
    """[start, stop) column ranges of `n_robots` contiguous, equal-width bands."""
    edges = np.cumsum([0] + [len(b) for b in np.array_split(np.arange(n_cols), n_robots)])
    return [(int(edges[i]), int(edges[i + 1])) for i in range(n_robots)]


def sweep_order(targets: np.ndarray, start: tuple[int, int]) -> np.ndarray:
    """(K, 2) target cells of the (R, C) bool mask `targets` in the alternating row-wise sweep whose
    first cell is nearest `start` (see the module docstring)."""
    rows = [r for r in range(targets.shape[0]) if targets[r].any()]
    best: tuple[int, list[tuple[int, int]]] | None = None
    for top_first in (True, False):
        for left_first in (True, False):
            order: list[tuple[int, int]] = []
            ordered_rows = rows if top_first else rows[::-1]
            for k, r in enumerate(ordered_rows):
                cols = np.flatnonzero(targets[r])
                forward = left_first if k % 2 == 0 else not left_first
                order.extend((r, int(c)) for c in (cols if forward else cols[::-1]))
            if not order:
                return np.empty((0, 2), dtype=np.int64)
            d = abs(order[0][0] - start[0]) + abs(order[0][1] - start[1])
            if best is None or d < best[0]:
                best = (d, order)
    assert best is not None  # rows is not empty here (an empty order returned above)
    return np.array(best[1], dtype=np.int64)


def plan_boustrophedon(grid: SemanticGrid, team: Sequence[Robot], *, seed: int = 0) -> Plan:
    """Capability-blind column-band sweep (module docstring). `seed` is unused (deterministic)."""
    del seed
    t0 = time.perf_counter()
    graph = terrain_graph(grid)
    n_rows, n_cols = grid.shape
    bands = column_bands(n_cols, len(team))
    order = sorted(range(len(team)), key=lambda i: (team[i].start[1], i))
    band_of = {robot: bands[k] for k, robot in enumerate(order)}
    paths, allocation, unreachable = [], np.zeros((len(team), n_rows, n_cols), dtype=bool), []
    for i, robot in enumerate(team):
        lo, hi = band_of[i]
        targets = np.zeros_like(graph)
        targets[:, lo:hi] = graph[:, lo:hi]
        visited = np.zeros_like(graph)
        cur = (int(robot.start[0]), int(robot.start[1]))
        visited[cur] = True
        walk = [np.array([cur[0] * n_cols + cur[1]])]
        missed = 0
        for r, c in sweep_order(targets, cur):
            if visited[r, c]:
                continue
            seg = astar_path(graph, cur[0], cur[1], int(r), int(c))
            if len(seg) == 0:
                missed += 1
                continue
            walk.append(seg[1:])
            visited.ravel()[seg] = True
            cur = (int(r), int(c))
        flat = np.concatenate(walk)
        paths.append(np.stack([flat // n_cols, flat % n_cols], axis=1))
        allocation[i] = targets & visited
        unreachable.append(missed)
    info = {"bands": [list(band_of[i]) for i in range(len(team))], "unreachable": unreachable, "seconds": time.perf_counter() - t0}
    return walk_plan(NAME, paths, grid.shape, info, allocation)
