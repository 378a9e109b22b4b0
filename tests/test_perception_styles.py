"""Style families beyond the street grid: vector layouts (curved roads, rotated houses, rivers),
realistic materials, the seeded camera model, and leave-one-style-out evaluation."""

import json
import math

import cv2
import numpy as np
import pytest

from semcov.errors import SemcovError
from semcov.perception.__main__ import main as perception_main
from semcov.perception.layouts import CLEAR, TREE, WATER, organic_layout, riverside_layout
from semcov.perception.render import render_aerial
from semcov.perception.styles import FAMILIES, check_families, family_of, render_family, render_family_set

BUILDING = (1, 2, 3, 4)


def _interior_components(binary: np.ndarray):
    """(area px, minAreaRect) of 4-connected components not touching the image border."""
    n, lab, stats, _ = cv2.connectedComponentsWithStats(binary.astype(np.uint8), connectivity=4)
    h, w = binary.shape
    out = []
    for k in range(1, n):
        x, y, bw, bh, area = stats[k]
        if x == 0 or y == 0 or x + bw == w or y + bh == h:
            continue
        pts = np.argwhere(lab == k)[:, ::-1].astype(np.float32)
        out.append((int(area), cv2.minAreaRect(pts)))
    return out


@pytest.mark.parametrize("draw", [organic_layout, riverside_layout])
def test_layouts_are_seeded_labelled_and_hint_only_road_pixels(draw):
    a = draw(160, 200, seed=3, gsd_m=0.25)
    b = draw(160, 200, seed=3, gsd_m=0.25)
    c = draw(160, 200, seed=4, gsd_m=0.25)
    assert np.array_equal(a.mask, b.mask) and not np.array_equal(a.mask, c.mask)
    assert a.mask.shape == (160, 200) and a.mask.dtype == np.int16
    assert set(np.unique(a.mask)) <= set(range(-1, 10))
    assert (a.mask[a.road] == CLEAR).all() and (a.mask[a.marking] == CLEAR).all()
    assert (a.angle[~np.isin(a.mask, BUILDING)] == 0).all()
    with pytest.raises(SemcovError, match="gsd_m"):
        draw(64, 64, seed=0, gsd_m=0.0)
    with pytest.raises(SemcovError, match="16x16"):
        draw(8, 64, seed=0)


def test_organic_houses_are_rotated_and_sized_in_metres_at_any_resolution():
    angles, sides_m = [], []
    for gsd in (0.15, 0.3):
        px = 1 / gsd
        for seed in range(6):
            lay = organic_layout(256, 256, seed=seed, gsd_m=gsd)
            for value in BUILDING:
                for area, ((_, _), (w, h), ang) in _interior_components(lay.mask == value):
                    if area > 20 * px:  # skip slivers cut by neighbours
                        angles.append(ang % 90)
                        sides_m.append((min(w, h) / px, max(w, h) / px))
    assert len(angles) > 20
    # houses follow curved roads: orientations spread, not all axis-aligned
    off_axis = np.mean([(a > 5) and (a < 85) for a in angles])
    assert off_axis > 0.5
    short, long_ = np.array(sides_m).T
    # footprints are 8-17 m x 7-13 m (an L wing adds up to ~11 m across); at both resolutions
    assert np.median(short) > 5.5 and np.median(long_) < 22 and np.median(long_) > 7


def test_riverside_has_a_river_with_bridges_and_trees_on_the_banks():
    for seed in range(4):
        lay = riverside_layout(256, 256, seed=seed, gsd_m=0.3)
        water = lay.mask == WATER
        assert water.mean() > 0.03
        assert (lay.mask == TREE).any()
        # roads are drawn over the river (bridges): a paved pixel is never water
        assert not (lay.road & water).any()


def test_real_materials_change_the_look_not_the_labels_and_tile_stays_as_it_was():
    lay = organic_layout(128, 128, seed=2, gsd_m=0.25)
    tile = render_aerial(lay.mask, seed=11, gsd_m=0.25, road_mask=lay.road)
    tile_again = render_aerial(lay.mask, seed=11, gsd_m=0.25, road_mask=lay.road, materials="tile")
    real = render_aerial(lay.mask, seed=11, gsd_m=0.25, road_mask=lay.road, materials="real", marking=lay.marking,
                         building_angle=lay.angle)
    assert np.array_equal(tile, tile_again)  # the default is the tile look, drawn as before
    assert real.shape == tile.shape and not np.array_equal(real, tile)
    if lay.marking.any():  # markings are brighter than the asphalt around them
        road_only = lay.road & ~cv2.dilate(lay.marking.astype(np.uint8), np.ones((5, 5), np.uint8)).astype(bool)
        assert real[lay.marking].mean() > real[road_only].mean() + 20
    with pytest.raises(SemcovError, match="materials"):
        render_aerial(lay.mask, seed=1, materials="photo")


def test_families_mix_by_seed_and_the_camera_changes_pixels_not_labels():
    assert check_families(["grid", "organic"]) == ("grid", "organic")
    with pytest.raises(SemcovError, match="unknown style families"):
        check_families(["grid", "desert"])
    with pytest.raises(SemcovError, match="no style family"):
        check_families([])
    drawn = [family_of(s, FAMILIES) for s in range(60)]
    assert set(drawn) == set(FAMILIES) and all(family_of(s, FAMILIES) == d for s, d in enumerate(drawn))
    assert all(family_of(s, ["riverside"]) == "riverside" for s in range(5))
    for fam in FAMILIES:
        clean, mask = render_family(21, 96, fam)
        shot, mask2 = render_family(21, 96, fam, camera=True)
        assert np.array_equal(mask, mask2) and clean.dtype == np.uint8 and clean.shape == (96, 96, 3)
    images, masks, names = render_family_set(range(4), 64, ["organic", "riverside"])
    assert len(images) == 4 and set(names) <= {"organic", "riverside"}


def test_train_on_style_families_and_evaluate_a_held_out_one(tmp_path, capsys):
    out = tmp_path / "w.pt"
    assert perception_main(["train", "--styles", "organic,riverside", "--images", "3", "--size", "64", "--crop", "64",
                            "--batch", "2", "--steps", "2", "--threads", "1", "--eval-images", "1", "--eval-size", "64",
                            "--augment", "--out", str(out)]) == 0
    prov = json.loads(out.with_suffix(".json").read_text())
    assert prov["data"]["style_families"] == ["organic", "riverside"]
    js = tmp_path / "e.json"
    assert perception_main(["evaluate", "--weights", str(out), "--style", "grid", "--images", "1", "--size", "64",
                            "--threads", "1", "--json", str(js)]) == 0
    doc = json.loads(js.read_text())
    assert doc["style"] == "grid" and 0 <= doc["scores"]["micro_f1"] <= 1 and doc["scores"]["images"] == 1
    capsys.readouterr()
    # options that cannot apply are errors (exit 2), and nothing is written
    bad = tmp_path / "bad.pt"
    assert perception_main(["train", "--styles", "organic", "--clean-water", "0.5", "--images", "1", "--out", str(bad)]) == 2
    assert perception_main(["train", "--styles", "desert", "--images", "1", "--out", str(bad)]) == 2
    assert perception_main(["train", "--data", str(tmp_path), "--styles", "grid", "--out", str(bad)]) == 2
    assert perception_main(["evaluate", "--weights", str(out), "--style", "grid", "--water", "clean"]) == 2
    assert not bad.exists()
    assert "cannot apply" in capsys.readouterr().err


def test_loso_trains_without_the_held_out_family_and_scores_it(tmp_path, capsys):
    out = tmp_path / "loso.json"
    assert perception_main(["loso", "--families", "grid,organic", "--images", "2", "--steps", "2", "--eval-images", "1",
                            "--threads", "1", "--out", str(out)]) == 0
    rows = json.loads(out.read_text())["rows"]
    assert [r["held_out"] for r in rows] == ["grid", "organic"]
    assert [r["trained_on"] for r in rows] == [["organic"], ["grid"]]
    for r in rows:
        assert set(r["in_style_scores"]) == set(r["trained_on"]) and r["steps_run"] == 2
        assert 0 <= r["held_out_scores"]["micro_f1"] <= 1
    printed = capsys.readouterr().out
    assert printed.count("\n| grid |") == 1 and "held-out micro-F1" in printed
    assert perception_main(["loso", "--families", "grid"]) == 2
    assert perception_main(["loso", "--out", str(tmp_path / "x.txt")]) == 2
    assert math.isfinite(rows[0]["minutes"])


def test_loso_saves_each_model_beside_its_table(tmp_path):
    from semcov.perception.model import load_weights

    out = tmp_path / "loso.json"
    assert perception_main(["loso", "--families", "organic,riverside", "--images", "2", "--steps", "1", "--eval-images", "1",
                            "--threads", "1", "--out", str(out)]) == 0
    rows = json.loads(out.read_text())["rows"]
    for r in rows:
        path = tmp_path / f"unet_without_{r['held_out']}.pt"
        assert r["weights"] == str(path) and load_weights(path) is not None
        prov = json.loads(path.with_suffix(".json").read_text())
        assert prov["leave_one_style_out"]["trained_on"] == r["trained_on"]


def test_confidence_threshold_measured_on_style_families(tmp_path, capsys):
    js = tmp_path / "c.json"
    assert perception_main(["confidence", "--styles", "organic", "--images", "1", "--size", "64", "--threads", "1",
                            "--json", str(js)]) == 0
    doc = json.loads(js.read_text())
    rows = doc["organic"]["rows"]
    assert [r["threshold"] for r in rows][0] == 0.0 and rows[0]["unknown_share"] <= rows[-1]["unknown_share"]
    assert "organic renders 64px through the camera model" in capsys.readouterr().out
    from semcov.perception.confidence import measure
    from semcov.perception.model import load_weights

    with pytest.raises(ValueError, match="degraded cannot apply"):
        measure(load_weights(), [0], 64, degraded=True, style="grid")
    assert perception_main(["confidence", "--styles", "desert", "--images", "1"]) == 2
