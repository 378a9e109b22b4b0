"""Synthetic aerial renderer: determinism, exact labels, class appearance."""

import numpy as np
import pytest

from semcov.core.errors import SemcovError
from semcov.perception.data import render_sample, sample_settings, training_target
from semcov.perception.render import AerialStyle, render_aerial, render_scene
from semcov.maps.scenes import SceneParams, generate_mask


def test_same_seed_same_image_and_labels_are_the_scene():
    a_img, a_mask = render_scene(96, 128, seed=5, gsd_m=0.25)
    b_img, b_mask = render_scene(96, 128, seed=5, gsd_m=0.25)
    assert a_img.shape == (96, 128, 3) and a_img.dtype == np.uint8
    assert np.array_equal(a_img, b_img) and np.array_equal(a_mask, b_mask)
    expected = generate_mask(6, 8, seed=5, pixels_per_cell=16)[:96, :128]  # 4 m cells at 0.25 m/px
    assert np.array_equal(a_mask, expected)
    c_img, _ = render_scene(96, 128, seed=6, gsd_m=0.25)
    assert not np.array_equal(a_img, c_img)


def test_rendering_does_not_change_labels_and_colours_follow_classes():
    mask = np.full((64, 96), 6, dtype=np.int16)
    mask[:, :16] = 0  # flood water
    mask[8:24, 40:56] = 9  # pool
    mask[40:60, 20:50] = 8  # tree
    mask[30:34, 70:90] = -1  # occlusion
    img = render_aerial(mask, seed=1, gsd_m=0.25, style=AerialStyle(shadows=False, sensor_noise=False)).astype(float)
    inner_pool = img[12:20, 44:52].reshape(-1, 3).mean(0)
    water = img[:, 2:14].reshape(-1, 3).mean(0)
    tree = img[44:56, 24:46].reshape(-1, 3).mean(0)
    assert inner_pool[2] > inner_pool[0] + 60  # pools are bright blue
    assert water[2] < water[0]  # flood water is muddy (more red than blue)
    assert tree[1] > tree[0] and tree[1] > tree[2]  # canopy is green
    assert img[31, 75:85].mean() > 150  # haze over unlabelled patches


def test_damage_levels_look_different():
    means = []
    for level in (1, 2, 3, 4):
        mask = np.full((64, 64), 6, dtype=np.int16)
        mask[8:56, 8:56] = level
        img = render_aerial(mask, seed=3, gsd_m=0.2, style=AerialStyle(shadows=False, sensor_noise=False)).astype(float)
        roof = img[12:52, 12:52]
        means.append((roof.std(axis=(0, 1)).mean(), np.abs(np.diff(roof, axis=1)).mean()))
    texture = [m[1] for m in means]
    assert texture[3] > texture[0]  # rubble is far busier than an intact roof


def test_bad_inputs():
    with pytest.raises(SemcovError, match="gsd_m"):
        render_aerial(np.zeros((8, 8), np.int16), seed=0, gsd_m=0)
    with pytest.raises(SemcovError, match="2-D integer"):
        render_aerial(np.zeros((8, 8), float), seed=0)
    with pytest.raises(SemcovError, match="at least 8x8"):
        render_scene(4, 40, seed=0)


def test_samples_vary_and_targets_map_unlabelled():
    g1, c1, p1 = sample_settings(1)
    g2, c2, p2 = sample_settings(2)
    assert (g1, p1) != (g2, p2) and isinstance(p1, SceneParams)
    img, mask = render_sample(3, 64)
    assert img.shape == (64, 64, 3) and mask.shape == (64, 64)
    t = training_target(np.array([[-1, 0, 9, 12]]))
    assert t.tolist() == [[10, 0, 9, 10]]
