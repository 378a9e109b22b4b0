"""Temperature scaling: the fitted temperature recovers a known one, leaves every predicted class
unchanged, travels with the weights, and the calibrate command fits it on held-out images."""

import json

import numpy as np
import pytest
import torch

from semcov.perception.__main__ import main as perception_main
from semcov.perception.calibrate import calibration_error, fit_temperature
from semcov.perception.infer import predict_mask
from semcov.perception.model import UNet, UNetConfig, load_weights, save_weights


def _sampled(t_true: float, n: int = 60_000, k: int = 6, seed: int = 0):
    """Logits z and labels drawn from softmax(z / t_true): the NLL-optimal temperature is t_true."""
    g = torch.Generator().manual_seed(seed)
    z = 3.0 * torch.randn(n, k, generator=g)
    y = torch.multinomial(torch.softmax(z / t_true, dim=1), 1, generator=g).ravel()
    return z, y


@pytest.mark.parametrize("t_true", [0.5, 1.0, 2.5])
def test_fitted_temperature_recovers_the_one_labels_were_drawn_with(t_true):
    z, y = _sampled(t_true)
    t = fit_temperature(z, y)
    assert t == pytest.approx(t_true, rel=0.05)
    # calibrated confidences match accuracy better than the raw ones whenever t_true is not 1
    if t_true != 1.0:
        assert calibration_error(z, y, t) < 0.5 * calibration_error(z, y, 1.0)
    assert calibration_error(z, y, t) < 0.02


def test_temperature_changes_confidence_not_classes_and_is_saved(tmp_path):
    torch.manual_seed(0)
    model = UNet(UNetConfig(widths=(8, 8, 8, 8))).eval()
    image = np.random.default_rng(1).integers(0, 256, (64, 64, 3), dtype=np.uint8)
    labels1, conf1 = predict_mask(model, image, return_confidence=True)
    model.temperature.fill_(3.0)
    labels3, conf3 = predict_mask(model, image, return_confidence=True)
    assert np.array_equal(labels1, labels3)
    assert (conf3 <= conf1 + 1e-6).all() and conf3.mean() < conf1.mean()  # a higher temperature is less sure
    path = tmp_path / "w.pt"
    save_weights(model, path)
    assert float(load_weights(path).temperature) == pytest.approx(3.0)
    # weights written before temperatures existed load with T = 1
    blob = torch.load(path, weights_only=True)
    del blob["state"]["temperature"]
    torch.save(blob, path)
    assert float(load_weights(path).temperature) == 1.0


def test_calibrate_command_fits_on_held_out_renders_and_never_overwrites_the_shipped_file(tmp_path, capsys):
    w = tmp_path / "w.pt"
    assert perception_main(["train", "--styles", "grid", "--images", "2", "--size", "64", "--crop", "64", "--batch", "2",
                            "--steps", "2", "--threads", "1", "--eval-images", "1", "--eval-size", "64", "--out", str(w)]) == 0
    prov = json.loads(w.with_suffix(".json").read_text())
    assert prov["calibration"]["temperature"] == pytest.approx(float(load_weights(w).temperature))
    out = tmp_path / "cal.pt"
    assert perception_main(["calibrate", "--weights", str(w), "--styles", "organic", "--images", "2", "--threads", "1",
                            "--out", str(out)]) == 0
    doc = json.loads(out.with_suffix(".json").read_text())
    assert doc["calibration"]["pixels"] > 0 and "organic" in doc["calibration"]["data"]
    assert float(load_weights(out).temperature) == pytest.approx(doc["calibration"]["temperature"])
    assert doc["calibration"]["nll_after"] <= doc["calibration"]["nll_before"] + 1e-6
    from semcov.perception.model import DEFAULT_WEIGHTS

    capsys.readouterr()
    assert perception_main(["calibrate", "--out", str(DEFAULT_WEIGHTS), "--images", "1"]) == 2
    assert perception_main(["calibrate", "--weights", str(w), "--data", str(tmp_path), "--styles", "grid",
                            "--out", str(tmp_path / "x.pt")]) == 2
    assert perception_main(["calibrate", "--weights", str(w), "--gsd", "0.1", "--out", str(tmp_path / "y.pt")]) == 2
    assert "cannot apply" in capsys.readouterr().err


def test_training_resumes_exactly_where_it_stopped(tmp_path):
    from semcov.core.errors import SemcovError
    from semcov.perception.data import render_set
    from semcov.perception.train import TrainConfig, TrainHooks, train_model

    images, masks = render_set(range(7200, 7203), 64)
    small = UNetConfig(widths=(8, 8, 8, 8))
    cfg = TrainConfig(steps=6, batch=2, crop=64, seed=3, threads=1, augment=True, checkpoint_every=3, log_every=3)
    torch.manual_seed(0)
    _, straight, _ = train_model(images, masks, cfg, small)

    ckpt = tmp_path / "run.ckpt"

    def interrupt(step, loss):
        if step == 3:
            raise KeyboardInterrupt  # the user pressed Ctrl-C after the checkpoint of step 3

    torch.manual_seed(0)
    with pytest.raises(KeyboardInterrupt):
        train_model(images, masks, cfg, small, hooks=TrainHooks(report=interrupt, checkpoint=ckpt))
    assert ckpt.is_file() and not ckpt.with_name("run.ckpt.tmp").exists()
    model, resumed, summary = train_model(images, masks, cfg, small, hooks=TrainHooks(checkpoint=ckpt, resume=True))
    assert len(resumed) == 6 and summary["steps_run"] == 6
    assert resumed == pytest.approx(straight, rel=1e-4)  # the same batches and updates as without the stop
    with pytest.raises(SemcovError, match="other settings: lr"):
        train_model(images, masks, TrainConfig(**{**cfg.__dict__, "lr": 1e-3}), small, hooks=TrainHooks(checkpoint=ckpt, resume=True))
    with pytest.raises(SemcovError, match="other training data"):
        train_model(images[:2], masks[:2], cfg, small, hooks=TrainHooks(checkpoint=ckpt, resume=True))
    with pytest.raises(SemcovError, match="no checkpoint"):
        train_model(images, masks, cfg, small, hooks=TrainHooks(checkpoint=tmp_path / "none.ckpt", resume=True))
    assert perception_main(["train", "--resume", "--images", "1", "--out", str(tmp_path / "a.pt")]) == 2
