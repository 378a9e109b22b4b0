"""The settlement layout: seeded, class shares as described, sizes in metres, hints on their class."""

import cv2
import numpy as np
import pytest

from semcov.core.errors import SemcovError
from semcov.perception.layouts_settlement import settlement_layout

BUILDINGS = (1, 2, 3, 4)


def test_seeded():
    a = settlement_layout(128, 160, seed=5, gsd_m=0.4)
    b = settlement_layout(128, 160, seed=5, gsd_m=0.4)
    c = settlement_layout(128, 160, seed=6, gsd_m=0.4)
    assert a.mask.shape == (128, 160) and a.mask.dtype == np.int16
    for x, y in ((a.mask, b.mask), (a.road, b.road), (a.marking, b.marking), (a.angle, b.angle)):
        assert np.array_equal(x, y)
    assert not np.array_equal(a.mask, c.mask)


def test_class_shares_follow_the_description():
    # 192 px at 0.4 m/px: a 77 m square, a few hundred huts
    shares = []
    for seed in range(4):
        m = settlement_layout(192, 192, seed=seed, gsd_m=0.4).mask
        assert m.min() >= -1 and m.max() <= 9
        shares.append({k: float(np.isin(m, v).mean()) for k, v in
                       {"building": BUILDINGS, "heavy": (3, 4), "vehicle": (5,), "clear": (6,), "blocked": (7,),
                        "tree": (8,), "water": (0,), "pool": (9,), "haze": (-1,)}.items()})
    for s in shares:
        assert 0.08 <= s["building"] <= 0.6  # very many small buildings, but lanes, a road and open lots between
        assert 0.3 <= s["clear"] <= 0.9  # bare ground, lanes and the road make up most of the rest
        assert s["tree"] <= 0.08  # sparse trees
        assert s["water"] <= 0.15  # occasional water
        assert s["haze"] <= 0.05  # light haze
        assert s["vehicle"] <= 0.02  # a few vehicles, on the road only
        assert s["pool"] == 0  # no swimming pools in a settlement
    mean = {k: np.mean([s[k] for s in shares]) for k in shares[0]}
    assert mean["heavy"] / mean["building"] >= 0.15  # heavy damage in parts
    assert mean["blocked"] > 0.005 and mean["tree"] > 0.001 and mean["vehicle"] > 0


def _median_building_px(size: int, gsd: float) -> float:
    areas = []
    for seed in range(3):
        m = settlement_layout(size, size, seed=seed, gsd_m=gsd).mask
        n, _, stats, _ = cv2.connectedComponentsWithStats(np.isin(m, BUILDINGS).astype(np.uint8), connectivity=4)
        areas += stats[1:, cv2.CC_STAT_AREA].tolist()
    return float(np.median(areas))


def test_building_sizes_scale_with_gsd():
    # the same 51 m of ground at 0.2 and at 0.4 m/px: huts are 3-8 m, so 7-40 px on a side at 0.4,
    # where rounding the outline to whole pixels adds up to about half a pixel all round (~15 % of
    # the area of a median hut, half that at 0.2); the ratio is 4 within that
    fine, coarse = _median_building_px(256, 0.2), _median_building_px(128, 0.4)
    assert 3.0 <= fine / coarse <= 5.0
    assert 3 * 3 / 0.4 ** 2 * 0.7 <= coarse <= 8 * 8 / 0.4 ** 2  # 3-8 m on a side, smaller huts 0.7x


def test_hints_lie_on_their_class():
    for seed in range(3):
        lay = settlement_layout(160, 160, seed=seed, gsd_m=0.3)
        assert lay.road.any()
        assert np.all(lay.mask[lay.road] == 6)
        assert not (lay.marking & ~lay.road).any()
        assert np.all(lay.angle[~np.isin(lay.mask, BUILDINGS)] == 0)
        assert lay.fields is None


@pytest.mark.parametrize("h, w, gsd", [(8, 64, 0.25), (64, 15, 0.25), (64, 64, 0.0), (64, 64, -0.3)])
def test_bad_sizes_raise(h, w, gsd):
    with pytest.raises(SemcovError):
        settlement_layout(h, w, seed=0, gsd_m=gsd)
