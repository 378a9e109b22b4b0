"""Style families beyond the street grid: vector layouts (curved roads, rotated houses, rivers,
farmland), realistic materials, the seeded camera model, and leave-one-style-out evaluation."""

import hashlib
import json
import math
from dataclasses import replace

import cv2
import numpy as np
import pytest

from semcov.core.errors import SemcovError
from semcov.perception.__main__ import main as perception_main
from semcov.perception.layouts import CLEAR, TREE, WATER, organic_layout, riverside_layout, rural_layout
from semcov.perception.render import AerialStyle, LayoutHints, render_aerial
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


@pytest.mark.parametrize("draw", [organic_layout, riverside_layout, rural_layout])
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


def test_rural_layout_is_farmland_of_parcels_with_farmsteads_and_trees():
    masks, field_shares = [], []
    for seed in range(6):
        lay = rural_layout(192, 192, seed=seed, gsd_m=0.3)
        assert lay.fields is not None and lay.fields.shape == lay.mask.shape and lay.fields.dtype == np.int16
        # parcel ids mark open land only, never pavement; 0 (margins, yards, tracks) is not a field
        assert (lay.mask[lay.fields > 0] == CLEAR).all() and not (lay.road & (lay.fields > 0)).any()
        masks.append(lay.mask)
        field_shares.append((lay.fields > 0).mean())
    stack = np.stack(masks)
    assert (stack == CLEAR).mean() > 0.6 and np.mean(field_shares) > 0.3  # fields and open land dominate
    assert sum(np.isin(m, BUILDING).any() for m in masks) >= 5  # a farmstead in (nearly) every scene
    assert sum((m == TREE).any() for m in masks) >= 4
    assert max(int(rural_layout(192, 192, seed=s, gsd_m=0.3).fields.max()) for s in range(2)) >= 2  # several parcels
    assert organic_layout(64, 64, seed=1).fields is None  # the other layouts carry no parcels


def test_rural_buildings_are_sized_in_metres_at_any_resolution():
    # The same 80 m x 80 m of ground at 0.2 and 0.4 m/px: farmsteads, tracks and haze draw from
    # generators of their own, so the same seed gives the same barns and houses in metres.
    ratios = []
    for seed in range(6):
        area = {}
        for gsd, n in ((0.2, 400), (0.4, 200)):
            mask = rural_layout(n, n, seed=seed, gsd_m=gsd).mask
            area[gsd] = np.isin(mask, BUILDING).sum()
            for a, (_, (w, h), _) in _interior_components(np.isin(mask, BUILDING)):
                if a * gsd**2 > 30:  # whole footprints, not haze slivers: houses 8-14 m x 7-11 m, barns 15-40 m x 10-20 m
                    assert max(w, h) * gsd < 40.5 and min(w, h) * gsd < 20.5
        assert area[0.4] > 0
        ratios.append(area[0.2] / area[0.4])
    # Pixel areas scale with 1/gsd^2 = 4x. Rasterisation moves a footprint's area by about half a
    # pixel along its perimeter: for the smallest house (8 m x 7 m) ~11% at 0.4 m/px and ~5% at
    # 0.2 m/px, so 4 x (1 +- 0.16). A candidate spot can fit at one resolution only (the 3 m
    # clearance rounds to whole pixels), which changes a scene's buildings: hence the median.
    assert 3.4 < np.median(ratios) < 4.6


def test_field_texture_changes_field_pixels_not_the_mask():
    lay = rural_layout(128, 128, seed=1, gsd_m=0.2)
    style = AerialStyle(materials="real", sensor_noise=False)
    plain = render_aerial(lay.mask, seed=5, gsd_m=0.2, style=style, hints=replace(lay.hints(), fields=None))
    crops = render_aerial(lay.mask, seed=5, gsd_m=0.2, style=style, hints=lay.hints())
    field = lay.fields > 0
    assert field.mean() > 0.2
    assert np.abs(plain[field].astype(int) - crops[field]).mean() > 5
    # off the fields only shadows could differ, and shadows do not depend on the fields
    assert np.array_equal(plain[~field], crops[~field])
    image, mask = render_family(3, 96, "rural")
    assert np.array_equal(mask, rural_layout(96, 96, seed=3, gsd_m=_gsd(3)).mask) and image.shape == (96, 96, 3)
    with pytest.raises(SemcovError, match="fields"):
        render_aerial(lay.mask, seed=1, hints=LayoutHints(fields=lay.fields[:10]))


def _gsd(seed: int) -> float:
    from semcov.perception.styles import sample_gsd_m

    return sample_gsd_m(seed, "rural")


# sha256 of render_family(seed, 128, family, camera=True) image + mask bytes, measured before the
# rural family (and the renderer's `fields` argument) was added: those families must render as before.
BEFORE_RURAL = {
    ("grid", 11): "402ac3162f2b321bc0346f4311b1bdb4fbb67c2d3eb2f94b4e4f429a343f9612",
    ("grid", 12): "639be9a0229c76bf0900a40c2f19d27efa0b1bbbd1ee1c2de40bee662b7ac8fa",
    ("organic", 11): "bc4730740e80d34f63876c2e70b12a19b708d7c41cb1d937e4849ae01e57974f",
    ("organic", 12): "07ce724c499a147bc3e1725ef00d2643e15c6c7ece66ac1a7ba3e3fee3eb0232",
    ("riverside", 11): "b995632ef4dfa2f9924afac3c7bc3d887b7e77fe830bd0cfb5dea8d7df77457c",
    ("riverside", 12): "12754def0f18c46fb09980e09146583d4821e36ddbdf46ef067b23e2242179fa",
}


@pytest.mark.parametrize("family,seed", sorted(BEFORE_RURAL))
def test_other_families_render_byte_identical_to_before_the_rural_family(family, seed):
    image, mask = render_family(seed, 128, family, camera=True)
    assert hashlib.sha256(image.tobytes() + mask.tobytes()).hexdigest() == BEFORE_RURAL[(family, seed)]


def test_real_materials_change_the_look_not_the_labels_and_tile_stays_as_it_was():
    lay = organic_layout(128, 128, seed=2, gsd_m=0.25)
    road = LayoutHints(road_mask=lay.road)
    tile = render_aerial(lay.mask, seed=11, gsd_m=0.25, hints=road)
    tile_again = render_aerial(lay.mask, seed=11, gsd_m=0.25, hints=road, style=AerialStyle(materials="tile"))
    real = render_aerial(lay.mask, seed=11, gsd_m=0.25, style=AerialStyle(materials="real"),
                         hints=LayoutHints(road_mask=lay.road, marking=lay.marking, building_angle=lay.angle))
    assert np.array_equal(tile, tile_again)  # the default is the tile look, drawn as before
    assert real.shape == tile.shape and not np.array_equal(real, tile)
    if lay.marking.any():  # markings are brighter than the asphalt around them
        road_only = lay.road & ~cv2.dilate(lay.marking.astype(np.uint8), np.ones((5, 5), np.uint8)).astype(bool)
        assert real[lay.marking].mean() > real[road_only].mean() + 20
    with pytest.raises(SemcovError, match="materials"):
        render_aerial(lay.mask, seed=1, style=AerialStyle(materials="photo"))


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
    assert perception_main(["loso", "--families", "organic,riverside,grid", "--held", "riverside", "--images", "2",
                            "--steps", "1", "--eval-images", "1", "--threads", "1", "--out", str(out)]) == 0
    rows = json.loads(out.read_text())["rows"]
    assert [(r["held_out"], r["trained_on"]) for r in rows] == [("riverside", ["organic", "grid"])]  # --held: one model
    assert not (tmp_path / "unet_without_organic.pt").exists()
    assert perception_main(["loso", "--families", "organic,grid", "--held", "rural"]) == 2  # not among --families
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
