"""Folder datasets of labelled aerial images for `train --data` and `evaluate --data`.

A dataset folder holds RGB images (PNG / JPEG / TIFF / BMP) and one label mask per image, paired by
file stem. Two layouts are read:

- flat: `DIR/x.jpg` beside `DIR/x_mask.png` (also `_lab`, `_label`, `_labels`, `_gt` suffixes), as
  `python -m semcov.perception render` writes them;
- split: an image folder (`images`, `img`, `imgs`, `image` or any `*-org-img`) beside a mask folder
  (`masks`, `mask`, `labels`, `label`, `annotations`, `gt` or any `*-label-img`), with the mask named
  like the image or with one of the suffixes above (RescueNet / FloodNet: `x.jpg`, `x_lab.png`).
  A dataset root holding `train/`, `val/`, `test/` is refused with a hint: point at one split, so
  training and held-out images are never mixed.

Formats (`--format`) say what the mask values mean:

- `semcov`: taxonomy class ids 0..9, 255 unlabelled (this project's renders and `convert` output);
- `rescuenet`, `floodnet`, `satellite`: source label ids mapped by `semcov.perception.convert`
  (background and unmapped ids become unlabelled). RescueNet's 12-class pre-release is refused
  (`convert.check_dataset_version`).

Unlabelled pixels are returned as -1. Training leaves them out of the loss (they are not taught as
"no terrain"), and evaluation does not count them.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from semcov.core.errors import SemcovError

FORMATS = ("semcov", "rescuenet", "floodnet", "satellite")
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".tif", ".tiff", ".bmp")
MASK_TAGS = ("_mask", "_lab", "_label", "_labels", "_gt")
IMAGE_DIRS = ("images", "image", "img", "imgs")
MASK_DIRS = ("masks", "mask", "labels", "label", "annotations", "gt")


@dataclass(frozen=True)
class Pair:
    """One image file and its label mask file."""

    image: Path
    mask: Path


def _is_mask_name(stem: str) -> bool:
    return any(stem.lower().endswith(t) for t in MASK_TAGS)


def _files(folder: Path) -> list[Path]:
    return sorted(p for p in folder.iterdir() if p.is_file() and p.suffix.lower() in IMAGE_SUFFIXES)


def _split_dirs(folder: Path) -> tuple[Path, Path] | None:
    subs = [p for p in folder.iterdir() if p.is_dir()]
    imgs = [p for p in subs if p.name.lower() in IMAGE_DIRS or p.name.lower().endswith("-org-img")]
    masks = [p for p in subs if p.name.lower() in MASK_DIRS or p.name.lower().endswith("-label-img")]
    if len(imgs) == 1 and len(masks) == 1:
        return imgs[0], masks[0]
    if len(imgs) > 1 or len(masks) > 1:
        raise SemcovError(f"data: {folder} has several image or mask folders ({[p.name for p in imgs + masks]}); "
                          "point --data at one split")
    return None


def _pair(images: list[Path], masks: list[Path], where: Path) -> list[Pair]:
    by_stem = {m.stem.lower(): m for m in masks}
    pairs = []
    for im in images:
        stem = im.stem.lower()
        cands = [by_stem.get(stem + t) for t in ("",) + MASK_TAGS]
        found = next((c for c in cands if c is not None and c != im), None)
        if found is None:
            raise SemcovError(f"data: image {im} has no label mask in {where} (expected {im.stem}.png or "
                              f"{im.stem}{MASK_TAGS[0]}.png / {im.stem}_lab.png)")
        pairs.append(Pair(im, found))
    return pairs


def find_pairs(folder: str | Path) -> list[Pair]:
    """The (image, mask) file pairs of a dataset folder (module docstring for the layouts)."""
    folder = Path(folder)
    if not folder.is_dir():
        raise SemcovError(f"data: dataset folder {folder} not found")
    split = _split_dirs(folder)
    if split is not None:
        pairs = _pair(_files(split[0]), _files(split[1]), split[1])
    else:
        files = _files(folder)
        images = [p for p in files if not _is_mask_name(p.stem)]
        masks = [p for p in files if _is_mask_name(p.stem)]
        if images and masks:
            pairs = _pair(images, masks, folder)
        else:
            splits = [sub for sub in ("train", "val", "test") if (folder / sub).is_dir()]
            if splits:  # never mix training and held-out images silently
                raise SemcovError(f"data: {folder} holds the splits {splits}; point --data at one of them "
                                  f"(e.g. {folder / splits[0]})")
            pairs = []
    if not pairs:
        raise SemcovError(f"data: no image/mask pairs in {folder} (expected x.jpg + x_mask.png, or images/ + masks/ folders)")
    return pairs


def taxonomy_mask(raw: np.ndarray, fmt: str, labels: dict | None, path: Path) -> np.ndarray:
    """(H, W) int16 taxonomy ids (-1 unlabelled) of a raw mask in format `fmt`."""
    from semcov.perception.convert import convert_mask

    if fmt == "semcov":
        if raw.ndim != 2 or not np.issubdtype(raw.dtype, np.integer):
            raise SemcovError(f"data: {path}: a semcov mask is a single-channel PNG of class ids, got shape {raw.shape}")
        m = raw.astype(np.int32)
        bad = (m > 9) & (m != 255)
        if bad.any():
            raise SemcovError(f"data: {path}: semcov mask values are class ids 0..9 or 255 (unlabelled); found {int(m[bad][0])}")
        return np.where(m == 255, -1, m).astype(np.int16)
    try:
        return convert_mask(raw, fmt, labels)
    except SemcovError as e:
        raise SemcovError(f"data: {path}: {e}") from None


def resample(image: np.ndarray, mask: np.ndarray, scale: float) -> tuple[np.ndarray, np.ndarray]:
    """Resize an image (area / linear) and its mask (nearest) by `scale` (new size / old size)."""
    if abs(scale - 1.0) < 1e-6:
        return image, mask
    h, w = mask.shape
    size = (max(8, round(w * scale)), max(8, round(h * scale)))
    image = cv2.resize(image, size, interpolation=cv2.INTER_AREA if scale < 1 else cv2.INTER_LINEAR)
    mask = cv2.resize(mask.astype(np.int16), size, interpolation=cv2.INTER_NEAREST)
    return image, mask


def load_dataset(
    folder: str | Path,
    fmt: str,
    labels: dict | None = None,
    gsd_m: float | None = None,
    max_images: int | None = None,
) -> tuple[list[np.ndarray], list[np.ndarray], list[Pair]]:
    """Read a dataset folder into lists of RGB images (H, W, 3) uint8 and masks (H, W) int16 (-1 unlabelled).

    Args:
        folder: the dataset folder (module docstring).
        fmt: 'semcov', 'rescuenet', 'floodnet' or 'satellite'.
        labels: optional labels document for the converters (`convert.load_labels`).
        gsd_m: ground sampling distance of the images in metres per pixel; when given, images and
            masks are resampled to the model's `segmenters.MODEL_GSD_M` (0.25 m/px).
        max_images: read at most this many pairs (in file order).
    Raises SemcovError naming the file for unreadable images, size mismatches, bad mask values, or
    RescueNet's 12-class pre-release.
    """
    from semcov.perception.convert import check_dataset_version, label_histogram, read_raw_mask
    from semcov.perception.segmenters import MODEL_GSD_M, read_image

    if fmt not in FORMATS:
        raise SemcovError(f"data: --format {fmt!r}; expected one of {list(FORMATS)}")
    if gsd_m is not None and not gsd_m > 0:
        raise SemcovError(f"data: --gsd expected a positive ground sampling distance in m/px, got {gsd_m}")
    pairs = find_pairs(folder)[: max_images or None]
    raws = [read_raw_mask(p.mask) for p in pairs]
    if fmt != "semcov":
        hist: dict[int, int] = {}
        for r in raws:
            if r.ndim == 2:
                for k, v in label_histogram(r).items():
                    hist[k] = hist.get(k, 0) + v
        check_dataset_version(fmt, hist, labels, where=str(folder))
    images, masks = [], []
    scale = 1.0 if gsd_m is None else gsd_m / MODEL_GSD_M
    for p, raw in zip(pairs, raws):
        image = read_image(p.image, "data")
        mask = taxonomy_mask(raw, fmt, labels, p.mask)
        if mask.shape != image.shape[:2]:
            raise SemcovError(f"data: mask {p.mask} is {mask.shape[1]}x{mask.shape[0]} but image {p.image} is "
                              f"{image.shape[1]}x{image.shape[0]}; expected the same size")
        image, mask = resample(image, mask, scale)
        images.append(image)
        masks.append(mask)
    return images, masks, pairs
