import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from semcov.core.errors import SemcovError
from semcov.core.grid import SemanticGrid, grid_from_mask

GROUND = {6, 7, 8}


def naive_dominant(mask, rows, cols, k=10):
    h, w = mask.shape
    out = np.full((rows, cols), -1)
    for r in range(rows):
        for c in range(cols):
            block = mask[[y for y in range(h) if y * rows // h == r]][:, [x for x in range(w) if x * cols // w == c]]
            labels = block[(block >= 0) & (block < k)]
            if labels.size:
                counts = np.bincount(labels, minlength=k)
                out[r, c] = int(np.argmax(counts))  # first max = smallest id
    return out


def test_dominant_class_ties_and_unknown():
    mask = np.array(
        [
            [6, 6, 0, 0],
            [6, 1, 0, -1],
            [255, 255, 7, 8],
            [255, 255, 8, 7],
        ]
    )
    grid = grid_from_mask(mask, 2, 2)
    assert grid.classes.tolist() == [[6, 0], [-1, 7]]  # 7/8 tie -> smaller id
    assert grid.known.tolist() == [[True, True], [False, True]]


def test_impurity_and_hidden_fraction_by_hand():
    # left cell: 3 road + 1 water (dominant road, 1 hidden non-traversable pixel for ground)
    # right cell: 4 building (pure, dominant outside the ground set -> nothing hidden)
    mask = np.array([[6, 6, 1, 1], [6, 0, 1, 1]])
    grid = grid_from_mask(mask, 1, 2)
    assert grid.impurity_map().tolist() == [[0.25, 0.0]]
    assert grid.impurity() == pytest.approx(1 / 8)
    assert grid.hidden_fraction_map(GROUND).tolist() == [[0.25, 0.0]]
    assert grid.hidden_fraction(GROUND) == pytest.approx(1 / 8)
    # for the UAV set water is admitted, so nothing is hidden in the left cell
    assert grid.hidden_fraction({0, 1, 2, 3, 4, 5, 6, 7, 9}) == 0.0


@settings(max_examples=60, deadline=None)
@given(
    h=st.integers(1, 24),
    w=st.integers(1, 24),
    seed=st.integers(0, 10_000),
    data=st.data(),
)
def test_aggregation_matches_naive_loop(h, w, seed, data):
    rows = data.draw(st.integers(1, h))
    cols = data.draw(st.integers(1, w))
    mask = np.random.default_rng(seed).integers(-1, 12, size=(h, w))
    grid = grid_from_mask(mask, rows, cols)
    assert np.array_equal(grid.classes, naive_dominant(mask, rows, cols))
    assert grid.pixel_counts.sum() == ((mask >= 0) & (mask < 10)).sum()


def test_bad_masks_and_grids_raise():
    with pytest.raises(SemcovError, match="2-D"):
        grid_from_mask(np.zeros((2, 2, 3), int), 1, 1)
    with pytest.raises(SemcovError, match="between 1x1"):
        grid_from_mask(np.zeros((4, 4), int), 5, 1)
    with pytest.raises(SemcovError, match="integer"):
        SemanticGrid(np.zeros((2, 2), float))
    with pytest.raises(SemcovError, match="fidelity"):
        SemanticGrid(np.zeros((2, 2), int)).impurity()


def test_cell_centres_in_metres():
    grid = SemanticGrid(np.zeros((3, 4), int), cell_size_m=2.0)
    xy = grid.cell_center_m(np.array([0, 2]), np.array([0, 3]))
    assert xy.tolist() == [[1.0, 5.0], [7.0, 1.0]]  # row 0 is the top (north) edge
