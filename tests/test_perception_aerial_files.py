"""Aerial image files as users have them. Orthomosaics with transparent no-data: the pixels outside
the survey are unlabelled whatever the segmenter reads in them, cells mostly outside it are unknown
(no robot is sent there), and an image without alpha, or with every pixel opaque, is segmented as
before. 16-bit files are read over their full range; 12-bit data in a 16-bit file, and float pixels,
are refused rather than read nearly black."""

import cv2
import numpy as np
import pytest

from semcov.core.errors import SemcovError

from semcov.perception.__main__ import main as perception_main
from semcov.perception.segmenters import read_aerial, read_label_mask, write_label_mask
from semcov.perception.styles import render_family
from semcov.pipeline import world_from_dict


@pytest.fixture()
def survey(tmp_path):
    """A 128 x 128 render whose right 40 columns are transparent (black, alpha 0): an 8 x 8 grid of
    16 px cells has columns 0-4 inside, 5 on the edge (8 of 16 px columns inside), 6-7 outside."""
    image, mask = render_family(4_000_400, 128, "organic", camera=True)
    bgra = cv2.cvtColor(image, cv2.COLOR_RGB2BGRA)
    bgra[:, 88:, :3] = 0
    bgra[:, 88:, 3] = 0
    cv2.imwrite(str(tmp_path / "ortho.png"), bgra)
    cv2.imwrite(str(tmp_path / "opaque.png"), cv2.cvtColor(image, cv2.COLOR_RGB2BGRA))
    cv2.imwrite(str(tmp_path / "plain.jpg"), image[:, :, ::-1])
    write_label_mask(tmp_path / "truth.png", mask)
    return tmp_path


def _doc(path: str, **image) -> dict:
    return {"name": "ortho", "cell_size_m": 2.0, "map": {"image": {"path": path, "rows": 8, "cols": 8, **image}},
            "robots": [{"name": "u", "platform": "uav", "start": [0, 0], "capabilities": "uav"}]}


def test_coverage_is_read_from_alpha_only(survey):
    image, covered = read_aerial(survey / "ortho.png")
    assert covered is not None and covered[:, :88].all() and not covered[:, 88:].any()
    opaque, none = read_aerial(survey / "opaque.png")  # every pixel opaque
    assert none is None and np.array_equal(opaque[:, :88], image[:, :88])
    assert read_aerial(survey / "plain.jpg")[1] is None
    grey, none = read_aerial(survey / "truth.png")  # single channel: three equal channels
    assert none is None and grey.shape == (128, 128, 3) and (grey[..., 0] == grey[..., 2]).all()


def test_16_bit_files_are_read_over_their_full_range_and_12_bit_data_is_refused(survey):
    image, _ = read_aerial(survey / "plain.jpg")
    bgr16 = image[:, :, ::-1].astype(np.uint16) * 257  # the same picture in 16 bits
    cv2.imwrite(str(survey / "full16.png"), bgr16)
    cv2.imwrite(str(survey / "full16.tif"), np.dstack([bgr16, np.full(image.shape[:2], 65535, np.uint16)]))
    for name in ("full16.png", "full16.tif"):
        same, covered = read_aerial(survey / name)
        assert np.array_equal(same, image) and covered is None
    cv2.imwrite(str(survey / "twelve.png"), (image[:, :, ::-1].astype(np.uint16) * 16))  # at most 4080: 12-bit data
    with pytest.raises(SemcovError, match=r"twelve.png is a 16-bit image whose largest value is \d+: its data does not use the 16-bit"):
        read_aerial(survey / "twelve.png", "map.image.path")
    cv2.imwrite(str(survey / "float.tif"), image.astype(np.float32) / 255)
    with pytest.raises(SemcovError, match="float32 pixels"):
        read_aerial(survey / "float.tif")


@pytest.mark.parametrize("segmenter", [{"segmenter": "unet", "min_confidence": 0}, {"segmenter": "mask", "mask": "truth.png"}])
def test_no_data_pixels_are_unlabelled_and_cells_outside_unknown(survey, segmenter):
    world = world_from_dict(_doc("ortho.png", **segmenter), base_dir=survey)
    assert (world.mask[:, 88:] == -1).all()
    classes = world.grid.classes
    assert (classes[:, 6:] == -1).all()  # wholly outside the survey
    assert (classes[:, :5] >= 0).sum() >= 36  # inside: segmented (a few cells may be all "no terrain")
    edge = world.mask[:, 80:96]  # column 5: 8 px inside, 8 outside; known only where one class has >= 8 px of 16 x 16
    assert world.perception.no_data_pixel_share == pytest.approx(40 / 128)
    opaque = world_from_dict(_doc("opaque.png", **segmenter), base_dir=survey)
    assert opaque.perception.no_data_pixel_share is None and "no_data_pixel_share" not in opaque.perception.to_json()
    assert (opaque.mask[:, 88:] >= 0).any()  # the same pixels, opaque, are segmented
    for r in range(8):
        cell = edge[16 * r : 16 * r + 16]
        counts = np.bincount(cell[cell >= 0], minlength=10)
        assert (classes[r, 5] >= 0) == (counts.max() >= (cell < 0).sum())


def test_segment_leaves_transparent_pixels_unlabelled(survey, capsys):
    assert perception_main(["segment", str(survey / "ortho.png"), str(survey / "out.png")]) == 0
    out = read_label_mask(survey / "out.png")
    assert (out[:, 88:] == -1).all() and (out[:, :88] >= 0).mean() > 0.5
    assert "31.2 % of the pixels are transparent (no data)" in capsys.readouterr().out
