"""U-Net, tiled inference, shipped weights, and a short training run whose loss must fall."""

import json

import numpy as np
import pytest
import torch

from semcov.core.errors import SemcovError
from semcov.perception.data import TEST_SEED0, render_sample, render_set
from semcov.perception.evaluate import segmentation_metrics
from semcov.perception.infer import Execution, _spans, predict_mask
from semcov.perception.model import DEFAULT_WEIGHTS, UNet, UNetConfig, load_weights, save_weights
from semcov.perception.render import render_scene
from semcov.perception.segmenters import MaskSegmenter, get_segmenter
from semcov.perception.train import TrainConfig, train_model


@pytest.fixture(scope="module")
def shipped():
    torch.set_num_threads(2)
    return load_weights()


def test_shipped_weights_are_small_and_have_provenance():
    assert DEFAULT_WEIGHTS.stat().st_size < 5e6
    prov = json.loads(DEFAULT_WEIGHTS.with_suffix(".json").read_text())
    assert prov["command"].startswith("python -m semcov.perception train")
    assert {"seed", "data", "train", "metrics_heldout"} <= set(prov)
    assert prov["metrics_heldout"]["micro_f1"] >= 0.859


def test_shipped_weights_segment_held_out_renders(shipped):
    truth, pred = [], []
    for s in (TEST_SEED0 + 500, TEST_SEED0 + 501):  # held-out seeds, not used in training
        image, mask = render_sample(s, 192)
        truth.append(mask)
        pred.append(predict_mask(shipped, image))
    m = segmentation_metrics(np.stack(truth), np.stack(pred))
    assert m.micro_f1 > 0.8


@pytest.mark.parametrize("length, tile, overlap", [(70, 64, 8), (200, 64, 16), (1080, 1024, 32), (1920, 1024, 32), (33, 512, 32)])
def test_tile_spans_cover_every_pixel_once(length, tile, overlap):
    spans = _spans(length, tile, overlap, 32)
    kept = np.zeros(length, int)
    for start, stop, k0, k1 in spans:
        assert start <= k0 <= k1 <= stop and (stop - start) % 32 == 0
        kept[k0:k1] += 1
    assert (kept == 1).all()


def test_tiled_inference_matches_one_pass_and_any_size(shipped):
    image, _ = render_sample(TEST_SEED0 + 502, (150, 230))
    whole = predict_mask(shipped, image, run=Execution(tile=1024))
    tiled = predict_mask(shipped, image, run=Execution(tile=160, overlap=48))  # 2 x 2 tiles; context differs only near seams
    assert whole.shape == (150, 230) and whole.dtype == np.int16
    assert (whole == tiled).mean() > 0.93
    odd = predict_mask(shipped, image[:37, :53])
    assert odd.shape == (37, 53) and odd.min() >= -1 and odd.max() <= 9


def test_segmenter_plugins(shipped, tmp_path):
    image, mask = render_sample(TEST_SEED0 + 503, 64)
    assert get_segmenter("unet").segment(image).shape == (64, 64)
    assert np.array_equal(MaskSegmenter(mask).segment(image), mask)
    with pytest.raises(SemcovError, match="same size"):
        MaskSegmenter(mask[:10]).segment(image)
    with pytest.raises(SemcovError, match="unknown segmenter"):
        get_segmenter("sam")


def test_weights_roundtrip_and_bad_files(tmp_path):
    model = UNet(UNetConfig(widths=(8, 8, 8, 8))).eval()
    path = tmp_path / "w.pt"
    save_weights(model, path, {"seed": 1})
    again = load_weights(path)
    x = torch.rand(1, 3, 64, 64)
    with torch.inference_mode():
        assert torch.allclose(model(x), again(x), atol=5e-2)
    assert json.loads(path.with_suffix(".json").read_text()) == {"seed": 1}
    (tmp_path / "bad.pt").write_bytes(b"not a checkpoint")
    with pytest.raises(SemcovError, match="cannot read"):
        load_weights(tmp_path / "bad.pt")
    with pytest.raises(SemcovError, match="not found"):
        load_weights(tmp_path / "missing.pt")


def test_short_training_run_lowers_the_loss():
    images, masks = render_set(range(7000, 7006), 64)
    cfg = TrainConfig(steps=30, batch=4, crop=64, lr=5e-3, seed=0, threads=2, log_every=10)
    model, losses, summary = train_model(images, masks, cfg, UNetConfig(widths=(16, 16, 24, 32)))
    assert summary["steps_run"] == 30
    assert np.mean(losses[-6:]) < 0.85 * np.mean(losses[:6])  # about 0.72 for seeds 0..2
    with pytest.raises(SemcovError, match="crop"):
        train_model(images, masks, TrainConfig(steps=1, crop=128))


def test_gsd_resampling_segments_fine_imagery_at_the_model_scale():
    image, mask = render_scene(320, 320, seed=TEST_SEED0 + 504, gsd_m=0.0625)  # 4x finer than the model's scale
    seg = get_segmenter("unet", gsd_m=0.0625)
    pred = seg.segment(image)
    assert pred.shape == mask.shape
    assert segmentation_metrics(mask, pred).micro_f1 > 0.8
    with pytest.raises(SemcovError, match="gsd_m"):
        get_segmenter("unet", gsd_m=0)


def test_inference_network_folds_batch_norms_and_gives_the_same_outputs():
    import copy

    import torch

    from semcov.perception.infer import inference_network
    from semcov.perception.model import UNet, UNetConfig

    torch.manual_seed(0)
    model = UNet(UNetConfig(widths=(8, 12, 16, 24)))
    model.train()
    for _ in range(3):  # non-trivial running statistics
        model(torch.rand(2, 3, 64, 64))
    model.eval()
    before = copy.deepcopy(model.state_dict())
    net = inference_network(model)
    assert not any(isinstance(m, torch.nn.BatchNorm2d) for m in net.modules())
    assert sum(isinstance(m, torch.nn.BatchNorm2d) for m in model.modules()) > 0  # the model is untouched
    assert all(torch.equal(before[k], v) for k, v in model.state_dict().items())
    x = torch.rand(1, 3, 96, 128)
    with torch.no_grad():
        a, b = model(x), net(x.contiguous(memory_format=torch.channels_last))
    assert torch.allclose(a, b, atol=1e-4, rtol=1e-4)


def test_test_time_views_make_the_labels_flip_equivariant(shipped):
    # averaging a view and its mirror makes the prediction of the mirrored image the mirror of the
    # prediction (exactly, up to float ties), which one view alone is not; size a multiple of the stride
    image, _ = render_sample(TEST_SEED0 + 503, (128, 160))
    one, one_m = predict_mask(shipped, image), predict_mask(shipped, image[:, ::-1].copy())
    four, four_m = predict_mask(shipped, image, views=4), predict_mask(shipped, image[:, ::-1].copy(), views=4)
    two, two_r = predict_mask(shipped, image, views=2), predict_mask(shipped, image[::-1, ::-1].copy(), views=2)
    assert (four_m[:, ::-1] == four).mean() > 0.999 and (two_r[::-1, ::-1] == two).mean() > 0.999
    assert (one_m[:, ::-1] == one).mean() < 0.999
    labels, conf = predict_mask(shipped, image, views=4, return_confidence=True)
    assert (labels == four).all() and (conf <= 1.0 + 1e-6).all() and (conf >= 1 / 11 - 1e-6).all()
    with pytest.raises(SemcovError, match="views"):
        predict_mask(shipped, image, views=3)


def test_calibrated_softmax_equals_torch_softmax_of_the_scaled_logits_even_for_large_logits():
    from semcov.perception.infer import _calibrated_softmax

    g = torch.Generator().manual_seed(0)
    logits = torch.randn(1, 11, 7, 9, generator=g) * 30
    logits[0, 3, 0, 0] = 1000.0  # exp(1000) overflows float32: only a max-shifted exponential stays finite
    logits = logits.contiguous(memory_format=torch.channels_last)
    for temperature in (0.5, 0.963, 2.0):
        got = _calibrated_softmax(logits, temperature)
        assert torch.allclose(got, torch.softmax(logits / temperature, 1), atol=1e-6)
        assert torch.isfinite(got).all() and torch.allclose(got.sum(1), torch.ones(1, 7, 9))
    assert got[0, 3, 0, 0] == 1.0
