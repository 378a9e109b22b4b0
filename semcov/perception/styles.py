"""Style families of rendered training and evaluation scenes, for leave-one-style-out evaluation.

A style family is a way of drawing scenes that a model can be trained on or held out from:

- "grid": `semcov.maps.scenes` lattice layouts (straight road grid, axis-aligned lots) with the
  tile-map materials and muddy flood water (what the first shipped weights saw);
- "organic": curved roads and houses rotated along them (`layouts.organic_layout`), realistic
  roof and road materials, clean or muddy water;
- "riverside": a meandering river with flooded banks, bridges, tree belts and scattered rotated
  buildings (`layouts.riverside_layout`), realistic materials, clean or muddy water;
- "rural": farmland: crop parcels (rows, stubble, ploughed furrows, bare soil, meadow), dirt tracks
  and perhaps a paved road, farmsteads of barns and houses, hedgerows, woods, orchards, ponds and
  ditches (`layouts.rural_layout`), realistic materials, clean or muddy water;
- "downtown": a rotated street grid of avenues and narrow streets, blocks of large flat-roofed
  buildings, parking lots full of cars, a plaza or park, collapsed blocks with rubble on the
  street, flooded streets (`layouts_downtown.downtown_layout`), realistic materials;
- "settlement": a dense informal settlement on bare ground: many small buildings packed along
  winding unpaved lanes, one paved road, sparse trees, clusters of heavy damage and debris
  (`layouts_settlement.settlement_layout`), realistic materials.

Every sample draws its family's settings (ground sampling distance 0.15-0.4 m/px, water style,
layout) from its seed; `camera=True` then applies a seeded camera model (blur, JPEG, haze, white
balance, exposure, noise: `augment.photometric`), as a held-out set should look unlike clean
renders. Training sets name the families they draw from; a sample's family is chosen by its seed.
"""

from __future__ import annotations

import numpy as np

from semcov.core.errors import SemcovError

FAMILIES = ("grid", "organic", "riverside", "rural", "downtown", "settlement")
GSD_RANGE_M = (0.15, 0.4)


def check_families(names) -> tuple[str, ...]:
    """The family names as a tuple, or a SemcovError naming an unknown or missing one."""
    names = tuple(names)
    bad = [n for n in names if n not in FAMILIES]
    if bad or not names:
        raise SemcovError(f"styles: unknown style families {bad}; expected some of {list(FAMILIES)}" if bad
                          else f"styles: no style family given; expected some of {list(FAMILIES)}")
    return names


def sample_gsd_m(seed: int, family: str) -> float:
    """Ground sampling distance (metres per pixel) sample `seed` of `family` is rendered at."""
    from semcov.perception.data import sample_settings

    check_families([family])
    if family == "grid":
        return sample_settings(seed)[0]
    return float(np.random.default_rng([seed, 0x57F1]).uniform(*GSD_RANGE_M))


def render_family(seed: int, size: int | tuple[int, int], family: str, camera: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """One sample of `family`: (image (H, W, 3) uint8 RGB, mask (H, W) int16, -1 unlabelled), at
    `sample_gsd_m(seed, family)` metres per pixel."""
    from semcov.perception.augment import photometric
    from semcov.perception.data import render_sample, sample_style
    from semcov.perception.layouts import organic_layout, riverside_layout, rural_layout
    from semcov.perception.layouts_downtown import downtown_layout
    from semcov.perception.layouts_settlement import settlement_layout
    from semcov.perception.render import AerialStyle, render_aerial

    h, w = (size, size) if isinstance(size, int) else size
    gsd = sample_gsd_m(seed, family)
    if family == "grid":
        water, warp = sample_style(seed)
        image, mask = render_sample(seed, (h, w), water_style=water, warp_m=warp)
    else:
        rng = np.random.default_rng([seed, 0x57F1])
        rng.uniform()  # the draw of sample_gsd_m
        water = "clean" if rng.random() < 0.6 else "muddy"
        draw = {"organic": organic_layout, "riverside": riverside_layout, "rural": rural_layout,
                "downtown": downtown_layout, "settlement": settlement_layout}[family]
        lay = draw(h, w, seed=seed, gsd_m=gsd)
        image = render_aerial(lay.mask, seed=seed + 7919, gsd_m=gsd, style=AerialStyle(water_style=water, materials="real"),
                              hints=lay.hints())
        mask = lay.mask
    if camera:
        image = photometric(image, np.random.default_rng([seed, 0xCA3]))
    return image, mask


def family_of(seed: int, families) -> str:
    """The family sample `seed` is drawn from in a set mixing `families` (uniform, seeded)."""
    families = check_families(families)
    return families[int(np.random.default_rng([seed, 0xFA3]).integers(len(families)))]


def render_family_set(seeds, size: int, families, camera: bool = False, progress: bool = False) -> tuple[list, list, list]:
    """Samples `seeds`, each from `family_of(seed, families)`: (images, masks, family names)."""
    families = check_families(families)
    seeds = list(seeds)
    if progress:
        from tqdm import tqdm

        seeds = tqdm(seeds, desc="render", unit="img")
    images, masks, names = [], [], []
    for s in seeds:
        f = family_of(s, families)
        im, m = render_family(s, size, f, camera)
        images.append(im)
        masks.append(m)
        names.append(f)
    return images, masks, names
