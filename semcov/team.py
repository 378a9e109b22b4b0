"""Robots of a heterogeneous team."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from semcov.errors import SemcovError
from semcov.grid import SemanticGrid

PLATFORMS = ("quadruped", "uav", "other")


@dataclass(frozen=True)
class Robot:
    """One robot.

    Attributes:
        name: unique within the team.
        platform: "quadruped", "uav" or "other" (selects the motion model used for grounding).
        start: start cell (row, col).
        capabilities: class ids the robot may occupy, traverse and be assigned.
        motion: the platform's motion limits and model parameters (SI units): a validated
            `semcov.config.motion.QuadrupedMotion` / `UAVMotion` from the world file, or None for
            the platform's defaults (`semcov.config.motion.motion_of`).
    """

    name: str
    platform: str
    start: tuple[int, int]
    capabilities: frozenset[int]
    motion: Any = None


def check_team(grid: SemanticGrid, team: Sequence[Robot]) -> None:
    """Raise SemcovError unless the team is non-empty, names are unique, and every start lies on the
    grid on a cell its own robot may occupy."""
    if not team:
        raise SemcovError("robots: expected at least one robot")
    seen: set[str] = set()
    n_rows, n_cols = grid.shape
    for i, robot in enumerate(team):
        where = f"robots[{i}] ({robot.name})"
        if robot.name in seen:
            raise SemcovError(f"{where}.name: duplicate robot name {robot.name!r}; names must be unique")
        seen.add(robot.name)
        if not robot.capabilities:
            raise SemcovError(f"{where}.capabilities: capability set is empty; expected at least one class id")
        r, c = robot.start
        if not (0 <= r < n_rows and 0 <= c < n_cols):
            raise SemcovError(
                f"{where}.start: cell {[r, c]} is outside the {n_rows}x{n_cols} grid; "
                f"expected 0 <= row < {n_rows} and 0 <= col < {n_cols}"
            )
        cls = int(grid.classes[r, c])
        if cls not in robot.capabilities:
            raise SemcovError(
                f"{where}.start: cell {[r, c]} has class {cls}, which this robot may not occupy; "
                f"expected one of {sorted(robot.capabilities)}"
            )


def admitted_masks(grid: SemanticGrid, team: Sequence[Robot]) -> np.ndarray:
    """(N, R, C) bool: per robot, the cells its capability set admits."""
    return np.stack([grid.admitted(robot.capabilities) for robot in team])
