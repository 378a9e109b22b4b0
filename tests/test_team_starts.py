"""A start cell a segmentation leaves unknown, or gives a class its robot may not occupy, takes a
class the robot may occupy (semcov.core.team.resolve_start_cells).

Expected outcomes are written from the rule by hand: the robot stands on its start cell, so the cell
holds a class every robot starting there may occupy; the one with the most labelled pixels."""

import numpy as np
import pytest

from semcov.core.errors import SemcovError
from semcov.core.grid import SemanticGrid
from semcov.core.team import Robot, check_team, resolve_start_cells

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
    grid, resolved = resolve_start_cells(_grid([[-1, 6]], counts), [("spot", (0, 0), GROUND)])
    assert grid.classes.tolist() == [[8, 6]]
    assert [r.to_json() for r in resolved] == [{"cell": [0, 0], "segmented_class": -1, "class": 8, "robots": ["spot"], "pixels": 25,
                         "labelled_pixels": 85}]
    check_team(grid, [Robot("spot", "quadruped", (0, 0), GROUND)])  # the world now loads


def test_a_tie_goes_to_the_smaller_class_id():
    counts = _counts(1, 1, {(0, 0): {7: 10, 6: 10, 8: 9}})
    grid, _ = resolve_start_cells(_grid([[-1]], counts), [("spot", (0, 0), GROUND)])
    assert grid.classes[0, 0] == 6


def test_robots_sharing_a_start_cell_get_a_class_all_of_them_may_occupy():
    counts = _counts(1, 1, {(0, 0): {1: 50, 7: 5}})  # a building for the UAV, blocked road for both
    grid, resolved = resolve_start_cells(_grid([[-1]], counts), [("hawk", (0, 0), UAV), ("spot", (0, 0), GROUND)])
    assert grid.classes[0, 0] == 7 and resolved[0].robots == ("hawk", "spot")
    alone, _ = resolve_start_cells(_grid([[-1]], counts), [("hawk", (0, 0), UAV)])
    assert alone.classes[0, 0] == 1


def test_without_a_pixel_the_robot_may_occupy_the_start_stays_unknown_and_is_refused():
    counts = _counts(1, 2, {(0, 0): {0: 60, 4: 3}, (0, 1): {6: 9}})
    grid, resolved = resolve_start_cells(_grid([[-1, 6]], counts), [("spot", (0, 0), GROUND)])
    assert resolved == () and grid.classes[0, 0] == -1
    with pytest.raises(SemcovError, match=r"start: cell \[0, 0\] has class -1"):
        check_team(grid, [Robot("spot", "quadruped", (0, 0), GROUND)])


def test_a_start_segmented_as_a_class_the_robot_may_not_occupy_takes_one_it_may():
    # 90 water pixels and 10 of clear road: the robot stands there, so it is not water
    counts = _counts(1, 2, {(0, 0): {0: 90, 6: 10}, (0, 1): {0: 50}})
    grid, resolved = resolve_start_cells(_grid([[0, 0]], counts), [("spot", (0, 0), GROUND)])
    assert grid.classes.tolist() == [[6, 0]]
    assert [r.to_json() for r in resolved] == [{"cell": [0, 0], "segmented_class": 0, "class": 6, "robots": ["spot"], "pixels": 10,
                         "labelled_pixels": 100}]
    # a building is the UAV's to start on, not the quadruped's: with both there it must be ground
    counts = _counts(1, 1, {(0, 0): {1: 70, 8: 4}})
    grid, _ = resolve_start_cells(_grid([[1]], counts), [("hawk", (0, 0), UAV)])
    assert grid.classes[0, 0] == 1
    grid, resolved = resolve_start_cells(_grid([[1]], counts), [("hawk", (0, 0), UAV), ("spot", (0, 0), GROUND)])
    assert grid.classes[0, 0] == 8 and resolved[0].segmented_class == 1
    # without a pixel of a class it may occupy, the contradiction stands and the start is refused
    counts = _counts(1, 1, {(0, 0): {0: 90}})
    grid, resolved = resolve_start_cells(_grid([[0]], counts), [("spot", (0, 0), GROUND)])
    assert resolved == () and grid.classes[0, 0] == 0
    with pytest.raises(SemcovError, match=r"start: cell \[0, 0\] has class 0"):
        check_team(grid, [Robot("spot", "quadruped", (0, 0), GROUND)])


def test_admissible_start_cells_other_cells_and_grids_without_pixels_are_left_alone():
    counts = _counts(2, 2, {(0, 0): {7: 60, 6: 90}, (1, 1): {6: 50}, (0, 1): {6: 40}})
    classes = [[7, -1], [-1, -1]]  # blocked road: the quadruped may start there, so it is kept
    grid, resolved = resolve_start_cells(_grid(classes, counts), [("spot", (0, 0), GROUND), ("far", (5, 5), GROUND)])
    assert resolved == () and grid.classes.tolist() == classes
    plain = SemanticGrid(np.array([[-1]], dtype=np.int16), 1.0)
    assert resolve_start_cells(plain, [("spot", (0, 0), GROUND)]) == (plain, ())
    # only the start cell is resolved: an unknown neighbour with road pixels stays unknown
    grid, resolved = resolve_start_cells(_grid(classes, counts), [("spot", (1, 1), GROUND)])
    assert grid.classes.tolist() == [[7, -1], [-1, 6]] and [r.cell for r in resolved] == [(1, 1)]


def test_an_image_world_whose_start_is_segmented_as_water_loads_and_says_so(tmp_path):
    import cv2

    from semcov.perception.segmenters import write_label_mask
    from semcov.pipeline import world_from_dict
    from semcov.run import perception_line

    predicted = np.full((16, 16), 6, dtype=np.int16)
    predicted[0:8, 0:8] = 0  # the start cell: water ...
    predicted[0:2, 0:3] = 6  # ... but for 6 of its 64 pixels
    cv2.imwrite(str(tmp_path / "img.png"), np.full((16, 16, 3), 128, np.uint8))
    write_label_mask(tmp_path / "predicted.png", predicted)
    doc = {"name": "wet-start", "cell_size_m": 2.0,
           "map": {"image": {"path": "img.png", "rows": 2, "cols": 2, "segmenter": "mask", "mask": "predicted.png"}},
           "robots": [{"name": "spot", "platform": "quadruped", "start": [0, 0], "capabilities": "ground"}]}
    world = world_from_dict(doc, base_dir=tmp_path)
    assert world.grid.classes.tolist() == [[6, 6], [6, 6]]
    assert world.perception.to_json()["starts_resolved"] == [{"cell": [0, 0], "segmented_class": 0, "class": 6, "robots": ["spot"],
                                                             "pixels": 6, "labelled_pixels": 64}]
    assert world.perception.starts_resolved[0].class_id == 6
    assert "start cell [0, 0] of spot was class 0, which spot may not occupy: taken as class 6" in perception_line(world.perception)
    assert ("start cell [0, 0] of spot was class 0 (water), which spot may not occupy: taken as class 6 (clear_road)"
            in perception_line(world.perception, world.taxonomy))
    predicted[0:2, 0:3] = 0  # not one pixel of ground: the world is refused, naming the start
    write_label_mask(tmp_path / "predicted.png", predicted)
    with pytest.raises(SemcovError, match=r"robots\[0\] \(spot\)\.start: cell \[0, 0\] has class 0"):
        world_from_dict(doc, base_dir=tmp_path)
