"""Out-of-distribution warning (issue 24, item 3): the statistics and their limits, the one warning
line of `segment` and `semcov.run`, plan.json's record, and the check that matters: the warning
fires on both real photographs (tests/data/real_photos, OpenCV's aero1 / aero3, downscaled) and
on none of the in-style renders."""

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from semcov.perception import ood
from semcov.perception.__main__ import main as perception_main

PHOTOS = Path(__file__).parent / "data" / "real_photos"
REAL = [PHOTOS / "aero1_480.jpg", PHOTOS / "aero3_480.jpg"]


def _stats(unknown_kind: float, entropy: float, n: int = 10_000) -> dict:
    return {"unknown_kind_share": unknown_kind, "mean_kind_entropy": entropy, "unknown_share": 0.5, "pixels": n}


def test_statistics_count_the_covered_pixels_at_the_default_threshold():
    labels = np.array([[0, 1, -1, 2]])
    conf = np.array([[0.9, 0.59, 0.99, 0.61]], np.float32)
    kind = np.array([[[0.95, 0.59, 0.99, 0.7]], [[0.1, 0.5, 0.3, 0.2]]], np.float32)
    s = ood.image_statistics(labels, conf, kind)
    assert s["unknown_share"] == pytest.approx(0.5)  # the 0.59 pixel and the "no terrain" one
    assert s["unknown_kind_share"] == pytest.approx(0.25)  # only the 0.59 kind
    assert s["mean_kind_entropy"] == pytest.approx(0.275) and s["pixels"] == 4
    covered = np.array([[True, False, False, True]])
    s = ood.image_statistics(labels, conf, kind, covered)
    assert s["unknown_kind_share"] == 0.0 and s["mean_kind_entropy"] == pytest.approx(0.15) and s["pixels"] == 2
    assert ood.image_statistics(labels, conf, kind, np.zeros((1, 4), bool))["pixels"] == 0
    with pytest.raises(ValueError):
        ood.image_statistics(labels, conf, kind[0])


def test_kinds_split_every_output_once_and_the_kind_maps_agree_with_the_probabilities():
    import torch

    from semcov.perception.infer import inference_network, predict_mask
    from semcov.perception.model import load_weights
    from semcov.perception.styles import render_family

    assert sorted(i for k in ood.TERRAIN_KINDS for i in k) == list(range(11)) and len(ood.KIND_NAMES) == len(ood.TERRAIN_KINDS)
    model = load_weights()
    image, _ = render_family(4_000_301, 64, "rural", camera=True)
    _, conf, kind = predict_mask(model, image, return_confidence=True, kinds=ood.TERRAIN_KINDS, views=1)
    # by hand from the calibrated softmax of the same network
    from semcov.perception.infer import image_tensor

    with torch.inference_mode():
        p = torch.softmax(inference_network(model)(image_tensor(image)[None]) / float(model.temperature), 1)[0].numpy()
    g = np.stack([p[list(k)].sum(0) for k in ood.TERRAIN_KINDS])
    assert np.allclose(kind[0], g.max(0), atol=1e-4) and np.allclose(conf, p.max(0), atol=1e-4)
    h = -(g * np.log(np.clip(g, 1e-12, None))).sum(0) / np.log(6)
    assert np.allclose(kind[1], h, atol=1e-4) and (kind[0] >= conf - 1e-6).all()  # a kind is at least as sure as its top class
    with pytest.raises(Exception, match="kinds"):
        predict_mask(model, image, kinds=((0, 1),))


@pytest.mark.parametrize("unknown, entropy, exceeded", [
    (ood.UNKNOWN_KIND_SHARE_LIMIT - 1e-4, ood.KIND_ENTROPY_LIMIT - 1e-4, []),
    (ood.UNKNOWN_KIND_SHARE_LIMIT + 1e-4, ood.KIND_ENTROPY_LIMIT - 1e-4, ["unknown_kind_share"]),
    (ood.UNKNOWN_KIND_SHARE_LIMIT - 1e-4, ood.KIND_ENTROPY_LIMIT + 1e-4, ["mean_kind_entropy"]),
    (ood.UNKNOWN_KIND_SHARE_LIMIT + 1e-4, ood.KIND_ENTROPY_LIMIT + 1e-4, ["unknown_kind_share", "mean_kind_entropy"]),
])
def test_verdict_just_inside_and_just_outside_each_limit(unknown, entropy, exceeded):
    v = ood.verdict(_stats(unknown, entropy))
    assert v["exceeded"] == exceeded and v["out_of_distribution"] == bool(exceeded)
    if exceeded:
        line = ood.warning_line(v, "x.jpg")
        assert line.startswith("warning: x.jpg") and "\n" not in line
        assert "python -m semcov.perception train --data" in line
        if "unknown_kind_share" in exceeded:
            assert f"{100 * unknown:.1f} %" in line and f"{100 * ood.UNKNOWN_KIND_SHARE_LIMIT:.0f} %" in line
        if "mean_kind_entropy" in exceeded:
            assert f"{entropy:.3f}" in line
    assert not ood.verdict(_stats(1.0, 1.0, n=0))["out_of_distribution"]  # nothing covered: nothing to judge


def test_segment_with_statistics_gives_the_segment_mask():
    from semcov.perception.segmenters import UNetSegmenter
    from semcov.perception.styles import render_family

    image, _ = render_family(4_000_300, 128, "organic", camera=True)
    seg = UNetSegmenter(threads=1)
    mask, stats = seg.segment_with_statistics(image)
    assert np.array_equal(mask, seg.segment(image))
    assert 0 <= stats["unknown_kind_share"] <= stats["unknown_share"] <= 1 and 0 <= stats["mean_kind_entropy"] <= 1
    assert stats["pixels"] == 128 * 128


@pytest.mark.parametrize("photo", REAL, ids=lambda p: p.name)
def test_the_warning_fires_on_both_real_photographs(photo, tmp_path, capsys):
    assert perception_main(["segment", str(photo), str(tmp_path / "m.png")]) == 0
    captured = capsys.readouterr()
    warnings = [line for line in captured.err.splitlines() if line.startswith("warning:")]
    assert len(warnings) == 1 and "looks unlike anything the segmenter was trained on" in warnings[0]
    assert "python -m semcov.perception train --data" in warnings[0]
    assert "out-of-distribution check" in captured.out


def test_the_warning_fires_on_none_of_the_in_style_renders(tmp_path, capsys):
    """Two renders of each style family through the camera model, at seeds the limits were not
    measured on (their measurement used 4000200-4000223)."""
    from semcov.perception.infer import predict_mask
    from semcov.perception.model import load_weights
    from semcov.perception.styles import FAMILIES, render_family

    model = load_weights()
    for family in FAMILIES:
        for seed in (4_000_400, 4_000_401):
            image, _ = render_family(seed, 384, family, camera=True)
            labels, conf, kind = predict_mask(model, image, return_confidence=True, kinds=ood.TERRAIN_KINDS, views=2)
            v = ood.verdict(ood.image_statistics(labels, conf, kind))
            assert not v["out_of_distribution"], (family, seed, v)
    image, _ = render_family(4_000_400, 384, "riverside", camera=True)  # and the command stays silent
    cv2.imwrite(str(tmp_path / "r.png"), image[:, :, ::-1])
    assert perception_main(["segment", str(tmp_path / "r.png"), str(tmp_path / "m.png")]) == 0
    assert "warning" not in capsys.readouterr().err


def test_a_world_run_prints_the_warning_once_and_plan_json_records_it(tmp_path, capsys, monkeypatch):
    from semcov.run import main as run_main

    monkeypatch.setenv("SEMCOV_SEGMENTATION_CACHE", str(tmp_path / "cache"))
    photo = tmp_path / "aero1.jpg"
    photo.write_bytes(REAL[0].read_bytes())
    world = {"name": "photo", "cell_size_m": 2.0, "map": {"image": {"path": "aero1.jpg", "rows": 18, "cols": 24}},
             "robots": [{"name": "u", "platform": "uav", "start": [0, 0], "capabilities": "uav"}]}
    (tmp_path / "w.yaml").write_text(json.dumps(world))
    for run in ("first", "cached"):  # the second run reads mask and statistics from the cache
        out = tmp_path / run
        assert run_main([str(tmp_path / "w.yaml"), "--out", str(out), "--no-figures", "--no-dynamics"]) == 0
        err = capsys.readouterr().err
        assert sum(line.startswith("warning:") and "aero1.jpg" in line for line in err.splitlines()) == 1
        doc = json.loads((out / "plan.json").read_text())["perception"]
        assert doc["segmentation_cached"] == (run == "cached"), sorted(p.name for p in (tmp_path / "cache").iterdir())
        v = doc["out_of_distribution"]
        assert v["out_of_distribution"] is True and v["warning"].startswith("warning:")
        assert v["unknown_kind_share_limit"] == ood.UNKNOWN_KIND_SHARE_LIMIT and v["kind_entropy_limit"] == ood.KIND_ENTROPY_LIMIT
        assert v["exceeded"]
    assert list((tmp_path / "cache").glob("*.ood.json"))
