"""A world's aerial image is segmented once: the server, the agents and reruns read the mask from
the segmentation cache, and any change to what the mask depends on segments again."""

from pathlib import Path

import cv2
import numpy as np
import pytest

from semcov.pipeline import load_world

ROOT = Path(__file__).resolve().parents[1]


def _world(tmp_path: Path, image: np.ndarray) -> Path:
    cv2.imwrite(str(tmp_path / "aerial.png"), image[:, :, ::-1])
    (tmp_path / "w.yaml").write_text(
        "cell_size_m: 4.0\nmap: {image: {path: aerial.png, rows: 8, cols: 8, segmenter: unet, min_confidence: 0.0}}\n"
        "robots: [{name: hawk, platform: uav, start: [0, 0], capabilities: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]}]\n")
    return tmp_path / "w.yaml"


@pytest.fixture
def image() -> np.ndarray:
    full = cv2.imread(str(ROOT / "worlds" / "assets" / "aerial_block.png"), cv2.IMREAD_COLOR)[:, :, ::-1]
    return np.ascontiguousarray(full[:128, :128])


def test_a_second_load_reads_the_same_mask_from_the_cache(tmp_path, image, monkeypatch):
    monkeypatch.setenv("SEMCOV_SEGMENTATION_CACHE", str(tmp_path / "cache"))
    first = load_world(_world(tmp_path, image))
    again = load_world(_world(tmp_path, image))
    assert first.perception.segmentation_cached is False and again.perception.segmentation_cached is True
    assert np.array_equal(first.mask, again.mask) and np.array_equal(first.grid.classes, again.grid.classes)
    assert len(list((tmp_path / "cache").glob("*.npy"))) == 1


def test_a_changed_image_or_option_is_segmented_again(tmp_path, image, monkeypatch):
    monkeypatch.setenv("SEMCOV_SEGMENTATION_CACHE", str(tmp_path / "cache"))
    load_world(_world(tmp_path, image))
    changed = image.copy()
    changed[0, 0] ^= 1  # one pixel's blue channel, one bit
    assert load_world(_world(tmp_path, changed)).perception.segmentation_cached is False
    w = _world(tmp_path, changed)
    w.write_text(w.read_text().replace("min_confidence: 0.0", "min_confidence: 0.0, gsd_m: 0.25"))
    assert load_world(w).perception.segmentation_cached is False
    assert len(list((tmp_path / "cache").glob("*.npy"))) == 3


def test_off_never_reads_or_writes_and_a_damaged_entry_is_recomputed(tmp_path, image, monkeypatch):
    monkeypatch.setenv("SEMCOV_SEGMENTATION_CACHE", "off")
    off = [load_world(_world(tmp_path, image)).perception.segmentation_cached for _ in range(2)]
    assert off == [False, False]
    monkeypatch.setenv("SEMCOV_SEGMENTATION_CACHE", str(tmp_path / "cache"))
    good = load_world(_world(tmp_path, image))
    (entry,) = (tmp_path / "cache").glob("*.npy")
    entry.write_bytes(b"not a mask")
    again = load_world(_world(tmp_path, image))
    assert again.perception.segmentation_cached is False and np.array_equal(good.mask, again.mask)
