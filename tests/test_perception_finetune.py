"""Fine-tuning without forgetting (issue 24, item 4): `train --data` rehearses rendered style
families by default, re-fits the temperature on held-out images of the folder and records it
truthfully, warns when --max-minutes cut training short, and one confidence default serves
`evaluate`, `segment` and world runs."""

import json

import numpy as np
import pytest
import torch

from semcov.core.errors import SemcovError
from semcov.perception.__main__ import main as perception_main
from semcov.perception.model import DEFAULT_WEIGHTS, UNetConfig, load_weights
from semcov.perception.train import TrainConfig, _batch, rehearsal_split, train_model

from test_perception_datasets import write_dataset


def test_rehearsal_split_halves_the_batch_at_ratio_one_and_keeps_one_of_each():
    assert rehearsal_split(16, 1.0) == (8, 8)
    assert rehearsal_split(16, 0.0) == (16, 0)
    assert rehearsal_split(16, 3.0) == (4, 12)
    assert rehearsal_split(2, 0.01) == (1, 1)  # just above 0: still one rendered crop
    assert rehearsal_split(2, 100.0) == (1, 1)  # never all rendered
    with pytest.raises(SemcovError, match="rehearsal_ratio"):
        rehearsal_split(16, -0.1)


def test_rehearsal_batches_draw_the_documented_share_from_each_set():
    """With ratio 1 every batch holds 8 crops of the user's images and 8 rendered ones: the user
    images are all 0 and the rendered all 255, so each crop tells where it came from."""
    user = [np.zeros((64, 64, 3), np.uint8) for _ in range(3)]
    rendered = [np.full((64, 64, 3), 255, np.uint8) for _ in range(5)]
    images = user + rendered
    targets = [np.zeros((64, 64), np.int64)] * 8
    rng = np.random.default_rng(0)
    n_user, n_r = rehearsal_split(16, 1.0)
    for _ in range(5):
        idx = np.concatenate([rng.integers(0, 3, n_user), 3 + rng.integers(0, 5, n_r)])
        x, _ = _batch(images, targets, rng, 16, 32, idx=idx)
        bright = x.mean(dim=(1, 2, 3)) > 0.5
        assert int(bright.sum()) == 8


def test_the_time_cap_is_reported_with_the_steps_done_of_those_planned(tmp_path, capsys):
    write_dataset(tmp_path, "semcov", n=2)
    images = [np.zeros((64, 64, 3), np.uint8)]
    masks = [np.zeros((64, 64), np.int16)]
    small = UNetConfig(widths=(8, 8, 8, 8))
    _, _, summary = train_model(images, masks, TrainConfig(steps=5, batch=2, crop=32, threads=1, max_seconds=1e-9), small)
    assert summary["stopped_by_time"] and summary["steps_run"] < summary["steps_planned"] == 5
    _, _, summary = train_model(images, masks, TrainConfig(steps=2, batch=2, crop=32, threads=1), small)
    assert not summary["stopped_by_time"] and summary["steps_run"] == 2
    w = tmp_path / "w.pt"
    assert perception_main(["train", "--data", str(tmp_path), "--steps", "50", "--batch", "2", "--crop", "32", "--threads", "1",
                            "--max-minutes", "0.0001", "--no-rehearsal", "--out", str(w)]) == 0
    err = capsys.readouterr().err
    prov = json.loads(w.with_suffix(".json").read_text())
    assert prov["train"]["stopped_by_time"] is True
    assert f"{prov['train']['steps_run']} of 50 planned steps" in err and "--max-minutes" in err


def test_fine_tuning_rehearses_the_families_and_records_the_temperature_it_fitted(tmp_path, capsys):
    write_dataset(tmp_path / "d", "semcov", n=5, size=64)
    w = tmp_path / "ft.pt"
    common = ["--data", str(tmp_path / "d"), "--init", str(DEFAULT_WEIGHTS), "--steps", "3", "--batch", "4", "--crop", "64",
              "--threads", "1", "--size", "64", "--rehearsal-images", "4"]
    assert perception_main(["train", *common, "--styles", "organic,downtown", "--out", str(w)]) == 0
    out = capsys.readouterr().out
    assert "2 crops of your images + 2 rendered" in out
    prov = json.loads(w.with_suffix(".json").read_text())
    reh = prov["data"]["rehearsal"]
    assert reh["style_families"] == ["organic", "downtown"] and reh["crops_per_batch"] == {"user": 2, "rendered": 2}
    assert sum(reh["per_family"].values()) == 4
    cal = prov["calibration"]
    assert cal is not None and cal["fitted"] is True
    # the temperature in the JSON is the one the weights load with, fitted on the held-out image, not trained on
    assert float(load_weights(w).temperature) == pytest.approx(cal["temperature"])
    assert prov["data"]["images"] == 4 and len(prov["data"]["calibration_images"]) == 1
    assert prov["data"]["calibration_images"][0] not in prov["data"]["train_images"]
    assert prov["data"]["calibration_images"][0].split("/")[-1] in cal["data"]
    # fine-tuning keeps the batch norms' running statistics by default: they are the init's, exactly
    assert prov["train"]["freeze_norm_stats"] is True

    def running_means(path):
        return [m.running_mean.clone() for m in load_weights(path).modules() if isinstance(m, torch.nn.BatchNorm2d)]

    assert all(torch.equal(a, b) for a, b in zip(running_means(w), running_means(DEFAULT_WEIGHTS)))
    # no rehearsal: recorded as such; --styles then picks nothing and is refused; the statistics may move
    w2 = tmp_path / "ft2.pt"
    assert perception_main(["train", *common, "--no-rehearsal", "--no-freeze-norm-stats", "--out", str(w2)]) == 0
    assert json.loads(w2.with_suffix(".json").read_text())["data"]["rehearsal"] is None
    assert json.loads(w2.with_suffix(".json").read_text())["train"]["freeze_norm_stats"] is False
    assert not all(torch.equal(a, b) for a, b in zip(running_means(w2), running_means(DEFAULT_WEIGHTS)))
    capsys.readouterr()
    assert perception_main(["train", *common, "--no-rehearsal", "--styles", "grid", "--out", str(tmp_path / "x.pt")]) == 2
    assert "--styles" in capsys.readouterr().err and not (tmp_path / "x.pt").exists()
    assert perception_main(["train", *common, "--calibration-share", "1", "--out", str(tmp_path / "y.pt")]) == 2
    assert "--calibration-share" in capsys.readouterr().err


def test_without_images_to_hold_out_or_renders_the_inherited_temperature_is_recorded_as_not_fitted(tmp_path, capsys):
    write_dataset(tmp_path / "d", "semcov", n=1, size=64)
    w = tmp_path / "ft.pt"
    assert perception_main(["train", "--data", str(tmp_path / "d"), "--init", str(DEFAULT_WEIGHTS), "--steps", "1", "--batch", "2",
                            "--crop", "64", "--threads", "1", "--no-rehearsal", "--out", str(w)]) == 0
    cal = json.loads(w.with_suffix(".json").read_text())["calibration"]
    shipped_t = float(load_weights(DEFAULT_WEIGHTS).temperature)
    assert cal["fitted"] is False and cal["temperature"] == pytest.approx(shipped_t)
    assert float(load_weights(w).temperature) == pytest.approx(shipped_t) and "not fitted" in capsys.readouterr().err


def test_one_confidence_default_for_evaluate_segment_and_world_runs(tmp_path):
    from semcov.perception import confidence, infer, ood, source, thresholds
    from semcov.perception.__main__ import build_parser
    from semcov.perception.segmenters import UNetSegmenter

    default = thresholds.DEFAULT_MIN_CONFIDENCE
    assert confidence.DEFAULT_MIN_CONFIDENCE is default and infer.DEFAULT_MIN_CONFIDENCE is default
    assert source.WORLD_DEFAULT_MIN_CONFIDENCE is default and ood.DEFAULT_MIN_CONFIDENCE is default
    assert UNetSegmenter().min_confidence == default
    p = build_parser()
    assert p.parse_args(["evaluate"]).min_confidence is None  # resolved to the default when run
    assert p.parse_args(["segment", "a.png", "b.png"]).min_confidence is None
    report = tmp_path / "e.json"
    assert perception_main(["evaluate", "--style", "organic", "--images", "1", "--size", "64", "--threads", "1",
                            "--json", str(report)]) == 0
    assert json.loads(report.read_text())["min_confidence"] == default
    assert perception_main(["evaluate", "--style", "organic", "--images", "1", "--size", "64", "--threads", "1",
                            "--min-confidence", "0", "--json", str(report)]) == 0
    assert json.loads(report.read_text())["min_confidence"] == 0.0
    assert perception_main(["evaluate", "--images", "1", "--size", "64", "--min-confidence", "1.01"]) == 2


def test_evaluate_styles_pools_the_families(tmp_path):
    report = tmp_path / "s.json"
    assert perception_main(["evaluate", "--styles", "organic,rural", "--images", "1", "--size", "64", "--threads", "1",
                            "--min-confidence", "0", "--json", str(report)]) == 0
    doc = json.loads(report.read_text())
    assert set(doc["families"]) == {"organic", "rural"}
    f1s = [doc["families"][f]["micro_f1"] for f in ("organic", "rural")]
    assert min(f1s) - 1e-9 <= doc["pooled_micro_f1"] <= max(f1s) + 1e-9
    assert perception_main(["evaluate", "--styles", "organic", "--style", "rural", "--images", "1"]) == 2


def test_render_writes_a_look_the_shipped_weights_never_saw(tmp_path):
    from semcov.perception.looks import LOW_DRONE_GSD_M, other_sensor, render_look
    from semcov.perception.styles import GSD_RANGE_M

    assert LOW_DRONE_GSD_M < GSD_RANGE_M[0]  # finer than every training render
    assert perception_main(["render", str(tmp_path), "--look", "low-drone", "--images", "1", "--height", "64", "--width", "64",
                            "--seed0", "7"]) == 0
    image, mask = render_look(7, 64)
    from semcov.perception.segmenters import read_image, read_label_mask

    assert np.array_equal(read_image(tmp_path / "scene_7.png"), image)
    assert np.array_equal(read_label_mask(tmp_path / "scene_7_mask.png"), mask)
    grey = np.full((4, 4, 3), 128, np.uint8)  # a grey pixel has no hue: only the gamma moves it
    assert int(other_sensor(grey)[0, 0, 0]) == round(255 * (128 / 255) ** 1.4)
    assert perception_main(["render", str(tmp_path), "--look", "low-drone", "--style", "grid"]) == 2


def _fine_tune(**cfg):
    """A small fresh model, then 4 steps of fine-tuning from it with the TrainConfig `cfg`: (start, result)."""
    from semcov.perception.data import render_set

    images, masks = render_set(range(7300, 7302), 64)
    small = UNetConfig(widths=(8, 8, 8, 8))
    start, _, _ = train_model(images, masks, TrainConfig(steps=2, batch=2, crop=32, threads=1, seed=1), small)
    before = {n: q.detach().clone() for n, q in start.named_parameters()}
    model, _, _ = train_model(images, masks, TrainConfig(steps=4, batch=2, crop=32, threads=1, lr=1e-2, **cfg), init=start)
    return before, dict(model.named_parameters())


def test_encoder_learning_rate_share_and_l2sp_hold_the_weights_to_where_fine_tuning_started():
    before, frozen = _fine_tune(encoder_lr_scale=0.0)
    enc = [n for n in before if n.startswith(("stem.", "enc."))]
    dec = [n for n in before if not n.startswith(("stem.", "enc."))]
    assert enc and dec
    assert all(torch.equal(before[n], frozen[n]) for n in enc)  # share 0: the encoder does not move
    assert any(not torch.equal(before[n], frozen[n]) for n in dec)  # the rest learns
    drift = {}
    for weight in (0.0, 100.0):
        before, after = _fine_tune(l2sp=weight)
        drift[weight] = sum(float(((after[n].detach() - before[n]) ** 2).sum()) for n in before)
    assert 0 < drift[100.0] < drift[0.0]  # the pull towards the starting weights
    with pytest.raises(SemcovError, match="encoder_lr_scale"):
        _fine_tune(encoder_lr_scale=-1.0)
