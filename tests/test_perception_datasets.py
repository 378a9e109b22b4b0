"""Users' labelled folders: layouts and formats, the RescueNet version check, ignored labels, and the
train / evaluate / segment / convert commands end to end on tiny datasets made here."""

import json

import cv2
import numpy as np
import pytest
import torch

from semcov.core.errors import SemcovError
from semcov.perception.__main__ import main as perception_main
from semcov.perception.datasets import find_pairs, load_dataset
from semcov.perception.model import DEFAULT_WEIGHTS, UNetConfig
from semcov.perception.segmenters import read_label_mask
from semcov.perception.train import IGNORE, TrainConfig, targets_for, train_model

# taxonomy classes drawn in the fixture scenes, and each format's source id for them
# (class: water 0, building 1, clear road 6, tree 8; None = the dataset's background / open land)
COLOURS = {0: (40, 90, 160), 1: (200, 80, 70), 6: (128, 128, 128), 8: (30, 110, 40), None: (150, 170, 90)}
SOURCE_IDS = {
    "semcov": {0: 0, 1: 1, 6: 6, 8: 8, None: 255},
    "rescuenet": {0: 1, 1: 2, 6: 7, 8: 9, None: 0},
    "floodnet": {0: 5, 1: 2, 6: 4, 8: 6, None: 0},
    "satellite": {0: 3, 1: 1, 6: 2, 8: 4, None: 0},
}


def scene(seed: int, size: int = 64) -> tuple[np.ndarray, np.ndarray]:
    """A tiny labelled scene: RGB image and taxonomy mask (-1 for the background / open land)."""
    rng = np.random.default_rng(seed)
    mask = np.full((size, size), -1, np.int16)
    for label in (0, 1, 6, 8):
        for _ in range(2):
            y, x = rng.integers(0, size - 16, 2)
            h, w = rng.integers(8, 24, 2)
            mask[y : y + h, x : x + w] = label
    image = np.zeros((size, size, 3), np.uint8)
    for cls, colour in COLOURS.items():
        image[mask == (-1 if cls is None else cls)] = colour
    noise = rng.normal(0, 6, image.shape)
    return np.clip(image + noise, 0, 255).astype(np.uint8), mask


def write_dataset(root, fmt: str, n: int = 3, seed0: int = 0, size: int = 64, extra_id: int | None = None):
    """Write n scenes in `fmt`'s usual layout under root; returns the taxonomy masks."""
    ids = SOURCE_IDS[fmt]
    if fmt == "semcov":
        img_dir = mask_dir = root
        suffix = "_mask"
    elif fmt in ("rescuenet", "floodnet"):
        img_dir, mask_dir, suffix = root / "train-org-img", root / "train-label-img", "_lab"
    else:
        img_dir, mask_dir, suffix = root / "images", root / "masks", ""
    img_dir.mkdir(parents=True, exist_ok=True)
    mask_dir.mkdir(parents=True, exist_ok=True)
    truths = []
    for i in range(n):
        image, mask = scene(seed0 + i, size)
        src = np.zeros(mask.shape, np.uint8)
        for cls, sid in ids.items():
            src[mask == (-1 if cls is None else cls)] = sid
        if extra_id is not None and i == 0:
            src[:4, :4] = extra_id
        cv2.imwrite(str(img_dir / f"{i:04d}.png"), image[:, :, ::-1])
        cv2.imwrite(str(mask_dir / f"{i:04d}{suffix}.png"), src)
        truths.append(mask)
    return truths


@pytest.mark.parametrize("fmt", ["semcov", "rescuenet", "floodnet", "satellite"])
def test_every_format_reads_into_the_taxonomy_with_background_unlabelled(tmp_path, fmt):
    truths = write_dataset(tmp_path, fmt)
    images, masks, pairs = load_dataset(tmp_path, fmt)
    assert len(pairs) == 3 and images[0].shape == (64, 64, 3)
    for got, want in zip(masks, truths):
        assert np.array_equal(got, want)  # background / open land -> -1 (ignored), never a class


def test_gsd_resamples_images_and_masks_to_the_model_scale(tmp_path):
    write_dataset(tmp_path, "semcov", n=1, size=96)
    images, masks, _ = load_dataset(tmp_path, "semcov", gsd_m=0.125)  # twice as fine as 0.25 m/px
    assert images[0].shape == (48, 48, 3) and masks[0].shape == (48, 48)
    assert set(np.unique(masks[0])) <= {-1, 0, 1, 6, 8}


def test_bad_folders_and_masks_name_the_file(tmp_path):
    with pytest.raises(SemcovError, match="not found"):
        find_pairs(tmp_path / "none")
    (tmp_path / "a.png").write_bytes(b"")
    with pytest.raises(SemcovError, match="no image/mask pairs"):
        find_pairs(tmp_path)
    write_dataset(tmp_path / "s", "semcov", n=1)
    cv2.imwrite(str(tmp_path / "s" / "0000_mask.png"), np.full((64, 64), 12, np.uint8))
    with pytest.raises(SemcovError, match="0000_mask.png.*0..9 or 255"):
        load_dataset(tmp_path / "s", "semcov")
    with pytest.raises(SemcovError, match="--format"):
        load_dataset(tmp_path / "s", "xview")
    (tmp_path / "s" / "0000_mask.png").unlink()
    cv2.imwrite(str(tmp_path / "s" / "0000_mask.jpg"), np.full((64, 64), 6, np.uint8))
    with pytest.raises(SemcovError, match="0000_mask.jpg is a JPEG"):
        load_dataset(tmp_path / "s", "semcov")


def test_rescuenet_prerelease_is_refused_unless_mapped(tmp_path, capsys):
    write_dataset(tmp_path / "d", "rescuenet", n=2, extra_id=11)  # id 11 (sand) exists only in the 12-class pre-release
    with pytest.raises(SemcovError, match="12-class pre-release"):
        load_dataset(tmp_path / "d", "rescuenet")
    assert perception_main(["convert", "rescuenet", str(tmp_path / "d" / "train-label-img"), str(tmp_path / "o")]) == 2
    assert "pre-release" in capsys.readouterr().err and not (tmp_path / "o").exists()
    table = {str(i): c for i, c in enumerate([None, 7, 0, 1, 2, 3, 4, 5, 6, 8, 9, 6])}
    _, masks, _ = load_dataset(tmp_path / "d", "rescuenet", {"labels": table})
    assert masks[0][0, 0] == 6  # sand -> open land, by the user's own table


def test_convert_accepts_the_flat_id_mapping_and_prints_the_histogram(tmp_path, capsys):
    src = tmp_path / "m.png"
    cv2.imwrite(str(src), np.array([[0, 7, 8], [9, 10, 0]], np.uint8))
    labels = tmp_path / "labels.json"
    labels.write_text(json.dumps({"0": 6, "10": None}))  # the documented {id: class} form
    assert perception_main(["convert", "rescuenet", str(src), str(tmp_path / "o.png"), "--labels", str(labels)]) == 0
    assert read_label_mask(tmp_path / "o.png").tolist() == [[6, 6, 7], [8, -1, 6]]
    out = capsys.readouterr().out
    assert "clear_road" in out and "50.0%" in out and "ignored" in out
    labels.write_text(json.dumps({"road": 6}))
    assert perception_main(["convert", "rescuenet", str(src), str(tmp_path / "o2.png"), "--labels", str(labels)]) == 2
    assert "{source id: taxonomy class id 0..9 or null}" in capsys.readouterr().err
    labels.write_text(json.dumps({"3": "road"}))
    assert perception_main(["convert", "rescuenet", str(src), str(tmp_path / "o3.png"), "--labels", str(labels)]) == 2
    assert "expected a class id 0..9 or null" in capsys.readouterr().err


def test_ignored_labels_are_left_out_of_the_loss_not_taught_as_no_terrain():
    mask = np.array([[-1, 0, 9, 12]])
    assert targets_for(mask, 10, "ignore").tolist() == [[IGNORE, 0, 9, IGNORE]]
    assert targets_for(mask, 10, "no_terrain").tolist() == [[10, 0, 9, 10]]
    pairs = [scene(100 + i) for i in range(4)]
    images, masks = [p[0] for p in pairs], [p[1] for p in pairs]
    cfg = dict(steps=40, batch=4, crop=64, lr=1e-2, seed=0, threads=1, log_every=1000)
    small = UNetConfig(widths=(8, 8, 8, 8))
    share = {}
    for mode in ("ignore", "no_terrain"):
        torch.manual_seed(0)
        model, _, _ = train_model(images, masks, TrainConfig(unlabelled=mode, **cfg), small)
        with torch.inference_mode():
            x = torch.from_numpy(np.stack(images)).permute(0, 3, 1, 2).float() / 255
            pred = model(x).argmax(1).numpy()
        background = np.stack(masks) < 0
        share[mode] = float((pred[background] == 10).mean())  # open land predicted "no terrain"
    assert share["ignore"] < 0.02  # never a target, so never learned
    assert share["no_terrain"] > share["ignore"] + 0.2


def test_train_evaluate_segment_end_to_end_on_a_rescuenet_folder(tmp_path, capsys):
    write_dataset(tmp_path / "train", "rescuenet", n=3, seed0=0)
    write_dataset(tmp_path / "val", "rescuenet", n=2, seed0=50)
    w1 = tmp_path / "w1.pt"
    common = ["--format", "rescuenet", "--steps", "3", "--batch", "2", "--crop", "64", "--threads", "1", "--rehearsal-images", "2"]
    assert perception_main(["train", "--data", str(tmp_path / "train"), *common, "--out", str(w1),
                            "--eval-data", str(tmp_path / "val"), "--augment"]) == 0
    out = capsys.readouterr().out
    assert "read 3 labelled images" in out and "per-class IoU" in out and "micro_f1" in out
    prov = json.loads(w1.with_suffix(".json").read_text())
    assert prov["data"]["format"] == "rescuenet" and prov["train"]["unlabelled"] == "ignore"
    assert prov["metrics_heldout"]["micro_f1"] >= 0.0 and prov["train"]["steps_run"] == 3
    w2 = tmp_path / "w2.pt"  # fine-tune from the first weights
    assert perception_main(["train", "--data", str(tmp_path / "train"), *common, "--init", str(w1), "--out", str(w2)]) == 0
    assert json.loads(w2.with_suffix(".json").read_text())["init"] == str(w1)
    report = tmp_path / "eval.json"
    assert perception_main(["evaluate", "--data", str(tmp_path / "val"), "--format", "rescuenet", "--weights", str(w2),
                            "--threads", "1", "--json", str(report)]) == 0
    doc = json.loads(report.read_text())
    assert doc["images"] == 2 and set(doc["metrics"]["iou"]) >= {"water", "clear_road"}
    from semcov.perception.confidence import DEFAULT_MIN_CONFIDENCE as default  # evaluate scores as segment does

    assert set(doc["unsafe_admissions"]) == {"ground", "uav"} and doc["min_confidence"] == default == 0.6
    assert perception_main(["segment", str(tmp_path / "val" / "train-org-img" / "0000.png"), str(tmp_path / "p.png"),
                            "--weights", str(w2), "--gsd", "0.125"]) == 0
    assert read_label_mask(tmp_path / "p.png").shape == (64, 64)
    # four test-time views: the mask of the command is predict_mask's with views=4 (255 = unlabelled)
    import cv2

    from semcov.perception.infer import DEFAULT_MIN_CONFIDENCE, predict_mask
    from semcov.perception.model import load_weights

    src = tmp_path / "val" / "train-org-img" / "0000.png"
    assert perception_main(["segment", str(src), str(tmp_path / "p4.png"), "--weights", str(w2), "--views", "4"]) == 0
    expected = predict_mask(load_weights(w2), cv2.imread(str(src))[:, :, ::-1].copy(), views=4, min_confidence=DEFAULT_MIN_CONFIDENCE)
    assert (read_label_mask(tmp_path / "p4.png") == expected).all()


def test_train_never_overwrites_the_shipped_weights_unasked(tmp_path, capsys):
    before = DEFAULT_WEIGHTS.stat().st_mtime_ns
    write_dataset(tmp_path, "semcov", n=1)
    assert perception_main(["train", "--data", str(tmp_path), "--steps", "1", "--crop", "64", "--out", str(DEFAULT_WEIGHTS)]) == 2
    assert "shipped weights" in capsys.readouterr().err and DEFAULT_WEIGHTS.stat().st_mtime_ns == before
    assert perception_main(["train", "--data", str(tmp_path), "--steps", "1", "--crop", "64", "--out", str(tmp_path / "w.txt")]) == 2
    assert perception_main(["segment", str(tmp_path / "0000.png"), str(tmp_path / "p.png"), "--segmenter", "yolo", "--gsd", "0.2"]) == 2
    assert perception_main(["segment", str(tmp_path / "0000.png"), str(tmp_path / "p.png"), "--segmenter", "yolo", "--views", "2"]) == 2


def test_convert_mask_refuses_the_prerelease_and_takes_a_flat_table():
    from semcov.perception.convert import convert_mask

    src = np.array([[0, 1, 11]], np.uint8)
    with pytest.raises(SemcovError, match="pre-release"):
        convert_mask(src, "rescuenet")
    assert convert_mask(src, "rescuenet", {"0": None, "1": 7, "11": 6}).tolist() == [[-1, 7, 6]]
    assert convert_mask(np.array([[0, 1, 200]], np.uint8), "rescuenet").tolist() == [[-1, 0, -1]]


def test_a_dataset_root_with_splits_asks_for_one_split(tmp_path):
    write_dataset(tmp_path / "train", "floodnet", n=1)
    write_dataset(tmp_path / "val", "floodnet", n=1, seed0=9)
    with pytest.raises(SemcovError, match="point --data at one of them"):
        find_pairs(tmp_path)
    assert len(find_pairs(tmp_path / "val")) == 1
