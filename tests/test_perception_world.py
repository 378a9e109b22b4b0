"""map.image world source: segmentation into a grid, truth agreement, errors, the CLI."""

import json
from pathlib import Path

import numpy as np
import pytest

from semcov.core.errors import SemcovError
from semcov.core.grid import grid_from_mask
from semcov.perception.render import render_scene
from semcov.perception.segmenters import write_label_mask
from semcov.run import main as run_main
from semcov.pipeline import load_world, world_from_dict

import cv2

WORLDS = Path(__file__).resolve().parents[1] / "worlds"


def _doc(image: dict) -> dict:
    return {
        "name": "img",
        "cell_size_m": 2.0,
        "map": {"image": image},
        "robots": [{"name": "u", "platform": "uav", "start": [0, 0], "capabilities": "uav"}],
    }


@pytest.fixture()
def scene_files(tmp_path):
    image, mask = render_scene(96, 96, seed=11, gsd_m=0.25)
    mask = mask.copy()
    mask[0:8, 0:8] = 6  # keep the start cell clear for the UAV
    cv2.imwrite(str(tmp_path / "img.png"), image[:, :, ::-1])
    write_label_mask(tmp_path / "truth.png", mask)
    return tmp_path, mask


def test_precomputed_mask_segmenter_gives_the_mask_grid(scene_files):
    d, mask = scene_files
    world = world_from_dict(_doc({"path": "img.png", "rows": 12, "cols": 12, "segmenter": "mask",
                                  "mask": "truth.png", "truth": "truth.png"}), base_dir=d)
    expected = grid_from_mask(mask, 12, 12)
    assert np.array_equal(world.grid.classes, expected.classes)
    assert world.grid.cell_size_m == 2.0 and world.mask.shape == (96, 96)
    assert world.perception.segmenter == "mask"
    assert world.perception.truth.agreement.agreement_known == 1.0
    assert world.perception.truth.pixel_micro_f1 == 1.0


@pytest.mark.parametrize(
    "image, match",
    [
        ({"path": "img.png", "rows": 4, "cols": 4, "segmenter": "mask"}, "needs mask"),
        ({"path": "img.png", "rows": 4, "cols": 4, "segmenter": "yolo"}, "needs weights"),
        ({"path": "img.png", "rows": 4, "cols": 4, "mask": "truth.png"}, "only used with segmenter 'mask'"),
        ({"path": "img.png", "rows": 4, "cols": 4, "segmenter": "sam"}, "segmenter"),
        ({"path": "img.png", "rows": 0, "cols": 4}, "rows"),
        ({"path": "missing.png", "rows": 4, "cols": 4, "segmenter": "mask", "mask": "truth.png"}, "map.image.path"),
        ({"path": "img.png", "rows": 200, "cols": 4, "segmenter": "mask", "mask": "truth.png"}, "must not exceed"),
        ({"path": "img.png", "rows": 4, "cols": 4, "segmenter": "mask", "mask": "img.png"}, "single-channel"),
        ({"path": "img.png", "rows": 4, "cols": 4, "weights": "nope.pt"}, "not found"),
        ({"path": "img.png", "rows": 4, "cols": 4, "segmenter": "mask", "mask": "truth.png", "views": 2}, "views is only used"),
        ({"path": "img.png", "rows": 4, "cols": 4, "views": 3}, "views"),
    ],
)
def test_errors_name_the_field(scene_files, image, match):
    d, _ = scene_files
    with pytest.raises(SemcovError, match=match):
        world_from_dict(_doc(image), base_dir=d)


def test_exactly_one_map_source(scene_files):
    d, _ = scene_files
    doc = _doc({"path": "img.png", "rows": 4, "cols": 4})
    doc["map"]["scene"] = {"rows": 4, "cols": 4}
    with pytest.raises(SemcovError, match="exactly one of inline, npy, mask, scene, image"):
        world_from_dict(doc, base_dir=d)


def test_shipped_aerial_world_runs_end_to_end(tmp_path, capsys):
    src = WORLDS / "aerial_block.yaml"
    world = load_world(src)
    assert world.grid.shape == (20, 20)
    assert world.perception.truth.agreement.agreement_known > 0.85
    out = tmp_path / "run"
    assert run_main([str(src), "--out", str(out), "--no-figures", "--no-dynamics"]) == 0
    captured = capsys.readouterr()
    text = captured.out
    assert "segmentation: unet" in text and "cell agreement" in text
    doc = json.loads((out / "plan.json").read_text())
    assert doc["perception"]["segmentation_s"] > 0
    assert doc["metrics"]["infeasible_allocation_pct"] == 0.0
    ground = doc["perception"]["truth"]["admission_by_profile"]["ground"]  # judged against the truth grid
    assert ground["forbidden_cells"] > 0 and 0 <= ground["unsafe_admitted_share"] < 0.5
    # the world names no threshold, so the world default applies: unsure cells become unknown and
    # no robot is sent into one
    import yaml

    from semcov.perception.source import WORLD_DEFAULT_MIN_CONFIDENCE

    assert "min_confidence" not in yaml.safe_load(src.read_text())["map"]["image"]
    assert doc["perception"]["min_confidence"] == WORLD_DEFAULT_MIN_CONFIDENCE == 0.6
    ood = doc["perception"]["out_of_distribution"]  # an in-style render: no out-of-distribution warning
    assert ood["out_of_distribution"] is False and ood["warning"] is None and "looks unlike" not in captured.err
    unknown = np.array(doc["grid"]["classes"]) == -1
    assert unknown.sum() == doc["perception"]["unknown_cells"] > 0
    assert (np.array(doc["assignment"])[unknown] == -1).all()
    assert doc["metrics"]["assigned_cells"] == doc["metrics"]["known_cells"] == 400 - unknown.sum()


def test_shipped_aerial_world_starts_the_quadruped_on_truly_enterable_ground():
    """The start is judged on the truth label PNG, not on the model: the dominant true class of
    each robot's start cell is one the robot may enter (the old quadruped start [19, 0] was truly
    an intact building that the argmax called clear road)."""
    from semcov.core.grid import cell_histogram
    from semcov.perception.segmenters import read_label_mask

    world = load_world(WORLDS / "aerial_block.yaml")
    truth = read_label_mask(WORLDS / "assets" / "aerial_block_truth.png", "truth")
    counts = cell_histogram(truth, 20, 20, 10)
    for robot in world.team:
        r, c = robot.start
        assert int(counts[r, c].argmax()) in set(robot.capabilities), (robot.name, counts[r, c])
    assert int(counts[19, 0].argmax()) == 1  # building_no_damage: why the start moved


def test_truth_mask_must_match_image(scene_files):
    d, mask = scene_files
    write_label_mask(d / "small.png", mask[:50])
    with pytest.raises(SemcovError, match="truth"):
        world_from_dict(_doc({"path": "img.png", "rows": 4, "cols": 4, "segmenter": "mask", "mask": "truth.png",
                              "truth": "small.png"}), base_dir=d)


@pytest.mark.parametrize(
    "rows, cols, cell, ok",
    [
        (12, 12, 2.0, True),  # 96 px x 0.25 m/px = 24 m: 12 cells of 2 m
        (12, 12, 2.0 * 1.049, True),  # just inside the 5 % tolerance
        (12, 12, 2.0 * 1.051, False),  # just outside
        (12, 12, 2.0 / 1.049, True),
        (12, 12, 2.0 / 1.051, False),
        (12, 11, 2.0, False),  # the columns are 2.18 m: 9 % off in one direction only
        (8, 8, 2.0, False),  # 3 m cells
    ],
)
def test_an_image_footprint_that_disagrees_with_the_cell_size_is_refused(scene_files, rows, cols, cell, ok):
    d, _ = scene_files
    doc = {**_doc({"path": "img.png", "rows": rows, "cols": cols, "segmenter": "unet", "gsd_m": 0.25, "min_confidence": 0}),
           "cell_size_m": cell}
    if ok:
        assert world_from_dict(doc, base_dir=d).grid.shape == (rows, cols)
    else:
        with pytest.raises(SemcovError, match=rf"map.image.gsd_m: at 0.25 m/px the 96x96 px image covers 24.0 x 24.0 m.*"
                                              rf"use rows {round(24 / cell)} and cols {round(24 / cell)}"):
            world_from_dict(doc, base_dir=d)


@pytest.mark.parametrize("value, ok", [(9, True), (255, True), (10, False), (254, False)])
def test_truth_and_precomputed_masks_with_values_outside_the_taxonomy_are_refused(scene_files, value, ok):
    d, mask = scene_files
    other = mask.copy()
    other[40:44, 40:44] = value  # 16 of 9,216 pixels
    write_label_mask(d / "other.png", other)
    for image in ({"path": "img.png", "rows": 12, "cols": 12, "segmenter": "mask", "mask": "truth.png", "truth": "other.png"},
                  {"path": "img.png", "rows": 12, "cols": 12, "segmenter": "mask", "mask": "other.png"}):
        if ok:
            world_from_dict(_doc(image), base_dir=d)
            continue
        field = "truth" if "truth" in image else "mask"
        with pytest.raises(SemcovError, match=rf"map.image.{field} .*other.png: label values {value} \(0.17 % of the pixels\)"):
            world_from_dict(_doc(image), base_dir=d)


def test_a_jpeg_label_mask_is_refused_for_truth_and_mask(scene_files):
    d, mask = scene_files
    cv2.imwrite(str(d / "truth.jpg"), np.where(mask < 0, 255, mask).astype(np.uint8))
    for image, field in (({"path": "img.png", "rows": 4, "cols": 4, "segmenter": "mask", "mask": "truth.png", "truth": "truth.jpg"},
                          "map.image.truth"),
                         ({"path": "img.png", "rows": 4, "cols": 4, "segmenter": "mask", "mask": "truth.jpg"}, "segmenter.mask")):
        with pytest.raises(SemcovError, match=rf"{field}: label mask .*truth.jpg is a JPEG"):
            world_from_dict(_doc(image), base_dir=d)
