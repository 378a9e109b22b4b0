"""SemanticGrid: an R x C map of terrain class ids built from pixel label masks.

Cells are (row, col) with row 0 at the top of the image. A mask of H x W pixels maps onto R x C
cells by integer proportion: pixel (y, x) falls in cell (y * R // H, x * C // W), so any R x C works,
whether or not it divides the image. Pixels whose label is outside 0..K-1 are unlabelled (ignored).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Iterable

import numpy as np

from semcov.core.errors import SemcovError
from semcov.core.frames import centre_m
from semcov.core.taxonomy import UNKNOWN

DEFAULT_CELL_SIZE_M = 1.0
"""Edge of a cell in metres where a world or a caller gives none (the one place this default is written)."""


@dataclass(frozen=True)
class SemanticGrid:
    """Terrain class per cell.

    Attributes:
        classes: (R, C) int16 class ids, -1 for unknown.
        cell_size_m: edge length of one square cell in metres (x east along columns, y north
            against rows).
        pixel_counts: optional (R, C, K) labelled-pixel histogram the grid was aggregated from;
            needed for the fidelity metrics (impurity, hidden non-traversable fraction).
        posterior: optional (R, C, K) float32 class probabilities per cell (each cell's row sums
            to 1), e.g. a segmenter's calibrated posterior (a `map.image` world's unet path: the
            mean of the cell footprint's calibrated pixel softmax, `semcov.perception.source`); the
            closed loop's entry rule starts its belief from it (`semcov.mission.safety`) and
            planning admits a cell to a robot only where the mass on its capability set reaches
            `safety.planning_threshold`. None: the classes are all the map says.
    """

    classes: np.ndarray
    cell_size_m: float = DEFAULT_CELL_SIZE_M
    pixel_counts: np.ndarray | None = None
    posterior: np.ndarray | None = None

    def __post_init__(self) -> None:
        arr = np.asarray(self.classes)
        if arr.ndim != 2 or arr.shape[0] == 0 or arr.shape[1] == 0:
            raise SemcovError(f"grid: expected a non-empty 2-D array of class ids, got shape {arr.shape}")
        if not np.issubdtype(arr.dtype, np.integer):
            raise SemcovError(f"grid: expected integer class ids, got dtype {arr.dtype}")
        if arr.min() < UNKNOWN:
            raise SemcovError(f"grid: class id {int(arr.min())} is invalid; -1 means unknown")
        object.__setattr__(self, "classes", arr.astype(np.int16, copy=False))
        if self.cell_size_m <= 0:
            raise SemcovError(f"grid: cell_size_m must be positive, got {self.cell_size_m}")
        if self.posterior is not None:
            post = np.asarray(self.posterior, dtype=np.float32)
            if post.ndim != 3 or post.shape[:2] != arr.shape:
                raise SemcovError(f"grid: expected an (R, C, K) posterior for a {arr.shape} grid, got shape {post.shape}")
            if not np.isfinite(post).all() or post.min() < 0 or not np.allclose(post.sum(axis=2), 1.0, atol=1e-3):
                raise SemcovError("grid: the posterior must hold finite probabilities that sum to 1 per cell")
            object.__setattr__(self, "posterior", post)

    @property
    def shape(self) -> tuple[int, int]:
        """(rows, cols)."""
        return self.classes.shape  # type: ignore[return-value]

    @property
    def known(self) -> np.ndarray:
        """(R, C) bool: cells with a class (not unknown)."""
        return self.classes >= 0

    def admitted(self, capability: Iterable[int]) -> np.ndarray:
        """(R, C) bool: cells whose class is in `capability` (unknown cells never are)."""
        lut = _membership_lut(capability, int(self.classes.max()) + 1)
        return lut[self.classes + 1]

    def cell_center_m(self, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
        """Metric (x east, y north) centres of cells, origin at the grid's bottom-left corner
        (`semcov.core.frames`).

        Returns an (..., 2) float array in metres.
        """
        x, y = centre_m(np.asarray(rows), np.asarray(cols), self.shape[0], self.cell_size_m)
        return np.stack([x, y], axis=-1)

    # ---- fidelity metrics (need pixel_counts) -------------------------------------------------
    def _counts(self) -> np.ndarray:
        if self.pixel_counts is None:
            raise SemcovError("grid: fidelity metrics need the pixel mask the grid was built from")
        return self.pixel_counts

    def impurity_map(self) -> np.ndarray:
        """(R, C) share of a cell's labelled pixels that differ from its dominant class; NaN if unknown."""
        counts = self._counts()
        total = counts.sum(axis=2)
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(total > 0, 1.0 - counts.max(axis=2) / total, np.nan)

    def impurity(self) -> float:
        """Pixel-weighted intra-cell impurity over all labelled pixels, in [0, 1]."""
        counts = self._counts()
        total = counts.sum()
        return float((total - counts.max(axis=2).sum()) / total) if total else 0.0

    def _hidden_counts(self, capability: Iterable[int]) -> tuple[np.ndarray, np.ndarray]:
        counts = self._counts()
        inside = _membership_lut(capability, counts.shape[2])[1 : counts.shape[2] + 1]
        outside_pixels = counts[:, :, ~inside].sum(axis=2)
        concealed = self.admitted(capability)
        return np.where(concealed, outside_pixels, 0), counts.sum(axis=2)

    def hidden_fraction_map(self, capability: Iterable[int]) -> np.ndarray:
        """(R, C) share of each cell's pixels that lie outside `capability` while the cell's dominant
        class lies inside it (non-traversable content concealed by aggregation); NaN if unknown."""
        hidden, total = self._hidden_counts(capability)
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(total > 0, hidden / total, np.nan)

    def hidden_fraction(self, capability: Iterable[int]) -> float:
        """Concealed non-traversable pixels for `capability` over all labelled pixels, in [0, 1]."""
        hidden, total = self._hidden_counts(capability)
        denom = total.sum()
        return float(hidden.sum() / denom) if denom else 0.0


def _membership_lut(capability: Iterable[int], size: int) -> np.ndarray:
    """Lookup table over ids -1..size-1 (index id + 1): True where the id is in `capability`."""
    members = [int(c) for c in capability]
    lut = np.zeros(max([size, *(m + 1 for m in members)]) + 1, dtype=bool)
    for m in members:
        if m >= 0:
            lut[m + 1] = True
    return lut


LOSSY_SUFFIXES = (".jpg", ".jpeg")


def check_lossless_label_file(path: str | Path, where: str) -> None:
    """Raise SemcovError for a label mask stored as JPEG: its compression changes class ids along
    every boundary (and invents ids that are no class), so labels must be PNG, TIFF or BMP."""
    if Path(path).suffix.lower() in LOSSY_SUFFIXES:
        raise SemcovError(f"{where}: label mask {path} is a JPEG; its compression changes class ids at every "
                          "boundary: store label masks losslessly (PNG, TIFF or BMP)")


def check_label_values(mask: np.ndarray, class_ids: Iterable[int], where: str, unlabelled: Iterable[int] = (-1,)) -> None:
    """Raise SemcovError naming the values of a label mask that are neither a class id of the
    taxonomy nor an unlabelled value (a mask labelled with another table would otherwise be read
    with those pixels silently unlabelled, or counted as the wrong class)."""
    allowed = np.array(sorted({int(i) for i in class_ids} | {int(u) for u in unlabelled}))
    values = np.unique(np.asarray(mask))
    bad = values[~np.isin(values, allowed)]
    if bad.size:
        shown = ", ".join(str(int(v)) for v in bad[:10]) + (", ..." if bad.size > 10 else "")
        share = float(np.isin(mask, bad).mean())
        raise SemcovError(f"{where}: label values {shown} ({100 * share:.2g} % of the pixels) are not class ids "
                          f"{sorted(int(i) for i in class_ids)} of the taxonomy nor unlabelled (255)")


def cell_histogram(mask: np.ndarray, rows: int, cols: int, num_classes: int) -> np.ndarray:
    """Per-cell labelled-pixel histogram of a label mask.

    Args:
        mask: (H, W) integer labels; values outside 0..num_classes-1 are unlabelled.
        rows, cols: grid size R x C chosen by the operator (each at most the mask's size).
        num_classes: K, the histogram length.
    Returns:
        (R, C, K) int64 counts.
    """
    mask = np.asarray(mask)
    if mask.ndim != 2:
        raise SemcovError(f"mask: expected a 2-D label image, got shape {mask.shape}")
    h, w = mask.shape
    if not (1 <= rows <= h and 1 <= cols <= w):
        raise SemcovError(f"mask: grid {rows}x{cols} must be between 1x1 and the mask size {h}x{w}")
    if not np.issubdtype(mask.dtype, np.integer):
        raise SemcovError(f"mask: expected integer labels, got dtype {mask.dtype}")
    cell_r = (np.arange(h) * rows // h).astype(np.int64)
    cell_c = (np.arange(w) * cols // w).astype(np.int64)
    flat_cell = cell_r[:, None] * cols + cell_c[None, :]
    labels = mask.astype(np.int64, copy=False)
    valid = (labels >= 0) & (labels < num_classes)
    bins = flat_cell[valid] * num_classes + labels[valid]
    counts = np.bincount(bins, minlength=rows * cols * num_classes)
    return counts.reshape(rows, cols, num_classes)


def grid_from_mask(
    mask: np.ndarray, rows: int, cols: int, num_classes: int = 10, cell_size_m: float = DEFAULT_CELL_SIZE_M
) -> SemanticGrid:
    """Aggregate a pixel label mask into an R x C SemanticGrid by dominant class per cell.

    The dominant class is the most frequent label among a cell's labelled pixels; a tie goes to
    the smaller class id. A cell without any labelled pixel is unknown (-1).
    """
    counts = cell_histogram(mask, rows, cols, num_classes)
    dominant = counts.argmax(axis=2).astype(np.int16)
    dominant[counts.sum(axis=2) == 0] = UNKNOWN
    return SemanticGrid(dominant, cell_size_m=cell_size_m, pixel_counts=counts)
