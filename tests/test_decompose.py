import numpy as np
from hypothesis import given, settings

from conftest import grids_and_teams, reference_bfs
from semcov.planning.proposed.decompose import distance_maps, geodesic_voronoi
from semcov.core.grid import SemanticGrid
from semcov.core.team import Robot

GROUND = frozenset({6, 7, 8})
UAV = frozenset({0, 1, 2, 3, 4, 5, 6, 7, 9})


def test_water_splits_ground_robot_but_not_uav():
    classes = np.array(
        [
            [6, 6, 0, 6, 6],
            [6, 6, 0, 6, 8],
            [6, 6, 0, 6, 6],
        ]
    )
    grid = SemanticGrid(classes)
    team = [Robot("g", "quadruped", (1, 0), GROUND), Robot("u", "uav", (1, 3), UAV)]
    owner = geodesic_voronoi(grid, team)
    # the tree cell (1, 4) is reachable only by the ground robot, which cannot cross water
    assert owner[1, 4] == -1
    assert (owner[:, :2] == 0).all()
    assert (owner[:, 2:4] == 1).all()


def test_ties_go_to_first_listed_robot():
    grid = SemanticGrid(np.full((1, 3), 6))
    team = [Robot("a", "uav", (0, 0), UAV), Robot("b", "uav", (0, 2), UAV)]
    assert geodesic_voronoi(grid, team).tolist() == [[0, 0, 1]]
    assert geodesic_voronoi(grid, team[::-1]).tolist() == [[1, 0, 0]]  # b is listed first now


@settings(max_examples=150, deadline=None)
@given(grids_and_teams())
def test_voronoi_properties(case):
    grid, team = case
    dist = distance_maps(grid, team)
    owner = geodesic_voronoi(grid, team)
    for i, robot in enumerate(team):
        ref = reference_bfs(grid.admitted(robot.capabilities), robot.start)
        assert np.array_equal(dist[i], ref)
        mine = owner == i
        # reachable through admitted cells, never outside its own set
        assert (ref[mine] >= 0).all()
        assert np.isin(grid.classes[mine], list(robot.capabilities)).all()
    # argmin with ties to the first robot; unreachable-by-all stays unassigned
    big = np.where(dist < 0, np.iinfo(np.int32).max, dist)
    reachable = (dist >= 0).any(axis=0)
    assert np.array_equal(owner[reachable], np.argmin(big, axis=0)[reachable])
    assert (owner[~reachable] == -1).all()
    assert (owner[~grid.known] == -1).all()
