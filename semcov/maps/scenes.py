"""Seeded post-disaster urban scene generator.

A scene is a top-down pixel label mask (class ids of the default taxonomy, -1 unlabelled): a road
network over open land, building blocks with four damage levels, rubble spilling onto roads, tree
clusters, pools, parked vehicles, flood water, and a few unlabelled patches (occlusions) that become
unknown cells. Same arguments, same scene.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any

import cv2
import numpy as np

from semcov.core.errors import SemcovError
from semcov.core.grid import DEFAULT_CELL_SIZE_M, SemanticGrid, grid_from_mask

WATER, B_NONE, B_MEDIUM, B_MAJOR, B_TOTAL, VEHICLE, CLEAR, BLOCKED, TREE, POOL = range(10)
UNLABELLED = -1


@dataclass(frozen=True)
class SceneParams:
    """Densities of scene content; lengths are in cells of the target grid."""

    road_spacing: float = 6.0  # mean distance between parallel roads
    road_width: float = 1.2
    building_fill: float = 0.8  # share of lattice lots that hold a building
    damage_weights: tuple[float, float, float, float] = (0.35, 0.25, 0.2, 0.2)  # none..total
    tree_clusters_per_100_cells: float = 1.5
    tree_radius: float = 0.9
    pools_per_100_cells: float = 0.6
    vehicles_per_100_cells: float = 1.2
    debris_segments_per_100_cells: float = 1.2
    flood_share: float = 0.08  # share of the scene under water
    unknown_share: float = 0.02  # share of the scene left unlabelled

    @classmethod
    def from_dict(cls, values: dict) -> "SceneParams":
        """Build from a dict (a world's `map.scene.params`), naming any key that is not a parameter
        and any value outside its range (`PARAM_RANGES`): numbers must be finite numbers, not booleans."""
        names = [f.name for f in fields(cls)]
        if not isinstance(values, dict):
            raise SemcovError(f"map.scene.params: expected a mapping of scene parameters, got {type(values).__name__}")
        unknown = sorted(str(k)[:60] for k in set(values) - set(names))
        if unknown:
            raise SemcovError(f"map.scene.params: unknown scene parameters {unknown[:6]}; expected some of {sorted(names)}")
        out: dict[str, Any] = {}
        for key, value in values.items():
            where = f"map.scene.params.{key}"
            if key == "damage_weights":
                if not isinstance(value, (list, tuple)) or len(value) != 4:
                    raise SemcovError(f"{where}: expected 4 weights (none, medium, major, total), got {_shown(value)}")
                weights = tuple(_number(where, v, 0.0, 1e6) for v in value)
                if sum(weights) <= 0:
                    raise SemcovError(f"{where}: expected weights with a positive sum, got {list(weights)}")
                out[key] = weights
            else:
                low, high, low_open = PARAM_RANGES[key]
                out[key] = _number(where, value, low, high, low_open)
        return cls(**out)


PARAM_RANGES: dict[str, tuple[float, float, bool]] = {
    "road_spacing": (1.0, 1e6, False),
    "road_width": (0.0, 100.0, True),
    "building_fill": (0.0, 1.0, False),
    "tree_clusters_per_100_cells": (0.0, 50.0, False),
    "tree_radius": (0.0, 20.0, True),
    "pools_per_100_cells": (0.0, 50.0, False),
    "vehicles_per_100_cells": (0.0, 50.0, False),
    "debris_segments_per_100_cells": (0.0, 50.0, False),
    "flood_share": (0.0, 1.0, False),
    "unknown_share": (0.0, 1.0, False),
}
"""Scene parameter -> (low, high, low excluded): the accepted range of each number (lengths in cells)."""


def _shown(value: object) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _number(where: str, value: object, low: float, high: float, low_open: bool = False) -> float:
    """`value` as a float within [low, high] ((low, high] with `low_open`); SemcovError otherwise."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise SemcovError(f"{where}: expected a number, got {_shown(value)}")
    v = float(value)
    if not math.isfinite(v) or v > high or v < low or (low_open and v == low):
        raise SemcovError(f"{where}: expected a finite number {'>' if low_open else '>='} {low:g} and <= {high:g}, "
                          f"got {_shown(value)}")
    return v


def generate_mask(
    rows: int, cols: int, *, seed: int, pixels_per_cell: int = 8, params: SceneParams = SceneParams()
) -> np.ndarray:
    """Render a scene as an (rows * ppc, cols * ppc) int16 label mask (-1 unlabelled).

    Args:
        rows, cols: size of the target grid in cells; the scene's layout scales with it.
        seed: random seed.
        pixels_per_cell: mask resolution per grid cell (ppc).
        params: content densities.
    """
    if rows < 2 or cols < 2:
        raise SemcovError(f"map.scene: expected rows and cols >= 2, got {rows}x{cols}")
    if pixels_per_cell < 1:
        raise SemcovError(f"map.scene.pixels_per_cell: expected >= 1, got {pixels_per_cell}")
    rng = np.random.default_rng(seed)
    ppc = pixels_per_cell
    h, w = rows * ppc, cols * ppc
    mask = np.full((h, w), CLEAR, dtype=np.int16)
    area = rows * cols / 100.0

    road = np.zeros((h, w), dtype=bool)
    for axis, length in ((0, rows), (1, cols)):
        n_roads = max(1, int(round(length / params.road_spacing)))
        centres = (np.arange(n_roads) + rng.uniform(0.3, 0.7, n_roads)) * length / n_roads
        for centre in centres:
            half = max(1, int(round(params.road_width * ppc * rng.uniform(0.8, 1.2) / 2)))
            lo, hi = max(0, int(centre * ppc) - half), int(centre * ppc) + half
            if axis == 0:
                road[lo:hi, :] = True
            else:
                road[:, lo:hi] = True

    def count(per_100: float) -> int:
        return int(rng.poisson(per_100 * area))

    def disc(cy: float, cx: float, radius: float) -> tuple[tuple[slice, slice], np.ndarray]:
        """A disc as (window of the mask, bool mask within that window)."""
        y0, x0 = min(h, max(0, int(cy - radius))), min(w, max(0, int(cx - radius)))
        y1, x1 = max(y0, min(h, int(cy + radius) + 1)), max(x0, min(w, int(cx + radius) + 1))
        yy, xx = np.ogrid[y0:y1, x0:x1]
        return (slice(y0, y1), slice(x0, x1)), (yy - cy) ** 2 + (xx - cx) ** 2 <= radius**2

    for _ in range(count(params.tree_clusters_per_100_cells)):
        cy, cx = rng.uniform(0, h), rng.uniform(0, w)
        for _ in range(rng.integers(2, 6)):
            r = params.tree_radius * ppc * rng.uniform(0.6, 1.3)
            win, inside = disc(cy + rng.normal(0, r), cx + rng.normal(0, r), r)
            mask[win][inside & ~road[win]] = TREE

    # buildings: one rectangle per lot of a jittered lattice, clipped to stay off roads and trees
    weights = np.asarray(params.damage_weights, dtype=float)
    weights = weights / weights.sum()
    pitch = 3.5 * ppc
    for ly in np.arange(0, h, pitch):
        for lx in np.arange(0, w, pitch):
            if rng.random() > params.building_fill:
                continue
            bh, bw = (rng.uniform(0.5, 0.95, 2) * pitch).astype(int) + 1
            y0 = int(ly + rng.uniform(0, max(0.0, pitch - bh)))  # bh may exceed the pitch at 1 pixel per cell
            x0 = int(lx + rng.uniform(0, max(0.0, pitch - bw)))
            foot = (slice(y0, min(h, y0 + bh)), slice(x0, min(w, x0 + bw)))
            lot = ~road[foot] & (mask[foot] != TREE)
            if lot.sum() < 0.5 * lot.size or lot.size == 0:
                continue
            level = B_NONE + int(rng.choice(4, p=weights))
            mask[foot][lot] = level
            if level == B_TOTAL and rng.random() < 0.7:  # rubble spills onto the ground around it
                win, inside = disc(y0 + bh / 2, x0 + bw / 2, 0.75 * max(bh, bw))
                mask[win][inside & (mask[win] >= CLEAR) & (mask[win] != TREE)] = BLOCKED

    ys, xs = np.nonzero(road)
    for _ in range(count(params.debris_segments_per_100_cells) if len(ys) else 0):
        k = rng.integers(len(ys))
        seg_len = rng.uniform(1.0, 4.0) * ppc
        horizontal = rng.random() < 0.5
        dy, dx = (params.road_width * ppc, seg_len) if horizontal else (seg_len, params.road_width * ppc)
        seg = (slice(max(int(ys[k] - dy / 2), 0), int(ys[k] + dy / 2)), slice(max(int(xs[k] - dx / 2), 0), int(xs[k] + dx / 2)))
        mask[seg][road[seg]] = BLOCKED

    for _ in range(count(params.pools_per_100_cells)):
        ph, pw = (rng.uniform(0.5, 1.2, 2) * ppc).astype(int) + 1
        y0, x0 = rng.integers(0, h - ph), rng.integers(0, w - pw)
        foot = (slice(y0, y0 + ph), slice(x0, x0 + pw))
        if (mask[foot] == CLEAR).all() and not road[foot].any():
            mask[foot] = POOL

    if params.flood_share > 0:
        noise = cv2.GaussianBlur(rng.standard_normal((h, w)).astype(np.float32), (0, 0), sigmaX=2.5 * ppc)
        floodable = (mask == CLEAR) | (mask == BLOCKED) | (mask == TREE)
        level = np.quantile(noise, 1.0 - params.flood_share)
        mask[(noise >= level) & floodable] = WATER

    ys, xs = np.nonzero(road & (mask == CLEAR))
    for _ in range(count(params.vehicles_per_100_cells) if len(ys) else 0):
        k = rng.integers(len(ys))
        vh, vw = (int(0.5 * ppc) + 1, int(1.0 * ppc) + 1)
        if rng.random() < 0.5:
            vh, vw = vw, vh
        mask[ys[k] : ys[k] + vh, xs[k] : xs[k] + vw] = VEHICLE

    if params.unknown_share > 0:
        noise = cv2.GaussianBlur(rng.standard_normal((h, w)).astype(np.float32), (0, 0), sigmaX=1.0 * ppc)
        level = np.quantile(noise, 1.0 - params.unknown_share)
        mask[noise >= level] = UNLABELLED
    return mask


def generate_grid(
    rows: int,
    cols: int,
    *,
    seed: int,
    pixels_per_cell: int = 8,
    params: SceneParams = SceneParams(),
    cell_size_m: float = DEFAULT_CELL_SIZE_M,
) -> tuple[SemanticGrid, np.ndarray]:
    """A scene aggregated into a rows x cols SemanticGrid; returns (grid, pixel mask)."""
    mask = generate_mask(rows, cols, seed=seed, pixels_per_cell=pixels_per_cell, params=params)
    return grid_from_mask(mask, rows, cols, num_classes=10, cell_size_m=cell_size_m), mask
