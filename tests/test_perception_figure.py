"""`segment --figure`: the image beside its predicted classes, with pixel shares that add up."""

import cv2
import numpy as np

from semcov.perception.__main__ import main
from semcov.perception.imagefiles import UNKNOWN_RGB, label_rgb, label_shares
from semcov.perception.render import render_scene
from semcov.core.taxonomy import DEFAULT_CLASSES


def test_shares_and_colours_follow_the_mask():
    mask = np.array([[0, 0, 6, -1], [6, 6, 8, -1]], dtype=np.int16)
    shares = label_shares(mask)
    assert shares["water"] == 25.0 and shares["clear_road"] == 37.5 and shares["tree"] == 12.5 and shares["unknown"] == 25.0
    assert abs(sum(shares.values()) - 100.0) < 1e-9
    rgb = label_rgb(mask)
    colour = {c.id: c.color for c in DEFAULT_CLASSES}
    assert tuple(rgb[0, 0]) == colour[0] and tuple(rgb[1, 2]) == colour[8] and tuple(rgb[0, 3]) == UNKNOWN_RGB


def test_segment_writes_the_mask_and_the_figure(tmp_path, capsys):
    image, _ = render_scene(96, 128, seed=5)
    cv2.imwrite(str(tmp_path / "img.png"), image[:, :, ::-1])
    code = main(["segment", str(tmp_path / "img.png"), str(tmp_path / "mask.png"), "--figure", str(tmp_path / "fig.png")])
    assert code == 0
    mask = cv2.imread(str(tmp_path / "mask.png"), cv2.IMREAD_UNCHANGED)
    fig = cv2.imread(str(tmp_path / "fig.png"))
    assert mask.shape == (96, 128) and fig is not None and fig.shape[1] > 2 * 128
    printed = capsys.readouterr().out
    unknown = 100.0 * (mask == 255).mean()
    assert f"unknown {unknown:.1f}" in printed or unknown == 0
