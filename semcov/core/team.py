"""Robots of a heterogeneous team."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping, Protocol, Sequence, runtime_checkable

import numpy as np

from semcov.core.errors import SemcovError
from semcov.core.grid import SemanticGrid

PLATFORMS = ("quadruped", "uav", "other")


@runtime_checkable
class MotionLimits(Protocol):
    """What `Robot.motion` holds once validated: a platform's motion limits (SI units) that can
    name themselves for cache keys (`semcov.config.motion.QuadrupedMotion` / `UAVMotion`)."""

    def signature(self) -> str:
        """A short stable hash of every limit."""
        ...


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
            the platform's defaults (`semcov.config.motion.motion_of`); a robot built in code may
            carry a raw mapping of limits, validated by `motion_of`.
    """

    name: str
    platform: str
    start: tuple[int, int]
    capabilities: frozenset[int]
    motion: MotionLimits | Mapping[str, Any] | None = None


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


def capability_lut(team: Sequence[Robot], num_classes: int) -> np.ndarray:
    """(N, K + 1) bool: lut[i, cls + 1] is True where robot i admits class cls (index 0 = unknown,
    never admitted), for classes 0..K-1: `lut[:, classes + 1]` gives `admitted_masks` on a map
    whose classes change (the closed loop's view of a team)."""
    lut = np.zeros((len(team), num_classes + 1), dtype=bool)
    for i, robot in enumerate(team):
        for c in robot.capabilities:
            if 0 <= c < num_classes:
                lut[i, c + 1] = True
    return lut


@dataclass(frozen=True)
class ResolvedStart:
    """One start cell `resolve_start_cells` set: `cell` (row, col), `segmented_class` the grid's
    class there before (-1 unknown), `class_id` the class it took, `robots` the names of the robots
    starting on it, `pixels` the labelled pixels of that class in the cell and `labelled_pixels`
    the labelled pixels of any class there."""

    cell: tuple[int, int]
    segmented_class: int
    class_id: int
    robots: tuple[str, ...]
    pixels: int
    labelled_pixels: int

    def to_json(self) -> dict[str, Any]:
        """The plain-JSON record {"cell": [r, c], "segmented_class", "class", "robots": [names],
        "pixels", "labelled_pixels"}."""
        return {"cell": list(self.cell), "segmented_class": self.segmented_class, "class": self.class_id,
                "robots": list(self.robots), "pixels": self.pixels, "labelled_pixels": self.labelled_pixels}


def resolve_start_cells(grid: SemanticGrid, starts: Sequence[tuple[str, tuple[int, int], frozenset[int]]]
                        ) -> tuple[SemanticGrid, tuple[ResolvedStart, ...]]:
    """A robot stands on its start cell, so the cell holds a class the robot may occupy: the robot's
    position observes its own cell. Where a grid aggregated from labelled pixels (`pixel_counts`,
    e.g. a segmented image) left a start cell unknown, or gave it a class some robot starting there
    may not occupy, the cell takes the class with the most labelled pixels there among those every
    robot starting on it may occupy (ties: the smallest id). A cell without such a pixel is left as
    it is (`check_team` then refuses the start); start cells every robot on them may occupy are
    never changed, nor is any other cell.

    Args:
        grid: the aggregated grid.
        starts: (robot name, start cell (row, col), capability set) per robot; cells outside
            the grid are left to `check_team`.

    Returns:
        (grid, resolved): the grid with those cells set, and per resolved cell (in row-major
        order) a `ResolvedStart`.
    """
    counts = grid.pixel_counts
    if counts is None:
        return grid, ()
    rows, cols = grid.shape
    on: dict[tuple[int, int], list[tuple[str, frozenset[int]]]] = {}
    for name, (r, c), caps in starts:
        if 0 <= r < rows and 0 <= c < cols:
            on.setdefault((r, c), []).append((name, caps))
    classes, resolved = grid.classes.copy(), list[ResolvedStart]()
    for (r, c), robots in sorted(on.items()):
        may = frozenset.intersection(*(caps for _, caps in robots))
        if classes[r, c] >= 0 and int(classes[r, c]) in may:
            continue
        allowed = sorted(k for k in may if 0 <= k < counts.shape[2])
        if not allowed:
            continue
        k = max(allowed, key=lambda k: (int(counts[r, c, k]), -k))
        if counts[r, c, k] == 0:
            continue
        resolved.append(ResolvedStart(cell=(r, c), segmented_class=int(classes[r, c]), class_id=int(k),
                                      robots=tuple(name for name, _ in robots), pixels=int(counts[r, c, k]),
                                      labelled_pixels=int(counts[r, c].sum())))
        classes[r, c] = k
    if not resolved:
        return grid, ()
    return SemanticGrid(classes, cell_size_m=grid.cell_size_m, pixel_counts=counts), tuple(resolved)

