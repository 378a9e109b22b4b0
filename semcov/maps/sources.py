"""The map sources of a world that are data (inline, npy, mask, scene, movingai) -> SemanticGrid.

`load_map` reads the map of a validated world document (`semcov.config.world.read_world`);
`load_world` and `world_from_dict` read, validate and build a World whose map is data. A `map.image`
source needs a segmenter and is resolved one layer up, by `semcov.pipeline.load_world` (which is also
`semcov.load_world`); `load_world` here refuses it.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import cv2
import numpy as np

from semcov.config.loading import (
    DEFAULT_LIMITS, Limits, abbreviate, check_file, check_image, load_npy, native_stderr, shorten,
)

from semcov.config.validation import bounded_message
from semcov.core.errors import SemcovError
from semcov.core.grid import SemanticGrid, check_label_values, check_lossless_label_file, grid_from_mask
from semcov.maps.movingai import load_movingai
from semcov.maps.scenes import SceneParams, generate_grid
from semcov.core.taxonomy import Taxonomy
from semcov.config.world import World, WorldDocument, WorldSpec, _check_cells, build_world, parse_world, read_world


def load_world(path: str | Path, seed: int | None = None) -> World:
    """Read, validate and build the world in `path` (YAML); `seed` overrides the world's seed.

    A world whose map is an aerial image needs a segmenter: load it with `semcov.load_world`
    (`semcov.pipeline.load_world`), which resolves the image and otherwise does the same."""
    wd = read_world(path, seed)
    return build_world(wd, *load_map(wd))


def world_from_dict(doc: dict[str, Any], base_dir: Path = Path("."), source: Path | None = None) -> World:
    """Validate a world document (as parsed from YAML) and build the World; paths relative to
    base_dir. As `load_world`, it does not segment images."""
    wd = parse_world(doc, base_dir, source)
    return build_world(wd, *load_map(wd))


def load_map(wd: WorldDocument) -> tuple[SemanticGrid, np.ndarray | None]:
    """The grid (and the pixel label mask it was aggregated from, if any) of a world whose map
    source is data; SemcovError for `map.image`, which the pipeline resolves."""
    try:
        return _load_map(wd.spec, wd.taxonomy, wd.base_dir, wd.limits)
    except SemcovError as e:
        raise SemcovError(bounded_message(f"{wd.label}: {e}")) from None
    except (MemoryError, OverflowError, RecursionError) as e:  # a budget the checks above did not foresee
        raise SemcovError(f"{wd.label}: map: the map source is too large to read ({type(e).__name__}); lower its size "
                          "or raise --max-cells / --max-pixels only on a machine with the memory") from None


def _load_map(spec: WorldSpec, taxonomy: Taxonomy, base_dir: Path,
              limits: Limits = DEFAULT_LIMITS) -> tuple[SemanticGrid, np.ndarray | None]:
    m = spec.map
    mask = None
    if m.inline is not None:
        widths = {len(row) for row in m.inline}
        if not m.inline or len(widths) != 1 or 0 in widths:
            lengths = sorted(widths)
            raise SemcovError(f"map.inline: expected a non-empty rectangular list of rows, got {len(m.inline)} rows of "
                              f"lengths {abbreviate(lengths)}")
        _check_cells("map.inline", len(m.inline), len(m.inline[0]), limits)
        classes = np.array(m.inline, dtype=np.int64)
        where = "map.inline"
    elif m.npy is not None:
        classes = load_npy(base_dir / m.npy, "map.npy", limits)
        where = "map.npy"
    elif m.mask is not None:
        file = base_dir / m.mask.path
        check_lossless_label_file(file, "map.mask.path")
        check_image(file, "map.mask.path", limits, "label image")
        _check_cells("map.mask", m.mask.rows, m.mask.cols, limits)
        with native_stderr() as said:
            mask = cv2.imread(str(file), cv2.IMREAD_UNCHANGED)
        if mask is None:
            raise SemcovError(f"map.mask.path: cannot read label image {shorten(str(file), 160)}{said.note()}")
        if mask.ndim != 2:
            raise SemcovError(f"map.mask.path: expected a single-channel label image, got shape {mask.shape}")
        if mask.size > limits.pixels:
            raise SemcovError(f"map.mask.path: {mask.shape[1]}x{mask.shape[0]} pixels, over the limit of {limits.pixels}")
        if m.mask.rows > mask.shape[0] or m.mask.cols > mask.shape[1]:
            raise SemcovError(f"map.mask: a {m.mask.rows}x{m.mask.cols} grid needs at least one pixel per cell; the label "
                              f"image has {mask.shape[0]}x{mask.shape[1]} pixels")
        check_label_values(mask, taxonomy.ids, f"map.mask.path {shorten(str(file), 160)}", unlabelled=(255,))
        grid = grid_from_mask(mask.astype(np.int64), m.mask.rows, m.mask.cols, taxonomy.num_classes, spec.cell_size_m)
        classes, where = grid.classes, "map.mask"
    elif m.movingai is not None:
        check_file(base_dir / m.movingai.path, "map.movingai.path",
                   min(limits.file_bytes, 2 * limits.cells + (1 << 16)), "MovingAI map")
        try:
            classes = load_movingai(base_dir / m.movingai.path, m.movingai.classes, taxonomy)
        except SemcovError as e:
            raise SemcovError(f"map.movingai: {e}") from None
        n_rows, n_cols = classes.shape
        _check_cells("map.movingai", n_rows, n_cols, limits)
        where = "map.movingai"
    elif m.image is not None:
        raise SemcovError("map.image: an aerial image needs its segmenter; load this world with semcov.load_world "
                          "(semcov.pipeline.load_world), which segments it")
    else:
        s = m.scene
        assert s is not None  # the schema requires one map source
        _check_cells("map.scene", s.rows, s.cols, limits)
        if s.pixels_per_cell > limits.pixels_per_cell:
            raise SemcovError(f"map.scene.pixels_per_cell: expected at most {limits.pixels_per_cell}, got {s.pixels_per_cell}")
        pixels = s.rows * s.cols * s.pixels_per_cell**2
        if pixels > limits.pixels:
            raise SemcovError(f"map.scene: {s.rows}x{s.cols} cells at {s.pixels_per_cell} pixels per cell render "
                              f"{pixels} pixels, over the limit of {limits.pixels} (lower pixels_per_cell, or --max-pixels)")
        params = SceneParams.from_dict(s.params)
        seed = spec.seed if s.seed is None else s.seed
        grid, mask = generate_grid(
            s.rows, s.cols, seed=seed, pixels_per_cell=s.pixels_per_cell, params=params, cell_size_m=spec.cell_size_m
        )
        classes, where = grid.classes, "map.scene"
    bad = sorted(set(np.unique(classes).tolist()) - taxonomy.ids - {-1})
    if bad:
        raise SemcovError(f"{where}: class ids {abbreviate(bad)} are not in the class table {sorted(taxonomy.ids)} (-1 is unknown)")
    if m.mask is not None or m.scene is not None:
        return grid, mask
    return SemanticGrid(classes, cell_size_m=spec.cell_size_m), mask
