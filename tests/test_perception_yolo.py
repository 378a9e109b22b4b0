"""YOLO adapter pieces that need no ultralytics: instance composition, polygon export, the error
when the extra is missing. The adapter itself is proved by `make test-yolo`."""

import importlib.util

import cv2
import numpy as np
import pytest

from semcov.core.errors import SemcovError
from semcov.perception.yolo import compose_instances, export_dataset, mask_to_instances


def test_most_confident_instance_wins_and_class_map_applies():
    masks = np.zeros((3, 6, 6), bool)
    masks[0, :4, :4] = True
    masks[1, 2:, 2:] = True
    masks[2, 0, 5] = True
    out = compose_instances(masks, classes=np.array([1, 6, 3]), confidences=np.array([0.9, 0.4, 0.8]))
    assert out[3, 3] == 1 and out[5, 5] == 6 and out[0, 5] == 3 and out[5, 0] == -1
    mapped = compose_instances(masks, np.array([1, 6, 3]), np.array([0.9, 0.4, 0.8]), class_map={1: 4, 6: 7})
    assert mapped[0, 0] == 4 and mapped[5, 5] == 7 and mapped[0, 5] == -1  # class 3 unmapped: dropped


def test_polygons_reproduce_the_mask():
    mask = np.full((64, 80), 6, np.int16)
    mask[10:30, 10:40] = 1
    cv2.circle(mask, (60, 45), 10, 8, -1)
    mask[50:60, 5:9] = -1
    inst = mask_to_instances(mask)
    assert {c for c, _ in inst} == {1, 6, 8}
    canvas = np.full(mask.shape, -1, np.int16)
    for cls in (6, 1, 8):  # background class first, as YOLO-style painting would
        for c, poly in inst:
            if c == cls:
                pts = np.round(poly * [80, 64]).astype(np.int32)
                cv2.fillPoly(canvas, [pts], int(c))
    for cls in (1, 8):
        a, b = canvas == cls, mask == cls
        assert (a & b).sum() / (a | b).sum() > 0.85
    assert all(((p >= 0) & (p <= 1)).all() for _, p in inst)


def test_export_writes_a_yolo_dataset(tmp_path):
    data = export_dataset(tmp_path, n_train=2, n_val=1, size=64)
    text = data.read_text()
    assert "train: images/train" in text and "9: pool" in text
    labels = sorted((tmp_path / "labels" / "train").glob("*.txt"))
    assert len(labels) == 2 and len(list((tmp_path / "images" / "val").glob("*.png"))) == 1
    first = labels[0].read_text().splitlines()[0].split()
    assert 0 <= int(first[0]) <= 9 and len(first) >= 7 and len(first) % 2 == 1


@pytest.mark.skipif(importlib.util.find_spec("ultralytics") is not None, reason="ultralytics is installed here")
def test_missing_extra_is_a_clear_error(tmp_path):
    from semcov.perception.segmenters import get_segmenter

    with pytest.raises(SemcovError, match="requirements-yolo.txt"):
        get_segmenter("yolo", weights=str(tmp_path / "w.pt"))
