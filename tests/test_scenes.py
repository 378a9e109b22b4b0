import numpy as np
import pytest

from semcov.core.errors import SemcovError
from semcov.maps.scenes import SceneParams, generate_grid, generate_mask


def test_same_seed_same_scene_other_seed_other_scene():
    a = generate_mask(20, 20, seed=5)
    assert np.array_equal(a, generate_mask(20, 20, seed=5))
    assert not np.array_equal(a, generate_mask(20, 20, seed=6))


def test_scene_has_post_disaster_content_and_some_unknown():
    share = np.mean([np.bincount(generate_mask(24, 24, seed=s).ravel() + 1, minlength=11) for s in range(6)], axis=0)
    share = share / share.sum()
    unknown, classes = share[0], share[1:]
    assert 0.002 < unknown < 0.06
    assert (classes[[0, 1, 2, 3, 4, 5, 6, 7, 8]] > 0).all()  # water, 4 damage levels, vehicle, road, debris, trees
    assert classes[6] > 0.3  # roads and open land dominate


def test_any_size_and_grid_from_scene():
    grid, mask = generate_grid(7, 31, seed=1, pixels_per_cell=3, cell_size_m=2.5)
    assert mask.shape == (21, 93) and grid.shape == (7, 31) and grid.cell_size_m == 2.5
    assert grid.pixel_counts is not None


def test_bad_scene_parameters():
    with pytest.raises(SemcovError, match="unknown scene parameters"):
        SceneParams.from_dict({"trees": 3})
    with pytest.raises(SemcovError, match="rows and cols >= 2"):
        generate_mask(1, 5, seed=0)
