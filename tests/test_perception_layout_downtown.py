"""The downtown layout: a rotated street grid of avenues and narrow streets, blocks of large
buildings, parking lots, plaza or park, collapsed blocks with rubble, flooded streets in some scenes."""

import numpy as np
import pytest

from semcov.core.errors import SemcovError
from semcov.perception.layouts import BLOCKED, CLEAR, TREE, VEHICLE, WATER
from semcov.perception.layouts_downtown import downtown_layout

BUILDING = (1, 2, 3, 4)


def test_downtown_is_seeded_labelled_and_hints_only_road_pixels():
    a = downtown_layout(96, 128, seed=3, gsd_m=0.4)
    b = downtown_layout(96, 128, seed=3, gsd_m=0.4)
    c = downtown_layout(96, 128, seed=4, gsd_m=0.4)
    assert np.array_equal(a.mask, b.mask) and not np.array_equal(a.mask, c.mask)
    assert a.mask.shape == (96, 128) and a.mask.dtype == np.int16
    for lay in (a, c):
        assert set(np.unique(lay.mask)) <= set(range(-1, 10))
        assert (lay.mask[lay.road] == CLEAR).all() and (lay.mask[lay.marking] == CLEAR).all()
        assert (lay.angle[~np.isin(lay.mask, BUILDING)] == 0).all()
    with pytest.raises(SemcovError, match="gsd_m"):
        downtown_layout(64, 64, seed=0, gsd_m=0.0)
    with pytest.raises(SemcovError, match="16x16"):
        downtown_layout(8, 64, seed=0)


def test_downtown_class_shares_are_a_dense_city_centre():
    masks = [downtown_layout(160, 160, seed=s, gsd_m=0.4).mask for s in range(8)]  # 64 m x 64 m each
    stack = np.stack(masks)
    share = {k: (stack == k).mean() for k in range(-1, 10)}
    buildings = np.isin(stack, BUILDING).mean()
    # blocks 40-120 m, most of each filled with buildings, streets 8-25 m plus 2-5 m pavements
    assert 0.15 < buildings < 0.7
    assert 0.25 < share[CLEAR] < 0.75  # streets, pavements, lots, plaza / park, courtyards
    assert 0.005 < share[VEHICLE] < 0.1  # kerbside, lanes, parking rows
    assert share[TREE] < 0.12  # street trees and the park only
    assert share[WATER] < 0.15 and share[BLOCKED] < 0.1 and share[-1] < 0.03  # light haze
    assert sum(np.isin(m, BUILDING).any() for m in masks) >= 7
    # rubble only in some scenes, next to collapsed (totally destroyed) buildings
    for m in masks:
        if (m == BLOCKED).any():
            assert (m == 4).any()


def test_downtown_buildings_scale_with_gsd():
    # The same 64 m x 64 m of ground at 0.2 and 0.4 m/px: geometry is drawn in metres from
    # generators that do not depend on the resolution, so pixel areas scale with 1/gsd^2 = 4x.
    # Outlines are filled with sub-pixel corners; a footprint gains or loses about half a pixel
    # along its perimeter: for the smallest (15 m x 15 m, minus 0.5-2 m gaps) ~7% at 0.4 m/px and
    # ~3.5% at 0.2 m/px, courtyards add perimeter; haze and the rubble edge move too: 4 x (1 +- 0.12).
    ratios = []
    for seed in range(6):
        area = {gsd: np.isin(downtown_layout(n, n, seed=seed, gsd_m=gsd).mask, BUILDING).sum() for gsd, n in ((0.2, 320), (0.4, 160))}
        if area[0.4] > 0:
            ratios.append(area[0.2] / area[0.4])
    assert len(ratios) >= 4
    assert 3.5 < np.median(ratios) < 4.5
