"""A mission on an aerial-image map with a truth mask runs in the labelled world, not the perceived one.

The world: 6 x 6 cells of 8 x 8 px, all clear road in truth except cell (2, 3), a building. The
segmentation (a precomputed mask) calls the building road, leaves cell (4, 4) unlabelled and calls
cell (5, 0) water. One quadruped ("ground": clear road, blocked road, tree) starts at (0, 0) and
senses the cells within 1 of its own (Chebyshev) before it steps.

Expected from the rules, before running: the plan hands the building to the quadruped (one unsafe
cell against the truth); in the labelled world the robot sees the building from a neighbour cell,
corrects its map and never enters it (no violation); it sees that (4, 4) and (5, 0) are road and
takes them, so every truly reachable cell (the 35 road cells) is covered, including the two the
perceived map did not offer. Judged on the perceived grid instead, the building would count as
covered road.
"""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from semcov.core.errors import SemcovError
from semcov.mission.loop import run_world_mission
from semcov.perception.segmenters import write_label_mask
from semcov.pipeline import plan_world, world_from_dict
from semcov.run import main as run_main

CELL_PX = 8
BUILDING, UNLABELLED, WATER_PREDICTED = (2, 3), (4, 4), (5, 0)


def _cell(mask: np.ndarray, rc: tuple[int, int], value: int) -> None:
    r, c = rc
    mask[r * CELL_PX:(r + 1) * CELL_PX, c * CELL_PX:(c + 1) * CELL_PX] = value


@pytest.fixture()
def image_world(tmp_path):
    truth = np.full((6 * CELL_PX, 6 * CELL_PX), 6, dtype=np.int16)
    _cell(truth, BUILDING, 1)
    predicted = np.full_like(truth, 6)
    _cell(predicted, UNLABELLED, -1)
    _cell(predicted, WATER_PREDICTED, 0)
    cv2.imwrite(str(tmp_path / "img.png"), np.full((*truth.shape, 3), 128, np.uint8))
    write_label_mask(tmp_path / "truth.png", truth)
    write_label_mask(tmp_path / "predicted.png", predicted)

    def doc(truth_section: dict | None = None) -> dict:
        d = {"name": "labelled", "cell_size_m": 2.0,
             "map": {"image": {"path": "img.png", "rows": 6, "cols": 6, "segmenter": "mask",
                               "mask": "predicted.png", "truth": "truth.png"}},
             "robots": [{"name": "spot", "platform": "quadruped", "start": [0, 0], "capabilities": "ground"}],
             "sharing": {"sensor_radius": 1}, "output": {"figures": False}}
        if truth_section is not None:
            d["truth"] = truth_section
        return d

    return tmp_path, doc


def test_mission_runs_in_the_labelled_world(image_world):
    d, doc = image_world
    world = world_from_dict(doc({}), base_dir=d)
    assert world.grid.classes[BUILDING] == 6 and world.grid.classes[UNLABELLED] == -1
    plan = plan_world(world, dynamics=False).plan
    assert plan.assignment()[BUILDING] == 0  # the plan sends the quadruped onto the building
    result = run_world_mission(world, plan, use_dynamics=False)
    m = result.summary()
    assert m["violations"] == 0
    assert m["truth_unreachable_assigned_cells"] == 1  # the building
    assert m["coverage_of_all_reachable_truth_pct"] == 100.0
    # of the known cells of the perceived map (35), the 34 truly reachable ones were covered
    assert m["coverage_of_reachable_truth_pct"] == 100.0
    assert m["cells_corrected"] == 3  # the building, the unlabelled cell and the water that is road
    assert m["converged"]
    # the robot passed within 1 cell of every cell: the shared map ends as the labelled truth
    expected = np.full((6, 6), 6)
    expected[BUILDING] = 1
    assert np.array_equal(result.server_map, expected)


def test_explicit_truth_cells_apply_over_the_mask(image_world):
    d, doc = image_world
    world = world_from_dict(doc({"cells": [{"cell": [1, 1], "class": 0}]}), base_dir=d)
    m = run_world_mission(world, plan_world(world, dynamics=False).plan, use_dynamics=False).summary()
    assert m["violations"] == 0
    # 34 truly reachable road cells now (the building and the water at (1, 1) excluded), all covered
    assert m["coverage_of_all_reachable_truth_pct"] == 100.0
    assert m["cells_corrected"] == 4


@pytest.mark.parametrize("section, field", [({"hidden": {"threshold": 0.3}}, "truth.hidden"),
                                            ({"misclassified": {"share": 0.1}}, "truth.misclassified")])
def test_invented_truth_is_refused_beside_a_truth_mask(image_world, section, field):
    d, doc = image_world
    with pytest.raises(SemcovError, match=field):
        world_from_dict(doc(section), base_dir=d)


def test_run_reports_the_labelled_mission(image_world, capsys):
    d, doc = image_world
    (d / "world.yaml").write_text(json.dumps(doc({})))
    assert run_main([str(d / "world.yaml"), "--no-dynamics", "--out", str(d / "out")]) == 0
    printed = capsys.readouterr().out
    assert "violations 0" in printed and "100.0 % of all" in printed
    plan = json.loads((d / "out" / "plan.json").read_text())
    assert plan["perception"]["truth"]["unsafe_assigned_cells"] == 1
    assert plan["mission"]["violations"] == 0


def test_a_robot_that_finds_more_ground_than_mapped_gets_the_time_to_cover_it(tmp_path):
    # the segmentation calls everything water except the start cell; truly it is all road: the
    # plan's route is one cell (a default time budget of 3 x 1 s + 60 s); covering the 100 true
    # cells takes at least 99 moves, one a second from t = 0, so the last at 98 s or later
    truth = np.full((10 * CELL_PX, 10 * CELL_PX), 6, dtype=np.int16)
    predicted = np.zeros_like(truth)
    _cell(predicted, (0, 0), 6)
    cv2.imwrite(str(tmp_path / "img.png"), np.full((*truth.shape, 3), 128, np.uint8))
    write_label_mask(tmp_path / "truth.png", truth)
    write_label_mask(tmp_path / "predicted.png", predicted)
    doc = {"name": "flooded-on-paper", "cell_size_m": 2.0, "truth": {},
           "map": {"image": {"path": "img.png", "rows": 10, "cols": 10, "segmenter": "mask",
                             "mask": "predicted.png", "truth": "truth.png"}},
           "robots": [{"name": "spot", "platform": "quadruped", "start": [0, 0], "capabilities": "ground"}]}
    world = world_from_dict(doc, base_dir=tmp_path)
    plan = plan_world(world, dynamics=False).plan
    assert len(plan.paths[0]) == 1
    m = run_world_mission(world, plan, use_dynamics=False).summary()
    assert m["converged"] and m["violations"] == 0
    assert m["coverage_of_all_reachable_truth_pct"] == 100.0
    assert m["duration_s"] >= 98.0
    # a budget the world sets is kept: the mission stops unconverged when it runs out, after the
    # moves at t = 0, 1, ..., 50 s: the start and at most 51 more cells
    doc["sharing"] = {"max_time_s": 50.0}
    m = run_world_mission(world_from_dict(doc, base_dir=tmp_path), plan, use_dynamics=False).summary()
    assert not m["converged"] and m["duration_s"] == pytest.approx(50.0)
    assert m["coverage_of_all_reachable_truth_pct"] <= 52.0
