"""Training and evaluation data made by the project itself: rendered scenes with exact labels.

Each sample draws its own scene densities, ground sampling distance and layout scale from
`SampleRanges`, so the model sees more variety than any one fixed setting. Samples are addressed by
an integer seed; training and held-out sets use disjoint seed ranges (`TRAIN_SEED0`, `TEST_SEED0`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from semcov.perception.render import render_scene
from semcov.maps.scenes import SceneParams

TRAIN_SEED0 = 0
TEST_SEED0 = 1_000_000
NO_TERRAIN = 10  # training target index of unlabelled pixels (the model's extra output)


@dataclass(frozen=True)
class SampleRanges:
    """Uniform ranges the per-sample scene settings are drawn from (lengths in scene cells)."""

    gsd_m: tuple[float, float] = (0.15, 0.4)
    cell_m: tuple[float, float] = (3.5, 4.5)
    road_spacing: tuple[float, float] = (4.0, 8.0)
    road_width: tuple[float, float] = (0.9, 1.6)
    building_fill: tuple[float, float] = (0.5, 0.95)
    tree_clusters_per_100_cells: tuple[float, float] = (0.5, 3.0)
    pools_per_100_cells: tuple[float, float] = (0.3, 2.0)
    vehicles_per_100_cells: tuple[float, float] = (0.5, 3.0)
    debris_segments_per_100_cells: tuple[float, float] = (0.5, 3.0)
    flood_share: tuple[float, float] = (0.0, 0.25)
    unknown_share: tuple[float, float] = (0.0, 0.04)


def sample_settings(seed: int, ranges: SampleRanges = SampleRanges()) -> tuple[float, float, SceneParams]:
    """(gsd_m, cell_m, SceneParams) drawn for sample `seed`."""
    rng = np.random.default_rng([seed, 0x5E6])
    draw = {name: float(rng.uniform(*getattr(ranges, name))) for name in SampleRanges.__dataclass_fields__}
    gsd, cell = draw.pop("gsd_m"), draw.pop("cell_m")
    d = rng.dirichlet((2.0, 1.5, 1.5, 1.5))
    damage = (float(d[0]), float(d[1]), float(d[2]), float(d[3]))
    return gsd, cell, SceneParams(damage_weights=damage, **draw)


def render_sample(seed: int, size: int | tuple[int, int] = 256, ranges: SampleRanges = SampleRanges(),
                  water_style: str = "muddy", warp_m: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """One rendered sample: (image (H, W, 3) uint8 RGB, mask (H, W) int16, -1 unlabelled).

    `water_style` and `warp_m` (metres) select the out-of-training styles of `render.render_scene`.
    """
    h, w = (size, size) if isinstance(size, int) else size
    gsd, cell, params = sample_settings(seed, ranges)
    return render_scene(h, w, seed=seed, gsd_m=gsd, cell_m=cell, params=params, water_style=water_style, warp_m=warp_m)


def sample_style(seed: int, clean_water_share: float = 0.0, warp_max_m: float = 0.0) -> tuple[str, float]:
    """(water_style, warp_m) drawn for sample `seed`: clean water with probability `clean_water_share`,
    a warp uniform in [0, warp_max_m] metres."""
    rng = np.random.default_rng([seed, 0x57E])
    water = "clean" if rng.random() < clean_water_share else "muddy"
    return water, float(rng.uniform(0, warp_max_m)) if warp_max_m > 0 else 0.0


def render_set(seeds, size: int | tuple[int, int] = 256, progress: bool = False,
               clean_water_share: float = 0.0, warp_max_m: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Stack samples: images (N, H, W, 3) uint8 and masks (N, H, W) int16.

    With `clean_water_share` / `warp_max_m` each sample draws its style by `sample_style`; both 0
    (the default) reproduce the shipped weights' training set.
    """
    seeds = list(seeds)
    if progress:
        from tqdm import tqdm

        seeds = tqdm(seeds, desc="render", unit="img")
    pairs = []
    for s in seeds:
        water, warp = sample_style(s, clean_water_share, warp_max_m)
        pairs.append(render_sample(s, size, water_style=water, warp_m=warp))
    return np.stack([p[0] for p in pairs]), np.stack([p[1] for p in pairs])


def training_target(mask: np.ndarray, num_classes: int = 10) -> np.ndarray:
    """Class ids as int64 targets with unlabelled pixels mapped to the extra "no terrain" index."""
    mask = np.asarray(mask).astype(np.int64)
    return np.where((mask >= 0) & (mask < num_classes), mask, num_classes)
