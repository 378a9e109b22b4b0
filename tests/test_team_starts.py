"""A start cell a segmentation leaves unknown takes a class its robot may occupy (semcov.team.resolve_unknown_starts).

Expected outcomes are written from the rule by hand: the robot stands on its start cell, so the cell
holds a class every robot starting there may occupy; the one with the most labelled pixels."""

import numpy as np
import pytest

from semcov.errors import SemcovError
from semcov.grid import SemanticGrid
from semcov.team import Robot, check_team, resolve_unknown_starts

GROUND = frozenset({6, 7, 8})  # clear road, blocked road, open land
UAV = frozenset(range(10))


def _grid(classes, counts):
    return SemanticGrid(np.array(classes, dtype=np.int16), 1.0, pixel_counts=np.array(counts, dtype=np.int64))


def _counts(rows, cols, cells):
    c = np.zeros((rows, cols, 10), dtype=np.int64)
    for (r, col), hist in cells.items():
        for k, n in hist.items():
            c[r, col, k] = n
    return c


def test_the_most_seen_class_the_robot_may_occupy_not_the_most_seen_class():
    # 40 water pixels, 25 open land, 20 clear road, the rest below the confidence threshold
    counts = _counts(1, 2, {(0, 0): {0: 40, 8: 25, 6: 20}, (0, 1): {6: 100}})
    grid, resolved = resolve_unknown_starts(_grid([[-1, 6]], counts), [("spot", (0, 0), GROUND)])
    assert grid.classes.tolist() == [[8, 6]]
    assert resolved == [{"cell": [0, 0], "class": 8, "robots": ["spot"], "pixels": 25, "labelled_pixels": 85}]
    check_team(grid, [Robot("spot", "quadruped", (0, 0), GROUND)])  # the world now loads


def test_a_tie_goes_to_the_smaller_class_id():
    counts = _counts(1, 1, {(0, 0): {7: 10, 6: 10, 8: 9}})
    grid, _ = resolve_unknown_starts(_grid([[-1]], counts), [("spot", (0, 0), GROUND)])
    assert grid.classes[0, 0] == 6


def test_robots_sharing_a_start_cell_get_a_class_all_of_them_may_occupy():
    counts = _counts(1, 1, {(0, 0): {1: 50, 7: 5}})  # a building for the UAV, blocked road for both
    grid, resolved = resolve_unknown_starts(_grid([[-1]], counts), [("hawk", (0, 0), UAV), ("spot", (0, 0), GROUND)])
    assert grid.classes[0, 0] == 7 and resolved[0]["robots"] == ["hawk", "spot"]
    alone, _ = resolve_unknown_starts(_grid([[-1]], counts), [("hawk", (0, 0), UAV)])
    assert alone.classes[0, 0] == 1


def test_without_a_pixel_the_robot_may_occupy_the_start_stays_unknown_and_is_refused():
    counts = _counts(1, 2, {(0, 0): {0: 60, 4: 3}, (0, 1): {6: 9}})
    grid, resolved = resolve_unknown_starts(_grid([[-1, 6]], counts), [("spot", (0, 0), GROUND)])
    assert resolved == [] and grid.classes[0, 0] == -1
    with pytest.raises(SemcovError, match=r"start: cell \[0, 0\] has class -1"):
        check_team(grid, [Robot("spot", "quadruped", (0, 0), GROUND)])


def test_known_start_cells_other_cells_and_grids_without_pixels_are_left_alone():
    counts = _counts(2, 2, {(0, 0): {0: 90, 6: 10}, (1, 1): {6: 50}})
    classes = [[0, -1], [-1, -1]]  # a start predicted as water is a contradiction, not a guess to fix
    grid, resolved = resolve_unknown_starts(_grid(classes, counts), [("spot", (0, 0), GROUND), ("far", (5, 5), GROUND)])
    assert resolved == [] and grid.classes.tolist() == classes
    plain = SemanticGrid(np.array([[-1]], dtype=np.int16), 1.0)
    assert resolve_unknown_starts(plain, [("spot", (0, 0), GROUND)]) == (plain, [])
    # only the start cell is resolved: an unknown neighbour with road pixels stays unknown
    grid, resolved = resolve_unknown_starts(_grid(classes, counts), [("spot", (1, 1), GROUND)])
    assert grid.classes.tolist() == [[0, -1], [-1, 6]] and [r["cell"] for r in resolved] == [[1, 1]]
