"""The `map.image` source of a world file: an aerial image segmented into an R x C grid.

Its fields (path, rows, cols, segmenter, weights, mask, truth, device, gsd_m, min_confidence,
views, class_map) are the schema `semcov.config.maps.ImageSource`, documented there, and reach this
stage as the plain `ImageMapSpec` (`semcov.pipeline.perception.image_map_spec`); `min_confidence` null
means WORLD_DEFAULT_MIN_CONFIDENCE below. `load_image_map` segments (through the segmentation
cache) and aggregates; `semcov.pipeline.load_world` calls it.

With the unet segmenter and a threshold above 0, a cell keeps its dominant class only if that class
covers at least as many pixels as the cell's unknown pixels (`confident_grid`); otherwise the cell is
unknown and no robot is assigned it. A PNG or TIFF image with an alpha channel (an orthomosaic whose
outside is transparent) has its transparent pixels unlabelled whatever the segmenter said there, and
the same rule makes cells mostly outside the survey unknown (`segmenters.read_aerial`).

With the unet segmenter the grid also carries the segmenter's class posterior per cell
(`SemanticGrid.posterior`, (rows, cols, K)): the mean, over the cell's footprint, of every pixel's
calibrated softmax (the network's pass at the temperature of its weights, averaged over the
test-time views; pixels below the confidence threshold included, so their doubt stays in the
cell's posterior; transparent no-data pixels left out), with the "no terrain" output's mass spread
evenly over the K classes (`segmenters.class_posterior`). The closed loop's entry rule starts its
belief from it and planning admits a cell to a robot only when the posterior mass on the robot's
capability set reaches `safety.planning_threshold` (`semcov.pipeline.perception.planning_admitted`).
It is cached with the mask (`SEGMENTATION_CACHE_VERSION`).

With the unet segmenter the report (`semcov.core.perception_report.PerceptionInfo`, `World.perception`,
printed by `semcov.run` and written into plan.json) holds under "out_of_distribution" the image's share of pixels of no sure kind of terrain
and mean kind entropy against the limits of `semcov.perception.ood` and, when either passes, the one warning line
`semcov.run` prints ("warning", else null); both are cached with the mask. With a truth mask, the
report holds under `truth` the cell agreement, pixel metrics and, per robot of the world
(`truth_admission_figures`, called once the team is known), the cells the truth forbids the robot
that the predicted grid admits ("unsafe admissions"), and the truly reachable cells the predicted
grid still admits. The figures that need the plan (infeasible allocation against the truth, unsafe
cells actually assigned) are `truth_plan_figures(plan, truth, robots)` (for a world:
`semcov.pipeline.perception.plan_truth_figures(world, plan)`).

The model is loaded only when a world uses it (torch is not imported otherwise).
"""

from __future__ import annotations

import hashlib
import os
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from semcov.core.errors import SemcovError
from semcov.core.grid import SemanticGrid, check_label_values, grid_from_mask
from semcov.core.perception_report import (AdmissionFigures, CellAgreement, PerceptionInfo, PlanTruthFigures,
                                           RobotTruthFigures, TruthFigures)
from semcov.core.plans import Plan
from semcov.perception.thresholds import DEFAULT_MIN_CONFIDENCE
from semcov.core.team import resolve_start_cells


@dataclass(frozen=True)
class ImageMapSpec:
    """The plain values of a world's `map.image` that this stage reads (the schema
    `semcov.config.maps.ImageSource` validates and documents each; paths relative to the world's
    folder)."""

    path: str
    rows: int
    cols: int
    segmenter: str = "unet"  # "unet" | "mask" | "yolo"
    weights: str | None = None
    mask: str | None = None
    truth: str | None = None
    device: str = "cpu"
    gsd_m: float | None = None
    min_confidence: float | None = None
    views: int | None = None
    class_map: dict[int, int] | None = None


WORLD_DEFAULT_MIN_CONFIDENCE = DEFAULT_MIN_CONFIDENCE
"""Confidence threshold (softmax probability, 0..1) of a world's unet segmenter when
`map.image.min_confidence` is not given: `semcov.perception.confidence.DEFAULT_MIN_CONFIDENCE`
itself (the same constant as `segment` and `evaluate`; the measurement is in its docstring).

Pixels below it are unknown and a cell whose dominant class has fewer pixels than its unknown
pixels is unknown (`confident_grid`), which no robot enters; a robot's start cell left unknown, or
segmented as a class the robot may not occupy, takes the robot's most-seen admissible class (it
stands there; `semcov.core.team.resolve_start_cells`), and a start that has none is refused when the
world loads. Set `min_confidence: 0` in a world for the plain argmax.
"""


def confident_grid(mask: np.ndarray, rows: int, cols: int, num_classes: int, cell_size_m: float) -> SemanticGrid:
    """`grid_from_mask`, then cells without a confident dominant class made unknown.

    A cell keeps its dominant class only if that class covers at least as many of the cell's pixels
    as its unlabelled pixels (-1: below the segmenter's confidence threshold, or "no terrain");
    otherwise it is unknown, which no robot is assigned.
    """
    grid = grid_from_mask(mask, rows, cols, num_classes, cell_size_m)
    counts = grid.pixel_counts
    assert counts is not None  # grid_from_mask keeps the histogram
    h, w = mask.shape
    per_row = np.bincount(np.arange(h) * rows // h, minlength=rows)
    per_col = np.bincount(np.arange(w) * cols // w, minlength=cols)
    pixels = per_row[:, None] * per_col[None, :]
    unlabelled = pixels - counts.sum(axis=2)
    classes = grid.classes.copy()
    classes[counts.max(axis=2) < unlabelled] = -1
    return SemanticGrid(classes, cell_size_m=cell_size_m, pixel_counts=counts)


FOOTPRINT_TOLERANCE = 0.05
"""How far (as a ratio, either way) the cell edge an image's `gsd_m` gives may differ from `cell_size_m`."""


def check_footprint(gsd_m: float, image_hw: tuple[int, int], grid_rc: tuple[int, int], cell_size_m: float) -> None:
    """Raise SemcovError unless the ground an image covers at `gsd_m` metres per pixel, cut into the
    grid's rows x cols, gives cells of `cell_size_m` metres in both directions (within
    `FOOTPRINT_TOLERANCE`): otherwise the plan's metres (motion grounding, makespans) would not be the
    image's. The message names the rows, cols or cell size that would agree."""
    (h, w), (rows, cols) = image_hw, grid_rc
    cell_h, cell_w = gsd_m * h / rows, gsd_m * w / cols
    ratios = [cell_h / cell_size_m, cell_w / cell_size_m]
    if max(max(r, 1 / r) for r in ratios) <= 1 + FOOTPRINT_TOLERANCE:
        return
    raise SemcovError(
        f"map.image.gsd_m: at {gsd_m:g} m/px the {w}x{h} px image covers {gsd_m * w:.1f} x {gsd_m * h:.1f} m, so its "
        f"{rows} x {cols} cells are {cell_h:.2f} m (rows) x {cell_w:.2f} m (cols), but cell_size_m is {cell_size_m:g}; "
        f"for {cell_size_m:g} m cells use rows {max(1, round(gsd_m * h / cell_size_m))} and cols "
        f"{max(1, round(gsd_m * w / cell_size_m))}, or set cell_size_m to match")


def cell_agreement(pred: SemanticGrid, truth: SemanticGrid) -> CellAgreement:
    """Share of cells (known in the truth grid) whose dominant class matches, and of all cells."""
    if pred.shape != truth.shape:
        raise SemcovError(f"agreement: grids differ in shape {pred.shape} vs {truth.shape}")
    known = truth.known
    same = pred.classes == truth.classes
    return CellAgreement(cells=int(same.size), known_truth_cells=int(known.sum()),
                         agreement_known=float(same[known].mean()) if known.any() else float("nan"),
                         agreement_all=float(same.mean()))


def truth_admission_figures(pred: SemanticGrid, truth: SemanticGrid,
                            capabilities: dict[str, frozenset[int]]) -> dict[str, AdmissionFigures]:
    """Per capability set, the predicted grid's admissions judged against the truth grid.

    For each name -> class-id set, an `AdmissionFigures`: `forbidden_cells` (known truth cells outside the set),
    `unsafe_admitted_cells` (of those, cells the predicted grid admits: a robot with this set could be
    assigned terrain it may not enter), `unsafe_admitted_share` (unsafe / forbidden, 0..1),
    `unsafe_admitted_share_of_cells` (unsafe / all cells), `reachable_cells` (truth cells inside
    the set), `reachable_admitted_share` (of those, still admitted by the prediction, 0..1).
    """
    out: dict[str, AdmissionFigures] = {}
    for name, ids in capabilities.items():
        ta, pa = truth.admitted(ids), pred.admitted(ids)
        forbidden = truth.known & ~ta
        unsafe = int((pa & forbidden).sum())
        out[name] = AdmissionFigures(
            forbidden_cells=int(forbidden.sum()),
            unsafe_admitted_cells=unsafe,
            unsafe_admitted_share=unsafe / int(forbidden.sum()) if forbidden.any() else 0.0,
            unsafe_admitted_share_of_cells=unsafe / ta.size,
            reachable_cells=int(ta.sum()),
            reachable_admitted_share=float((ta & pa).sum() / ta.sum()) if ta.any() else float("nan"),
        )
    return out


def truth_plan_figures(plan: Plan, truth: SemanticGrid | None,
                       robots: Sequence[tuple[str, frozenset[int]]]) -> PlanTruthFigures | None:
    """A plan's figures against the truth grid, beside `semcov.planning.metrics` on the predicted grid.

    Args:
        plan: the `semcov.core.plans.Plan` made on the predicted grid (its (N, R, C) allocation).
        truth: the truth grid, or None.
        robots: (name, capability set) per robot, in the plan's robot order.
    Returns None without a truth grid; else a `PlanTruthFigures`: `infeasible_allocation_truth_pct` (allocation pairs whose
    true class is outside the robot's set, or unknown in truth, over all pairs, 0..100),
    `unsafe_assigned_cells` (cells assigned to a robot the truth forbids there), per robot
    `{name: {forbidden_cells, unsafe_assigned_cells, unsafe_assigned_share}}` (share of the cells the
    robot may not enter by the truth that the plan assigned to it, 0..1), and
    `coverage_truth_reachable_pct` (truly reachable cells assigned to a robot the truth admits there,
    over truly reachable cells, 0..100).
    """
    if truth is None:
        return None
    alloc = np.asarray(plan.allocation, bool)
    if alloc.shape[1:] != truth.shape:
        raise SemcovError(f"truth figures: plan grid {alloc.shape[1:]} and truth grid {truth.shape} differ")
    admitted = np.stack([truth.admitted(caps) for _, caps in robots])
    pairs = int(alloc.sum())
    bad = alloc & ~admitted
    reachable = admitted.any(axis=0)
    per_robot: dict[str, RobotTruthFigures] = {}
    for i, (name, _) in enumerate(robots):
        forbidden = truth.known & ~admitted[i]
        n = int((alloc[i] & forbidden).sum())
        per_robot[name] = RobotTruthFigures(forbidden_cells=int(forbidden.sum()), unsafe_assigned_cells=n,
                                            unsafe_assigned_share=n / int(forbidden.sum()) if forbidden.any() else 0.0)
    return PlanTruthFigures(
        infeasible_allocation_truth_pct=100.0 * int(bad.sum()) / pairs if pairs else 0.0,
        infeasible_pairs_truth=int(bad.sum()),
        unsafe_assigned_cells=int((bad & truth.known[None]).any(axis=0).sum()),
        robots=per_robot,
        coverage_truth_reachable_pct=100.0 * int((alloc & admitted).any(axis=0).sum()) / int(reachable.sum()) if reachable.any() else 0.0,
    )


def segmentation_cache_dir() -> Path | None:
    """Where segmentations are kept between processes and runs: $SEMCOV_SEGMENTATION_CACHE (a
    directory; "off" disables), else $XDG_CACHE_HOME/semcov/segmentation (or ~/.cache/...)."""
    env = os.environ.get("SEMCOV_SEGMENTATION_CACHE")
    if env is not None:
        return None if env.strip().lower() in ("", "off", "0", "no") else Path(env)
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "semcov" / "segmentation"


def _segmentation_key(image_file: Path, segmenter: str, options: dict) -> str:
    """A hash of everything a segmenter's mask depends on: the image file's bytes, the segmenter
    and its options (the bytes of any weights file), and this package's sources and shipped weights
    (so changed code or weights never read an old mask)."""
    h = hashlib.sha256()
    h.update(image_file.read_bytes())
    h.update(repr((segmenter, sorted((k, v) for k, v in options.items() if k != "weights"))).encode())
    if options.get("weights") is not None:
        try:
            h.update(Path(options["weights"]).read_bytes())
        except FileNotFoundError:
            raise SemcovError(f"map.image.weights: weights file {options['weights']} not found") from None
        except OSError as e:
            raise SemcovError(f"map.image.weights: cannot read weights file {options['weights']} ({e.strerror})") from None
    here = Path(__file__).parent
    for f in sorted([*here.glob("*.py"), *(here / "weights").glob("*")]):
        h.update(f.name.encode())
        h.update(f.read_bytes())
    return h.hexdigest()[:24]


def _segment_cached(cache: Path | None, key: str, segment) -> tuple[np.ndarray, bool]:
    """The mask stored under `key` in `cache`, else `segment()`'s, stored there (written to a
    temporary file and renamed, so concurrent processes never read half a mask); and whether it
    came from the cache. An unwritable cache costs time, not correctness."""
    file = cache / f"{key}.npy" if cache is not None else None
    if file is not None and file.exists():
        try:
            return np.load(file, allow_pickle=False), True
        except (OSError, ValueError):
            pass  # a damaged entry is recomputed and replaced
    mask = segment()
    if file is not None:
        try:
            file.parent.mkdir(parents=True, exist_ok=True)
            tmp = file.with_name(f".{file.name}.{os.getpid()}.tmp")
            with open(tmp, "wb") as f:
                np.save(f, mask, allow_pickle=False)
            os.replace(tmp, file)
        except OSError:
            pass
    return mask, False


SEGMENTATION_CACHE_VERSION = 2
"""Layout of a unet cache entry, hashed into its key: 2 added the grid's class posterior
(`{key}.posterior`, an .npy array under a name of its own, and the grid's rows and cols in the key), so an entry of version 1 is never
read as one of 2."""


def _segment_unet_cached(cache: Path | None, key: str, make_segmenter, image: np.ndarray, covered: np.ndarray | None,
                         grid: tuple[int, int]) -> tuple[np.ndarray, dict, np.ndarray, bool]:
    """(mask, out-of-distribution statistics, (rows, cols, K) class posterior, whether from the
    cache) of the unet segmenter that `make_segmenter()` builds, for the `grid` (rows, cols) the
    image is cut into. The three (`UNetSegmenter.segment_for_grid`, one network pass) are kept side
    by side in `cache` (`{key}.npy`, `{key}.ood.json`, `{key}.posterior`, each written to a
    temporary file and renamed); an entry missing any of them, or damaged, is recomputed."""
    import json

    if cache is not None:
        try:
            mask = np.load(cache / f"{key}.npy", allow_pickle=False)
            stats = json.loads((cache / f"{key}.ood.json").read_text())
            post = np.load(cache / f"{key}.posterior", allow_pickle=False)
            if (isinstance(stats, dict) and {"unknown_kind_share", "mean_kind_entropy", "unknown_share", "pixels"} <= set(stats)
                    and post.ndim == 3 and post.shape[:2] == tuple(grid)):
                return mask, stats, post, True
        except (OSError, ValueError):
            pass  # absent or damaged: recomputed and replaced
    mask, stats, post = make_segmenter().segment_for_grid(image, covered, *grid)
    if cache is not None:
        try:
            cache.mkdir(parents=True, exist_ok=True)
            for name, write in ((f"{key}.npy", lambda f: np.save(f, mask, allow_pickle=False)),
                                (f"{key}.ood.json", lambda f: f.write(json.dumps(stats).encode())),
                                (f"{key}.posterior", lambda f: np.save(f, post, allow_pickle=False))):
                tmp = cache / f".{name}.{os.getpid()}.tmp"
                with open(tmp, "wb") as f:
                    write(f)
                os.replace(tmp, cache / name)
        except OSError:
            pass
    return mask, stats, post, False


def load_image_map(
    source: ImageMapSpec, base_dir: Path, num_classes: int, cell_size_m: float, cache: Path | None | str = "default",
    starts: Sequence[tuple[str, tuple[int, int], frozenset[int]]] = (), limits=None,
) -> tuple[SemanticGrid, np.ndarray, PerceptionInfo]:
    """Segment the source image and aggregate it into its rows x cols grid.

    `starts` ((robot name, start cell, capability set) per robot): a start cell the segmentation
    leaves unknown, or gives a class the robot may not occupy, takes the robot's most-seen
    admissible class (`semcov.core.team.resolve_start_cells`), since the robot stands there;
    info.starts_resolved lists those cells.

    Returns (grid, predicted pixel mask, info) where info (a `PerceptionInfo`) holds the segmenter, image size,
    segmentation time in seconds (of this call: near 0 when the mask came from the cache),
    `segmentation_cached` and, with a truth mask, cell agreement and pixel metrics. The unet and
    yolo masks are kept in `cache` (default `segmentation_cache_dir()`; None: no cache), so the
    server and agent processes of one mission, and reruns, segment an image once.
    """
    from semcov.perception.segmenters import get_segmenter, read_aerial, read_label_mask, refuse_grey

    image, covered = read_aerial(base_dir / source.path, "map.image.path", limits)
    if source.segmenter == "unet":
        refuse_grey(image, f"map.image.path {base_dir / source.path}")
    h, w = image.shape[:2]
    if not (source.rows <= h and source.cols <= w):
        raise SemcovError(f"map.image: grid {source.rows}x{source.cols} must not exceed the image size {w}x{h} pixels")
    if source.gsd_m is not None:
        check_footprint(source.gsd_m, (h, w), (source.rows, source.cols), cell_size_m)
    options: dict[str, Any] = {"device": source.device}
    if source.segmenter == "mask":
        assert source.mask is not None  # the schema requires mask with segmenter 'mask'
        options = {"mask": str(base_dir / source.mask)}
    if source.weights is not None:
        options["weights"] = str(base_dir / source.weights)
    if source.class_map is not None:
        options["class_map"] = dict(source.class_map)
    if source.gsd_m is not None:
        options["gsd_m"] = source.gsd_m
    if source.segmenter == "unet":
        options["min_confidence"] = WORLD_DEFAULT_MIN_CONFIDENCE if source.min_confidence is None else source.min_confidence
        if source.views is not None:
            options["views"] = source.views
    t0 = time.perf_counter()
    ood_stats, posterior = None, None
    if source.segmenter == "mask":  # reading a precomputed mask: nothing to keep
        mask, cached = get_segmenter("mask", **options).segment(image), False
        check_label_values(mask, range(num_classes), f"map.image.mask {options['mask']}")
    else:
        where = segmentation_cache_dir() if cache == "default" else cache
        folder = Path(where) if where is not None else None
        if source.segmenter == "unet":  # the out-of-distribution statistics and the posterior come from the same pass
            key = _segmentation_key(base_dir / source.path, "unet",
                                    {**options, "cache_version": SEGMENTATION_CACHE_VERSION, "grid": (source.rows, source.cols)})
            mask, ood_stats, posterior, cached = _segment_unet_cached(folder, key, lambda: get_segmenter("unet", **options),
                                                                      image, covered, (source.rows, source.cols))
        else:
            key = _segmentation_key(base_dir / source.path, source.segmenter, options)
            mask, cached = _segment_cached(folder, key, lambda: get_segmenter(source.segmenter, **options).segment(image))
    seconds = time.perf_counter() - t0
    if covered is not None:  # transparent no-data outside the survey: unlabelled, whatever was segmented there
        mask = np.where(covered, mask, -1).astype(mask.dtype)
    threshold = float(options.get("min_confidence") or 0.0)
    if threshold > 0 or covered is not None:
        grid = confident_grid(mask, source.rows, source.cols, num_classes, cell_size_m)
    else:
        grid = grid_from_mask(mask, source.rows, source.cols, num_classes, cell_size_m)
    grid, resolved = resolve_start_cells(grid, starts)
    if posterior is not None and posterior.shape[2] == num_classes:  # a model of another taxonomy gives none
        grid = replace(grid, posterior=posterior)
    no_data = float((~covered).mean()) if covered is not None else None
    unet: dict[str, Any] = {}
    if source.segmenter == "unet":
        from semcov.perception.ood import verdict, warning_line

        unet = {"min_confidence": threshold, "unknown_pixel_share": float((mask < 0).mean()),
                "unknown_cells": int((~grid.known).sum())}
        if ood_stats is not None:
            ood = verdict(ood_stats)
            ood["warning"] = warning_line(ood, str(base_dir / source.path), options.get("weights")) if ood["out_of_distribution"] else None
            unet["out_of_distribution"] = ood
    truth_figures, truth_grid = None, None
    if source.truth is not None:
        from semcov.perception.evaluate import segmentation_metrics

        truth = read_label_mask(base_dir / source.truth, "map.image.truth")
        check_label_values(truth, range(num_classes), f"map.image.truth {base_dir / source.truth}")
        if truth.shape != mask.shape:
            raise SemcovError(f"map.image.truth: truth mask is {truth.shape[1]}x{truth.shape[0]}, image is {w}x{h}; expected the same size")
        truth_grid = grid_from_mask(truth, source.rows, source.cols, num_classes, cell_size_m)
        m = segmentation_metrics(truth, mask, num_classes)
        from semcov.core.taxonomy import DEFAULT_PROFILES

        profiles = {k: v for k, v in DEFAULT_PROFILES.items() if max(v) < num_classes}
        truth_figures = TruthFigures(cell_agreement(grid, truth_grid), pixel_precision=m.precision, pixel_recall=m.recall,
                                     pixel_micro_f1=m.micro_f1,
                                     admission_by_profile=truth_admission_figures(grid, truth_grid, profiles))
    info = PerceptionInfo(segmenter=source.segmenter, image_px=(w, h), segmentation_s=seconds, segmentation_cached=cached,
                          starts_resolved=resolved, no_data_pixel_share=no_data, **unet,
                          truth=truth_figures, truth_grid=truth_grid)
    return grid, mask, info
