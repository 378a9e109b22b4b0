"""Breadth-first search over cells whose 4-neighbour steps a callback admits (`bfs_cells`), in `neighbours` order.
"""

from __future__ import annotations

from collections import deque
from typing import Callable

import numpy as np


def neighbours(cell: tuple[int, int], shape: tuple[int, int]) -> list[tuple[int, int]]:
    """The 4-neighbours of `cell` (row, col) on a grid of `shape`, in the order east, south, west, north."""
    r, c = cell
    return [(r + dr, c + dc) for dr, dc in ((0, 1), (1, 0), (0, -1), (-1, 0)) if 0 <= r + dr < shape[0] and 0 <= c + dc < shape[1]]


def bfs_cells(ok_cells: np.ndarray, edge_ok: Callable[[tuple, tuple], bool], start: tuple[int, int], goal: tuple[int, int] | None = None):
    """Breadth-first search over `ok_cells` (R, C) through 4-neighbour steps with edge_ok(u, v):
    the reached (R, C) mask, or with `goal` the shortest cell path start..goal (None if there is
    none). Neighbours are expanded east, south, west, north."""
    seen = np.zeros(ok_cells.shape, dtype=bool)
    prev: dict = {}
    if not ok_cells[start]:
        return seen if goal is None else None
    seen[start] = True
    q = deque([start])
    while q:
        u = q.popleft()
        if goal is not None and u == goal:
            path = [u]
            while path[-1] != start:
                path.append(prev[path[-1]])
            return path[::-1]
        for v in neighbours(u, ok_cells.shape):
            if ok_cells[v] and not seen[v] and edge_ok(u, v):
                seen[v] = True
                prev[v] = u
                q.append(v)
    return seen if goal is None else None
