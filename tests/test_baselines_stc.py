"""STC: the tour covers every cell of a connected region, with 4-connected steps, from the root."""

import numpy as np
from hypothesis import given, settings, strategies as st

from semcov.planning.baselines.common import label_components
from semcov.planning.baselines.stc import kruskal_tree, stc_path, tree_component


def _region(seed: int, rows: int, cols: int, density: float) -> np.ndarray:
    rng = np.random.default_rng(seed)
    mask = rng.random((rows, cols)) < density
    labels, n = label_components(mask)
    if n == 0:
        mask[rows // 2, cols // 2] = True
        return mask
    sizes = np.bincount(labels.ravel())[1:]
    return labels == 1 + int(np.argmax(sizes))


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 10_000), st.integers(1, 13), st.integers(1, 13), st.floats(0.4, 1.0))
def test_stc_covers_region(seed, rows, cols, density):
    region = _region(seed, rows, cols, density)
    cells = np.argwhere(region)
    root = tuple(cells[seed % len(cells)])
    path, sub_moves = stc_path(region, root)
    n = int(region.sum())
    assert sub_moves == 4 * n  # every sub-cell of every cell once
    assert tuple(path[0]) == root and tuple(path[-1]) == root
    if len(path) > 1:
        assert (np.abs(np.diff(path, axis=0)).sum(axis=1) == 1).all()
    covered = np.zeros_like(region)
    covered[path[:, 0], path[:, 1]] = True
    assert (covered == region).all()
    assert len(path) - 1 == 2 * (n - 1)  # each tree edge crossed twice


def test_kruskal_tree_spans_a_region_with_holes():
    region = np.ones((7, 9), dtype=bool)
    region[2:5, 3:6] = False
    region[0, 0] = False
    bits = kruskal_tree(region)
    edges = int(np.unpackbits(bits[..., None], axis=-1).sum())
    assert edges == region.sum() - 1
    assert (tree_component(bits, region, (6, 8)) == region).all()
