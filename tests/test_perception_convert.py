"""Dataset label converters on small masks made here."""

import json

import cv2
import numpy as np
import pytest

from semcov.core.errors import SemcovError
from semcov.perception.__main__ import main as perception_main
from semcov.perception.convert import FLOODNET, RESCUENET, convert_mask, resolve_table
from semcov.perception.segmenters import read_label_mask


def test_rescuenet_maps_every_label_and_ignores_background_and_unknown_ids():
    src = np.array([[0, 1, 2, 3, 4, 5], [6, 7, 8, 9, 10, 42]], dtype=np.uint8)
    out = convert_mask(src, "rescuenet")
    assert out.dtype == np.int16
    assert out.tolist() == [[-1, 0, 1, 2, 3, 4], [5, 6, 7, 8, 9, -1]]


def test_floodnet_grass_is_clear_road_and_flooded_road_is_water():
    src = np.array([[0, 1, 2, 3, 4], [5, 6, 7, 8, 9]], dtype=np.uint8)
    out = convert_mask(src, "floodnet")
    assert out.tolist() == [[-1, 2, 1, 0, 6], [0, 8, 5, 9, 6]]
    assert FLOODNET[9] == 6 and RESCUENET[0] is None


def test_satellite_default_and_named_order():
    src = np.array([[0, 1, 2, 3, 4, 5, 6, 7, 8, 9]], dtype=np.uint8)
    assert convert_mask(src, "satellite").tolist() == [[-1, 1, 6, 0, 8, 6, 6, 5, 9, -1]]
    labels = {"names": {"0": "Unlabeled", "1": "Water", "2": "Land", "3": "Road", "4": "Building", "5": "Vegetation"}}
    assert convert_mask(src[:, :7], "satellite", labels).tolist() == [[-1, 0, 6, 6, 1, 8, -1]]


def test_overrides_and_palette():
    src = np.array([[1, 2]], dtype=np.uint8)
    assert convert_mask(src, "rescuenet", {"labels": {"1": None, "2": 4}}).tolist() == [[-1, 4]]
    rgb = np.array([[[255, 0, 0], [0, 0, 255], [1, 2, 3]]], dtype=np.uint8)
    palette = {"palette": {"#ff0000": 9, "#0000ff": 1}}
    assert convert_mask(rgb, "rescuenet", palette).tolist() == [[8, 0, -1]]


@pytest.mark.parametrize(
    "call, match",
    [
        (lambda: convert_mask(np.zeros((2, 2), np.uint8), "xview"), "unknown dataset"),
        (lambda: convert_mask(np.zeros((2, 2, 3), np.uint8), "floodnet"), "palette"),
        (lambda: resolve_table("satellite", {"names": {"1": "spaceship"}}), "no taxonomy class"),
        (lambda: convert_mask(np.zeros((2, 2), np.uint8), "floodnet", {"labels": {"1": 12}}), "expected 0..9"),
    ],
)
def test_errors(call, match):
    with pytest.raises(SemcovError, match=match):
        call()


def test_cli_converts_a_folder(tmp_path, capsys):
    src = tmp_path / "src"
    src.mkdir()
    for i in range(2):
        cv2.imwrite(str(src / f"m{i}.png"), np.array([[0, 7, 8], [9, 10, 200]], dtype=np.uint8))
    labels = tmp_path / "labels.json"
    labels.write_text(json.dumps({"labels": {"10": 9}}))
    assert perception_main(["convert", "rescuenet", str(src), str(tmp_path / "out"), "--labels", str(labels)]) == 0
    out = read_label_mask(tmp_path / "out" / "m1.png")
    assert out.tolist() == [[-1, 6, 7], [8, 9, -1]]
    assert perception_main(["convert", "rescuenet", str(tmp_path / "none"), str(tmp_path / "o2")]) == 2
    assert "not found" in capsys.readouterr().err


def test_render_and_segment_commands(tmp_path, capsys):
    assert perception_main(["render", str(tmp_path / "r"), "--images", "1", "--height", "96", "--width", "128", "--seed0", "3"]) == 0
    image, mask = tmp_path / "r" / "scene_3.png", tmp_path / "r" / "scene_3_mask.png"
    truth = read_label_mask(mask)
    assert truth.shape == (96, 128) and truth.max() <= 9
    assert perception_main(["segment", str(image), str(tmp_path / "pred.png")]) == 0
    pred = read_label_mask(tmp_path / "pred.png")
    assert pred.shape == truth.shape and (pred == truth).mean() > 0.7
    assert perception_main(["segment", str(tmp_path / "nope.png"), str(tmp_path / "p2.png")]) == 2
    assert "cannot read image" in capsys.readouterr().err
