"""Helpers shared by the capability-blind baselines.

Every baseline plans on one shared terrain graph: all known cells of the grid, 4-connected, with
the robots' start cells as roots. Capability sets are ignored while planning; the metrics score
the plans against them afterwards (`semcov.planning.metrics.evaluate`).
"""

from __future__ import annotations

from typing import Callable, Sequence

import numpy as np
from scipy import ndimage

from semcov.core.grid import SemanticGrid
from semcov.core.plans import Plan, PlannerFailure, allocation_from_paths
from semcov.core.team import Robot

_CROSS = np.array([[0, 1, 0], [1, 1, 1], [0, 1, 0]], dtype=bool)


def terrain_graph(grid: SemanticGrid) -> np.ndarray:
    """(R, C) bool vertices of the shared terrain graph: every known cell (4-connected)."""
    return np.ascontiguousarray(grid.known)


def roots(team: Sequence[Robot]) -> np.ndarray:
    """(N, 2) int64 start cells (row, col) of the team, in team order."""
    return np.array([robot.start for robot in team], dtype=np.int64).reshape(-1, 2)


def require_distinct_roots(planner: str, team: Sequence[Robot]) -> None:
    """PlannerFailure('incompatible_roots') when two robots start on the same cell: the tree-based
    planners need one root vertex per robot."""
    seen: dict[tuple[int, int], str] = {}
    for robot in team:
        start = (int(robot.start[0]), int(robot.start[1]))
        if start in seen:
            raise PlannerFailure(
                planner,
                "incompatible_roots",
                f"robots {seen[start]!r} and {robot.name!r} both start at cell {list(start)}; "
                "the planner needs a distinct root cell per robot",
            )
        seen[start] = robot.name


def label_components(mask: np.ndarray) -> tuple[np.ndarray, int]:
    """4-connected components of `mask`: ((R, C) int32 labels, 0 outside, count)."""
    labels, count = ndimage.label(mask, structure=_CROSS)
    return labels.astype(np.int32), int(count)


def rooted_part(graph: np.ndarray, team: Sequence[Robot]) -> np.ndarray:
    """(R, C) bool cells of `graph` in a component that holds at least one robot's start."""
    labels, _ = label_components(graph)
    ids = {int(labels[r, c]) for r, c in roots(team)} - {0}
    return np.isin(labels, sorted(ids)) if ids else np.zeros_like(graph)


def walk_plan(name: str, paths: list[np.ndarray], shape: tuple[int, int], info: dict, allocation: np.ndarray | None = None) -> Plan:
    """A Plan whose allocation is the unique cells of each walk unless `allocation` is given."""
    paths = [np.asarray(p, dtype=np.int64).reshape(-1, 2) for p in paths]
    if allocation is None:
        allocation = allocation_from_paths(paths, shape)
    return Plan(name, allocation, paths, 0.0, info)


def post_order(root: int, children_of: Callable[[int], Sequence[int]]) -> list[int]:
    """The vertices of the tree below `root` in post-order (children in the order `children_of`
    lists them, each before its parent), without recursion.

    Example: with children = {0: [1, 2], 1: [3]}, post_order(0, lambda v: children.get(v, []))
    is [3, 1, 2, 0]."""
    post: list[int] = []
    stack = [(root, False)]
    while stack:
        v, done = stack.pop()
        if done:
            post.append(v)
            continue
        stack.append((v, True))
        for ch in reversed(children_of(v)):
            stack.append((ch, False))
    return post


def match_roots(near: list[list[int]], n_roots: int) -> list[int] | None:
    """Bipartite matching of subtrees to roots by augmenting paths (Kuhn): `near[j]` lists the
    roots subtree j may go to. Returns per root the subtree matched to it (-1 for none), or None
    when some subtree cannot be matched. Deterministic: roots are tried in the order of `near[j]`."""
    match_root = [-1] * n_roots

    def augment(j: int, seen: set[int]) -> bool:
        for i in near[j]:
            if i not in seen:
                seen.add(i)
                if match_root[i] < 0 or augment(match_root[i], seen):
                    match_root[i] = j
                    return True
        return False

    for j in range(len(near)):
        if not augment(j, set()):
            return None
    return match_root
