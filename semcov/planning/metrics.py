"""Plan quality metrics on a semantic grid.

Definitions (all percentages in 0..100):
- coverage: known cells allocated to at least one robot whose capability set admits the cell, over
  all known cells (unknown cells are outside the denominator).
- infeasible allocation: robot-cell allocation pairs whose cell class is outside that robot's set,
  over all allocation pairs.
- path length: moves (cells - 1) of a robot's walk; makespan: the longest path length.
- revisits: steps of a walk that land on a cell the same robot has already visited.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Sequence

import numpy as np

from semcov.core.grid import SemanticGrid
from semcov.core.plans import Plan
from semcov.core.team import Robot, admitted_masks


@dataclass(frozen=True)
class Metrics:
    """Summary figures of one plan (see the module docstring for definitions)."""

    coverage_pct: float
    infeasible_allocation_pct: float
    known_cells: int
    assigned_cells: int
    unassigned_cells: int
    allocation_pairs: int
    infeasible_pairs: int
    path_lengths: tuple[int, ...]
    makespan: int
    revisits: tuple[int, ...]
    runtime_s: float

    def as_dict(self) -> dict:
        """JSON-ready dict."""
        return asdict(self)


def evaluate(grid: SemanticGrid, team: Sequence[Robot], plan: Plan) -> Metrics:
    """Compute `Metrics` for `plan` of `team` on `grid`."""
    known = grid.known
    alloc = plan.allocation & known[None]
    admitted = admitted_masks(grid, team)
    feasible = alloc & admitted
    n_known = int(known.sum())
    covered = int(feasible.any(axis=0).sum())
    assigned = int(alloc.any(axis=0).sum())
    pairs = int(alloc.sum())
    infeasible = pairs - int(feasible.sum())
    lengths = tuple(max(len(p) - 1, 0) for p in plan.paths)
    revisits = tuple(_revisits(p, grid.shape[1]) for p in plan.paths)
    return Metrics(
        coverage_pct=100.0 * covered / n_known if n_known else 0.0,
        infeasible_allocation_pct=100.0 * infeasible / pairs if pairs else 0.0,
        known_cells=n_known,
        assigned_cells=assigned,
        unassigned_cells=n_known - assigned,
        allocation_pairs=pairs,
        infeasible_pairs=infeasible,
        path_lengths=lengths,
        makespan=max(lengths, default=0),
        revisits=revisits,
        runtime_s=float(plan.runtime_s),
    )


def _revisits(path: np.ndarray, n_cols: int) -> int:
    path = np.asarray(path).reshape(-1, 2)
    flat = path[:, 0] * n_cols + path[:, 1]
    return int(len(flat) - len(np.unique(flat)))
