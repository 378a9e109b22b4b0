"""The value every planner returns."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from semcov.core.errors import SemcovError


class PlannerFailure(SemcovError):
    """A planner could not produce a plan for this instance (e.g. DARP on disconnected free space).

    `reason` is a short machine-readable tag, the message says why in words.
    """

    def __init__(self, planner: str, reason: str, message: str):
        super().__init__(f"{planner}: {message}")
        self.planner = planner
        self.reason = reason


@dataclass
class Plan:
    """A multi-robot coverage plan on an R x C grid for a team of N robots.

    Attributes:
        planner: name of the planner that made it.
        allocation: (N, R, C) bool, robot-cell allocation pairs (the cells each robot is responsible
            for; for walk-based planners, the unique cells of its walk).
        paths: per robot an (L, 2) int array of 4-connected cells (row, col), starting at its start.
        runtime_s: wall-clock planning time in seconds.
        info: planner-specific details (parameters, iterations, unreachable targets, ...).
    """

    planner: str
    allocation: np.ndarray
    paths: list[np.ndarray]
    runtime_s: float = 0.0
    info: dict[str, Any] = field(default_factory=dict)

    def assignment(self) -> np.ndarray:
        """(R, C) int16: index of the first robot allocated each cell, -1 where none is."""
        alloc = self.allocation
        label = np.argmax(alloc, axis=0).astype(np.int16)
        label[~alloc.any(axis=0)] = -1
        return label


def allocation_from_paths(paths: list[np.ndarray], shape: tuple[int, int]) -> np.ndarray:
    """(N, R, C) bool allocation recovered from the unique cells of each robot's walk."""
    alloc = np.zeros((len(paths), *shape), dtype=bool)
    for i, path in enumerate(paths):
        path = np.asarray(path).reshape(-1, 2)
        alloc[i, path[:, 0], path[:, 1]] = True
    return alloc
