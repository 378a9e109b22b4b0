import numpy as np
from hypothesis import given, settings

from conftest import grids_and_teams, reference_bfs, reference_coverage
from semcov.planning.proposed.coverage import coverage_path
from semcov.core.gridsearch import astar_path
from semcov.core.grid import SemanticGrid
from semcov.planning.metrics import evaluate
from semcov.planning.registry import make_plan
from semcov.core.team import Robot

UAV = frozenset({0, 1, 2, 3, 4, 5, 6, 7, 9})


def test_nearest_target_tie_break_is_row_major():
    # from the centre, four targets at Manhattan distance 1: the topmost-leftmost (up) comes first
    allowed = np.ones((3, 3), bool)
    region = np.zeros((3, 3), bool)
    region[[0, 1, 1, 2], [1, 0, 2, 1]] = True
    path, missed = coverage_path(allowed, region, (1, 1))
    assert path[:2].tolist() == [[1, 1], [0, 1]]
    assert len(missed) == 0


def test_implicit_stitching_covers_cells_passed_on_the_way():
    allowed = np.ones((1, 5), bool)
    region = np.zeros((1, 5), bool)
    region[0, [2, 3, 4]] = True
    path, _ = coverage_path(allowed, region, (0, 0))
    assert path.tolist() == [[0, 0], [0, 1], [0, 2], [0, 3], [0, 4]]


@settings(max_examples=80, deadline=None)
@given(grids_and_teams(max_side=10, max_robots=1))
def test_astar_is_shortest(case):
    grid, (robot,) = case
    allowed = grid.admitted(robot.capabilities)
    dist = reference_bfs(allowed, robot.start)
    for goal in np.argwhere(allowed)[:10]:
        path = astar_path(allowed, *robot.start, *goal)
        if dist[tuple(goal)] < 0:
            assert len(path) == 0
        else:
            assert len(path) == dist[tuple(goal)] + 1


@settings(max_examples=150, deadline=None)
@given(grids_and_teams())
def test_paths_properties(case):
    grid, team = case
    plan = make_plan(grid, team)
    owner = plan.assignment()
    for i, (robot, path) in enumerate(zip(team, plan.paths)):
        assert tuple(path[0]) == robot.start
        steps = np.abs(np.diff(path, axis=0)).sum(axis=1)
        assert (steps == 1).all(), "4-connected moves"
        classes = grid.classes[path[:, 0], path[:, 1]]
        assert np.isin(classes, list(robot.capabilities)).all(), "only admitted cells, never unknown"
        visited = np.zeros(grid.shape, bool)
        visited[path[:, 0], path[:, 1]] = True
        assert visited[owner == i].all(), "every assigned cell is covered"
    metrics = evaluate(grid, team, plan)
    assert metrics.infeasible_allocation_pct == 0.0
    assert (plan.allocation.sum(axis=0) <= 1).all(), "at most one robot per cell"


def test_metrics_by_hand():
    # 2 x 3 grid, one unknown cell, one tree cell the UAV may not take
    grid = SemanticGrid(np.array([[6, 6, 8], [6, -1, 6]]))
    team = [Robot("u", "uav", (0, 0), UAV)]
    plan = make_plan(grid, team)
    m = evaluate(grid, team, plan)
    assert m.known_cells == 5 and m.assigned_cells == 3 and m.unassigned_cells == 2
    assert m.coverage_pct == 60.0 and m.infeasible_allocation_pct == 0.0
    assert plan.paths[0].tolist() == [[0, 0], [0, 1], [0, 0], [1, 0]]
    assert m.path_lengths == (3,) and m.makespan == 3 and m.revisits == (1,)


@settings(max_examples=100, deadline=None)
@given(grids_and_teams(max_side=9, max_robots=3))
def test_paths_match_independent_reference(case):
    grid, team = case
    plan = make_plan(grid, team)
    for i, robot in enumerate(team):
        expected = reference_coverage(grid.admitted(robot.capabilities), plan.allocation[i], robot.start)
        assert [tuple(c) for c in plan.paths[i].tolist()] == expected
