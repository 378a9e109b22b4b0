"""Uncertainty becomes unknown (confidence threshold, cell rule) and figures against the truth grid."""

import json

import cv2
import numpy as np
import pytest
import torch

from semcov.core.errors import SemcovError
from semcov.core.grid import grid_from_mask
from semcov.perception.__main__ import main as perception_main
from semcov.perception.confidence import expected_calibration_error
from semcov.perception.data import TEST_SEED0, render_sample
from semcov.perception.infer import DEFAULT_MIN_CONFIDENCE, predict_mask
from semcov.perception.model import UNet, UNetConfig, load_weights
from semcov.perception.segmenters import UNetSegmenter, get_segmenter, write_label_mask
from semcov.perception.source import confident_grid, truth_admission_figures
from semcov.pipeline.perception import plan_truth_figures
from semcov.core.plans import Plan
from semcov.pipeline import world_from_dict


@pytest.fixture(scope="module")
def shipped():
    torch.set_num_threads(1)
    return load_weights()


def test_threshold_turns_low_confidence_pixels_unknown(shipped):
    image, _ = render_sample(TEST_SEED0 + 600, 96)
    plain, conf = predict_mask(shipped, image, return_confidence=True)
    assert conf.shape == plain.shape and 0 < conf.min() and conf.max() <= 1
    assert np.array_equal(predict_mask(shipped, image), plain)
    cut = predict_mask(shipped, image, min_confidence=0.6)
    low = conf < 0.6
    assert (cut[low] == -1).all() and np.array_equal(cut[~low], plain[~low])
    assert (predict_mask(shipped, image, min_confidence=1.0) == -1).all()
    with pytest.raises(SemcovError, match="min_confidence"):
        predict_mask(shipped, image, min_confidence=1.5)
    with pytest.raises(SemcovError, match="min_confidence"):
        get_segmenter("unet", min_confidence=-0.1)


def test_an_unsure_model_admits_nothing():
    model = UNet(UNetConfig(widths=(8, 8, 8, 8))).eval()
    with torch.no_grad():  # all logits equal: every class at probability 1/11
        model.head.weight.zero_()
        model.head.bias.zero_()
    seg = UNetSegmenter.from_model(model, min_confidence=DEFAULT_MIN_CONFIDENCE)
    mask = seg.segment(np.full((64, 64, 3), (120, 130, 110), np.uint8))  # a colour image (a grey one is refused)
    assert (mask == -1).all()
    grid = confident_grid(mask, 4, 4, 10, 1.0)
    assert not grid.known.any() and not grid.admitted({6, 7, 8}).any()
    assert UNetSegmenter().min_confidence == DEFAULT_MIN_CONFIDENCE == 0.6


def test_cell_rule_needs_a_dominant_class_at_least_as_large_as_the_unknown_pixels():
    mask = np.full((4, 8), -1, np.int16)
    mask[:, :1] = 6  # left cell: 4 road pixels of 16, 12 unknown -> unknown
    mask[:, 4:6] = 1  # right cell: 8 building of 16, 8 unknown -> building (a tie keeps it)
    mask[:, 6:7] = 6
    grid = confident_grid(mask, 1, 2, 10, 1.0)
    assert grid.classes.tolist() == [[-1, 1]]
    assert grid_from_mask(mask, 1, 2).classes.tolist() == [[6, 1]]  # the plain rule kept the road


def test_ece_is_zero_when_confidence_equals_accuracy():
    conf = np.full(1000, 0.7)
    correct = np.arange(1000) < 700
    assert expected_calibration_error(correct, conf) == pytest.approx(0.0)
    assert expected_calibration_error(np.ones(10, bool), np.full(10, 0.5)) == pytest.approx(0.5)


def _world_files(tmp_path):
    truth = np.full((40, 40), 6, np.int16)
    truth[:, 20:] = 1  # the right half is buildings: a ground robot may not enter it
    pred = truth.copy()
    pred[:20, 20:30] = 6  # predicted road on two truly building cells (top-middle)
    image = np.zeros((40, 40, 3), np.uint8)
    cv2.imwrite(str(tmp_path / "img.png"), image)
    write_label_mask(tmp_path / "truth.png", truth)
    write_label_mask(tmp_path / "pred.png", pred)
    doc = {"name": "t", "cell_size_m": 2.0,
           "map": {"image": {"path": "img.png", "rows": 4, "cols": 4, "segmenter": "mask", "mask": "pred.png", "truth": "truth.png"}},
           "robots": [{"name": "spot", "platform": "quadruped", "start": [0, 0], "capabilities": "ground"},
                      {"name": "hawk", "platform": "uav", "start": [0, 3], "capabilities": "uav"}]}
    return doc


def test_truth_figures_count_unsafe_admissions_and_assignments(tmp_path):
    world = world_from_dict(_world_files(tmp_path), base_dir=tmp_path)
    info = world.perception
    ground = info.truth.admission_by_profile["ground"]
    assert ground.forbidden_cells == 8 and ground.unsafe_admitted_cells == 2  # cells (0,2), (1,2)
    assert ground.unsafe_admitted_share == pytest.approx(0.25) and ground.reachable_admitted_share == 1.0
    assert info.truth.admission_by_profile["uav"].unsafe_admitted_cells == 0
    json.dumps(info.to_json())  # plain JSON (the truth grid is not written)
    alloc = np.zeros((2, 4, 4), bool)
    alloc[0, :, :3] = True  # spot gets the predicted-road columns 0..2, two of them truly buildings
    alloc[1, :, 3] = True
    plan = Plan(planner="test", allocation=alloc, paths=[np.array([[0, 0]]), np.array([[0, 3]])])
    fig = plan_truth_figures(world, plan)
    assert fig is not None and fig.infeasible_pairs_truth == 4  # column 2 is truly building in all four rows
    assert fig.infeasible_allocation_truth_pct == pytest.approx(100 * 4 / 16)
    assert fig.to_json()["robots"]["spot"] == {"forbidden_cells": 8, "unsafe_assigned_cells": 4, "unsafe_assigned_share": 0.5}
    assert fig.robots["hawk"].unsafe_assigned_cells == 0
    assert fig.coverage_truth_reachable_pct == pytest.approx(100 * 12 / 16)  # column 2 is reachable (by hawk) but was given to spot
    assert truth_admission_figures(world.grid, info.truth_grid, {"ground": frozenset({6})})["ground"].unsafe_admitted_cells == 2


def test_world_threshold_option_and_its_errors(tmp_path):
    from semcov.perception.render import render_scene

    image, _ = render_scene(64, 64, seed=TEST_SEED0 + 601, gsd_m=0.25)
    cv2.imwrite(str(tmp_path / "img.png"), image[:, :, ::-1])
    doc = {"name": "t", "cell_size_m": 4.0, "map": {"image": {"path": "img.png", "rows": 4, "cols": 4, "min_confidence": 1.0}},
           "robots": [{"name": "hawk", "platform": "uav", "start": [0, 0], "capabilities": "uav"}]}
    with pytest.raises(SemcovError, match="class -1"):  # at 1.0 every cell is unknown, the start too
        world_from_dict(doc, base_dir=tmp_path)
    doc["map"]["image"]["min_confidence"] = 0.6
    world = world_from_dict(doc, base_dir=tmp_path)  # seeded render: its start cell is confident
    assert world.perception.min_confidence == 0.6 and 0 <= world.perception.unknown_pixel_share < 0.5
    doc["map"]["image"].update({"segmenter": "mask", "mask": "img.png"})
    with pytest.raises(SemcovError, match="min_confidence is only used"):
        world_from_dict(doc, base_dir=tmp_path)


def test_confidence_command_prints_the_table(tmp_path, capsys):
    out = tmp_path / "c.json"
    assert perception_main(["confidence", "--images", "1", "--size", "64", "--threads", "1", "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert "ECE" in text and "unsafe ground" in text
    doc = json.loads(out.read_text())
    assert [r["threshold"] for r in doc["clean"]["rows"]][:2] == [0.0, 0.4]
