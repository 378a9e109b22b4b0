"""Pluggable segmenters: anything with `segment(image) -> label mask` turns an aerial image into
pixel labels that `semcov.core.grid.grid_from_mask` aggregates into a grid.

    unet   the project's U-Net (`semcov/perception/weights/unet_semcov.pt` unless `weights` is given)
    mask   a precomputed label mask (PNG of class ids, 255 or any id outside the table = unlabelled)
    yolo   a user's ultralytics YOLO segmentation weights (optional extra, `requirements-yolo.txt`),
           see `semcov.perception.yolo`

A mask is (H, W) int16 with class ids of the taxonomy and -1 where there is no terrain label.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Callable, Protocol

import cv2
import numpy as np

from semcov.core.errors import SemcovError
from semcov.core.grid import check_lossless_label_file
from semcov.perception.yolo import YoloSegmenter

class Segmenter(Protocol):
    """An image-to-label-mask model."""

    name: str

    def segment(self, image: np.ndarray) -> np.ndarray:
        """(H, W, 3) uint8 RGB -> (H, W) int16 class ids, -1 unlabelled."""
        ...


def read_aerial(path: str | Path, where: str = "image", limits=None) -> tuple[np.ndarray, np.ndarray | None]:
    """Read an aerial image file as (H, W, 3) uint8 RGB and its survey coverage.

    The coverage is the (H, W) bool of pixels that an alpha channel marks covered (alpha > 0: an
    orthomosaic's outside is transparent no-data), or None when the file has no alpha or every pixel
    is opaque. A grey file becomes three equal channels (`refuse_grey` tells the U-Net's callers). A
    16-bit PNG or TIFF is scaled to 8 bits over its full range (value / 257) only when it uses that
    range: one whose largest value is below 4096 (12-bit or less sensor data in a 16-bit file) would
    come out nearly black, and is refused with the stretch to do; floating-point images are refused.
    JPEGs are read as the camera meant them (EXIF orientation applied). A path that exists is first
    checked as a regular file whose header declares a bounded image (`semcov.config.loading.check_image`,
    under `limits`, a `semcov.config.loading.Limits`; None: the defaults).
    """
    if os.path.lexists(os.fspath(path)):
        from semcov.config.loading import DEFAULT_LIMITS, check_image

        check_image(path, where, DEFAULT_LIMITS if limits is None else limits)
    if Path(path).suffix.lower() in (".jpg", ".jpeg"):
        bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
        if bgr is None:
            raise SemcovError(f"{where}: cannot read image file {path} (missing, or not PNG/JPEG/TIFF/BMP)")
        return np.ascontiguousarray(bgr[:, :, ::-1]), None
    raw = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if raw is None:
        raise SemcovError(f"{where}: cannot read image file {path} (missing, or not PNG/JPEG/TIFF/BMP)")
    if raw.ndim == 2:
        colour, alpha = raw[:, :, None], None
    elif raw.shape[2] == 2:  # grey + alpha
        colour, alpha = raw[:, :, :1], raw[:, :, 1]
    else:  # BGR or BGRA
        colour, alpha = raw[:, :, 2::-1], (raw[:, :, 3] if raw.shape[2] == 4 else None)
    if raw.dtype == np.uint16:
        top = int(colour.max())
        if top < 4096:
            raise SemcovError(f"{where}: {path} is a 16-bit image whose largest value is {top}: its data does not use the "
                              "16-bit range (12-bit or less), so it would read nearly black; stretch it to 8-bit RGB first")
        colour = np.round(colour / 257.0).astype(np.uint8)
    elif raw.dtype != np.uint8:
        raise SemcovError(f"{where}: {path} has {raw.dtype} pixels; expected 8- or 16-bit RGB")
    rgb = np.repeat(colour, 3, axis=2) if colour.shape[2] == 1 else colour
    covered = None if alpha is None or (alpha > 0).all() else alpha > 0
    return np.ascontiguousarray(rgb), covered


def read_image(path: str | Path, where: str = "image") -> np.ndarray:
    """Read an image file as (H, W, 3) uint8 RGB (`read_aerial` without the coverage)."""
    return read_aerial(path, where)[0]


def is_grey(image: np.ndarray) -> bool:
    """Whether an (H, W, 3) image's three colour channels are equal everywhere (a grey image, read
    or saved as RGB)."""
    return bool(np.array_equal(image[:, :, 0], image[:, :, 1]) and np.array_equal(image[:, :, 1], image[:, :, 2]))


def refuse_grey(image: np.ndarray, where: str = "image") -> None:
    """Raise SemcovError for a grey image: the U-Net was trained on colour aerial imagery, and on a
    grey copy of a colour render it reads forbidden ground as enterable far more often (four organic
    renders, plain argmax: 27.7 % of the pixels a quadruped may not enter predicted enterable against
    3.1 % in colour, and every pixel a UAV may not enter; tests/test_perception_grey.py)."""
    if is_grey(image):
        raise SemcovError(f"{where}: a grey image (its three colour channels are equal); the U-Net segmenter was "
                          "trained on colour aerial imagery and does not read grey ones reliably: give the colour image")


def read_label_mask(path: str | Path, where: str = "mask") -> np.ndarray:
    """Read a single-channel label image as (H, W) int16; values 255 (and any above 254) become -1.
    A JPEG is refused (`semcov.core.grid.check_lossless_label_file`)."""
    check_lossless_label_file(path, where)
    mask = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if mask is None:
        raise SemcovError(f"{where}: cannot read label image {path}")
    if mask.ndim != 2:
        raise SemcovError(f"{where}: expected a single-channel label image of class ids, got shape {mask.shape} in {path}")
    if not np.issubdtype(mask.dtype, np.integer):
        raise SemcovError(f"{where}: expected integer class ids, got dtype {mask.dtype} in {path}")
    mask = mask.astype(np.int32)
    return np.where(mask >= 255, -1, mask).astype(np.int16)


def write_label_mask(path: str | Path, mask: np.ndarray) -> None:
    """Write an (H, W) label mask as an 8-bit PNG of class ids, unlabelled (-1) as 255."""
    mask = np.asarray(mask)
    cv2.imwrite(str(path), np.where((mask < 0) | (mask > 254), 255, mask).astype(np.uint8))


MODEL_GSD_M = 0.25
"""Ground sampling distance (metres per pixel) the shipped weights work best at (trained on 0.15-0.4)."""


def cell_map(hw: tuple[int, int], grid: tuple[int, int], covered: np.ndarray | None = None) -> np.ndarray:
    """(H, W) int32 cell index (row-major, 0..rows * cols - 1) of each pixel of an H x W image cut
    into a rows x cols grid by integer proportion (`semcov.core.grid`), -1 outside `covered`."""
    (h, w), (rows, cols) = hw, grid
    if not (0 < rows <= h and 0 < cols <= w):
        raise SemcovError(f"segmenter: a {rows} x {cols} grid does not fit an image of {w}x{h} pixels")
    out = ((np.arange(h) * rows // h)[:, None] * cols + (np.arange(w) * cols // w)[None, :]).astype(np.int32)
    if covered is not None:
        out[~np.asarray(covered, bool)] = -1
    return out


def class_posterior(cell_means: np.ndarray) -> np.ndarray:
    """(R, C, K) float32 class posterior per cell from (R, C, K + 1) mean calibrated probabilities
    (the K classes, then "no terrain"): the "no terrain" mass (an occluder or background, with no
    word on the ground beneath) is spread evenly over the K classes, and a cell with no counted
    pixel (NaN row: all outside the survey) is uniform. Each row sums to 1."""
    m = np.asarray(cell_means, dtype=np.float64)
    k = m.shape[-1] - 1
    post = m[..., :k] + m[..., k:] / k
    post = np.where(np.isfinite(post).all(axis=-1, keepdims=True), post, 1.0 / k)
    post = np.clip(post, 0.0, None)
    return (post / post.sum(axis=-1, keepdims=True)).astype(np.float32)


class UNetSegmenter:
    """The built-in U-Net, tiled, on the CPU unless `device` says otherwise ('cuda' or 'auto').

    `gsd_m`, the image's ground sampling distance in metres per pixel, makes the segmenter resample
    the image to `MODEL_GSD_M` first (and the labels back to the image size), so imagery much finer
    or coarser than the training data is segmented at the scale the model knows.

    `min_confidence` (0..1, default `thresholds.DEFAULT_MIN_CONFIDENCE` = 0.6): pixels whose top softmax
    probability is below it are unlabelled (-1), so no low-confidence pixel is counted as terrain a
    robot may enter; 0 keeps the plain argmax.

    `views` (1, 2 or 4, default `infer.DEFAULT_VIEWS`): test-time views averaged
    (`infer.predict_mask`); each costs one more pass.
    """

    name = "unet"

    def __init__(self, weights: str | Path | None = None, device: str = "cpu", tile: int = 2048,
                 threads: int | None = None, gsd_m: float | None = None, min_confidence: float | None = None,
                 views: int | None = None):
        from semcov.perception.thresholds import DEFAULT_MIN_CONFIDENCE
        from semcov.perception.infer import DEFAULT_VIEWS, VIEW_FLIPS, resolve_device
        from semcov.perception.model import load_weights

        if gsd_m is not None and not gsd_m > 0:
            raise SemcovError(f"segmenter.gsd_m: expected a positive ground sampling distance in metres per pixel, got {gsd_m}")
        min_confidence = DEFAULT_MIN_CONFIDENCE if min_confidence is None else float(min_confidence)
        if not 0.0 <= min_confidence <= 1.0:
            raise SemcovError(f"segmenter.min_confidence: expected a softmax probability in 0..1, got {min_confidence}")
        views = DEFAULT_VIEWS if views is None else views
        if views not in VIEW_FLIPS:
            raise SemcovError(f"segmenter.views: expected 1, 2 or 4 test-time views, got {views!r}")
        self.device = resolve_device(device)
        self.model = load_weights(weights, self.device)
        self.tile, self.threads, self.gsd_m, self.min_confidence, self.views = tile, threads, gsd_m, min_confidence, views

    @classmethod
    def from_model(cls, model, gsd_m: float | None = None, tile: int = 2048, threads: int | None = None,
                   min_confidence: float = 0.0, views: int = 1) -> "UNetSegmenter":
        """A segmenter around an in-memory UNet (e.g. one just trained), on the CPU."""
        from semcov.perception.infer import resolve_device

        seg = cls.__new__(cls)
        seg.device, seg.model = resolve_device("cpu"), model.eval()
        seg.tile, seg.threads, seg.gsd_m, seg.min_confidence, seg.views = tile, threads, gsd_m, float(min_confidence), views
        return seg

    @property
    def execution(self):
        """The tiles, device and threads `infer.predict_mask` runs with (`infer.Execution`)."""
        from semcov.perception.infer import Execution

        return Execution(tile=self.tile, device=self.device, num_threads=self.threads)

    def segment(self, image: np.ndarray) -> np.ndarray:
        """(H, W, 3) uint8 RGB -> (H, W) int16 class ids, -1 unlabelled; a grey image is refused
        (`refuse_grey`)."""
        from semcov.perception.infer import predict_mask

        refuse_grey(image)
        h, w = image.shape[:2]
        scale = 1.0 if self.gsd_m is None else self.gsd_m / MODEL_GSD_M
        if abs(scale - 1.0) < 0.05:
            return predict_mask(self.model, image, run=self.execution,
                                min_confidence=self.min_confidence, views=self.views)
        size = (max(8, round(w * scale)), max(8, round(h * scale)))
        small = cv2.resize(image, size, interpolation=cv2.INTER_AREA if scale < 1 else cv2.INTER_LINEAR)
        labels = predict_mask(self.model, small, run=self.execution,
                              min_confidence=self.min_confidence, views=self.views)
        return cv2.resize(labels, (w, h), interpolation=cv2.INTER_NEAREST)

    def segment_with_statistics(self, image: np.ndarray, covered: np.ndarray | None = None) -> tuple[np.ndarray, dict]:
        """`segment(image)` and the image's out-of-distribution statistics (`ood.image_statistics`:
        shares of pixels unknown and of no sure kind of terrain, and the mean kind entropy, over the
        `covered` pixels, (H, W) bool, default all), from one pass of the network. With `gsd_m` the statistics
        are those of the image resampled to `MODEL_GSD_M`, as the network saw it."""
        labels, stats, _ = self._one_pass(image, covered, None)
        return labels, stats

    def segment_for_grid(self, image: np.ndarray, covered: np.ndarray | None, rows: int,
                         cols: int) -> tuple[np.ndarray, dict, np.ndarray]:
        """`segment_with_statistics(image, covered)` and the (rows, cols, K) class posterior of the
        grid the image is cut into (`class_posterior` of the cells' mean calibrated probabilities),
        from the same pass of the network.

        A pixel (y, x) of the image the network sees (resampled to `MODEL_GSD_M` with `gsd_m`)
        falls in cell (y * rows // H, x * cols // W), as `semcov.core.grid.grid_from_mask` cuts the
        mask; pixels outside `covered` are left out of their cell's mean.
        """
        labels, stats, means = self._one_pass(image, covered, (rows, cols))
        assert means is not None
        full = np.full((rows * cols, means.shape[1]), np.nan)  # cells past the last counted one have no pixel
        full[: len(means)] = means
        return labels, stats, class_posterior(full.reshape(rows, cols, -1))

    def _one_pass(self, image: np.ndarray, covered: np.ndarray | None,
                  grid: tuple[int, int] | None) -> tuple[np.ndarray, dict, np.ndarray | None]:
        """(labels, statistics, (rows * cols, K + 1) cell means or None) of one network pass."""
        from semcov.perception.infer import predict_mask
        from semcov.perception.ood import TERRAIN_KINDS, image_statistics

        refuse_grey(image)
        h, w = image.shape[:2]
        scale = 1.0 if self.gsd_m is None else self.gsd_m / MODEL_GSD_M
        small, cov = image, covered
        if abs(scale - 1.0) >= 0.05:
            size = (max(8, round(w * scale)), max(8, round(h * scale)))
            small = cv2.resize(image, size, interpolation=cv2.INTER_AREA if scale < 1 else cv2.INTER_LINEAR)
            if covered is not None:
                cov = cv2.resize(covered.astype(np.uint8), size, interpolation=cv2.INTER_NEAREST) > 0
        means = None
        if grid is None:
            labels, conf, kind = predict_mask(self.model, small, run=self.execution,
                                              return_confidence=True, kinds=TERRAIN_KINDS, views=self.views)
        else:
            labels, conf, kind, means = predict_mask(self.model, small, run=self.execution, return_confidence=True,
                                                     kinds=TERRAIN_KINDS, views=self.views, cell_of=cell_map(small.shape[:2], grid, cov))
        stats = image_statistics(labels, conf, kind, cov)
        if self.min_confidence > 0:
            labels = np.where(conf < self.min_confidence, -1, labels).astype(np.int16)
        if small is not image:
            labels = cv2.resize(labels, (w, h), interpolation=cv2.INTER_NEAREST)
        return labels, stats, means


class MaskSegmenter:
    """Returns a label mask computed elsewhere (a file or an array), checked against the image size."""

    name = "mask"

    def __init__(self, mask: str | Path | np.ndarray):
        self.mask = read_label_mask(mask, "segmenter.mask") if isinstance(mask, (str, Path)) else np.asarray(mask).astype(np.int16)
        if self.mask.ndim != 2:
            raise SemcovError(f"segmenter.mask: expected a 2-D label mask, got shape {self.mask.shape}")

    def segment(self, image: np.ndarray) -> np.ndarray:
        if image.shape[:2] != self.mask.shape:
            raise SemcovError(
                f"segmenter.mask: precomputed mask is {self.mask.shape[1]}x{self.mask.shape[0]} pixels but the image is "
                f"{image.shape[1]}x{image.shape[0]}; expected the same size"
            )
        return self.mask.copy()


def get_segmenter(name: str, **options) -> Segmenter:
    """Build the segmenter `name` ('unet', 'mask' or 'yolo') from keyword options.

    unet: weights=None, device='cpu', tile=2048, threads=None, gsd_m=None, min_confidence=None (confidence.DEFAULT_MIN_CONFIDENCE),
    views=None (infer.DEFAULT_VIEWS); mask: mask=<path or array>;
    yolo: weights=<path>, device='cpu', class_map=None, conf=0.25, imgsz=None.
    Options that are None are dropped, so callers may pass every field of a world's map.image.
    """
    if name not in SEGMENTERS:
        raise SemcovError(f"segmenter: unknown segmenter {name!r}; expected one of {list(SEGMENTERS)}")
    options = {k: v for k, v in options.items() if v is not None}
    if name == "mask":
        options.pop("device", None)  # a precomputed mask runs on no device
    try:
        return SEGMENTERS[name](**options)
    except TypeError as e:
        raise SemcovError(f"segmenter {name!r}: bad option ({e})") from None


SEGMENTERS: dict[str, Callable[..., Segmenter]] = {"unet": UNetSegmenter, "mask": MaskSegmenter, "yolo": YoloSegmenter}
"""Segmenter classes by the name a world's `map.image.segmenter` and `--segmenter` use."""
