"""Robustness options: clean water and warped (curved-road) renders, photometric and rotation
augmentation, and the evaluate command on those styles."""

import numpy as np
import pytest

from semcov.core.errors import SemcovError
from semcov.perception.__main__ import main as perception_main
from semcov.perception.augment import photometric, rotate
from semcov.perception.data import render_sample, render_set, sample_style
from semcov.perception.render import WATER, render_scene
from semcov.perception.train import IGNORE, TrainConfig, _batch, targets_for, train_model
from semcov.perception.model import UNetConfig
from semcov.maps.scenes import SceneParams

FLOODED = SceneParams(flood_share=0.25)


def test_clean_water_is_blue_green_and_muddy_is_olive():
    muddy, mask = render_scene(128, 128, seed=5, params=FLOODED)
    clean, mask2 = render_scene(128, 128, seed=5, params=FLOODED, water_style="clean")
    assert np.array_equal(mask, mask2) and (mask == WATER).mean() > 0.05
    m = muddy[mask == WATER].mean(axis=0)
    c = clean[mask == WATER].mean(axis=0)
    assert m[0] > m[2]  # olive: more red than blue
    assert c[2] > c[0] + 30 and c[1] > c[0] + 30  # blue-green
    with pytest.raises(SemcovError, match="water_style"):
        render_scene(32, 32, seed=5, water_style="pink")


def test_warp_bends_the_layout_and_keeps_labels_exact():
    straight, mask0 = render_scene(160, 160, seed=9)
    image, mask = render_scene(160, 160, seed=9, warp_m=6.0)
    again, mask_again = render_scene(160, 160, seed=9, warp_m=6.0)
    assert np.array_equal(image, again) and np.array_equal(mask, mask_again)  # seeded
    assert mask.shape == (160, 160) and set(np.unique(mask)) <= set(np.unique(mask0))
    assert (mask != mask0).mean() > 0.1  # the layout moved
    rows_all_road = ((mask == 6).mean(axis=1) > 0.98).sum()
    assert rows_all_road <= ((mask0 == 6).mean(axis=1) > 0.98).sum()  # fewer straight full-width road rows


def test_default_styles_reproduce_the_training_renders():
    a = render_sample(123, 64)
    b = render_sample(123, 64, water_style="muddy", warp_m=0.0)
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
    assert sample_style(1) == ("muddy", 0.0)
    styles = {sample_style(s, 0.5, 4.0)[0] for s in range(20)}
    assert styles == {"muddy", "clean"}
    images, masks = render_set(range(2), 64, clean_water_share=1.0, warp_max_m=3.0)
    assert images.shape == (2, 64, 64, 3) and masks.shape == (2, 64, 64)


def test_photometric_augmentation_is_seeded_and_keeps_shape():
    image, _ = render_sample(7, 64)
    a = photometric(image, np.random.default_rng(0))
    b = photometric(image, np.random.default_rng(0))
    assert np.array_equal(a, b) and a.shape == image.shape and a.dtype == np.uint8
    changed = [not np.array_equal(photometric(image, np.random.default_rng(s)), image) for s in range(10)]
    assert sum(changed) >= 8


def test_rotation_keeps_labels_and_ignores_the_new_border():
    image, mask = render_sample(8, 64)
    im, lab = rotate(image, mask, 45.0, border_label=IGNORE)
    assert im.shape == image.shape and lab.shape == mask.shape
    assert lab[0, 0] == IGNORE and set(np.unique(lab)) <= set(np.unique(mask)) | {IGNORE}
    targets = [targets_for(mask, 10, "ignore")]
    x, y = _batch([image], targets, np.random.default_rng(3), 8, 64, augment=True)
    assert x.shape == (8, 3, 64, 64) and y.shape == (8, 64, 64) and float(x.max()) <= 1.0
    assert set(np.unique(y.numpy())) <= set(np.unique(targets[0])) | {IGNORE}


def test_augmented_training_runs_and_is_deterministic():
    images, masks = render_set(range(7100, 7103), 64)
    cfg = TrainConfig(steps=4, batch=2, crop=64, seed=1, threads=1, augment=True, unlabelled="ignore")
    small = UNetConfig(widths=(8, 8, 8, 8))
    _, l1, _ = train_model(images, masks, cfg, small)
    _, l2, _ = train_model(images, masks, cfg, small)
    assert l1 == pytest.approx(l2, rel=1e-4) and len(l1) == 4  # same batches; float sums may differ in the last bits


def test_evaluate_on_out_of_style_renders(capsys):
    assert perception_main(["evaluate", "--images", "1", "--size", "64", "--threads", "1", "--water", "clean",
                            "--warp", "4", "--degrade"]) == 0
    assert "clean water, warp 4.0 m, blur+JPEG" in capsys.readouterr().out


def test_render_training_command_with_style_options(tmp_path, capsys):
    out = tmp_path / "w.pt"
    assert perception_main(["train", "--images", "2", "--size", "64", "--crop", "64", "--batch", "2", "--steps", "2",
                            "--threads", "1", "--eval-images", "1", "--eval-size", "64", "--clean-water", "0.5",
                            "--warp-max", "3", "--augment", "--out", str(out)]) == 0
    import json

    prov = json.loads(out.with_suffix(".json").read_text())
    assert prov["data"]["clean_water_share"] == 0.5 and prov["data"]["warp_max_m"] == 3.0
    assert prov["train"]["unlabelled"] == "no_terrain" and prov["train"]["augment"] is True
    assert "held-out generated images" in capsys.readouterr().out
