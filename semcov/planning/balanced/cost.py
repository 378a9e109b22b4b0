"""The balanced planner's cost model: seconds per move and per turn of each robot, walk and mission times.

A move between 4-adjacent cells takes cell_size_m / v (v the robot's nominal speed from its motion
limits); a change of heading adds a turn cost (quadruped: in-place yaw; UAV: stop and accelerate
again); the mission time is the longest robot's time. `objective="steps"` costs every move 1 and
turns nothing. The whole model is described in `semcov.planning.balanced`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from semcov.core.grid import DEFAULT_CELL_SIZE_M, SemanticGrid
from semcov.core.gridsearch import bfs_distance
from semcov.core.plans import Plan
from semcov.core.team import Robot


GRAVITY_MPS2 = 9.81
OBJECTIVES = ("time", "steps")  # plan_balanced's objective: mission time (s), or makespan (moves)
OTHER_SPEED_MPS = 1.0


@dataclass(frozen=True)
class StepCost:
    """Time a robot spends per walk step (seconds): a move to a 4-adjacent cell, and the extra time
    of a 90 degree heading change and of a reversal between two consecutive moves."""

    move_s: float
    turn90_s: float = 0.0
    turn180_s: float = 0.0


def step_cost(robot: Robot, cell_size_m: float = DEFAULT_CELL_SIZE_M) -> StepCost:
    """The cost model of the module docstring for one robot on cells of `cell_size_m` metres."""
    from semcov.config.motion import QuadrupedMotion, UAVMotion, motion_of

    lim = motion_of(robot)
    if isinstance(lim, QuadrupedMotion):
        yaw = float(lim.max_yaw_rate_rps)
        return StepCost(cell_size_m / float(lim.max_speed_mps), 0.5 * math.pi / yaw, math.pi / yaw)
    if isinstance(lim, UAVMotion):
        v = float(lim.cruise_speed_mps)
        stop_go = v / (GRAVITY_MPS2 * math.tan(math.radians(float(lim.max_tilt_deg))))
        return StepCost(cell_size_m / v, stop_go, stop_go)
    return StepCost(cell_size_m / OTHER_SPEED_MPS)


def team_step_costs(grid: SemanticGrid, team: Sequence[Robot]) -> list[StepCost]:
    """`step_cost` of every robot on `grid`'s cell size."""
    return [step_cost(r, float(grid.cell_size_m)) for r in team]


def walk_counts(path: np.ndarray) -> tuple[int, int, int]:
    """(moves, 90 degree turns, reversals) of a 4-connected walk given as (L, 2) cells."""
    path = np.asarray(path, dtype=np.int64).reshape(-1, 2)
    if len(path) < 2:
        return 0, 0, 0
    d = np.diff(path, axis=0)
    if len(d) < 2:
        return len(d), 0, 0
    dot = (d[1:] * d[:-1]).sum(axis=1)
    return int(len(d)), int((dot == 0).sum()), int((dot < 0).sum())


def walk_time_s(path: np.ndarray, cost: StepCost) -> float:
    """Seconds a robot with `cost` takes to walk `path` ((L, 2) cells) under the cost model."""
    moves, t90, t180 = walk_counts(path)
    return moves * cost.move_s + t90 * cost.turn90_s + t180 * cost.turn180_s


def mission_time_s(grid: SemanticGrid, team: Sequence[Robot], plan: Plan, costs: Sequence[StepCost] | None = None) -> float:
    """Longest robot's walk time in seconds (any planner's plan; default costs: `team_step_costs`)."""
    costs = team_step_costs(grid, team) if costs is None else costs
    return max((walk_time_s(p, c) for p, c in zip(plan.paths, costs)), default=0.0)


def reach_masks(team: Sequence[Robot], admitted: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """((N, R, C) int32 grid-step distances, -1 unreachable; (N, R, C) bool reach) of each robot
    from its start through its admitted cells."""
    dist = np.stack([bfs_distance(np.ascontiguousarray(admitted[i], dtype=bool), *r.start) for i, r in enumerate(team)])
    return dist, dist >= 0
