"""Coverage ordering of a robot's region: nearest uncovered target, capability-constrained A*,
implicit stitching (see `semcov.core.gridsearch.greedy_coverage` for the exact tie-breaks)."""

from __future__ import annotations

import numpy as np

from semcov.core.gridsearch import greedy_coverage


def coverage_path(allowed: np.ndarray, region: np.ndarray, start: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """Order the cells of `region` into one 4-connected walk from `start` through `allowed` cells.

    Runs in time close to linear in the number of grid cells: a few seconds for a whole 2000x2000
    grid on the 2-core development machine (BENCHMARKS.md, "Coverage ordering at scale").

    Args:
        allowed: (R, C) bool cells the robot may occupy.
        region: (R, C) bool cells to cover (cells outside `allowed` are ignored).
        start: (row, col) start cell; must be allowed.
    Returns:
        (path, unreachable): (L, 2) int cells (row, col) starting at `start`, and (K, 2) targets of
        `region` that A* could not reach from the walk (empty for a region from `geodesic_voronoi`).
    """
    allowed = np.ascontiguousarray(allowed, dtype=bool)
    region = np.ascontiguousarray(region & allowed, dtype=bool)
    flat, missed = greedy_coverage(allowed, region, int(start[0]), int(start[1]))
    n_cols = allowed.shape[1]
    return flat_to_cells(flat, n_cols), flat_to_cells(missed, n_cols)


def flat_to_cells(flat: np.ndarray, n_cols: int) -> np.ndarray:
    """(K, 2) int64 (row, col) cells from row-major flat indices on a grid with `n_cols` columns."""
    flat = np.asarray(flat, dtype=np.int64)
    return np.stack([flat // n_cols, flat % n_cols], axis=1)
